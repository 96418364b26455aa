/*
 * tfcbf_qp.h - exact solver for the per-agent QP of a TFCBF controller.
 *
 * Problem (docs/method.md §6.2). The paper's QP (Sharifi & Dimarogonas,
 * Section III, subsection "QP based formulation": min 1/2 z'z) is the case
 * q_i = 1, p = 1, no input bounds; here p is the spec's slack_weight, which
 * must be large (docs/method.md §6.3). With z = (u, eps), u in R^m:
 *
 *     min_{u, eps}  1/2 sum_i q_i (u_i - unom_i)^2 + 1/2 p eps^2
 *     s.t.          a.u + eps >= c,   lb_i <= u_i <= ub_i,   eps >= 0
 *
 * with q_i > 0, p > 0, lb_i <= ub_i (either may be infinite), unom finite,
 * a = dH/dx_k g_k and c = delta - rho(H) - dH/dt - dH/dx_k f_k. It is always
 * feasible (take eps large) and strictly convex, so the solution is unique.
 *
 * KKT conditions, with lam >= 0 the multiplier of a.u + eps >= c:
 *     u_i = clip(unom_i + lam a_i / q_i, lb_i, ub_i)    (box-constrained
 *                                                         stationarity in u)
 *     eps = lam / p                                     (eps >= 0 is then
 *                                                         never active)
 *     lam >= 0,  phi(lam) >= c,  lam (phi(lam) - c) = 0
 * where phi(lam) = a.u(lam) + lam / p. Each a_i u_i(lam) is continuous and
 * non-decreasing in lam (a_i clip(unom_i + lam a_i/q_i) moves in the
 * direction of a_i), and lam / p is strictly increasing, so phi is
 * continuous, piecewise affine and strictly increasing. Hence:
 *   - if phi(0) = a.clip(unom, lb, ub) >= c: lam = 0, u = clip(unom), eps = 0;
 *   - otherwise lam is the unique root of phi(lam) = c on (0, inf).
 *
 * Algorithm (exact up to rounding, no iterations): component i with a_i != 0
 * is free (unclipped) for lam in [t_in_i, t_out_i], where unom_i +
 * lam a_i / q_i enters the box at t_in_i (0 if unom_i is in the box) and
 * leaves it at t_out_i (+inf if the bound in the direction of a_i is
 * infinite). The finite breakpoints > 0 (at most 2m) are stored in `work` and
 * sorted by insertion sort. On each segment [lo, hi] between consecutive
 * distinct breakpoints phi(lam) = base + slope lam with
 *     slope = 1/p + sum_{i free} a_i^2 / q_i,
 *     base  = sum_{i free} a_i unom_i + sum_{i clipped} a_i u_i(clipped),
 * recomputed from scratch on each segment (no drift). The first segment with
 * phi(hi) >= c (the last one has hi = +inf) brackets the root, and
 * lam = (c - base) / slope, clamped to [lo, hi] against rounding. Cost
 * O(m^2) for the m <= ~6 of a robot. Divisions are only by a_i != 0, q_i > 0,
 * p > 0 and slope >= 1/p > 0; an overflow (e.g. c p > DBL_MAX) is reported as
 * TFCBF_ERR_NUMERIC.  Every answer is finally checked against its constraint:
 * a.u + eps - c >= -TFCBF_QP_TOL (|c| + eps + sum |a_i| (|u_i| + |unom_i|)), all
 * finite; an overflow that hides in an intermediate (1/p for p < 1/DBL_MAX, a_i^2/q_i for
 * |a_i| > 1.3e154 or a subnormal q_i) would otherwise give lam = 0 and a
 * violated constraint, and is reported as TFCBF_ERR_OVERFLOW. Results in the subnormal range (e.g. c ~ 1e-300) lose
 * relative precision, as any computation there does.
 * Without bounds and unom = 0 this is lam = max(0, c) / (sum a_i^2/q_i + 1/p);
 * a = 0 gives lam = c p.
 *
 * The Python function tfcbf_gen.qp.solve_tiny performs the same
 * floating-point operations in the same order, so the double build agrees
 * with it bit for bit. Keep it so: compile without FMA contraction
 * (gcc's default in -std=c99 mode; -ffp-contract=off for gnu modes) and
 * without x87 excess precision (FLT_EVAL_METHOD 0, e.g. SSE2 or any ARM FPU).
 *
 * More halfspace constraints (e.g. inter-agent collision CBFs) break the
 * single-multiplier structure; use CasADi's qrqp or an embedded OSQP/DAQP
 * for those, behind the same calling convention.
 */
#ifndef TFCBF_QP_H
#define TFCBF_QP_H

#include <stddef.h>

#include "tfcbf_types.h"

/* Number of tfcbf_real entries of the work array for m inputs. */
#define TFCBF_QP_WORK_SIZE(m) (2 * (m))

#ifdef __cplusplus
extern "C" {
#endif

/*
 * Solve the QP above.
 *   m      number of inputs, > 0
 *   a      [m]  constraint row, finite
 *   c      right-hand side, finite
 *   q      [m]  input weights, finite, > 0
 *   p      slack weight, finite, > 0
 *   lb, ub [m]  input bounds, lb_i <= ub_i, -inf/+inf allowed
 *   unom   [m]  nominal input, finite; NULL means 0
 *   work   [TFCBF_QP_WORK_SIZE(m)] scratch
 *   u      [m]  out: optimal input
 *   eps    out: optimal slack
 *   lam    out: multiplier of a.u + eps >= c (0 when inactive)
 * Returns TFCBF_OK, or a negative tfcbf_status on bad input
 * (TFCBF_ERR_ARG, _NONFINITE, _WEIGHT, _BOUNDS, checked in this order;
 * outputs untouched) or on overflow (TFCBF_ERR_NUMERIC: outputs written but
 * not finite; TFCBF_ERR_OVERFLOW: outputs written, finite, but violating the
 * constraint; never use them). Reentrant: no global state, no allocation, no I/O.
 */
int tfcbf_qp_solve(int m, const tfcbf_real *a, tfcbf_real c,
                   const tfcbf_real *q, tfcbf_real p,
                   const tfcbf_real *lb, const tfcbf_real *ub,
                   const tfcbf_real *unom, tfcbf_real *work,
                   tfcbf_real *u, tfcbf_real *eps, tfcbf_real *lam);

/*
 * tfcbf_qp_solve with unom = NULL for weights and a box that are constant data checked
 * once, such as a generated controller's: q, p, lb, ub are trusted (the spec's validated
 * ranges, input_weight in [1e-6, 1e6], slack_weight in [1e-6, 1e12], finite bounds within
 * 1e9, lb <= ub, make tfcbf_qp_check_weights_box pass in float and in double; the
 * generator checks it for every configuration it writes, in double and rounded to float).  Checks the pointers and the row
 * (a, c finite) as tfcbf_qp_solve does, then computes exactly what it computes (the same
 * operations: equal results and statuses for valid weights and box).  Skipping the
 * per-call check of the constant data saves about 120 instructions per step on a
 * Cortex-M4F (benchmarks/bench_m4.py, README "Firmware").  Never pass run-time weights or
 * bounds here.
 */
int tfcbf_qp_solve_row(int m, const tfcbf_real *a, tfcbf_real c,
                       const tfcbf_real *q, tfcbf_real p,
                       const tfcbf_real *lb, const tfcbf_real *ub,
                       tfcbf_real *work, tfcbf_real *u, tfcbf_real *eps, tfcbf_real *lam);

/*
 * The input checks every exact QP shares once its rows are checked: q, p and unom
 * (NULL means 0) finite (TFCBF_ERR_NONFINITE), then p > 0 and q_i > 0
 * (TFCBF_ERR_WEIGHT), then lb_i <= ub_i, lb_i < +inf, ub_i > -inf (TFCBF_ERR_BOUNDS).
 * Returns TFCBF_OK or the first failing status, in that order. Inline: it runs on every
 * call of tfcbf_qp_solve and of the multi-row QP (a hard-row step's hot path).
 */
static inline int tfcbf_qp_check_weights_box(int m, const tfcbf_real *q, tfcbf_real p,
                                             const tfcbf_real *lb, const tfcbf_real *ub,
                                             const tfcbf_real *unom)
{
    int i;
    if (!TFCBF_ISFINITE(p)) {
        return TFCBF_ERR_NONFINITE;
    }
    for (i = 0; i < m; ++i) {
        if (!TFCBF_ISFINITE(q[i]) || (unom != NULL && !TFCBF_ISFINITE(unom[i]))) {
            return TFCBF_ERR_NONFINITE;
        }
    }
    if (!(p > TFCBF_R(0.0))) {
        return TFCBF_ERR_WEIGHT;
    }
    for (i = 0; i < m; ++i) {
        if (!(q[i] > TFCBF_R(0.0))) {
            return TFCBF_ERR_WEIGHT;
        }
    }
    for (i = 0; i < m; ++i) {
        if (!(lb[i] <= ub[i]) || lb[i] >= TFCBF_INF || ub[i] <= -TFCBF_INF) {
            return TFCBF_ERR_BOUNDS;
        }
    }
    return TFCBF_OK;
}

#ifdef __cplusplus
}
#endif

#endif /* TFCBF_QP_H */
