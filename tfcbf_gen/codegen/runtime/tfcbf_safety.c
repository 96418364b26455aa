/*
 * tfcbf_safety.c - hard safety rows and the solver dispatch beside the task row; see
 * tfcbf_safety.h.
 * No allocation, no I/O, no global state. Operation order as in tfcbf_gen/synthesis/safety.py
 * (RowEvaluator) and tfcbf_gen/control/safety_step.py; change them together.
 */
#include "tfcbf_safety.h"

#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#endif

/* Hard rows k = 1..r into A (row-major, m per row) and c. */
static void tfcbf_safety_rows(const tfcbf_agent_config *cfg, const tfcbf_safety_config *scfg,
                              const tfcbf_real *h, const tfcbf_real *dh_dx,
                              const tfcbf_real *dh_dt, const tfcbf_real *f,
                              const tfcbf_real *g, tfcbf_real *A, tfcbf_real *c)
{
    const int n = cfg->n, m = cfg->m, R = scfg->r;
    tfcbf_real s, lf;
    int k, i, l;
    for (k = 0; k < R; ++k) {
        for (i = 0; i < m; ++i) {
            s = TFCBF_R(0.0);
            for (l = 0; l < n; ++l) {
                s += dh_dx[l * R + k] * g[i * n + l];
            }
            A[k * m + i] = s;
        }
        lf = TFCBF_R(0.0);
        for (l = 0; l < n; ++l) {
            lf += dh_dx[l * R + k] * f[l];
        }
        c[k] = -scfg->gain[k] * h[k] - dh_dt[k] - lf;
    }
}

int tfcbf_safety_solve(const tfcbf_agent_config *cfg, const tfcbf_safety_config *scfg,
                       const tfcbf_real *x,
                       int active, const tfcbf_real *a, tfcbf_real c0, const tfcbf_real *f,
                       const tfcbf_real *g, const tfcbf_real *h, const tfcbf_real *dh_dx,
                       const tfcbf_real *dh_dt, tfcbf_real *work, int *iwork, tfcbf_real *u,
                       tfcbf_real *eps)
{
    const int m = cfg->m, R = scfg->r;
    tfcbf_real *A = work, *c = A + (R + 1) * m, *lams = c + R + 1, *qpw = lams + R + 1,
               *qpnw = qpw + 2 * m, *unom = 0;
    tfcbf_real s, lam;
    int i, k, l, st, ok = 1;
    if (scfg->nominal != 0) { /* unom = N x: the input the QP stays closest to */
        unom = qpnw + TFCBF_QPN_WORK_SIZE(m, R);
        for (i = 0; i < m; ++i) {
            s = TFCBF_R(0.0);
            for (l = 0; l < cfg->n; ++l) {
                s += scfg->nominal[i * cfg->n + l] * x[l];
            }
            unom[i] = s;
        }
    }
    for (k = 0; k < R; ++k) {
        if (!TFCBF_ISFINITE(h[k]) || !TFCBF_ISFINITE(dh_dt[k])) {
            return TFCBF_ERR_NONFINITE;
        }
    }
    for (i = 0; i < m; ++i) {
        A[i] = a[i];
    }
    c[0] = c0;
    tfcbf_safety_rows(cfg, scfg, h, dh_dx, dh_dt, f, g, A + m, c + 1);
    /* fast path: the task row alone */
    st = tfcbf_qp_solve(m, A, c[0], cfg->input_weight, cfg->slack_weight, cfg->u_min,
                        cfg->u_max, unom, qpw, u, eps, &lam);
    if (st != TFCBF_OK) {
        return st;
    }
    for (k = 0; k < R && ok; ++k) { /* its input already satisfies the hard rows? */
        s = TFCBF_R(0.0);
        for (i = 0; i < m; ++i) {
            s += A[(k + 1) * m + i] * u[i];
        }
        ok = s >= c[k + 1];
    }
    if (!ok) {
        st = tfcbf_qpn_solve(m, R, A, c, cfg->input_weight, cfg->slack_weight, cfg->u_min,
                             cfg->u_max, unom, qpnw, iwork, u, eps, lams, 0);
    }
    if (st == TFCBF_OK && !active) {
        st = TFCBF_INACTIVE;
    }
    return st;
}
