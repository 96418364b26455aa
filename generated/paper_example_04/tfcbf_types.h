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
 *     TFCBF_SQRT(x) ...   sqrt/sqrtf, and likewise EXP LOG SIN COS TAN ASIN ACOS
 *                         ATAN ATAN2 SINH COSH TANH POW FABS FMIN FMAX FLOOR CEIL
 *                         FMOD ERF EXPM1 LOG1P COPYSIGN
 *     TFCBF_INF           +infinity in the real type (HUGE_VAL / HUGE_VALF)
 *     TFCBF_ISFINITE(x)   C99 type-generic isfinite
 *   so that the float build has no hidden promotion to double; it is compiled
 *   with -Wdouble-promotion -Wfloat-conversion -Werror in the tests.  The
 *   CasADi-generated files are rewritten to the same macros by the generator
 *   (tfcbf_gen/codegen/cfloat.py); in the double build every macro expands to the very
 *   tokens CasADi wrote.
 *
 * Status codes
 *   0 is success, positive values are non-error conditions, negative values
 *   are errors. tfcbf_status_message() (tfcbf_status.c) maps each code to a
 *   constant string. tfcbf_gen/synthesis/status.py reads this enum (keep the
 *   `TFCBF_NAME = value,` form), so Python and C cannot disagree.
 */
#ifndef TFCBF_TYPES_H
#define TFCBF_TYPES_H

#include <math.h>

#ifdef TFCBF_REAL_FLOAT
typedef float tfcbf_real;
#define TFCBF_R(x) x##f
#define TFCBF_SQRT(x) sqrtf(x)
#define TFCBF_EXP(x) expf(x)
#define TFCBF_LOG(x) logf(x)
#define TFCBF_SIN(x) sinf(x)
#define TFCBF_COS(x) cosf(x)
#define TFCBF_TAN(x) tanf(x)
#define TFCBF_ASIN(x) asinf(x)
#define TFCBF_ACOS(x) acosf(x)
#define TFCBF_ATAN(x) atanf(x)
#define TFCBF_ATAN2(x, y) atan2f((x), (y))
#define TFCBF_SINH(x) sinhf(x)
#define TFCBF_COSH(x) coshf(x)
#define TFCBF_TANH(x) tanhf(x)
#define TFCBF_POW(x, y) powf((x), (y))
#define TFCBF_FABS(x) fabsf(x)
/* fminf/fmaxf inline, with newlib's semantics to the bit (x NaN yields y, else y NaN
 * yields x; equal arguments, +0 and -0 included, yield y): newlib's are calls through
 * __fpclassifyf, a few dozen instructions each on a Cortex-M4F. */
#define TFCBF_FMIN(x, y) tfcbf_fminf((x), (y))
#define TFCBF_FMAX(x, y) tfcbf_fmaxf((x), (y))
static inline float tfcbf_fminf(float x, float y)
{
    return x != x ? y : (y != y ? x : (x < y ? x : y));
}
static inline float tfcbf_fmaxf(float x, float y)
{
    return x != x ? y : (y != y ? x : (x > y ? x : y));
}
#define TFCBF_FLOOR(x) floorf(x)
#define TFCBF_CEIL(x) ceilf(x)
#define TFCBF_FMOD(x, y) fmodf((x), (y))
#define TFCBF_ERF(x) erff(x)
#define TFCBF_EXPM1(x) expm1f(x)
#define TFCBF_LOG1P(x) log1pf(x)
#define TFCBF_COPYSIGN(x, y) copysignf((x), (y))
#define TFCBF_INF HUGE_VALF
#define TFCBF_REAL_NAME float
#else
typedef double tfcbf_real;
#define TFCBF_R(x) x
#define TFCBF_SQRT(x) sqrt(x)
#define TFCBF_EXP(x) exp(x)
#define TFCBF_LOG(x) log(x)
#define TFCBF_SIN(x) sin(x)
#define TFCBF_COS(x) cos(x)
#define TFCBF_TAN(x) tan(x)
#define TFCBF_ASIN(x) asin(x)
#define TFCBF_ACOS(x) acos(x)
#define TFCBF_ATAN(x) atan(x)
#define TFCBF_ATAN2(x, y) atan2((x), (y))
#define TFCBF_SINH(x) sinh(x)
#define TFCBF_COSH(x) cosh(x)
#define TFCBF_TANH(x) tanh(x)
#define TFCBF_POW(x, y) pow((x), (y))
#define TFCBF_FABS(x) fabs(x)
#define TFCBF_FMIN(x, y) fmin((x), (y))
#define TFCBF_FMAX(x, y) fmax((x), (y))
#define TFCBF_FLOOR(x) floor(x)
#define TFCBF_CEIL(x) ceil(x)
#define TFCBF_FMOD(x, y) fmod((x), (y))
#define TFCBF_ERF(x) erf(x)
#define TFCBF_EXPM1(x) expm1(x)
#define TFCBF_LOG1P(x) log1p(x)
#define TFCBF_COPYSIGN(x, y) copysign((x), (y))
#define TFCBF_INF HUGE_VAL
#define TFCBF_REAL_NAME double
#endif

#define TFCBF_ISFINITE(x) isfinite(x)

/* Relative rounding tolerance of the QP's final check a.u + eps >= c (tfcbf_qp.c). */
#ifdef TFCBF_REAL_FLOAT
#define TFCBF_QP_TOL TFCBF_R(1e-4)
#else
#define TFCBF_QP_TOL TFCBF_R(1e-9)
#endif

/* The larger of two integer constants (work-array sizes from CasADi's _SZ_* macros). */
#define TFCBF_SZ_MAX(a, b) ((a) > (b) ? (a) : (b))

/*
 * Link-time guard.  The runtime (tfcbf_status.c) defines one constant whose name carries
 * the runtime version and the real type, e.g. tfcbf_runtime_v1_double, and every
 * generated controller's configuration points at it.  A controller compiled for float
 * linked against a double runtime, or against a runtime of another version, therefore
 * fails to link ("undefined reference to tfcbf_runtime_v1_float") instead of computing
 * garbage.  TFCBF_REAL_TAG(name) appends the real type the same way (the generated
 * functions' own guard, <name>_fns_float / <name>_fns_double).  Bump the version with any
 * change of the runtime's calling conventions or structures.
 */
#define TFCBF_RUNTIME_VERSION 1
#ifdef TFCBF_REAL_FLOAT
#define TFCBF_RUNTIME_GUARD tfcbf_runtime_v1_float
#define TFCBF_REAL_TAG(name) name##_float
#else
#define TFCBF_RUNTIME_GUARD tfcbf_runtime_v1_double
#define TFCBF_REAL_TAG(name) name##_double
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

/* The link-time guard (above), defined once by the runtime. */
extern const char TFCBF_RUNTIME_GUARD;

/* Constant, human-readable text for a status code; never NULL. */
const char *tfcbf_status_message(int status);

#ifdef __cplusplus
}
#endif

#endif /* TFCBF_TYPES_H */
