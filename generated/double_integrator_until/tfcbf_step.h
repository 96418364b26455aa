/*
 * tfcbf_step.h - the hand-written part of one agent's control step.
 *
 * A generated step function evaluates the CasADi barrier and dynamics functions, forms the
 * task row a . u + eps >= c with tfcbf_step_row() (the paper's constraint (CLF)
 *
 *   dH/dx_k (f_k + g_k u) + dH/dt >= delta_k - rho_k(H) - eps,
 *   rho_k(r) = alpha sgn(r)|r|^(1+1/mu) + beta sgn(r)|r|^(1-1/mu)     (eq. (rho)),
 *
 * a = g_k^T dH/dx_k^T, c = delta - rho(H) - dH/dt - dH/dx_k f_k), caps c for the sampled
 * loop when cfg->sampled (tfcbf_step_directions(), tfcbf_step_cap(); the maths is in
 * tfcbf_step.c) and solves the QP exactly (tfcbf_qp.h): a step without hard rows through
 * tfcbf_step_finish() and tfcbf_qp_solve_row(), its weights and box being checked
 * constant data; tfcbf_step_solve() is the same QP with every input checked.  The same
 * arithmetic, in the same order, is in tfcbf_gen/control/controller.py; the closed loops agree bit
 * for bit.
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
 * as the constant 1e20 (BIG in tfcbf_gen/synthesis/barrier.py), not as h + 1e20.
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
    int sampled;                     /* 1: sampled-data row (default), 0: the paper's (CLF) */
    tfcbf_real dt;                   /* controller period of the sampled row, s */
    tfcbf_real theta;                /* sampled_step: fraction of the one-period ascent */
    const char *const *guard;        /* link-time guard of the generated functions, which
                                        points at the runtime's (tfcbf_types.h); unused */
} tfcbf_agent_config;

/* Work entries of a step for m inputs: the row a (m) and the QP's work. */
#define TFCBF_STEP_WORK_SIZE(m) (3 * (m))

/* Step C: mask[j] = 1 if t <= deactivation[j], else 0.  Returns the number of active terms. */
int tfcbf_mask(int p, const tfcbf_real *deactivation, tfcbf_real t, tfcbf_real *mask);

/* rho_k(r) of eq. (rho), with sgn(0) = 0. */
tfcbf_real tfcbf_rho(tfcbf_real r, tfcbf_real alpha, tfcbf_real beta, tfcbf_real gamma1,
                     tfcbf_real gamma2);

/* The continuous task row: a (m) and c.  dH_dx: n entries; f: n; g: n x m, column-major
 * (CasADi's layout).  Returns TFCBF_OK, or TFCBF_ERR_NONFINITE (H or dH_dt not finite;
 * a and c untouched). */
int tfcbf_step_row(const tfcbf_agent_config *cfg, tfcbf_real H, const tfcbf_real *dH_dx,
                   tfcbf_real dH_dt, const tfcbf_real *f, const tfcbf_real *g, tfcbf_real *a,
                   tfcbf_real *c);

/* w = sum_i a_i^2 / q_i (returned) and vv = |g d|^2 with d_i = a_i / q_i. */
tfcbf_real tfcbf_step_directions(const tfcbf_agent_config *cfg, const tfcbf_real *a,
                                 const tfcbf_real *g, tfcbf_real *vv);

/* The sampled requirement min(c, theta w^2 / (dt L vv)) (c where L vv <= 0); L is the
 * Frobenius norm of d2H/dx_k2 at the sample. */
tfcbf_real tfcbf_step_cap(tfcbf_real c, tfcbf_real w, tfcbf_real vv, tfcbf_real L,
                          tfcbf_real dt, tfcbf_real theta);

/* The entry checks of a step ("Statuses" above): TFCBF_ERR_ARG if a pointer is NULL, then
 * TFCBF_ERR_NONFINITE if t or one of the nbar entries of xbar is NaN or infinite, then
 * TFCBF_ERR_TIME if t < 0, else TFCBF_OK. */
int tfcbf_step_check(const tfcbf_real *xbar, int nbar, tfcbf_real t, const tfcbf_real *u,
                     const tfcbf_real *eps, const tfcbf_real *H);

/* Outputs of a step whose every term is discharged: u = the point of the box closest to 0
 * (m entries), eps = 0, H = +inf.  Returns TFCBF_INACTIVE. */
int tfcbf_step_discharged(const tfcbf_agent_config *cfg, tfcbf_real *u, tfcbf_real *eps,
                          tfcbf_real *H);

/* The row the step solves: tfcbf_step_row(), then, when cfg->sampled and c > 0, the cap
 * tfcbf_step_cap() with the curvature L.  a: m entries.  For finite xbar and t (the step
 * checks them first) a non-finite H or dH/dt is an overflow: returns TFCBF_ERR_OVERFLOW
 * (a and c untouched), else TFCBF_OK. */
int tfcbf_step_task_row(const tfcbf_agent_config *cfg, tfcbf_real H, const tfcbf_real *dH_dx,
                        tfcbf_real dH_dt, tfcbf_real L, const tfcbf_real *f,
                        const tfcbf_real *g, tfcbf_real *a, tfcbf_real *c);

/* Solve the QP on the row (a, c) exactly.  work: TFCBF_QP_WORK_SIZE(m) entries.  Writes u
 * (m) and eps; returns a tfcbf_status (tfcbf_qp.h). */
int tfcbf_step_solve(const tfcbf_agent_config *cfg, const tfcbf_real *a, tfcbf_real c,
                     tfcbf_real *work, tfcbf_real *u, tfcbf_real *eps);

/* The layout of a step's scratch (n own states, m inputs), written by the generated
 * <prefix>_eval and read by tfcbf_step_finish. */
#define TFCBF_STEP_DH_DX(n, m) 0                    /* dH/dx_k: n entries */
#define TFCBF_STEP_DT_L(n, m) (n)                   /* dH/dt, then the curvature L */
#define TFCBF_STEP_F(n, m) ((n) + 2)                /* f_k: n */
#define TFCBF_STEP_G(n, m) (2 * (n) + 2)            /* g_k: n x m, column-major */
#define TFCBF_STEP_A(n, m) (2 * (n) + 2 + (n) * (m)) /* the row a (m), then the QP's work */
#define TFCBF_STEP_SCRATCH_SIZE(n, m) (TFCBF_STEP_A(n, m) + TFCBF_STEP_WORK_SIZE(m))

/* After the evaluation (status: what <prefix>_eval returned, or an entry check's failure):
 * the outputs of a discharged task (TFCBF_INACTIVE), a failure passed on unchanged, or the
 * task row (tfcbf_step_task_row; L is read only for the sampled row) and its exact QP
 * (tfcbf_qp_solve_row, the row in scratch's a and the QP's work after it), an overflow of
 * the QP reported as TFCBF_ERR_OVERFLOW.  The body of every generated <prefix>_step
 * without hard rows:
 *     status = tfcbf_step_check(xbar, nbar, t, u, eps, H);
 *     if (status == TFCBF_OK) status = <prefix>_eval(xbar, t, H, scratch);
 *     return tfcbf_step_finish(&<prefix>_config, status, scratch, u, eps, H);
 * with scratch[TFCBF_STEP_SCRATCH_SIZE(n, m)] in the step's frame (nothing shared between
 * calls: the step stays reentrant). */
int tfcbf_step_finish(const tfcbf_agent_config *cfg, int status, tfcbf_real *scratch,
                      tfcbf_real *u, tfcbf_real *eps, tfcbf_real *H);

#ifdef __cplusplus
}
#endif

#endif /* TFCBF_STEP_H */
