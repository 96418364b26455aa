/*
 * tfcbf_qp.c - exact solver for the per-agent TFCBF QP.
 * The maths and the algorithm are stated in tfcbf_qp.h. The Python mirror
 * tfcbf_gen.qp.solve_tiny performs the same operations in the same order;
 * change both together.
 */
#include <stddef.h>

#include "tfcbf_qp.h"

#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#endif

/* x == 0 for finite x, written without == (firmware -Wfloat-equal builds) */
static int tfcbf_qp_zero(tfcbf_real x)
{
    return !(x < TFCBF_R(0.0)) && !(x > TFCBF_R(0.0));
}

static tfcbf_real tfcbf_qp_clip(tfcbf_real v, tfcbf_real lo, tfcbf_real hi)
{
    if (v < lo) {
        v = lo;
    }
    if (v > hi) {
        v = hi;
    }
    return v;
}

/*
 * Component with a_i != 0: unom_i + lam a_i / q_i is inside the box for lam
 * in [t_in, t_out]; for lam >= t_out it is clipped at v_out.
 */
static void tfcbf_qp_breaks(tfcbf_real ai, tfcbf_real qi, tfcbf_real lbi,
                            tfcbf_real ubi, tfcbf_real ui, tfcbf_real *t_in,
                            tfcbf_real *t_out, tfcbf_real *v_out)
{
    const tfcbf_real zero = TFCBF_R(0.0);
    if (ai > zero) {
        *t_in = (ui < lbi) ? (lbi - ui) * qi / ai : zero;
        *t_out = (ubi < TFCBF_INF) ? (ubi - ui) * qi / ai : TFCBF_INF;
        *v_out = ubi;
    } else {
        *t_in = (ui > ubi) ? (ubi - ui) * qi / ai : zero;
        *t_out = (lbi > -TFCBF_INF) ? (lbi - ui) * qi / ai : TFCBF_INF;
        *v_out = lbi;
    }
}

/*
 * State of component i (a_i != 0) on the segment (lo, hi) between two
 * consecutive breakpoints: returns 1 if free (then *v = unom_i), 0 if clipped
 * (then *v is the clipped value).
 */
static int tfcbf_qp_free(tfcbf_real ai, tfcbf_real qi, tfcbf_real lbi,
                         tfcbf_real ubi, tfcbf_real ui, tfcbf_real lo,
                         tfcbf_real hi, tfcbf_real *v)
{
    tfcbf_real t_in, t_out, v_out;
    tfcbf_qp_breaks(ai, qi, lbi, ubi, ui, &t_in, &t_out, &v_out);
    if (t_out <= lo) {
        *v = v_out;
        return 0;
    }
    if (t_in >= hi) {
        *v = tfcbf_qp_clip(ui, lbi, ubi);
        return 0;
    }
    *v = ui;
    return 1;
}

/* phi(lam) = base + slope * lam on the segment (lo, hi). */
static void tfcbf_qp_affine(int m, const tfcbf_real *a, const tfcbf_real *q,
                            tfcbf_real p, const tfcbf_real *lb,
                            const tfcbf_real *ub, const tfcbf_real *unom,
                            tfcbf_real lo, tfcbf_real hi, tfcbf_real *base,
                            tfcbf_real *slope)
{
    tfcbf_real b = TFCBF_R(0.0);
    tfcbf_real s = TFCBF_R(1.0) / p;
    tfcbf_real v, ui;
    int i;
    for (i = 0; i < m; ++i) {
        if (tfcbf_qp_zero(a[i])) {
            continue;
        }
        ui = (unom != NULL) ? unom[i] : TFCBF_R(0.0);
        if (tfcbf_qp_free(a[i], q[i], lb[i], ub[i], ui, lo, hi, &v)) {
            b = b + a[i] * v;
            s = s + a[i] * a[i] / q[i];
        } else {
            b = b + a[i] * v;
        }
    }
    *base = b;
    *slope = s;
}

/* u(lam) on the segment (lo, hi). */
static void tfcbf_qp_inputs(int m, const tfcbf_real *a, const tfcbf_real *q,
                            const tfcbf_real *lb, const tfcbf_real *ub,
                            const tfcbf_real *unom, tfcbf_real lo,
                            tfcbf_real hi, tfcbf_real lam, tfcbf_real *u)
{
    tfcbf_real v, ui;
    int i;
    for (i = 0; i < m; ++i) {
        ui = (unom != NULL) ? unom[i] : TFCBF_R(0.0);
        if (tfcbf_qp_zero(a[i])) {
            u[i] = tfcbf_qp_clip(ui, lb[i], ub[i]);
        } else if (tfcbf_qp_free(a[i], q[i], lb[i], ub[i], ui, lo, hi, &v)) {
            u[i] = tfcbf_qp_clip(ui + lam * a[i] / q[i], lb[i], ub[i]);
        } else {
            u[i] = v;
        }
    }
}

/* Sorted finite breakpoints > 0 into work; returns their number. */
static int tfcbf_qp_breakpoints(int m, const tfcbf_real *a,
                                const tfcbf_real *q, const tfcbf_real *lb,
                                const tfcbf_real *ub, const tfcbf_real *unom,
                                tfcbf_real *work)
{
    tfcbf_real t_in, t_out, v_out, ui, x;
    int i, j, n = 0;
    for (i = 0; i < m; ++i) {
        if (tfcbf_qp_zero(a[i])) {
            continue;
        }
        ui = (unom != NULL) ? unom[i] : TFCBF_R(0.0);
        tfcbf_qp_breaks(a[i], q[i], lb[i], ub[i], ui, &t_in, &t_out, &v_out);
        if (t_in > TFCBF_R(0.0) && t_in < TFCBF_INF) {
            work[n++] = t_in;
        }
        if (t_out > TFCBF_R(0.0) && t_out < TFCBF_INF) {
            work[n++] = t_out;
        }
    }
    for (i = 1; i < n; ++i) { /* insertion sort, ascending */
        x = work[i];
        for (j = i - 1; j >= 0 && work[j] > x; --j) {
            work[j + 1] = work[j];
        }
        work[j + 1] = x;
    }
    return n;
}

/* The row: c and every a_i finite (TFCBF_ERR_NONFINITE otherwise). */
static int tfcbf_qp_check_row(int m, const tfcbf_real *a, tfcbf_real c)
{
    int i;
    if (!TFCBF_ISFINITE(c)) {
        return TFCBF_ERR_NONFINITE;
    }
    for (i = 0; i < m; ++i) {
        if (!TFCBF_ISFINITE(a[i])) {
            return TFCBF_ERR_NONFINITE;
        }
    }
    return TFCBF_OK;
}

static int tfcbf_qp_check(int m, const tfcbf_real *a, tfcbf_real c,
                          const tfcbf_real *q, tfcbf_real p,
                          const tfcbf_real *lb, const tfcbf_real *ub,
                          const tfcbf_real *unom)
{
    int st = tfcbf_qp_check_row(m, a, c);
    return st != TFCBF_OK ? st : tfcbf_qp_check_weights_box(m, q, p, lb, ub, unom);
}

/*
 * The answer meets a.u + eps >= c up to rounding: g = a.u + eps - c >= -TOL * scale
 * with scale = |c| + eps + sum |a_i| (|u_i| + |unom_i|) (the magnitudes u and phi are
 * computed from), g and scale finite.  Otherwise an intermediate overflowed (1/p,
 * a_i^2/q_i, a_i u_i, ...) and the "solution" is not one: TFCBF_ERR_OVERFLOW.
 */
static int tfcbf_qp_verify(int m, const tfcbf_real *a, tfcbf_real c,
                           const tfcbf_real *unom, const tfcbf_real *u, tfcbf_real eps)
{
    tfcbf_real g = eps - c;
    tfcbf_real scale = TFCBF_FABS(c) + eps;
    tfcbf_real ui;
    int i;
    for (i = 0; i < m; ++i) {
        ui = (unom != NULL) ? unom[i] : TFCBF_R(0.0);
        g = g + a[i] * u[i];
        scale = scale + TFCBF_FABS(a[i]) * (TFCBF_FABS(u[i]) + TFCBF_FABS(ui));
    }
    if (!TFCBF_ISFINITE(g) || !TFCBF_ISFINITE(scale)) {
        return TFCBF_ERR_OVERFLOW;
    }
    return (g >= -(TFCBF_QP_TOL * scale)) ? TFCBF_OK : TFCBF_ERR_OVERFLOW;
}

/* The core is inlined into both entries: out of line it would add a frame (and its
 * stacked arguments) to the deepest stack chain of a step. */
#if defined(__GNUC__) || defined(__clang__)
#define TFCBF_QP_CORE static inline __attribute__((always_inline))
#else
#define TFCBF_QP_CORE static inline
#endif

/* The algorithm of tfcbf_qp.h on checked inputs (a, c finite; q, p, lb, ub, unom valid). */
TFCBF_QP_CORE int tfcbf_qp_run(int m, const tfcbf_real *a, tfcbf_real c, const tfcbf_real *q,
                        tfcbf_real p, const tfcbf_real *lb, const tfcbf_real *ub,
                        const tfcbf_real *unom, tfcbf_real *work, tfcbf_real *u,
                        tfcbf_real *eps, tfcbf_real *lam)
{
    tfcbf_real phi0 = TFCBF_R(0.0), lo, hi = TFCBF_INF, l, ui;
    tfcbf_real b = TFCBF_R(0.0), s = TFCBF_R(1.0);
    int i, k, n, st;
    for (i = 0; i < m; ++i) {
        ui = (unom != NULL) ? unom[i] : TFCBF_R(0.0);
        u[i] = tfcbf_qp_clip(ui, lb[i], ub[i]);
        phi0 = phi0 + a[i] * u[i];
    }
    if (phi0 >= c) { /* constraint inactive at the nominal input */
        *eps = TFCBF_R(0.0);
        *lam = TFCBF_R(0.0);
        return tfcbf_qp_verify(m, a, c, unom, u, *eps);
    }
    n = tfcbf_qp_breakpoints(m, a, q, lb, ub, unom, work);
    lo = TFCBF_R(0.0);
    for (k = 0; k < n; ++k) { /* first segment with phi(hi) >= c */
        hi = work[k];
        if (hi <= lo) {
            continue;
        }
        tfcbf_qp_affine(m, a, q, p, lb, ub, unom, lo, hi, &b, &s);
        if (b + s * hi >= c) {
            break;
        }
        lo = hi;
    }
    if (k == n) {
        hi = TFCBF_INF;
        tfcbf_qp_affine(m, a, q, p, lb, ub, unom, lo, hi, &b, &s);
    }
    l = (c - b) / s;
    if (l < lo) {
        l = lo;
    }
    if (l > hi) {
        l = hi;
    }
    tfcbf_qp_inputs(m, a, q, lb, ub, unom, lo, hi, l, u);
    *lam = l;
    *eps = l / p;
    st = TFCBF_ISFINITE(l) && TFCBF_ISFINITE(*eps) ? TFCBF_OK : TFCBF_ERR_NUMERIC;
    for (i = 0; i < m; ++i) {
        if (!TFCBF_ISFINITE(u[i])) {
            st = TFCBF_ERR_NUMERIC;
        }
    }
    return st == TFCBF_OK ? tfcbf_qp_verify(m, a, c, unom, u, *eps) : st;
}

static int tfcbf_qp_args(int m, const tfcbf_real *a, const tfcbf_real *q, const tfcbf_real *lb,
                         const tfcbf_real *ub, const tfcbf_real *work, const tfcbf_real *u,
                         const tfcbf_real *eps, const tfcbf_real *lam)
{
    return m > 0 && a != NULL && q != NULL && lb != NULL && ub != NULL && work != NULL &&
           u != NULL && eps != NULL && lam != NULL;
}

int tfcbf_qp_solve(int m, const tfcbf_real *a, tfcbf_real c,
                   const tfcbf_real *q, tfcbf_real p,
                   const tfcbf_real *lb, const tfcbf_real *ub,
                   const tfcbf_real *unom, tfcbf_real *work,
                   tfcbf_real *u, tfcbf_real *eps, tfcbf_real *lam)
{
    int st;
    if (!tfcbf_qp_args(m, a, q, lb, ub, work, u, eps, lam)) {
        return TFCBF_ERR_ARG;
    }
    st = tfcbf_qp_check(m, a, c, q, p, lb, ub, unom);
    return st != TFCBF_OK ? st : tfcbf_qp_run(m, a, c, q, p, lb, ub, unom, work, u, eps, lam);
}

int tfcbf_qp_solve_row(int m, const tfcbf_real *a, tfcbf_real c,
                       const tfcbf_real *q, tfcbf_real p,
                       const tfcbf_real *lb, const tfcbf_real *ub,
                       tfcbf_real *work, tfcbf_real *u, tfcbf_real *eps, tfcbf_real *lam)
{
    int st;
    if (!tfcbf_qp_args(m, a, q, lb, ub, work, u, eps, lam)) {
        return TFCBF_ERR_ARG;
    }
    st = tfcbf_qp_check_row(m, a, c);
    return st != TFCBF_OK ? st : tfcbf_qp_run(m, a, c, q, p, lb, ub, NULL, work, u, eps, lam);
}
