/*
 * tfcbf_step.c - the task row of the per-agent QP and its solution; see tfcbf_step.h.
 * No allocation, no I/O, no global state.
 *
 * Continuous row (the paper's constraint (CLF), cfg->sampled == 0):
 *   a = g_k^T dH/dx_k^T,   c = delta - rho(H) - dH/dt - dH/dx_k f_k,
 *   rho(r) = alpha sgn(r)|r|^(1+1/mu) + beta sgn(r)|r|^(1-1/mu)             (eq. (rho)).
 *
 * Sampled row (the default, cfg->sampled == 1).  Under zero-order hold with period dt the
 * one-step condition  H(x_{i+1}, t_{i+1}) - H(x_i, t_i) >= dt (delta - rho(H))  (the
 * discrete counterpart of (CLF)) is linearised in u; the row keeps a and caps c where one
 * period cannot deliver the ascent the row asks for.  The QP moves u along d = Q^{-1} a^T
 * (d_i = a_i / q_i), i.e. the own state along v = g_k d, with w = a . d.  If the gradient
 * is L-Lipschitz along the step, dH/dx_k v >= w - L |v|^2 s after moving s = dt lam along
 * v, so the ascent persists for lam <= w / (dt L |v|^2); the row asks lam = c / w.  L is the
 * Frobenius norm of d2H/dx_k2 at the sample (the local value; all directions count: at the
 * centre of a norm disc the curvature is tangential, 1/|e|).  Hence
 *   c_s = min(c, theta w^2 / (dt L |v|^2))     (L |v|^2 > 0; c_s = c otherwise),
 * theta = cfg->theta in (0, 1].  Far from the top of the barrier the cap is inactive and the
 * row is (CLF); near it the demanded ascent shrinks with the distance to the top instead of
 * overshooting it (which reverses the gradient and the input every period).
 * The same operations, in the same order, are in tfcbf_gen/control/controller.py.
 */
#include "tfcbf_step.h"

#include <stdint.h>

#include "tfcbf_qp.h"

/* No fused multiply-add, as in tfcbf_qp.c: the assembly of a and c must round as the
 * Python reference does (the build files also pass -ffp-contract=off). */
#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#endif

int tfcbf_mask(int p, const tfcbf_real *deactivation, tfcbf_real t, tfcbf_real *mask)
{
    int j;
    int active = 0;
    for (j = 0; j < p; ++j) {
        if (t <= deactivation[j]) {
            mask[j] = TFCBF_R(1.0);
            ++active;
        } else {
            mask[j] = TFCBF_R(0.0);
        }
    }
    return active;
}

/*
 * r^gamma1 and r^gamma2 for r > 0, weighted.  The double build calls pow twice, as
 * tfcbf_gen/control/controller.py does (bit parity).  The float build writes r^gamma =
 * exp(gamma log r): one logf and two expf cost about 200 instructions on a Cortex-M4F where
 * two newlib powf cost about 480, and the link needs no powf (1.9 KB of flash with its
 * rintf; benchmarks/bench_m4.py before and after, README "Firmware").  Error of each term (u = 2^-24; an ulp is at most 2u relative): log r is within
 * 2u relatively and the product gamma log r adds u, so the exponent is within
 * 3 u |gamma log r| absolutely, and exp adds one ulp: relative error
 * <= (3 |gamma log r| + 2) u, e.g. 1.6e-6 at r = 1e3, gamma = 1.25 (powf: 1 ulp).  The
 * range is powf's: exp overflows to +inf exactly where r^gamma exceeds FLT_MAX (to within
 * that error), and underflows to 0 where r^gamma is below the smallest float.
 */
static tfcbf_real tfcbf_rho_pos(tfcbf_real r, tfcbf_real alpha, tfcbf_real beta,
                                tfcbf_real gamma1, tfcbf_real gamma2)
{
#ifdef TFCBF_REAL_FLOAT
    const tfcbf_real l = TFCBF_LOG(r);
    return alpha * TFCBF_EXP(gamma1 * l) + beta * TFCBF_EXP(gamma2 * l);
#else
    return alpha * TFCBF_POW(r, gamma1) + beta * TFCBF_POW(r, gamma2);
#endif
}

tfcbf_real tfcbf_rho(tfcbf_real r, tfcbf_real alpha, tfcbf_real beta, tfcbf_real gamma1,
                     tfcbf_real gamma2)
{
    /* one call site, so the float build inlines one copy of the log and exp calls */
    const tfcbf_real s = r < TFCBF_R(0.0) ? -r : r;
    tfcbf_real v;
    if (!(s > TFCBF_R(0.0))) {
        return TFCBF_R(0.0); /* sgn(0) = 0 */
    }
    v = tfcbf_rho_pos(s, alpha, beta, gamma1, gamma2);
    return r < TFCBF_R(0.0) ? -v : v;
}

int tfcbf_step_row(const tfcbf_agent_config *cfg, tfcbf_real H, const tfcbf_real *dH_dx,
                   tfcbf_real dH_dt, const tfcbf_real *f, const tfcbf_real *g, tfcbf_real *a,
                   tfcbf_real *c)
{
    tfcbf_real lf = TFCBF_R(0.0);
    int i;
    int r;
    if (!TFCBF_ISFINITE(H) || !TFCBF_ISFINITE(dH_dt)) {
        return TFCBF_ERR_NONFINITE;
    }
    for (i = 0; i < cfg->m; ++i) {
        tfcbf_real s = TFCBF_R(0.0);
        for (r = 0; r < cfg->n; ++r) {
            s += dH_dx[r] * g[i * cfg->n + r];
        }
        a[i] = s;
    }
    for (r = 0; r < cfg->n; ++r) {
        lf += dH_dx[r] * f[r];
    }
    *c = cfg->delta - tfcbf_rho(H, cfg->alpha, cfg->beta, cfg->gamma1, cfg->gamma2) - dH_dt - lf;
    return TFCBF_OK;
}

tfcbf_real tfcbf_step_directions(const tfcbf_agent_config *cfg, const tfcbf_real *a,
                                 const tfcbf_real *g, tfcbf_real *vv)
{
    tfcbf_real w = TFCBF_R(0.0);
    tfcbf_real acc = TFCBF_R(0.0);
    int i;
    int r;
    for (i = 0; i < cfg->m; ++i) {
        w += a[i] * a[i] / cfg->input_weight[i];
    }
    for (r = 0; r < cfg->n; ++r) {
        tfcbf_real s = TFCBF_R(0.0);
        for (i = 0; i < cfg->m; ++i) {
            s += g[i * cfg->n + r] * (a[i] / cfg->input_weight[i]);
        }
        acc += s * s;
    }
    *vv = acc;
    return w;
}

tfcbf_real tfcbf_step_cap(tfcbf_real c, tfcbf_real w, tfcbf_real vv, tfcbf_real L,
                          tfcbf_real dt, tfcbf_real theta)
{
    tfcbf_real kappa = L * vv;
    tfcbf_real cap;
    if (kappa > TFCBF_R(0.0)) {
        cap = theta * w * w / (dt * kappa);
        if (c > cap) {
            return cap;
        }
    }
    return c;
}

/* The encoding of a tfcbf_real as an unsigned integer of its width: sign, exponent,
 * fraction (IEEE 754 binary32 / binary64, which the runtime assumes throughout). */
#ifdef TFCBF_REAL_FLOAT
typedef uint32_t tfcbf_bits;
#define TFCBF_BITS_MAGNITUDE UINT32_C(0x7FFFFFFF) /* all but the sign */
#define TFCBF_BITS_EXPONENT UINT32_C(0x7F800000)  /* the exponent field */
#else
typedef uint64_t tfcbf_bits;
#define TFCBF_BITS_MAGNITUDE UINT64_C(0x7FFFFFFFFFFFFFFF)
#define TFCBF_BITS_EXPONENT UINT64_C(0x7FF0000000000000)
#endif

/* The magnitude bits of x: at least TFCBF_BITS_EXPONENT (exponent field all ones) exactly
 * when x is infinite or NaN.  (A union reads the encoding, as C99 TC3 allows.) */
static tfcbf_bits tfcbf_magnitude_bits(tfcbf_real x)
{
    union {
        tfcbf_real r;
        tfcbf_bits b;
    } v;
    v.r = x;
    return v.b & TFCBF_BITS_MAGNITUDE;
}

int tfcbf_step_check(const tfcbf_real *xbar, int nbar, tfcbf_real t, const tfcbf_real *u,
                     const tfcbf_real *eps, const tfcbf_real *H)
{
    /* One integer comparison for the whole state: the largest magnitude encoding.  No
     * floating-point operation touches a non-finite input, so an infinite or NaN state
     * raises no floating-point exception (an FPU trap the firmware enabled would fire on
     * x - x), and -ffinite-math-only cannot fold the test away. */
    tfcbf_bits worst;
    tfcbf_bits b;
    int i;
    if (xbar == 0 || u == 0 || eps == 0 || H == 0) {
        return TFCBF_ERR_ARG;
    }
    worst = tfcbf_magnitude_bits(t);
    for (i = 0; i < nbar; ++i) {
        b = tfcbf_magnitude_bits(xbar[i]);
        worst = b > worst ? b : worst;
    }
    if (worst >= TFCBF_BITS_EXPONENT) {
        return TFCBF_ERR_NONFINITE;
    }
    return t < TFCBF_R(0.0) ? TFCBF_ERR_TIME : TFCBF_OK;
}

int tfcbf_step_discharged(const tfcbf_agent_config *cfg, tfcbf_real *u, tfcbf_real *eps,
                          tfcbf_real *H)
{
    int i;
    for (i = 0; i < cfg->m; ++i) {
        u[i] = cfg->u_min[i] > TFCBF_R(0.0) ? cfg->u_min[i]
             : (cfg->u_max[i] < TFCBF_R(0.0) ? cfg->u_max[i] : TFCBF_R(0.0));
    }
    *eps = TFCBF_R(0.0);
    *H = TFCBF_INF;
    return TFCBF_INACTIVE;
}

int tfcbf_step_task_row(const tfcbf_agent_config *cfg, tfcbf_real H, const tfcbf_real *dH_dx,
                        tfcbf_real dH_dt, tfcbf_real L, const tfcbf_real *f,
                        const tfcbf_real *g, tfcbf_real *a, tfcbf_real *c)
{
    tfcbf_real vv;
    tfcbf_real w;
    if (tfcbf_step_row(cfg, H, dH_dx, dH_dt, f, g, a, c) != TFCBF_OK) {
        return TFCBF_ERR_OVERFLOW; /* every input was finite: H or dH/dt overflowed */
    }
    if (cfg->sampled && *c > TFCBF_R(0.0) && TFCBF_ISFINITE(*c)) {
        /* the cap is positive, so a c <= 0 is never capped */
        w = tfcbf_step_directions(cfg, a, g, &vv);
        *c = tfcbf_step_cap(*c, w, vv, L, cfg->dt, cfg->theta);
    }
    return TFCBF_OK;
}

int tfcbf_step_solve(const tfcbf_agent_config *cfg, const tfcbf_real *a, tfcbf_real c,
                     tfcbf_real *work, tfcbf_real *u, tfcbf_real *eps)
{
    tfcbf_real lam;
    return tfcbf_qp_solve(cfg->m, a, c, cfg->input_weight, cfg->slack_weight, cfg->u_min,
                          cfg->u_max, 0, work, u, eps, &lam);
}

int tfcbf_step_finish(const tfcbf_agent_config *cfg, int status, tfcbf_real *scratch,
                      tfcbf_real *u, tfcbf_real *eps, tfcbf_real *H)
{
    const int n = cfg->n;
    const int m = cfg->m;
    const tfcbf_real *dt_L = scratch + TFCBF_STEP_DT_L(n, m);
    tfcbf_real *a = scratch + TFCBF_STEP_A(n, m);
    tfcbf_real lam;
    tfcbf_real c;
    if (status == TFCBF_INACTIVE) {
        return tfcbf_step_discharged(cfg, u, eps, H);
    }
    if (status != TFCBF_OK) {
        return status;
    }
    status = tfcbf_step_task_row(cfg, *H, scratch + TFCBF_STEP_DH_DX(n, m), dt_L[0],
                                 cfg->sampled ? dt_L[1] : TFCBF_R(0.0),
                                 scratch + TFCBF_STEP_F(n, m), scratch + TFCBF_STEP_G(n, m), a,
                                 &c);
    if (status != TFCBF_OK) {
        return status;
    }
    /* the QP directly, not through tfcbf_step_solve: one frame less on the step's stack */
    status = tfcbf_qp_solve_row(m, a, c, cfg->input_weight, cfg->slack_weight, cfg->u_min,
                                cfg->u_max, a + m, u, eps, &lam);
    /* every input was finite: a non-finite intermediate of the QP is an overflow */
    return status == TFCBF_ERR_NONFINITE ? TFCBF_ERR_OVERFLOW : status;
}
