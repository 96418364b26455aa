/*
 * tfcbf_qpn.c - exact multi-row QP: input checks, the data of the main and the fallback
 * problem, and the result; the maths is in tfcbf_qpn.h, the iteration in
 * tfcbf_qpn_core.c. The Python mirror tfcbf_gen.qpn performs the same operations in the
 * same order.
 */
#include <stddef.h>

#include "tfcbf_qpn.h"

#include "tfcbf_qp.h"
#include "tfcbf_qpn_core.h"

#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#endif

static int qpn_check(int m, int r, const tfcbf_real *A, const tfcbf_real *c,
                     const tfcbf_real *q, tfcbf_real p, const tfcbf_real *lb,
                     const tfcbf_real *ub, const tfcbf_real *unom)
{
    int i;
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
    return tfcbf_qp_check_weights_box(m, q, p, lb, ub, unom);
}

/*
 * The data of the dense core: main problem (fallback = 0): z = (u, eps), rows
 * [A_0, 1] and [A_k, 0]; fallback: z = (u, s_1..s_r), rows [A_k, e_k], k = 1..r.
 */
static void qpn_setup(int m, int r, int fallback, const tfcbf_real *A, const tfcbf_real *c,
                      const tfcbf_real *q, tfcbf_real p, const tfcbf_real *lb,
                      const tfcbf_real *ub, const tfcbf_real *unom, tfcbf_real *buf,
                      tfcbf_qpn_problem *P)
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
    tfcbf_qpn_problem P;
    tfcbf_qpn_warm wd;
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
    wd.m = m;
    wd.A = A;
    wd.c = c;
    wd.q = q;
    wd.lb = lb;
    wd.ub = ub;
    wd.unom = unom;
    wd.p = p;
    qpn_setup(m, r, 0, A, c, q, p, lb, ub, unom, buf, &P);
    st = tfcbf_qpn_dense(&P, &wd, core, iwork, z, lamg, &it);
    if (st == TFCBF_QPN_CORE_INFEASIBLE) {
        status = TFCBF_QPN_INFEASIBLE;
        qpn_setup(m, r, 1, A, c, q, p, lb, ub, unom, buf, &P);
        st = tfcbf_qpn_dense(&P, NULL, core, iwork, z, lamg, &it);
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
