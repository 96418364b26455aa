/*
 * tfcbf_qpn.h - exact solver for the per-agent QP with several constraint rows
 * (the task row with its slack, plus hard safety rows).
 *
 * Problem. With u in R^m, r >= 1 hard rows and the task row 0:
 *
 *     min_{u, eps}  1/2 sum_i q_i (u_i - unom_i)^2 + 1/2 p eps^2
 *     s.t.          A_0 . u + eps >= c_0           (task row, softened by eps)
 *                   A_k . u       >= c_k,  k = 1..r (hard rows: no slack)
 *                   lb_i <= u_i <= ub_i,  eps >= 0
 *
 * q_i > 0, p > 0, lb_i <= ub_i (either may be infinite), unom finite (NULL = 0).
 * Strictly convex; feasible iff the hard rows and the box have a common point.
 *
 * Method: the dual active-set method of Goldfarb and Idnani (Math. Programming 27,
 * 1983) on z = (u, eps) with the diagonal Hessian D = diag(q, p), in its numerically
 * stable form: the factors J (n x n) and R (upper triangular) with J^T G_W^T = [R; 0]
 * and J J^T = D^-1 are updated by Givens rotations when a constraint joins or leaves the
 * active set W (no Gram matrix is formed, so the condition number is not squared).
 * Bounds are constraints like the rows. Start (warm): the optimum of the task row alone
 * with the box (tfcbf_qp_solve, exact), whose active set and multipliers are optimal for
 * that subproblem, a valid start of the method; the fallback starts cold (znom, W empty).
 * Each iteration takes the most violated constraint p (slack g_p z - b_p below
 * -TFCBF_QPN_TOL times its magnitude), d = J^T g_p, and moves along
 *     dz = J_2 d_2 (primal),   r = R^-1 d_1 (dual),   lam_W -= t r,  lam_p += t,
 * with t the smaller of the full step -s_p / |d_2|^2 (p joins W) and the largest step
 * keeping lam_W >= 0 (the blocking constraint leaves W). If g_p depends on W
 * (|d_2|^2 <= TFCBF_QPN_DEP |d|^2) and no multiplier blocks, the hard rows are infeasible.
 * z is recomputed from the multipliers after each step, z = znom + D^-1 (G_W^T lam_W +
 * lam_p g_p), with active bounds set exactly; at the end the multipliers are recomputed
 * from W alone (y = R^-T (b_W - G_W znom), lam = R^-1 y) and z from them, then clipped.
 *
 * Finite and exact. Every full step raises the dual objective strictly, so no active set
 * recurs at a full step; between two full steps at most |W| <= n partial steps drop
 * constraints. With N finite constraints and n variables, the number of iterations is at
 * most (n + 1) * sum_{k=0..n} C(N, k) (computed by the solver, capped at 2^31 - 1): the
 * loop cannot stop before the optimum in exact arithmetic; only a rounding-induced cycle
 * could reach the cap (reported as TFCBF_ERR_NUMERIC). Measured: mean 4.2, at most 56
 * iterations on 100,000 random instances with up to 10 rows (tests/test_qpn.py).
 *
 * Infeasible hard rows (TFCBF_QPN_INFEASIBLE = 2, a defined, non-error result): the
 * solver then returns the solution of the always-feasible fallback
 *     min 1/2 sum_i q_i (u_i - unom_i)^2 + 1/2 p sum_k s_k^2
 *     s.t. A_k . u + s_k >= c_k (k = 1..r),  lb <= u <= ub,  s >= 0,
 * i.e. the task row is dropped and the least (weighted, squared) violation of the hard
 * rows is sought in the box; eps = max(0, c_0 - A_0 . u) (the slack the task would need)
 * and lam[0] = 0, lam[k] the fallback multipliers.
 *
 * The Python twin tfcbf_gen.qpn.solve_rows performs the same floating-point operations
 * in the same order (double build: bit-identical); change both together. Compile
 * without FMA contraction (-ffp-contract=off), as for tfcbf_qp.c.
 */
#ifndef TFCBF_QPN_H
#define TFCBF_QPN_H

#include "tfcbf_types.h"

/* Status of a step whose hard rows cannot hold within the input box (not an error). */
#define TFCBF_QPN_INFEASIBLE 2

/* Relative tolerances (rounding level of the real type): a constraint is violated when
 * its slack is below -TFCBF_QPN_TOL times its magnitude; a row depends on W when the
 * squared norm of its part outside W's span, |d_2|^2, is at most TFCBF_QPN_DEP |d|^2. */
#ifdef TFCBF_REAL_FLOAT
#define TFCBF_QPN_TOL TFCBF_R(1e-5)
#define TFCBF_QPN_DEP TFCBF_R(1e-10)
#else
#define TFCBF_QPN_TOL TFCBF_R(1e-13)
#define TFCBF_QPN_DEP TFCBF_R(1e-26)
#endif

/* Largest variable count: r slacks in the fallback, or u plus eps. */
#define TFCBF_QPN_NZ(m, r) ((m) + (r) + 1)
/* Work entries (tfcbf_real) and integer work entries for m inputs and r hard rows. */
#define TFCBF_QPN_WORK_SIZE(m, r) \
    (((r) + 1) * TFCBF_QPN_NZ(m, r) + 2 * TFCBF_QPN_NZ(m, r) * TFCBF_QPN_NZ(m, r) + \
     11 * TFCBF_QPN_NZ(m, r) + 2 * ((r) + 1))
#define TFCBF_QPN_IWORK_SIZE(m, r) (TFCBF_QPN_NZ(m, r))

#ifdef __cplusplus
extern "C" {
#endif

/*
 * Solve the QP above.
 *   m, r    inputs (> 0) and hard rows (>= 0)
 *   A       [(r + 1) x m] rows, row-major: row 0 the task row, rows 1..r the hard rows
 *   c       [r + 1] right-hand sides
 *   q, p, lb, ub, unom   as for tfcbf_qp_solve (unom may be NULL)
 *   work    [TFCBF_QPN_WORK_SIZE(m, r)], iwork [TFCBF_QPN_IWORK_SIZE(m, r)]
 *   u [m], eps, lam [r + 1] out; iters out (may be NULL): iterations used
 * Returns TFCBF_OK, TFCBF_QPN_INFEASIBLE (fallback solution written), or a negative
 * status: TFCBF_ERR_ARG, _NONFINITE, _WEIGHT, _BOUNDS (outputs untouched), or
 * TFCBF_ERR_NUMERIC (overflow or the iteration cap; outputs are then the box-clipped
 * nominal input, eps = 0, lam = 0: defined and finite). No allocation, no global state.
 */
int tfcbf_qpn_solve(int m, int r, const tfcbf_real *A, const tfcbf_real *c,
                    const tfcbf_real *q, tfcbf_real p, const tfcbf_real *lb,
                    const tfcbf_real *ub, const tfcbf_real *unom, tfcbf_real *work,
                    int *iwork, tfcbf_real *u, tfcbf_real *eps, tfcbf_real *lam, int *iters);

/* Text for the codes of tfcbf_status_message plus TFCBF_QPN_INFEASIBLE; never NULL. */
const char *tfcbf_qpn_status_message(int status);

#ifdef __cplusplus
}
#endif

#endif /* TFCBF_QPN_H */
