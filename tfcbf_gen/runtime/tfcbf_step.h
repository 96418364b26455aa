/*
 * tfcbf_step.h - the hand-written part of one agent's control step.
 *
 * A generated step function evaluates the CasADi barrier and dynamics functions and
 * hands their values to tfcbf_step_qp(), which forms the paper's QP constraint (CLF)
 *
 *   dH/dx_k (f_k + g_k u) + dH/dt >= delta_k - rho_k(H) - eps,
 *   rho_k(r) = alpha sgn(r)|r|^(1+1/mu) + beta sgn(r)|r|^(1-1/mu)     (eq. (rho)),
 *
 * i.e. a . u + eps >= c with a = g_k^T dH/dx_k^T, c = delta - rho(H) - dH/dt - dH/dx_k f_k,
 * and solves it exactly (tfcbf_qp.h).  The same arithmetic, in the same order, is in
 * tfcbf_gen/controller.py; the two closed loops agree to rounding.
 *
 * Statuses of a generated step function <name>_<agent>_step(xbar, t, u, eps, H), checked
 * in this order at its entry:
 *   TFCBF_ERR_ARG        a NULL pointer;
 *   TFCBF_ERR_NONFINITE  t or any entry of xbar is NaN or infinite (whatever t is, also
 *                        after every task is discharged, and also for a neighbour's state
 *                        that only discharged terms read);
 *   TFCBF_ERR_TIME       t < 0 (the barrier is designed for t >= 0 only);
 *   TFCBF_INACTIVE       every term is discharged (t beyond the last switching instant):
 *                        u = the point of the box closest to 0, eps = 0, H = +inf;
 * then, with every input finite:
 *   TFCBF_ERR_OVERFLOW   H, dH/dt, rho(H) or the QP overflowed (e.g. a huge |H| far from
 *                        the design range); u and eps are not a valid answer;
 *   TFCBF_ERR_EVAL       a CasADi function failed;
 *   TFCBF_OK             u, eps solve the QP (tfcbf_qp.h), H is the barrier value.
 * A discharged term cannot influence H, however large its h: it enters the smooth minimum
 * as the constant 1e20 (BIG in tfcbf_gen/barrier.py), not as h + 1e20.
 */
#ifndef TFCBF_STEP_H
#define TFCBF_STEP_H

#include "tfcbf_types.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Constant data of one agent's controller (written by the generator). */
typedef struct tfcbf_agent_config {
    int n;                           /* own states */
    int m;                           /* inputs */
    int p;                           /* barrier terms */
    tfcbf_real alpha;                /* rho gains */
    tfcbf_real beta;
    tfcbf_real gamma1;               /* 1 + 1/mu */
    tfcbf_real gamma2;               /* 1 - 1/mu */
    tfcbf_real delta;                /* robustness term delta_k */
    tfcbf_real slack_weight;         /* p: weight of eps^2 / 2 */
    const tfcbf_real *input_weight;  /* q, m entries */
    const tfcbf_real *u_min;         /* m entries, -TFCBF_INF where unbounded */
    const tfcbf_real *u_max;         /* m entries, +TFCBF_INF where unbounded */
    const tfcbf_real *deactivation;  /* p entries: term j is active for t <= deactivation[j] */
} tfcbf_agent_config;

/* Work entries tfcbf_step_qp needs for m inputs. */
#define TFCBF_STEP_WORK_SIZE(m) (3 * (m))

/* Step C: mask[j] = 1 if t <= deactivation[j], else 0.  Returns the number of active terms. */
int tfcbf_mask(int p, const tfcbf_real *deactivation, tfcbf_real t, tfcbf_real *mask);

/* rho_k(r) of eq. (rho), with sgn(0) = 0. */
tfcbf_real tfcbf_rho(tfcbf_real r, tfcbf_real alpha, tfcbf_real beta, tfcbf_real gamma1,
                     tfcbf_real gamma2);

/* Form and solve the QP.  dH_dx: n entries; f: n; g: n x m, column-major (CasADi's layout);
 * work: TFCBF_STEP_WORK_SIZE(m).  Writes u (m) and eps; returns a tfcbf_status. */
int tfcbf_step_qp(const tfcbf_agent_config *cfg, tfcbf_real H, const tfcbf_real *dH_dx,
                  tfcbf_real dH_dt, const tfcbf_real *f, const tfcbf_real *g,
                  tfcbf_real *work, tfcbf_real *u, tfcbf_real *eps);

#ifdef __cplusplus
}
#endif

#endif /* TFCBF_STEP_H */
