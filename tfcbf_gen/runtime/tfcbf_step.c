/*
 * tfcbf_step.c - constraint assembly of the per-agent QP; see tfcbf_step.h.
 * No allocation, no I/O, no global state.
 */
#include "tfcbf_step.h"

#include "tfcbf_qp.h"

/* No fused multiply-add, as in tfcbf_qp.c: the assembly of a and c must round as the
 * Python reference does (the build files also pass -ffp-contract=off). */
#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#endif

int tfcbf_mask(int p, const tfcbf_real *deactivation, tfcbf_real t, tfcbf_real *mask)
{
    int j;
    int active = 0;
    for (j = 0; j < p; ++j) {
        if (t <= deactivation[j]) {
            mask[j] = TFCBF_R(1.0);
            ++active;
        } else {
            mask[j] = TFCBF_R(0.0);
        }
    }
    return active;
}

tfcbf_real tfcbf_rho(tfcbf_real r, tfcbf_real alpha, tfcbf_real beta, tfcbf_real gamma1,
                     tfcbf_real gamma2)
{
    tfcbf_real s;
    if (r > TFCBF_R(0.0)) {
        return alpha * TFCBF_POW(r, gamma1) + beta * TFCBF_POW(r, gamma2);
    }
    if (r < TFCBF_R(0.0)) {
        s = -r;
        return -(alpha * TFCBF_POW(s, gamma1) + beta * TFCBF_POW(s, gamma2));
    }
    return TFCBF_R(0.0);
}

int tfcbf_step_qp(const tfcbf_agent_config *cfg, tfcbf_real H, const tfcbf_real *dH_dx,
                  tfcbf_real dH_dt, const tfcbf_real *f, const tfcbf_real *g,
                  tfcbf_real *work, tfcbf_real *u, tfcbf_real *eps)
{
    tfcbf_real *a = work;
    tfcbf_real lf = TFCBF_R(0.0);
    tfcbf_real c;
    tfcbf_real lam;
    int i;
    int r;
    if (!TFCBF_ISFINITE(H) || !TFCBF_ISFINITE(dH_dt)) {
        return TFCBF_ERR_NONFINITE;
    }
    for (i = 0; i < cfg->m; ++i) {
        tfcbf_real s = TFCBF_R(0.0);
        for (r = 0; r < cfg->n; ++r) {
            s += dH_dx[r] * g[i * cfg->n + r];
        }
        a[i] = s;
    }
    for (r = 0; r < cfg->n; ++r) {
        lf += dH_dx[r] * f[r];
    }
    c = cfg->delta - tfcbf_rho(H, cfg->alpha, cfg->beta, cfg->gamma1, cfg->gamma2) - dH_dt - lf;
    return tfcbf_qp_solve(cfg->m, a, c, cfg->input_weight, cfg->slack_weight, cfg->u_min,
                          cfg->u_max, 0, work + cfg->m, u, eps, &lam);
}
