/*
 * tfcbf_qpn.c - exact multi-row QP (dual active set); the maths is in tfcbf_qpn.h.
 * The Python mirror tfcbf_gen.qpn performs the same operations in the same order.
 *
 * Constraint j of the dense core (n variables, ng general rows G z >= b):
 *   j < ng            general row G[j]
 *   ng <= j < ng + n  lower bound  z_i >= zl_i   (row  e_i), i = j - ng
 *   ng + n <= j       upper bound -z_i >= -zu_i  (row -e_i), i = j - ng - n
 */
#include <stddef.h>

#include "tfcbf_qpn.h"

#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#endif

typedef struct qpn_problem {
    int n, ng;
    const tfcbf_real *G, *b, *d, *zn, *zl, *zu;
} qpn_problem;

/* Variable index and sign of a bound row (j >= ng). */
static int qpn_var(const qpn_problem *P, int j, tfcbf_real *sign)
{
    if (j < P->ng + P->n) {
        *sign = TFCBF_R(1.0);
        return j - P->ng;
    }
    *sign = TFCBF_R(-1.0);
    return j - P->ng - P->n;
}

static tfcbf_real qpn_rhs(const qpn_problem *P, int j)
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
static tfcbf_real qpn_dot(const qpn_problem *P, int j, const tfcbf_real *v, tfcbf_real *mag)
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

/* g_j D^-1 g_k. */
static tfcbf_real qpn_gram(const qpn_problem *P, int j, int k)
{
    tfcbf_real s = TFCBF_R(0.0), sj, sk;
    int l, ij, ik;
    if (j < P->ng && k < P->ng) {
        for (l = 0; l < P->n; ++l) {
            s = s + P->G[j * P->n + l] * P->G[k * P->n + l] / P->d[l];
        }
        return s;
    }
    if (j < P->ng) {
        ik = qpn_var(P, k, &sk);
        return sk * P->G[j * P->n + ik] / P->d[ik];
    }
    if (k < P->ng) {
        ij = qpn_var(P, j, &sj);
        return sj * P->G[k * P->n + ij] / P->d[ij];
    }
    ij = qpn_var(P, j, &sj);
    ik = qpn_var(P, k, &sk);
    return ij == ik ? sj * sk / P->d[ij] : TFCBF_R(0.0);
}

/* acc += w g_j. */
static void qpn_axpy(const qpn_problem *P, int j, tfcbf_real w, tfcbf_real *acc)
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
static void qpn_primal(const qpn_problem *P, int k, const int *W, const tfcbf_real *lam,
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

/* Solve (G_W D^-1 G_W^T) x = v by LDL^T in M (k x k); 0 on success. */
static int qpn_ldl(int k, tfcbf_real *M, const tfcbf_real *v, tfcbf_real *x)
{
    int i, j, l;
    tfcbf_real s;
    for (j = 0; j < k; ++j) {
        s = M[j * k + j];
        for (l = 0; l < j; ++l) {
            s = s - M[j * k + l] * M[j * k + l] * M[l * k + l];
        }
        if (!(s > TFCBF_R(0.0))) {
            return 1;
        }
        M[j * k + j] = s;
        for (i = j + 1; i < k; ++i) {
            s = M[i * k + j];
            for (l = 0; l < j; ++l) {
                s = s - M[i * k + l] * M[j * k + l] * M[l * k + l];
            }
            M[i * k + j] = s / M[j * k + j];
        }
    }
    for (i = 0; i < k; ++i) {
        s = v[i];
        for (l = 0; l < i; ++l) {
            s = s - M[i * k + l] * x[l];
        }
        x[i] = s;
    }
    for (i = 0; i < k; ++i) {
        x[i] = x[i] / M[i * k + i];
    }
    for (i = k - 1; i >= 0; --i) {
        s = x[i];
        for (l = i + 1; l < k; ++l) {
            s = s - M[l * k + i] * x[l];
        }
        x[i] = s;
    }
    return 0;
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
static int qpn_pick(const qpn_problem *P, int k, const int *W, const tfcbf_real *z)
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

/*
 * Final solve on the active set W: the bounds in W fix their variables, and the
 * multipliers of the general rows in W solve the reduced Gram system over the free
 * variables F,
 *     sum_b (sum_{l in F} G_al G_bl / d_l) lam_b = b_a - sum_{l notin F} G_al z_l
 *                                                     - sum_{l in F} G_al znom_l,
 * then z_F = znom_F + D_F^-1 G_WF^T lam. The iteration's multipliers carry the rounding
 * of every step (and the weights of fixed variables, e.g. p >> q, in the Gram matrix);
 * this recomputes them from W alone. On a factorisation failure the iterate is kept.
 */
static void qpn_polish(const qpn_problem *P, int k, int *W, tfcbf_real *lam,
                       tfcbf_real *work, tfcbf_real *z)
{
    const int n = P->n;
    tfcbf_real *M = work, *rhs = work + n * n, *x = rhs + n, *fixed = x + n, s;
    int a, c, l, kg = 0, ja, jc;
    for (l = 0; l < n; ++l) {
        fixed[l] = TFCBF_R(0.0);
    }
    for (a = 0; a < k; ++a) {
        if (W[a] >= P->ng) {
            fixed[qpn_var(P, W[a], &s)] = TFCBF_R(1.0);
        } else {
            W[kg] = W[a]; /* general rows first (the bounds are not needed further) */
            ++kg;
        }
    }
    for (a = 0; a < kg; ++a) {
        ja = W[a];
        s = P->b[ja];
        for (l = 0; l < n; ++l) {
            s = s - P->G[ja * n + l] * (fixed[l] > TFCBF_R(0.0) ? z[l] : P->zn[l]);
        }
        rhs[a] = s;
        for (c = 0; c <= a; ++c) {
            jc = W[c];
            s = TFCBF_R(0.0);
            for (l = 0; l < n; ++l) {
                if (!(fixed[l] > TFCBF_R(0.0))) {
                    s = s + P->G[ja * n + l] * P->G[jc * n + l] / P->d[l];
                }
            }
            M[a * kg + c] = s;
        }
    }
    if (qpn_ldl(kg, M, rhs, x)) {
        return;
    }
    for (l = 0; l < n; ++l) {
        if (!(fixed[l] > TFCBF_R(0.0))) {
            s = TFCBF_R(0.0);
            for (a = 0; a < kg; ++a) {
                s = s + x[a] * P->G[W[a] * n + l];
            }
            z[l] = P->zn[l] + s / P->d[l];
        }
    }
    for (a = 0; a < k; ++a) {
        lam[a] = a < kg ? x[a] : TFCBF_R(0.0);
        if (a >= kg) {
            W[a] = -1;
        }
    }
}

#define QPN_INFEASIBLE 1
#define QPN_NUMERIC 2

/*
 * Dense core. work: n * n + 4 n; W: n. Writes z (n) and lamg (ng). Returns 0,
 * QPN_INFEASIBLE or QPN_NUMERIC.
 */
static int qpn_dense(const qpn_problem *P, tfcbf_real *work, int *W, tfcbf_real *z,
                     tfcbf_real *lamg, long *iters)
{
    const int n = P->n;
    tfcbf_real *M = work, *lam = work + n * n, *rr = lam + n, *vv = rr + n, *acc = vv + n;
    tfcbf_real lam_p, theta, nrm, sp, mag, t1, t2, t, x;
    long cap = qpn_cap(n, P->ng + 2 * n);
    int i, k = 0, a, c, p, blk, dependent;
    for (i = 0; i < n; ++i) { /* start: clipped nominal, violated bounds active */
        z[i] = P->zn[i];
        if (P->zn[i] < P->zl[i]) {
            z[i] = P->zl[i];
            W[k] = P->ng + i;
            lam[k++] = P->d[i] * (P->zl[i] - P->zn[i]);
        } else if (P->zn[i] > P->zu[i]) {
            z[i] = P->zu[i];
            W[k] = P->ng + n + i;
            lam[k++] = P->d[i] * (P->zn[i] - P->zu[i]);
        }
    }
    while ((p = qpn_pick(P, k, W, z)) >= 0) {
        lam_p = TFCBF_R(0.0);
        for (;;) {
            if (++*iters > cap) {
                return QPN_NUMERIC;
            }
            for (a = 0; a < k; ++a) {
                vv[a] = qpn_gram(P, W[a], p);
                for (c = 0; c <= a; ++c) {
                    M[a * k + c] = qpn_gram(P, W[a], W[c]);
                }
            }
            if (qpn_ldl(k, M, vv, rr)) {
                return QPN_NUMERIC;
            }
            /* theta = g_p . dz = g_p D^-1 g_p - v . r */
            nrm = qpn_gram(P, p, p);
            theta = nrm;
            for (a = 0; a < k; ++a) {
                theta = theta - vv[a] * rr[a];
                nrm = nrm + TFCBF_FABS(vv[a] * rr[a]);
            }
            dependent = !(theta > TFCBF_QPN_DEP * nrm) || k == n;
            sp = qpn_dot(P, p, z, &mag) - qpn_rhs(P, p);
            t1 = TFCBF_INF;
            if (!dependent) {
                t1 = sp < TFCBF_R(0.0) ? -sp / theta : TFCBF_R(0.0);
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
                return QPN_INFEASIBLE;
            }
            t = t1 <= t2 ? t1 : t2;
            for (a = 0; a < k; ++a) {
                lam[a] = lam[a] - t * rr[a];
            }
            lam_p = lam_p + t;
            if (t1 <= t2) { /* full step: p joins W */
                W[k] = p;
                lam[k++] = lam_p;
                qpn_primal(P, k, W, lam, -1, lam_p, acc, z);
                break;
            }
            for (a = blk; a + 1 < k; ++a) { /* partial step: the blocking row leaves W */
                W[a] = W[a + 1];
                lam[a] = lam[a + 1];
            }
            --k;
            qpn_primal(P, k, W, lam, p, lam_p, acc, z);
        }
    }
    qpn_polish(P, k, W, lam, work, z);
    for (i = 0; i < P->ng; ++i) {
        lamg[i] = TFCBF_R(0.0);
    }
    for (a = 0; a < k; ++a) { /* the active rows hold (else: ill-conditioned, untrusted) */
        if (W[a] < 0 || W[a] >= P->ng) {
            continue;
        }
        lamg[W[a]] = lam[a];
        x = qpn_dot(P, W[a], z, &mag) - P->b[W[a]];
        if (x < -TFCBF_QPN_CHECK * (mag + TFCBF_FABS(P->b[W[a]]))) {
            return QPN_INFEASIBLE;
        }
    }
    for (i = 0; i < n; ++i) {
        z[i] = z[i] < P->zl[i] ? P->zl[i] : (z[i] > P->zu[i] ? P->zu[i] : z[i]);
        if (!TFCBF_ISFINITE(z[i])) {
            return QPN_NUMERIC;
        }
    }
    for (i = 0; i < P->ng; ++i) {
        if (!TFCBF_ISFINITE(lamg[i])) {
            return QPN_NUMERIC;
        }
    }
    return 0;
}

static int qpn_check(int m, int r, const tfcbf_real *A, const tfcbf_real *c,
                     const tfcbf_real *q, tfcbf_real p, const tfcbf_real *lb,
                     const tfcbf_real *ub, const tfcbf_real *unom)
{
    int i;
    if (!TFCBF_ISFINITE(p)) {
        return TFCBF_ERR_NONFINITE;
    }
    for (i = 0; i < (r + 1) * m; ++i) {
        if (!TFCBF_ISFINITE(A[i])) {
            return TFCBF_ERR_NONFINITE;
        }
    }
    for (i = 0; i <= r; ++i) {
        if (!TFCBF_ISFINITE(c[i])) {
            return TFCBF_ERR_NONFINITE;
        }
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

/*
 * The data of the dense core: main problem (fallback = 0): z = (u, eps), rows
 * [A_0, 1] and [A_k, 0]; fallback: z = (u, s_1..s_r), rows [A_k, e_k], k = 1..r.
 */
static void qpn_setup(int m, int r, int fallback, const tfcbf_real *A, const tfcbf_real *c,
                      const tfcbf_real *q, tfcbf_real p, const tfcbf_real *lb,
                      const tfcbf_real *ub, const tfcbf_real *unom, tfcbf_real *buf,
                      qpn_problem *P)
{
    const int nz = TFCBF_QPN_NZ(m, r);
    const int n = fallback ? m + r : m + 1;
    const int ng = fallback ? r : r + 1;
    const int first = fallback ? 1 : 0;
    tfcbf_real *G = buf, *b = G + (r + 1) * nz, *d = b + (r + 1), *zn = d + nz,
               *zl = zn + nz, *zu = zl + nz;
    int i, k;
    for (k = 0; k < ng; ++k) {
        for (i = 0; i < n; ++i) {
            G[k * n + i] = i < m ? A[(k + first) * m + i]
                                 : ((fallback ? i - m == k : k == 0) ? TFCBF_R(1.0)
                                                                     : TFCBF_R(0.0));
        }
        b[k] = c[k + first];
    }
    for (i = 0; i < n; ++i) {
        d[i] = i < m ? q[i] : p;
        zn[i] = (i < m && unom != NULL) ? unom[i] : TFCBF_R(0.0);
        zl[i] = i < m ? lb[i] : TFCBF_R(0.0);
        zu[i] = i < m ? ub[i] : TFCBF_INF;
    }
    P->n = n;
    P->ng = ng;
    P->G = G;
    P->b = b;
    P->d = d;
    P->zn = zn;
    P->zl = zl;
    P->zu = zu;
}

int tfcbf_qpn_solve(int m, int r, const tfcbf_real *A, const tfcbf_real *c,
                    const tfcbf_real *q, tfcbf_real p, const tfcbf_real *lb,
                    const tfcbf_real *ub, const tfcbf_real *unom, tfcbf_real *work,
                    int *iwork, tfcbf_real *u, tfcbf_real *eps, tfcbf_real *lam, int *iters)
{
    const int nz = TFCBF_QPN_NZ(m, r);
    tfcbf_real *buf = work, *z, *lamg, *core, s;
    qpn_problem P;
    long it = 0;
    int i, st, status = TFCBF_OK;
    if (m <= 0 || r < 0 || A == NULL || c == NULL || q == NULL || lb == NULL || ub == NULL ||
        work == NULL || iwork == NULL || u == NULL || eps == NULL || lam == NULL) {
        return TFCBF_ERR_ARG;
    }
    st = qpn_check(m, r, A, c, q, p, lb, ub, unom);
    if (st != TFCBF_OK) {
        return st;
    }
    z = buf + (r + 1) * nz + (r + 1) + 4 * nz;
    lamg = z + nz;
    core = lamg + (r + 1);
    qpn_setup(m, r, 0, A, c, q, p, lb, ub, unom, buf, &P);
    st = qpn_dense(&P, core, iwork, z, lamg, &it);
    if (st == QPN_INFEASIBLE) {
        status = TFCBF_QPN_INFEASIBLE;
        qpn_setup(m, r, 1, A, c, q, p, lb, ub, unom, buf, &P);
        st = qpn_dense(&P, core, iwork, z, lamg, &it);
    }
    if (iters != NULL) {
        *iters = (int)it;
    }
    if (st != 0) {
        for (i = 0; i < m; ++i) {
            s = (unom != NULL) ? unom[i] : TFCBF_R(0.0);
            u[i] = s < lb[i] ? lb[i] : (s > ub[i] ? ub[i] : s);
        }
        *eps = TFCBF_R(0.0);
        for (i = 0; i <= r; ++i) {
            lam[i] = TFCBF_R(0.0);
        }
        return TFCBF_ERR_NUMERIC;
    }
    for (i = 0; i < m; ++i) {
        u[i] = z[i];
    }
    if (status == TFCBF_OK) {
        *eps = z[m];
        for (i = 0; i <= r; ++i) {
            lam[i] = lamg[i];
        }
        return TFCBF_OK;
    }
    s = c[0];
    for (i = 0; i < m; ++i) {
        s = s - A[i] * u[i];
    }
    *eps = s > TFCBF_R(0.0) ? s : TFCBF_R(0.0);
    lam[0] = TFCBF_R(0.0);
    for (i = 0; i < r; ++i) {
        lam[i + 1] = lamg[i];
    }
    return status;
}

const char *tfcbf_qpn_status_message(int status)
{
    if (status == TFCBF_QPN_INFEASIBLE) {
        return "ok, hard rows infeasible within the input box: least-violation input";
    }
    return tfcbf_status_message(status);
}
