/*
 * tfcbf_safety.h - hard safety rows beside the task row of one agent's QP ([safety]).
 *
 * Row r of agent k (separation from agent j, or clearance from an obstacle) comes from
 * h_r(xbar) (CasADi-generated with dh_r/dx_k and dh_r/dt, tfcbf_gen/synthesis/safety.py):
 *
 *     A_r = dh_r/dx_k g_k,   c_r = -gain_r h_r - dh_r/dt - dh_r/dx_k f_k,   A_r . u >= c_r
 *
 * (the CBF condition dh/dt >= -kappa h; gain_r = kappa/2 for a pair: reciprocal sharing,
 * kappa for an obstacle). The task row (a, c) is formed by tfcbf_step.h (tfcbf_step_row
 * and the sampled cap), in one place, and keeps its slack; the hard rows have none.
 *
 * Dispatch: the one-row exact QP of the task row alone (tfcbf_qp_solve, the fast path);
 * if its input satisfies every hard row it is the optimum of the whole QP. Otherwise the
 * multi-row exact QP (tfcbf_qpn_solve). Status: TFCBF_OK (or TFCBF_INACTIVE when no task
 * term is active: task row a = 0, c = 0), TFCBF_QPN_INFEASIBLE (2) when the hard rows
 * cannot all hold within the input box (u: the least-violation input of tfcbf_qpn.h), or
 * an error < 0. The Python twin is tfcbf_gen/control/safety_step.py and safety.RowEvaluator.
 */
#ifndef TFCBF_SAFETY_H
#define TFCBF_SAFETY_H

#include "tfcbf_qp.h"
#include "tfcbf_qpn.h"
#include "tfcbf_step.h"
#include "tfcbf_types.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Constant data of one agent's hard rows (written by the generator). */
typedef struct tfcbf_safety_config {
    int r;                     /* number of hard rows */
    const tfcbf_real *gain;    /* r entries: kappa/2 (pair) or kappa (obstacle) */
    const tfcbf_real *nominal; /* m x n, row-major: the QP's nominal input unom = N x_k
                                  (a double integrator's -v/tau, docs/method.md §8.2);
                                  NULL: unom = 0 */
} tfcbf_safety_config;

/* Work entries for m inputs and r hard rows. */
#define TFCBF_SAFETY_WORK_SIZE(m, r) \
    (((r) + 1) * (m) + 2 * ((r) + 1) + TFCBF_QP_WORK_SIZE(m) + TFCBF_QPN_WORK_SIZE(m, r) + (m))
#define TFCBF_SAFETY_IWORK_SIZE(m, r) TFCBF_QPN_IWORK_SIZE(m, r)

/*
 * Form the hard rows beside the task row (a, c) (tfcbf_step_row, and the sampled cap when
 * the agent uses it: the row the QP would otherwise get) and solve. active: 0 when no task
 * term is active (a = 0, c = 0; then TFCBF_INACTIVE instead of TFCBF_OK). h: r entries;
 * dh_dx: r x n, column-major (CasADi's layout); dh_dt: r; f: n; g: n x m, column-major.
 * x: the agent's own state (n entries; read only when scfg->nominal is set).
 * work: TFCBF_SAFETY_WORK_SIZE(m, r), iwork: TFCBF_SAFETY_IWORK_SIZE(m, r). Writes u (m)
 * and eps.
 */
int tfcbf_safety_solve(const tfcbf_agent_config *cfg, const tfcbf_safety_config *scfg,
                       const tfcbf_real *x,
                       int active, const tfcbf_real *a, tfcbf_real c, const tfcbf_real *f,
                       const tfcbf_real *g, const tfcbf_real *h, const tfcbf_real *dh_dx,
                       const tfcbf_real *dh_dt, tfcbf_real *work, int *iwork, tfcbf_real *u,
                       tfcbf_real *eps);

#ifdef __cplusplus
}
#endif

#endif /* TFCBF_SAFETY_H */
