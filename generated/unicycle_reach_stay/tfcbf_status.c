/*
 * tfcbf_status.c - messages for the status codes of tfcbf_types.h.
 * tfcbf_gen/synthesis/status.py reads these texts and the codes of tfcbf_types.h: keep one
 * case label and one return of a string literal per code.
 */
#include "tfcbf_types.h"

/* The link-time guard of tfcbf_types.h: link this runtime once per binary. */
const char TFCBF_RUNTIME_GUARD = 0;

const char *tfcbf_status_message(int status)
{
    switch (status) {
    case TFCBF_OK:
        return "ok";
    case TFCBF_INACTIVE:
        return "ok, no barrier term active";
    case TFCBF_ERR_ARG:
        return "bad argument (NULL pointer or dimension <= 0)";
    case TFCBF_ERR_NONFINITE:
        return "non-finite input";
    case TFCBF_ERR_WEIGHT:
        return "weight not positive";
    case TFCBF_ERR_BOUNDS:
        return "inconsistent input bounds";
    case TFCBF_ERR_NUMERIC:
        return "non-finite result";
    case TFCBF_ERR_EVAL:
        return "function evaluation failed";
    case TFCBF_ERR_OVERFLOW:
        return "overflow: the constraint cannot be met in floating point";
    case TFCBF_ERR_TIME:
        return "time before the start (t < 0)";
    default:
        return "unknown status";
    }
}
