/*
 * tfcbf_types.h - real type, literal/maths macros and status codes of the
 * tfcbf runtime (the hand-written C that every generated controller copies).
 *
 * Real type
 *   tfcbf_real is double by default. Define TFCBF_REAL_FLOAT (e.g.
 *   -DTFCBF_REAL_FLOAT) for a single-precision build, as wanted on an FPU that
 *   only does float (Cortex-M4F). Runtime code never writes a bare floating
 *   literal or calls a double libm function directly; it uses
 *     TFCBF_R(1.0)        the literal in the real type (1.0 or 1.0f); the
 *                         argument must be a floating literal (with '.' or
 *                         an exponent), since the float build appends 'f'
 *     TFCBF_SQRT(x) ...   sqrt/sqrtf, fabs/fabsf, pow/powf, exp/expf, log/logf
 *     TFCBF_INF           +infinity in the real type (HUGE_VAL / HUGE_VALF)
 *     TFCBF_ISFINITE(x)   C99 type-generic isfinite
 *   so that the float build has no hidden promotion to double; it is compiled
 *   with -Wdouble-promotion -Werror in the tests.
 *
 * Status codes
 *   0 is success, positive values are non-error conditions, negative values
 *   are errors. tfcbf_status_message() (tfcbf_status.c) maps each code to a
 *   constant string. The Python mirror is tfcbf_gen.qp (STATUS_* constants);
 *   a test keeps the two in step.
 */
#ifndef TFCBF_TYPES_H
#define TFCBF_TYPES_H

#include <math.h>

#ifdef TFCBF_REAL_FLOAT
typedef float tfcbf_real;
#define TFCBF_R(x) x##f
#define TFCBF_SQRT(x) sqrtf(x)
#define TFCBF_FABS(x) fabsf(x)
#define TFCBF_POW(x, y) powf((x), (y))
#define TFCBF_EXP(x) expf(x)
#define TFCBF_LOG(x) logf(x)
#define TFCBF_INF HUGE_VALF
#else
typedef double tfcbf_real;
#define TFCBF_R(x) x
#define TFCBF_SQRT(x) sqrt(x)
#define TFCBF_FABS(x) fabs(x)
#define TFCBF_POW(x, y) pow((x), (y))
#define TFCBF_EXP(x) exp(x)
#define TFCBF_LOG(x) log(x)
#define TFCBF_INF HUGE_VAL
#endif

#define TFCBF_ISFINITE(x) isfinite(x)

/* Relative rounding tolerance of the QP's final check a.u + eps >= c (tfcbf_qp.c). */
#ifdef TFCBF_REAL_FLOAT
#define TFCBF_QP_TOL TFCBF_R(1e-4)
#else
#define TFCBF_QP_TOL TFCBF_R(1e-9)
#endif

typedef enum tfcbf_status {
    /* success */
    TFCBF_OK = 0,
    /* success, no barrier term active: u = the point of the box closest to 0, eps = 0,
       H = +inf */
    TFCBF_INACTIVE = 1,
    /* errors */
    TFCBF_ERR_ARG = -1,       /* NULL pointer or dimension <= 0 */
    TFCBF_ERR_NONFINITE = -2, /* NaN or infinity where a finite value is needed */
    TFCBF_ERR_WEIGHT = -3,    /* weight q_i <= 0 or slack weight p <= 0 */
    TFCBF_ERR_BOUNDS = -4,    /* lb > ub, NaN bound, lb = +inf or ub = -inf */
    TFCBF_ERR_NUMERIC = -5,   /* result not finite (overflow) */
    TFCBF_ERR_EVAL = -6,      /* a generated function reported failure */
    TFCBF_ERR_OVERFLOW = -7,  /* finite inputs, but an intermediate overflowed (H, rho(H),
                                 1/p, a_i^2/q_i, ...): no answer meets the constraint */
    TFCBF_ERR_TIME = -8       /* t < 0: the controller is defined from t = 0 on */
} tfcbf_status;

#ifdef __cplusplus
extern "C" {
#endif

/* Constant, human-readable text for a status code; never NULL. */
const char *tfcbf_status_message(int status);

#ifdef __cplusplus
}
#endif

#endif /* TFCBF_TYPES_H */
