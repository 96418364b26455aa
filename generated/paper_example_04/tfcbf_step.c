/*
 * tfcbf_step.c - the task row of the per-agent QP and its solution; see tfcbf_step.h.
 * No allocation, no I/O, no global state.
 *
 * Continuous row (the paper's constraint (CLF), cfg->sampled == 0):
 *   a = g_k^T dH/dx_k^T,   c = delta - rho(H) - dH/dt - dH/dx_k f_k,
 *   rho(r) = alpha sgn(r)|r|^(1+1/mu) + beta sgn(r)|r|^(1-1/mu)             (eq. (rho)).
 *
 * Sampled row (the default, cfg->sampled == 1).  Under zero-order hold with period dt the
 * one-step condition  H(x_{i+1}, t_{i+1}) - H(x_i, t_i) >= dt (delta - rho(H))  (the
 * discrete counterpart of (CLF)) is linearised in u; the row keeps a and caps c where one
 * period cannot deliver the ascent the row asks for.  The QP moves u along d = Q^{-1} a^T
 * (d_i = a_i / q_i), i.e. the own state along v = g_k d, with w = a . d.  If the gradient
 * is L-Lipschitz along the step, dH/dx_k v >= w - L |v|^2 s after moving s = dt lam along
 * v, so the ascent persists for lam <= w / (dt L |v|^2); the row asks lam = c / w.  L is the
 * Frobenius norm of d2H/dx_k2 at the sample (the local value; all directions count: at the
 * centre of a norm disc the curvature is tangential, 1/|e|).  Hence
 *   c_s = min(c, theta w^2 / (dt L |v|^2))     (L |v|^2 > 0; c_s = c otherwise),
 * theta = cfg->theta in (0, 1].  Far from the top of the barrier the cap is inactive and the
 * row is (CLF); near it the demanded ascent shrinks with the distance to the top instead of
 * overshooting it (which reverses the gradient and the input every period).
 * The same operations, in the same order, are in tfcbf_gen/controller.py.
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

int tfcbf_step_row(const tfcbf_agent_config *cfg, tfcbf_real H, const tfcbf_real *dH_dx,
                   tfcbf_real dH_dt, const tfcbf_real *f, const tfcbf_real *g, tfcbf_real *a,
                   tfcbf_real *c)
{
    tfcbf_real lf = TFCBF_R(0.0);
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
    *c = cfg->delta - tfcbf_rho(H, cfg->alpha, cfg->beta, cfg->gamma1, cfg->gamma2) - dH_dt - lf;
    return TFCBF_OK;
}

tfcbf_real tfcbf_step_directions(const tfcbf_agent_config *cfg, const tfcbf_real *a,
                                 const tfcbf_real *g, tfcbf_real *vv)
{
    tfcbf_real w = TFCBF_R(0.0);
    tfcbf_real acc = TFCBF_R(0.0);
    int i;
    int r;
    for (i = 0; i < cfg->m; ++i) {
        w += a[i] * a[i] / cfg->input_weight[i];
    }
    for (r = 0; r < cfg->n; ++r) {
        tfcbf_real s = TFCBF_R(0.0);
        for (i = 0; i < cfg->m; ++i) {
            s += g[i * cfg->n + r] * (a[i] / cfg->input_weight[i]);
        }
        acc += s * s;
    }
    *vv = acc;
    return w;
}

tfcbf_real tfcbf_step_cap(tfcbf_real c, tfcbf_real w, tfcbf_real vv, tfcbf_real L,
                          tfcbf_real dt, tfcbf_real theta)
{
    tfcbf_real kappa = L * vv;
    tfcbf_real cap;
    if (kappa > TFCBF_R(0.0)) {
        cap = theta * w * w / (dt * kappa);
        if (c > cap) {
            return cap;
        }
    }
    return c;
}

int tfcbf_step_solve(const tfcbf_agent_config *cfg, const tfcbf_real *a, tfcbf_real c,
                     tfcbf_real *work, tfcbf_real *u, tfcbf_real *eps)
{
    tfcbf_real lam;
    return tfcbf_qp_solve(cfg->m, a, c, cfg->input_weight, cfg->slack_weight, cfg->u_min,
                          cfg->u_max, 0, work, u, eps, &lam);
}
