/*
 * tfcbf_qpn_core.c - the dual active-set core of tfcbf_qpn.c (the maths is in tfcbf_qpn.h):
 * constraint access, the Goldfarb-Idnani factors, the warm start and the iteration.
 * The Python mirror is tfcbf_gen.qpn_factor and tfcbf_gen.qpn (same operations, same order).
 *
 * Constraint j of the dense core (n variables, ng general rows G z >= b):
 *   j < ng            general row G[j]
 *   ng <= j < ng + n  lower bound  z_i >= zl_i   (row  e_i), i = j - ng
 *   ng + n <= j       upper bound -z_i >= -zu_i  (row -e_i), i = j - ng - n
 */
#include <stddef.h>

#include "tfcbf_qpn_core.h"

#include "tfcbf_qp.h"
#include "tfcbf_qpn.h"

#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#endif

/* Variable index and sign of a bound row (j >= ng). */
static int qpn_var(const tfcbf_qpn_problem *P, int j, tfcbf_real *sign)
{
    if (j < P->ng + P->n) {
        *sign = TFCBF_R(1.0);
        return j - P->ng;
    }
    *sign = TFCBF_R(-1.0);
    return j - P->ng - P->n;
}

static tfcbf_real qpn_rhs(const tfcbf_qpn_problem *P, int j)
{
    if (j < P->ng) {
        return P->b[j];
    }
    if (j < P->ng + P->n) {
        return P->zl[j - P->ng];
    }
    return -P->zu[j - P->ng - P->n];
}

/* g_j . v, and sum_l |g_jl v_l| in *mag. */
static tfcbf_real qpn_dot(const tfcbf_qpn_problem *P, int j, const tfcbf_real *v, tfcbf_real *mag)
{
    tfcbf_real s = TFCBF_R(0.0), a = TFCBF_R(0.0), sign;
    int l, i;
    if (j < P->ng) {
        for (l = 0; l < P->n; ++l) {
            s = s + P->G[j * P->n + l] * v[l];
            a = a + TFCBF_FABS(P->G[j * P->n + l] * v[l]);
        }
    } else {
        i = qpn_var(P, j, &sign);
        s = sign * v[i];
        a = TFCBF_FABS(v[i]);
    }
    *mag = a;
    return s;
}

/* acc += w g_j. */
static void qpn_axpy(const tfcbf_qpn_problem *P, int j, tfcbf_real w, tfcbf_real *acc)
{
    tfcbf_real sign;
    int l, i;
    if (j < P->ng) {
        for (l = 0; l < P->n; ++l) {
            acc[l] = acc[l] + w * P->G[j * P->n + l];
        }
    } else {
        i = qpn_var(P, j, &sign);
        acc[i] = acc[i] + w * sign;
    }
}

/* z = znom + D^-1 (sum_a lam_a g_Wa + lam_p g_p); p < 0: no extra row. */
static void qpn_primal(const tfcbf_qpn_problem *P, int k, const int *W, const tfcbf_real *lam,
                       int p, tfcbf_real lam_p, tfcbf_real *acc, tfcbf_real *z)
{
    tfcbf_real sign;
    int a, l;
    for (l = 0; l < P->n; ++l) {
        acc[l] = TFCBF_R(0.0);
    }
    for (a = 0; a < k; ++a) {
        qpn_axpy(P, W[a], lam[a], acc);
    }
    if (p >= 0) {
        qpn_axpy(P, p, lam_p, acc);
    }
    for (l = 0; l < P->n; ++l) {
        z[l] = P->zn[l] + acc[l] / P->d[l];
    }
    for (a = 0; a < k; ++a) { /* an active bound holds exactly */
        if (W[a] >= P->ng) {
            l = qpn_var(P, W[a], &sign);
            z[l] = sign > TFCBF_R(0.0) ? P->zl[l] : P->zu[l];
        }
    }
}

/* (n + 1) sum_{k <= n} C(N, k), capped at 2^31 - 1. */
static long qpn_cap(int n, int N)
{
    double term = 1.0, sum = 1.0;
    int k;
    for (k = 1; k <= n && k <= N; ++k) {
        term = term * (double)(N - k + 1) / (double)k;
        sum = sum + term;
    }
    sum = sum * (double)(n + 1);
    return sum < 2147483647.0 ? (long)sum : 2147483647L;
}

/* Most violated constraint outside W, or -1. */
static int qpn_pick(const tfcbf_qpn_problem *P, int k, const int *W, const tfcbf_real *z)
{
    tfcbf_real worst = TFCBF_R(0.0), s, mag, b;
    int j, a, in, best = -1;
    for (j = 0; j < P->ng + 2 * P->n; ++j) {
        b = qpn_rhs(P, j);
        if (!TFCBF_ISFINITE(b)) {
            continue;
        }
        for (in = 0, a = 0; a < k; ++a) {
            in = in || W[a] == j;
        }
        if (in) {
            continue;
        }
        s = qpn_dot(P, j, z, &mag) - b;
        if (s < -TFCBF_QPN_TOL * (mag + TFCBF_FABS(b)) && s < worst) {
            worst = s;
            best = j;
        }
    }
    return best;
}

/* Givens rotation: c a + s b = h, -s a + c b = 0; returns h (0: identity). */
static tfcbf_real qpn_rot(tfcbf_real a, tfcbf_real b, tfcbf_real *c, tfcbf_real *s)
{
    tfcbf_real h = TFCBF_SQRT(a * a + b * b);
    if (!(h > TFCBF_R(0.0))) {
        *c = TFCBF_R(1.0);
        *s = TFCBF_R(0.0);
        return TFCBF_R(0.0);
    }
    *c = a / h;
    *s = b / h;
    return h;
}

/*
 * Factors of the active set (Goldfarb-Idnani): J (n x n) and R (upper triangular,
 * k x k, stored n x n), row-major, with J^T G_W^T = [R; 0] and J J^T = D^-1.
 */
typedef struct qpn_factor {
    int n, k;
    tfcbf_real *J, *R;
} qpn_factor;

static void qpn_factor_init(const tfcbf_qpn_problem *P, qpn_factor *F, tfcbf_real *work)
{
    int i, n = P->n;
    F->n = n;
    F->k = 0;
    F->J = work;
    F->R = work + n * n;
    for (i = 0; i < 2 * n * n; ++i) {
        work[i] = TFCBF_R(0.0);
    }
    for (i = 0; i < n; ++i) {
        F->J[i * n + i] = TFCBF_R(1.0) / TFCBF_SQRT(P->d[i]);
    }
}

/* d = J^T g_j. */
static void qpn_project(const tfcbf_qpn_problem *P, const qpn_factor *F, int j, tfcbf_real *d)
{
    const int n = F->n;
    tfcbf_real s, sign;
    int c, i;
    if (j < P->ng) {
        for (c = 0; c < n; ++c) {
            s = TFCBF_R(0.0);
            for (i = 0; i < n; ++i) {
                s = s + F->J[i * n + c] * P->G[j * n + i];
            }
            d[c] = s;
        }
    } else {
        i = qpn_var(P, j, &sign);
        for (c = 0; c < n; ++c) {
            d[c] = sign * F->J[i * n + c];
        }
    }
}

/* r = R^-1 d[0..k) (back substitution). */
static void qpn_back(const qpn_factor *F, const tfcbf_real *d, tfcbf_real *r)
{
    const int n = F->n;
    tfcbf_real s;
    int i, c;
    for (i = F->k - 1; i >= 0; --i) {
        s = d[i];
        for (c = i + 1; c < F->k; ++c) {
            s = s - F->R[i * n + c] * r[c];
        }
        r[i] = s / F->R[i * n + i];
    }
}

static void qpn_rotate_columns(qpn_factor *F, int a, int b, tfcbf_real c, tfcbf_real s)
{
    const int n = F->n;
    tfcbf_real x, y;
    int i;
    for (i = 0; i < n; ++i) {
        x = F->J[i * n + a];
        y = F->J[i * n + b];
        F->J[i * n + a] = c * x + s * y;
        F->J[i * n + b] = -s * x + c * y;
    }
}

/* Append the constraint with J^T g = d: rotate d[k+1..] into d[k]. */
static void qpn_add(qpn_factor *F, tfcbf_real *d)
{
    const int n = F->n, k = F->k;
    tfcbf_real c, s, h;
    int i, j;
    for (j = n - 1; j > k; --j) {
        h = qpn_rot(d[j - 1], d[j], &c, &s);
        if (h > TFCBF_R(0.0)) {
            d[j - 1] = h;
            d[j] = TFCBF_R(0.0);
            qpn_rotate_columns(F, j - 1, j, c, s);
        }
    }
    for (i = 0; i <= k; ++i) {
        F->R[i * n + k] = d[i];
    }
    F->k = k + 1;
}

/* Remove active constraint l and restore the triangle of R. */
static void qpn_drop(qpn_factor *F, int l)
{
    const int n = F->n, k = F->k;
    tfcbf_real c, s, h, x, y;
    int i, j, col;
    for (col = l; col < k - 1; ++col) {
        for (i = 0; i < k; ++i) {
            F->R[i * n + col] = F->R[i * n + col + 1];
        }
    }
    for (i = 0; i < k; ++i) {
        F->R[i * n + k - 1] = TFCBF_R(0.0);
    }
    for (j = l; j < k - 1; ++j) {
        h = qpn_rot(F->R[j * n + j], F->R[(j + 1) * n + j], &c, &s);
        if (!(h > TFCBF_R(0.0))) {
            continue;
        }
        for (col = j; col < k - 1; ++col) {
            x = F->R[j * n + col];
            y = F->R[(j + 1) * n + col];
            F->R[j * n + col] = c * x + s * y;
            F->R[(j + 1) * n + col] = -s * x + c * y;
        }
        F->R[(j + 1) * n + j] = TFCBF_R(0.0);
        qpn_rotate_columns(F, j, j + 1, c, s);
    }
    F->k = k - 1;
}

/*
 * Multipliers of the equality-constrained optimum on W from the factors (no Gram
 * matrix): y = R^-T (b_W - G_W znom), lam = R^-1 y. y: k entries of scratch.
 */
static void qpn_polish(const tfcbf_qpn_problem *P, const qpn_factor *F, const int *W,
                       tfcbf_real *y, tfcbf_real *lam)
{
    const int n = F->n;
    tfcbf_real s, mag;
    int i, c;
    for (i = 0; i < F->k; ++i) {
        s = qpn_dot(P, W[i], P->zn, &mag);
        s = qpn_rhs(P, W[i]) - s;
        for (c = 0; c < i; ++c) {
            s = s - F->R[c * n + i] * y[c];
        }
        y[i] = s / F->R[i * n + i];
    }
    qpn_back(F, y, lam);
}

/*
 * Start of the main problem at the one-row optimum: the task row alone with the box,
 * solved exactly by tfcbf_qp_solve. Its active set (the task row if its multiplier is
 * > 0, the bounds where u is clipped with a multiplier > 0, from stationarity
 * q_i (u_i - unom_i) = lam a_i + mu_lower - mu_upper) with those multipliers is optimal
 * for its subproblem: a valid Goldfarb-Idnani start. Factors the set into F; returns its
 * size (0: cold start, also when the one-row solve overflows). scratch: 3 m + n entries.
 */
static int qpn_warm(const tfcbf_qpn_problem *P, qpn_factor *F, const tfcbf_qpn_warm *wd, int *W,
                    tfcbf_real *lam, tfcbf_real *scratch)
{
    const int m = wd->m;
    tfcbf_real *u = scratch, *qpw = u + m, *d = qpw + 2 * m;
    tfcbf_real eps, lam0, un, mu_l, mu_u, tot, tail, x;
    int i, j, a, k = 0, kk = 0;
    if (tfcbf_qp_solve(m, wd->A, wd->c[0], wd->q, wd->p, wd->lb, wd->ub, wd->unom, qpw, u,
                       &eps, &lam0) != TFCBF_OK) {
        return 0;
    }
    if (lam0 > TFCBF_R(0.0)) {
        W[k] = 0;
        lam[k++] = lam0;
    }
    for (i = 0; i < m; ++i) {
        un = wd->unom != NULL ? wd->unom[i] : TFCBF_R(0.0);
        mu_l = wd->q[i] * (wd->lb[i] - un) - lam0 * wd->A[i];
        mu_u = lam0 * wd->A[i] - wd->q[i] * (wd->ub[i] - un);
        if (!(u[i] < wd->lb[i]) && !(u[i] > wd->lb[i]) && mu_l > TFCBF_R(0.0)) {
            W[k] = P->ng + i;
            lam[k++] = mu_l;
        } else if (!(u[i] < wd->ub[i]) && !(u[i] > wd->ub[i]) && mu_u > TFCBF_R(0.0)) {
            W[k] = P->ng + P->n + i;
            lam[k++] = mu_u;
        }
    }
    for (a = 0; a < k; ++a) { /* factor the independent ones, in order */
        j = W[a];
        x = lam[a];
        qpn_project(P, F, j, d);
        tot = TFCBF_R(0.0);
        tail = TFCBF_R(0.0);
        for (i = 0; i < P->n; ++i) {
            tot = tot + d[i] * d[i];
            if (i >= F->k) {
                tail = tail + d[i] * d[i];
            }
        }
        if (tail > TFCBF_QPN_DEP * tot && F->k < P->n) {
            qpn_add(F, d);
            W[kk] = j;
            lam[kk++] = x;
        }
    }
    return kk;
}

/*
 * Dense core. work: 2 n^2 + 6 n; W: n. Writes z (n) and lamg (ng). Returns 0,
 * TFCBF_QPN_CORE_INFEASIBLE or TFCBF_QPN_CORE_NUMERIC.
 */
int tfcbf_qpn_dense(const tfcbf_qpn_problem *P, const tfcbf_qpn_warm *wd, tfcbf_real *work, int *W,
                     tfcbf_real *z, tfcbf_real *lamg, long *iters)
{
    const int n = P->n;
    tfcbf_real *lam = work + 2 * n * n, *d = lam + n, *rr = d + n, *acc = rr + n;
    tfcbf_real lam_p, tot, tail, sp, mag, t1, t2, t, x;
    long cap = qpn_cap(n, P->ng + 2 * n);
    qpn_factor F;
    int i, k, a, p, blk, dependent;
    qpn_factor_init(P, &F, work);
    if (wd != NULL) {
        qpn_warm(P, &F, wd, W, lam, d);
    }
    qpn_primal(P, F.k, W, lam, -1, TFCBF_R(0.0), acc, z);
    while ((p = qpn_pick(P, F.k, W, z)) >= 0) {
        lam_p = TFCBF_R(0.0);
        for (;;) {
            if (++*iters > cap) {
                return TFCBF_QPN_CORE_NUMERIC;
            }
            k = F.k;
            qpn_project(P, &F, p, d);
            qpn_back(&F, d, rr);
            tot = TFCBF_R(0.0);
            tail = TFCBF_R(0.0);
            for (i = 0; i < n; ++i) {
                tot = tot + d[i] * d[i];
                if (i >= k) {
                    tail = tail + d[i] * d[i];
                }
            }
            dependent = !(tail > TFCBF_QPN_DEP * tot) || k == n;
            sp = qpn_dot(P, p, z, &mag) - qpn_rhs(P, p);
            t1 = TFCBF_INF;
            if (!dependent) {
                t1 = sp < TFCBF_R(0.0) ? -sp / tail : TFCBF_R(0.0);
            }
            t2 = TFCBF_INF;
            blk = -1;
            for (a = 0; a < k; ++a) {
                if (rr[a] > TFCBF_R(0.0)) {
                    x = lam[a] / rr[a];
                    if (x < t2) {
                        t2 = x;
                        blk = a;
                    }
                }
            }
            if (blk < 0 && dependent) {
                return TFCBF_QPN_CORE_INFEASIBLE;
            }
            t = t1 <= t2 ? t1 : t2;
            for (a = 0; a < k; ++a) {
                lam[a] = lam[a] - t * rr[a];
            }
            lam_p = lam_p + t;
            if (t1 <= t2) { /* full step: p joins W */
                qpn_add(&F, d);
                W[k] = p;
                lam[k] = lam_p;
                qpn_primal(P, F.k, W, lam, -1, lam_p, acc, z);
                break;
            }
            qpn_drop(&F, blk); /* partial step: the blocking constraint leaves W */
            for (a = blk; a + 1 < k; ++a) {
                W[a] = W[a + 1];
                lam[a] = lam[a + 1];
            }
            qpn_primal(P, F.k, W, lam, p, lam_p, acc, z);
        }
    }
    qpn_polish(P, &F, W, d, lam);
    qpn_primal(P, F.k, W, lam, -1, TFCBF_R(0.0), acc, z);
    for (i = 0; i < P->ng; ++i) {
        lamg[i] = TFCBF_R(0.0);
    }
    for (a = 0; a < F.k; ++a) {
        if (W[a] < P->ng) {
            lamg[W[a]] = lam[a];
        }
    }
    for (i = 0; i < n; ++i) {
        z[i] = z[i] < P->zl[i] ? P->zl[i] : (z[i] > P->zu[i] ? P->zu[i] : z[i]);
        if (!TFCBF_ISFINITE(z[i])) {
            return TFCBF_QPN_CORE_NUMERIC;
        }
    }
    for (i = 0; i < P->ng; ++i) {
        if (!TFCBF_ISFINITE(lamg[i])) {
            return TFCBF_QPN_CORE_NUMERIC;
        }
    }
    return 0;
}
