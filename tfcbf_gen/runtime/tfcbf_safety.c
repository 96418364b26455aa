/*
 * tfcbf_safety.c - hard safety rows and the solver dispatch; see tfcbf_safety.h.
 * No allocation, no I/O, no global state. Operation order as in tfcbf_gen/safety.py
 * (RowEvaluator) and tfcbf_gen/safety_step.py; change them together.
 */
#include "tfcbf_safety.h"

#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#endif

/*
 * The task row of constraint (CLF), the same arithmetic in the same order as
 * tfcbf_step_qp (tfcbf_step.c) and tfcbf_gen/controller.py: a = dH/dx_k g_k,
 * c = delta - rho(H) - dH/dt - dH/dx_k f_k. The C parity tests of the safety specs
 * compare it with the Python controller, which forms the row in one place.
 */
static tfcbf_real tfcbf_safety_task_row(const tfcbf_agent_config *cfg, tfcbf_real H,
                                        const tfcbf_real *dH_dx, tfcbf_real dH_dt,
                                        const tfcbf_real *f, const tfcbf_real *g,
                                        tfcbf_real *a)
{
    tfcbf_real lf = TFCBF_R(0.0), s;
    int i, r;
    for (i = 0; i < cfg->m; ++i) {
        s = TFCBF_R(0.0);
        for (r = 0; r < cfg->n; ++r) {
            s += dH_dx[r] * g[i * cfg->n + r];
        }
        a[i] = s;
    }
    for (r = 0; r < cfg->n; ++r) {
        lf += dH_dx[r] * f[r];
    }
    return cfg->delta - tfcbf_rho(H, cfg->alpha, cfg->beta, cfg->gamma1, cfg->gamma2) - dH_dt -
           lf;
}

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

int tfcbf_safety_step_qp(const tfcbf_agent_config *cfg, const tfcbf_safety_config *scfg,
                         int active, tfcbf_real H, const tfcbf_real *dH_dx, tfcbf_real dH_dt,
                         const tfcbf_real *f, const tfcbf_real *g, const tfcbf_real *h,
                         const tfcbf_real *dh_dx, const tfcbf_real *dh_dt, tfcbf_real *work,
                         int *iwork, tfcbf_real *u, tfcbf_real *eps)
{
    const int m = cfg->m, R = scfg->r;
    tfcbf_real *A = work, *c = A + (R + 1) * m, *lams = c + R + 1, *qpw = lams + R + 1,
               *qpnw = qpw + 2 * m;
    tfcbf_real lam, s;
    int i, k, st, ok = 1;
    for (k = 0; k < R; ++k) {
        if (!TFCBF_ISFINITE(h[k]) || !TFCBF_ISFINITE(dh_dt[k])) {
            return TFCBF_ERR_NONFINITE;
        }
    }
    if (active) {
        if (!TFCBF_ISFINITE(H) || !TFCBF_ISFINITE(dH_dt)) {
            return TFCBF_ERR_NONFINITE;
        }
        c[0] = tfcbf_safety_task_row(cfg, H, dH_dx, dH_dt, f, g, A);
    } else {
        for (i = 0; i < m; ++i) {
            A[i] = TFCBF_R(0.0);
        }
        c[0] = TFCBF_R(0.0);
    }
    tfcbf_safety_rows(cfg, scfg, h, dh_dx, dh_dt, f, g, A + m, c + 1);
    st = tfcbf_qp_solve(m, A, c[0], cfg->input_weight, cfg->slack_weight, cfg->u_min,
                        cfg->u_max, 0, qpw, u, eps, &lam);
    if (st != TFCBF_OK) {
        return st;
    }
    for (k = 0; k < R && ok; ++k) { /* fast path: the hard rows already hold */
        s = TFCBF_R(0.0);
        for (i = 0; i < m; ++i) {
            s += A[(k + 1) * m + i] * u[i];
        }
        ok = s >= c[k + 1];
    }
    if (!ok) {
        st = tfcbf_qpn_solve(m, R, A, c, cfg->input_weight, cfg->slack_weight, cfg->u_min,
                             cfg->u_max, 0, qpnw, iwork, u, eps, lams, 0);
    }
    if (st == TFCBF_OK && !active) {
        st = TFCBF_INACTIVE;
    }
    return st;
}
