/*
 * mixed_follow.c - per-agent step functions and their constant data (generated).
 * The maths is in tfcbf_step.h and tfcbf_qp.h; the barrier functions in mixed_follow_fns.c.
 */
#include "mixed_follow.h"

#include "mixed_follow_fns.h"
#include "tfcbf_step.h"
#include "tfcbf_safety.h"

/* A function the compiler must not inline (its frame must not join the caller's). */
#if defined(__GNUC__) || defined(__clang__)
#define TFCBF_NOINLINE __attribute__((noinline))
#else
#define TFCBF_NOINLINE
#endif

/* ---- agent lead ------------------------------------------------------------------- */

static const tfcbf_real mixed_follow_lead_input_weight[3] = {TFCBF_R(1.0), TFCBF_R(1.0), TFCBF_R(1.0)};
static const tfcbf_real mixed_follow_lead_u_min[3] = {TFCBF_R(-40.0), TFCBF_R(-40.0), TFCBF_R(-40.0)};
static const tfcbf_real mixed_follow_lead_u_max[3] = {TFCBF_R(40.0), TFCBF_R(40.0), TFCBF_R(40.0)};
/* Step C: term j is active for t <= deactivation[j].  Terms: norm(lead.p - [2, 1]) <= 0.3; norm(lead.p - [2, 1]) <= 0.3 */
static const tfcbf_real mixed_follow_lead_deactivation[2] = {TFCBF_R(15.0), TFCBF_R(40.0)};
/* Hard rows ([safety]): pair lead-uni; pair lead-dbl */
static const tfcbf_real mixed_follow_lead_safety_gain[2] = {TFCBF_R(1.0), TFCBF_R(1.0)};
static const tfcbf_safety_config mixed_follow_lead_safety = {.r = 2, .gain = mixed_follow_lead_safety_gain};


const tfcbf_agent_config mixed_follow_lead_config = {
    .n = 3,
    .m = 3,
    .p = 2,
    .alpha = TFCBF_R(0.6613879270715354),
    .beta = TFCBF_R(0.6613879270715354),
    .gamma1 = TFCBF_R(1.25),
    .gamma2 = TFCBF_R(0.75),
    .delta = TFCBF_R(0.0),
    .slack_weight = TFCBF_R(1000000.0),
    .input_weight = mixed_follow_lead_input_weight,
    .u_min = mixed_follow_lead_u_min,
    .u_max = mixed_follow_lead_u_max,
    .deactivation = mixed_follow_lead_deactivation,
    .sampled = 1,
    .dt = TFCBF_R(0.01),
    .theta = TFCBF_R(0.5),
    .guard = &TFCBF_REAL_TAG(mixed_follow_fns),
};

/* Step C (the mask of active terms) and the CasADi evaluations of the barrier and the
 * dynamics into the step's scratch (layout in tfcbf_step.h), in a frame of their own that
 * is released before the QP runs: the step's worst-case stack is then its own frame plus
 * the larger of this chain and the QP's, not their sum.  The sampled row: mixed_follow_lead_curv gives H, its derivatives and the
 * curvature L (into dt_L[1]) in one evaluation.
 * Returns TFCBF_OK, TFCBF_INACTIVE (no term active; nothing evaluated) or TFCBF_ERR_EVAL. */
static TFCBF_NOINLINE int mixed_follow_lead_eval(const tfcbf_real *xbar, tfcbf_real t, tfcbf_real *H,
                                         tfcbf_real *scratch)
{
    tfcbf_real mask[2];
    tfcbf_real w[TFCBF_SZ_MAX(mixed_follow_lead_safety_rows_SZ_W, TFCBF_SZ_MAX(mixed_follow_lead_curv_SZ_W, TFCBF_SZ_MAX(mixed_follow_lead_dyn_SZ_W, TFCBF_SZ_MAX(mixed_follow_lead_barrier_SZ_W, 1))))];
    int iw[TFCBF_SZ_MAX(mixed_follow_lead_safety_rows_SZ_IW, TFCBF_SZ_MAX(mixed_follow_lead_curv_SZ_IW, TFCBF_SZ_MAX(mixed_follow_lead_dyn_SZ_IW, TFCBF_SZ_MAX(mixed_follow_lead_barrier_SZ_IW, 1))))];
    const tfcbf_real *arg[TFCBF_SZ_MAX(mixed_follow_lead_safety_rows_SZ_ARG, TFCBF_SZ_MAX(mixed_follow_lead_curv_SZ_ARG, TFCBF_SZ_MAX(mixed_follow_lead_dyn_SZ_ARG, TFCBF_SZ_MAX(mixed_follow_lead_barrier_SZ_ARG, 1))))];
    tfcbf_real *res[TFCBF_SZ_MAX(mixed_follow_lead_safety_rows_SZ_RES, TFCBF_SZ_MAX(mixed_follow_lead_curv_SZ_RES, TFCBF_SZ_MAX(mixed_follow_lead_dyn_SZ_RES, TFCBF_SZ_MAX(mixed_follow_lead_barrier_SZ_RES, 1))))];
    tfcbf_real *dt_L = scratch + TFCBF_STEP_DT_L(3, 3); /* dH/dt, then L */
    if (tfcbf_mask(2, mixed_follow_lead_deactivation, t, mask) == 0) {
        return TFCBF_INACTIVE;
    }
    arg[0] = xbar;
    arg[1] = &t;
    arg[2] = mask;
    res[0] = H;
    res[1] = scratch + TFCBF_STEP_DH_DX(3, 3);
    res[2] = dt_L;
    res[3] = dt_L + 1;
    if (mixed_follow_lead_curv(arg, res, iw, w, 0) != 0) {
        return TFCBF_ERR_EVAL;
    }
    arg[0] = xbar + 0;
    res[0] = scratch + TFCBF_STEP_F(3, 3);
    res[1] = scratch + TFCBF_STEP_G(3, 3);
    if (mixed_follow_lead_dyn(arg, res, iw, w, 0) != 0) {
        return TFCBF_ERR_EVAL;
    }
    return TFCBF_OK;
}

/* The hard rows' functions h, dh/dx_k, dh/dt (and the dynamics when _eval did not run
 * them: no task term active), likewise in a frame of their own. */
static TFCBF_NOINLINE int mixed_follow_lead_safety_eval(const tfcbf_real *xbar, tfcbf_real t,
                                                int need_dyn, tfcbf_real *f, tfcbf_real *g,
                                                tfcbf_real *h, tfcbf_real *dh_dx,
                                                tfcbf_real *dh_dt)
{
    tfcbf_real w[TFCBF_SZ_MAX(mixed_follow_lead_safety_rows_SZ_W, TFCBF_SZ_MAX(mixed_follow_lead_curv_SZ_W, TFCBF_SZ_MAX(mixed_follow_lead_dyn_SZ_W, TFCBF_SZ_MAX(mixed_follow_lead_barrier_SZ_W, 1))))];
    int iw[TFCBF_SZ_MAX(mixed_follow_lead_safety_rows_SZ_IW, TFCBF_SZ_MAX(mixed_follow_lead_curv_SZ_IW, TFCBF_SZ_MAX(mixed_follow_lead_dyn_SZ_IW, TFCBF_SZ_MAX(mixed_follow_lead_barrier_SZ_IW, 1))))];
    const tfcbf_real *arg[TFCBF_SZ_MAX(mixed_follow_lead_safety_rows_SZ_ARG, TFCBF_SZ_MAX(mixed_follow_lead_curv_SZ_ARG, TFCBF_SZ_MAX(mixed_follow_lead_dyn_SZ_ARG, TFCBF_SZ_MAX(mixed_follow_lead_barrier_SZ_ARG, 1))))];
    tfcbf_real *res[TFCBF_SZ_MAX(mixed_follow_lead_safety_rows_SZ_RES, TFCBF_SZ_MAX(mixed_follow_lead_curv_SZ_RES, TFCBF_SZ_MAX(mixed_follow_lead_dyn_SZ_RES, TFCBF_SZ_MAX(mixed_follow_lead_barrier_SZ_RES, 1))))];
    if (need_dyn) {
        arg[0] = xbar + 0;
        res[0] = f;
        res[1] = g;
        if (mixed_follow_lead_dyn(arg, res, iw, w, 0) != 0) {
            return TFCBF_ERR_EVAL;
        }
    }
    arg[0] = xbar;
    arg[1] = &t;
    res[0] = h;
    res[1] = dh_dx;
    res[2] = dh_dt;
    return mixed_follow_lead_safety_rows(arg, res, iw, w, 0) != 0 ? TFCBF_ERR_EVAL : TFCBF_OK;
}

int mixed_follow_lead_step(const tfcbf_real *xbar, tfcbf_real t, tfcbf_real *u, tfcbf_real *eps,
                   tfcbf_real *H)
{
    tfcbf_real scratch[TFCBF_STEP_SCRATCH_SIZE(3, 3)];
    tfcbf_real *dt_L = scratch + TFCBF_STEP_DT_L(3, 3); /* dH/dt, then L */
    tfcbf_real *f = scratch + TFCBF_STEP_F(3, 3);
    tfcbf_real *g = scratch + TFCBF_STEP_G(3, 3);
    tfcbf_real *work = scratch + TFCBF_STEP_A(3, 3); /* the task row a */
    tfcbf_real h[2];
    tfcbf_real dh_dx[6];
    tfcbf_real dh_dt[2];
    tfcbf_real swork[TFCBF_SAFETY_WORK_SIZE(3, 2)];
    int iwork[TFCBF_SAFETY_IWORK_SIZE(3, 2)];
    tfcbf_real c;
    int i;
    int status;
    status = tfcbf_step_check(xbar, 10, t, u, eps, H);
    if (status != TFCBF_OK) {
        return status;
    }
    status = mixed_follow_lead_eval(xbar, t, H, scratch);
    if (status == TFCBF_INACTIVE) {
        /* task discharged: task row a = 0, c = 0; the hard rows still hold */
        for (i = 0; i < 3; ++i) {
            work[i] = TFCBF_R(0.0);
        }
        *H = TFCBF_INF;
        if (mixed_follow_lead_safety_eval(xbar, t, 1, f, g, h, dh_dx, dh_dt) != TFCBF_OK) {
            return TFCBF_ERR_EVAL;
        }
        return tfcbf_safety_solve(&mixed_follow_lead_config, &mixed_follow_lead_safety, xbar + 0, 0, work,
                                  TFCBF_R(0.0), f, g, h, dh_dx, dh_dt, swork, iwork, u, eps);
    }
    if (status != TFCBF_OK) {
        return status;
    }
    status = tfcbf_step_task_row(&mixed_follow_lead_config, *H, scratch + TFCBF_STEP_DH_DX(3, 3),
                                 dt_L[0], mixed_follow_lead_config.sampled ? dt_L[1] : TFCBF_R(0.0),
                                 f, g, work, &c);
    if (status != TFCBF_OK) {
        return status;
    }
    if (mixed_follow_lead_safety_eval(xbar, t, 0, f, g, h, dh_dx, dh_dt) != TFCBF_OK) {
        return TFCBF_ERR_EVAL;
    }
    status = tfcbf_safety_solve(&mixed_follow_lead_config, &mixed_follow_lead_safety, xbar + 0, 1, work, c,
                                f, g, h, dh_dx, dh_dt, swork, iwork, u, eps);
    /* every input was finite: a non-finite intermediate of the QP is an overflow */
    return status == TFCBF_ERR_NONFINITE ? TFCBF_ERR_OVERFLOW : status;
}
/* ---- agent uni ------------------------------------------------------------------- */

static const tfcbf_real mixed_follow_uni_input_weight[2] = {TFCBF_R(1.0), TFCBF_R(1.0)};
static const tfcbf_real mixed_follow_uni_u_min[2] = {TFCBF_R(-0.5), TFCBF_R(-2.0)};
static const tfcbf_real mixed_follow_uni_u_max[2] = {TFCBF_R(1.0), TFCBF_R(2.0)};
/* Step C: term j is active for t <= deactivation[j].  Terms: norm(uni.p - lead.p - [-0.8, 0.6]) <= 0.5 - 0.1 */
static const tfcbf_real mixed_follow_uni_deactivation[1] = {TFCBF_R(40.0)};
/* Hard rows ([safety]): pair uni-lead; pair uni-dbl */
static const tfcbf_real mixed_follow_uni_safety_gain[2] = {TFCBF_R(1.0), TFCBF_R(1.0)};
static const tfcbf_safety_config mixed_follow_uni_safety = {.r = 2, .gain = mixed_follow_uni_safety_gain};


const tfcbf_agent_config mixed_follow_uni_config = {
    .n = 3,
    .m = 2,
    .p = 1,
    .alpha = TFCBF_R(7.997638284627642),
    .beta = TFCBF_R(7.997638284627642),
    .gamma1 = TFCBF_R(1.25),
    .gamma2 = TFCBF_R(0.75),
    .delta = TFCBF_R(1.418),
    .slack_weight = TFCBF_R(1000000.0),
    .input_weight = mixed_follow_uni_input_weight,
    .u_min = mixed_follow_uni_u_min,
    .u_max = mixed_follow_uni_u_max,
    .deactivation = mixed_follow_uni_deactivation,
    .sampled = 1,
    .dt = TFCBF_R(0.01),
    .theta = TFCBF_R(0.5),
    .guard = &TFCBF_REAL_TAG(mixed_follow_fns),
};

/* Step C (the mask of active terms) and the CasADi evaluations of the barrier and the
 * dynamics into the step's scratch (layout in tfcbf_step.h), in a frame of their own that
 * is released before the QP runs: the step's worst-case stack is then its own frame plus
 * the larger of this chain and the QP's, not their sum.  The sampled row: mixed_follow_uni_curv gives H, its derivatives and the
 * curvature L (into dt_L[1]) in one evaluation.
 * Returns TFCBF_OK, TFCBF_INACTIVE (no term active; nothing evaluated) or TFCBF_ERR_EVAL. */
static TFCBF_NOINLINE int mixed_follow_uni_eval(const tfcbf_real *xbar, tfcbf_real t, tfcbf_real *H,
                                         tfcbf_real *scratch)
{
    tfcbf_real mask[1];
    tfcbf_real w[TFCBF_SZ_MAX(mixed_follow_uni_safety_rows_SZ_W, TFCBF_SZ_MAX(mixed_follow_uni_curv_SZ_W, TFCBF_SZ_MAX(mixed_follow_uni_dyn_SZ_W, TFCBF_SZ_MAX(mixed_follow_uni_barrier_SZ_W, 1))))];
    int iw[TFCBF_SZ_MAX(mixed_follow_uni_safety_rows_SZ_IW, TFCBF_SZ_MAX(mixed_follow_uni_curv_SZ_IW, TFCBF_SZ_MAX(mixed_follow_uni_dyn_SZ_IW, TFCBF_SZ_MAX(mixed_follow_uni_barrier_SZ_IW, 1))))];
    const tfcbf_real *arg[TFCBF_SZ_MAX(mixed_follow_uni_safety_rows_SZ_ARG, TFCBF_SZ_MAX(mixed_follow_uni_curv_SZ_ARG, TFCBF_SZ_MAX(mixed_follow_uni_dyn_SZ_ARG, TFCBF_SZ_MAX(mixed_follow_uni_barrier_SZ_ARG, 1))))];
    tfcbf_real *res[TFCBF_SZ_MAX(mixed_follow_uni_safety_rows_SZ_RES, TFCBF_SZ_MAX(mixed_follow_uni_curv_SZ_RES, TFCBF_SZ_MAX(mixed_follow_uni_dyn_SZ_RES, TFCBF_SZ_MAX(mixed_follow_uni_barrier_SZ_RES, 1))))];
    tfcbf_real *dt_L = scratch + TFCBF_STEP_DT_L(3, 2); /* dH/dt, then L */
    if (tfcbf_mask(1, mixed_follow_uni_deactivation, t, mask) == 0) {
        return TFCBF_INACTIVE;
    }
    arg[0] = xbar;
    arg[1] = &t;
    arg[2] = mask;
    res[0] = H;
    res[1] = scratch + TFCBF_STEP_DH_DX(3, 2);
    res[2] = dt_L;
    res[3] = dt_L + 1;
    if (mixed_follow_uni_curv(arg, res, iw, w, 0) != 0) {
        return TFCBF_ERR_EVAL;
    }
    arg[0] = xbar + 3;
    res[0] = scratch + TFCBF_STEP_F(3, 2);
    res[1] = scratch + TFCBF_STEP_G(3, 2);
    if (mixed_follow_uni_dyn(arg, res, iw, w, 0) != 0) {
        return TFCBF_ERR_EVAL;
    }
    return TFCBF_OK;
}

/* The hard rows' functions h, dh/dx_k, dh/dt (and the dynamics when _eval did not run
 * them: no task term active), likewise in a frame of their own. */
static TFCBF_NOINLINE int mixed_follow_uni_safety_eval(const tfcbf_real *xbar, tfcbf_real t,
                                                int need_dyn, tfcbf_real *f, tfcbf_real *g,
                                                tfcbf_real *h, tfcbf_real *dh_dx,
                                                tfcbf_real *dh_dt)
{
    tfcbf_real w[TFCBF_SZ_MAX(mixed_follow_uni_safety_rows_SZ_W, TFCBF_SZ_MAX(mixed_follow_uni_curv_SZ_W, TFCBF_SZ_MAX(mixed_follow_uni_dyn_SZ_W, TFCBF_SZ_MAX(mixed_follow_uni_barrier_SZ_W, 1))))];
    int iw[TFCBF_SZ_MAX(mixed_follow_uni_safety_rows_SZ_IW, TFCBF_SZ_MAX(mixed_follow_uni_curv_SZ_IW, TFCBF_SZ_MAX(mixed_follow_uni_dyn_SZ_IW, TFCBF_SZ_MAX(mixed_follow_uni_barrier_SZ_IW, 1))))];
    const tfcbf_real *arg[TFCBF_SZ_MAX(mixed_follow_uni_safety_rows_SZ_ARG, TFCBF_SZ_MAX(mixed_follow_uni_curv_SZ_ARG, TFCBF_SZ_MAX(mixed_follow_uni_dyn_SZ_ARG, TFCBF_SZ_MAX(mixed_follow_uni_barrier_SZ_ARG, 1))))];
    tfcbf_real *res[TFCBF_SZ_MAX(mixed_follow_uni_safety_rows_SZ_RES, TFCBF_SZ_MAX(mixed_follow_uni_curv_SZ_RES, TFCBF_SZ_MAX(mixed_follow_uni_dyn_SZ_RES, TFCBF_SZ_MAX(mixed_follow_uni_barrier_SZ_RES, 1))))];
    if (need_dyn) {
        arg[0] = xbar + 3;
        res[0] = f;
        res[1] = g;
        if (mixed_follow_uni_dyn(arg, res, iw, w, 0) != 0) {
            return TFCBF_ERR_EVAL;
        }
    }
    arg[0] = xbar;
    arg[1] = &t;
    res[0] = h;
    res[1] = dh_dx;
    res[2] = dh_dt;
    return mixed_follow_uni_safety_rows(arg, res, iw, w, 0) != 0 ? TFCBF_ERR_EVAL : TFCBF_OK;
}

int mixed_follow_uni_step(const tfcbf_real *xbar, tfcbf_real t, tfcbf_real *u, tfcbf_real *eps,
                   tfcbf_real *H)
{
    tfcbf_real scratch[TFCBF_STEP_SCRATCH_SIZE(3, 2)];
    tfcbf_real *dt_L = scratch + TFCBF_STEP_DT_L(3, 2); /* dH/dt, then L */
    tfcbf_real *f = scratch + TFCBF_STEP_F(3, 2);
    tfcbf_real *g = scratch + TFCBF_STEP_G(3, 2);
    tfcbf_real *work = scratch + TFCBF_STEP_A(3, 2); /* the task row a */
    tfcbf_real h[2];
    tfcbf_real dh_dx[6];
    tfcbf_real dh_dt[2];
    tfcbf_real swork[TFCBF_SAFETY_WORK_SIZE(2, 2)];
    int iwork[TFCBF_SAFETY_IWORK_SIZE(2, 2)];
    tfcbf_real c;
    int i;
    int status;
    status = tfcbf_step_check(xbar, 10, t, u, eps, H);
    if (status != TFCBF_OK) {
        return status;
    }
    status = mixed_follow_uni_eval(xbar, t, H, scratch);
    if (status == TFCBF_INACTIVE) {
        /* task discharged: task row a = 0, c = 0; the hard rows still hold */
        for (i = 0; i < 2; ++i) {
            work[i] = TFCBF_R(0.0);
        }
        *H = TFCBF_INF;
        if (mixed_follow_uni_safety_eval(xbar, t, 1, f, g, h, dh_dx, dh_dt) != TFCBF_OK) {
            return TFCBF_ERR_EVAL;
        }
        return tfcbf_safety_solve(&mixed_follow_uni_config, &mixed_follow_uni_safety, xbar + 3, 0, work,
                                  TFCBF_R(0.0), f, g, h, dh_dx, dh_dt, swork, iwork, u, eps);
    }
    if (status != TFCBF_OK) {
        return status;
    }
    status = tfcbf_step_task_row(&mixed_follow_uni_config, *H, scratch + TFCBF_STEP_DH_DX(3, 2),
                                 dt_L[0], mixed_follow_uni_config.sampled ? dt_L[1] : TFCBF_R(0.0),
                                 f, g, work, &c);
    if (status != TFCBF_OK) {
        return status;
    }
    if (mixed_follow_uni_safety_eval(xbar, t, 0, f, g, h, dh_dx, dh_dt) != TFCBF_OK) {
        return TFCBF_ERR_EVAL;
    }
    status = tfcbf_safety_solve(&mixed_follow_uni_config, &mixed_follow_uni_safety, xbar + 3, 1, work, c,
                                f, g, h, dh_dx, dh_dt, swork, iwork, u, eps);
    /* every input was finite: a non-finite intermediate of the QP is an overflow */
    return status == TFCBF_ERR_NONFINITE ? TFCBF_ERR_OVERFLOW : status;
}
/* ---- agent dbl ------------------------------------------------------------------- */

/* input_weight: equal to mixed_follow_uni_input_weight */
static const tfcbf_real mixed_follow_dbl_u_min[2] = {TFCBF_R(-1.5), TFCBF_R(-1.5)};
static const tfcbf_real mixed_follow_dbl_u_max[2] = {TFCBF_R(1.5), TFCBF_R(1.5)};
/* Step C: term j is active for t <= deactivation[j].  Terms: norm(dbl.p - lead.p - [-0.8, -0.6]) <= 0.6 - 0.3 */
/* deactivation: equal to mixed_follow_uni_deactivation */
/* Hard rows ([safety]): pair dbl-lead; pair dbl-uni; velocity dbl */
static const tfcbf_real mixed_follow_dbl_safety_gain[3] = {TFCBF_R(1.0), TFCBF_R(1.0), TFCBF_R(5.0)};
/* nominal input unom = N x_k, N row-major (m x n): a = -v / tau (tau = 0.3 s): dq/dt = 0, the control point held */
static const tfcbf_real mixed_follow_dbl_safety_nominal[8] = {TFCBF_R(0.0), TFCBF_R(0.0), TFCBF_R(-3.3333333333333335), TFCBF_R(0.0), TFCBF_R(0.0), TFCBF_R(0.0), TFCBF_R(0.0), TFCBF_R(-3.3333333333333335)};
static const tfcbf_safety_config mixed_follow_dbl_safety = {.r = 3, .gain = mixed_follow_dbl_safety_gain, .nominal = mixed_follow_dbl_safety_nominal};


const tfcbf_agent_config mixed_follow_dbl_config = {
    .n = 4,
    .m = 2,
    .p = 1,
    .alpha = TFCBF_R(10.386790989986594),
    .beta = TFCBF_R(10.386790989986594),
    .gamma1 = TFCBF_R(1.25),
    .gamma2 = TFCBF_R(0.75),
    .delta = TFCBF_R(1.446),
    .slack_weight = TFCBF_R(1000000.0),
    .input_weight = mixed_follow_uni_input_weight,
    .u_min = mixed_follow_dbl_u_min,
    .u_max = mixed_follow_dbl_u_max,
    .deactivation = mixed_follow_uni_deactivation,
    .sampled = 1,
    .dt = TFCBF_R(0.01),
    .theta = TFCBF_R(0.5),
    .guard = &TFCBF_REAL_TAG(mixed_follow_fns),
};

/* Step C (the mask of active terms) and the CasADi evaluations of the barrier and the
 * dynamics into the step's scratch (layout in tfcbf_step.h), in a frame of their own that
 * is released before the QP runs: the step's worst-case stack is then its own frame plus
 * the larger of this chain and the QP's, not their sum.  The sampled row: mixed_follow_dbl_curv gives H, its derivatives and the
 * curvature L (into dt_L[1]) in one evaluation.
 * Returns TFCBF_OK, TFCBF_INACTIVE (no term active; nothing evaluated) or TFCBF_ERR_EVAL. */
static TFCBF_NOINLINE int mixed_follow_dbl_eval(const tfcbf_real *xbar, tfcbf_real t, tfcbf_real *H,
                                         tfcbf_real *scratch)
{
    tfcbf_real mask[1];
    tfcbf_real w[TFCBF_SZ_MAX(mixed_follow_dbl_safety_rows_SZ_W, TFCBF_SZ_MAX(mixed_follow_dbl_curv_SZ_W, TFCBF_SZ_MAX(mixed_follow_dbl_dyn_SZ_W, TFCBF_SZ_MAX(mixed_follow_dbl_barrier_SZ_W, 1))))];
    int iw[TFCBF_SZ_MAX(mixed_follow_dbl_safety_rows_SZ_IW, TFCBF_SZ_MAX(mixed_follow_dbl_curv_SZ_IW, TFCBF_SZ_MAX(mixed_follow_dbl_dyn_SZ_IW, TFCBF_SZ_MAX(mixed_follow_dbl_barrier_SZ_IW, 1))))];
    const tfcbf_real *arg[TFCBF_SZ_MAX(mixed_follow_dbl_safety_rows_SZ_ARG, TFCBF_SZ_MAX(mixed_follow_dbl_curv_SZ_ARG, TFCBF_SZ_MAX(mixed_follow_dbl_dyn_SZ_ARG, TFCBF_SZ_MAX(mixed_follow_dbl_barrier_SZ_ARG, 1))))];
    tfcbf_real *res[TFCBF_SZ_MAX(mixed_follow_dbl_safety_rows_SZ_RES, TFCBF_SZ_MAX(mixed_follow_dbl_curv_SZ_RES, TFCBF_SZ_MAX(mixed_follow_dbl_dyn_SZ_RES, TFCBF_SZ_MAX(mixed_follow_dbl_barrier_SZ_RES, 1))))];
    tfcbf_real *dt_L = scratch + TFCBF_STEP_DT_L(4, 2); /* dH/dt, then L */
    if (tfcbf_mask(1, mixed_follow_uni_deactivation, t, mask) == 0) {
        return TFCBF_INACTIVE;
    }
    arg[0] = xbar;
    arg[1] = &t;
    arg[2] = mask;
    res[0] = H;
    res[1] = scratch + TFCBF_STEP_DH_DX(4, 2);
    res[2] = dt_L;
    res[3] = dt_L + 1;
    if (mixed_follow_dbl_curv(arg, res, iw, w, 0) != 0) {
        return TFCBF_ERR_EVAL;
    }
    arg[0] = xbar + 6;
    res[0] = scratch + TFCBF_STEP_F(4, 2);
    res[1] = scratch + TFCBF_STEP_G(4, 2);
    if (mixed_follow_dbl_dyn(arg, res, iw, w, 0) != 0) {
        return TFCBF_ERR_EVAL;
    }
    return TFCBF_OK;
}

/* The hard rows' functions h, dh/dx_k, dh/dt (and the dynamics when _eval did not run
 * them: no task term active), likewise in a frame of their own. */
static TFCBF_NOINLINE int mixed_follow_dbl_safety_eval(const tfcbf_real *xbar, tfcbf_real t,
                                                int need_dyn, tfcbf_real *f, tfcbf_real *g,
                                                tfcbf_real *h, tfcbf_real *dh_dx,
                                                tfcbf_real *dh_dt)
{
    tfcbf_real w[TFCBF_SZ_MAX(mixed_follow_dbl_safety_rows_SZ_W, TFCBF_SZ_MAX(mixed_follow_dbl_curv_SZ_W, TFCBF_SZ_MAX(mixed_follow_dbl_dyn_SZ_W, TFCBF_SZ_MAX(mixed_follow_dbl_barrier_SZ_W, 1))))];
    int iw[TFCBF_SZ_MAX(mixed_follow_dbl_safety_rows_SZ_IW, TFCBF_SZ_MAX(mixed_follow_dbl_curv_SZ_IW, TFCBF_SZ_MAX(mixed_follow_dbl_dyn_SZ_IW, TFCBF_SZ_MAX(mixed_follow_dbl_barrier_SZ_IW, 1))))];
    const tfcbf_real *arg[TFCBF_SZ_MAX(mixed_follow_dbl_safety_rows_SZ_ARG, TFCBF_SZ_MAX(mixed_follow_dbl_curv_SZ_ARG, TFCBF_SZ_MAX(mixed_follow_dbl_dyn_SZ_ARG, TFCBF_SZ_MAX(mixed_follow_dbl_barrier_SZ_ARG, 1))))];
    tfcbf_real *res[TFCBF_SZ_MAX(mixed_follow_dbl_safety_rows_SZ_RES, TFCBF_SZ_MAX(mixed_follow_dbl_curv_SZ_RES, TFCBF_SZ_MAX(mixed_follow_dbl_dyn_SZ_RES, TFCBF_SZ_MAX(mixed_follow_dbl_barrier_SZ_RES, 1))))];
    if (need_dyn) {
        arg[0] = xbar + 6;
        res[0] = f;
        res[1] = g;
        if (mixed_follow_dbl_dyn(arg, res, iw, w, 0) != 0) {
            return TFCBF_ERR_EVAL;
        }
    }
    arg[0] = xbar;
    arg[1] = &t;
    res[0] = h;
    res[1] = dh_dx;
    res[2] = dh_dt;
    return mixed_follow_dbl_safety_rows(arg, res, iw, w, 0) != 0 ? TFCBF_ERR_EVAL : TFCBF_OK;
}

int mixed_follow_dbl_step(const tfcbf_real *xbar, tfcbf_real t, tfcbf_real *u, tfcbf_real *eps,
                   tfcbf_real *H)
{
    tfcbf_real scratch[TFCBF_STEP_SCRATCH_SIZE(4, 2)];
    tfcbf_real *dt_L = scratch + TFCBF_STEP_DT_L(4, 2); /* dH/dt, then L */
    tfcbf_real *f = scratch + TFCBF_STEP_F(4, 2);
    tfcbf_real *g = scratch + TFCBF_STEP_G(4, 2);
    tfcbf_real *work = scratch + TFCBF_STEP_A(4, 2); /* the task row a */
    tfcbf_real h[3];
    tfcbf_real dh_dx[12];
    tfcbf_real dh_dt[3];
    tfcbf_real swork[TFCBF_SAFETY_WORK_SIZE(2, 3)];
    int iwork[TFCBF_SAFETY_IWORK_SIZE(2, 3)];
    tfcbf_real c;
    int i;
    int status;
    status = tfcbf_step_check(xbar, 10, t, u, eps, H);
    if (status != TFCBF_OK) {
        return status;
    }
    status = mixed_follow_dbl_eval(xbar, t, H, scratch);
    if (status == TFCBF_INACTIVE) {
        /* task discharged: task row a = 0, c = 0; the hard rows still hold */
        for (i = 0; i < 2; ++i) {
            work[i] = TFCBF_R(0.0);
        }
        *H = TFCBF_INF;
        if (mixed_follow_dbl_safety_eval(xbar, t, 1, f, g, h, dh_dx, dh_dt) != TFCBF_OK) {
            return TFCBF_ERR_EVAL;
        }
        return tfcbf_safety_solve(&mixed_follow_dbl_config, &mixed_follow_dbl_safety, xbar + 6, 0, work,
                                  TFCBF_R(0.0), f, g, h, dh_dx, dh_dt, swork, iwork, u, eps);
    }
    if (status != TFCBF_OK) {
        return status;
    }
    status = tfcbf_step_task_row(&mixed_follow_dbl_config, *H, scratch + TFCBF_STEP_DH_DX(4, 2),
                                 dt_L[0], mixed_follow_dbl_config.sampled ? dt_L[1] : TFCBF_R(0.0),
                                 f, g, work, &c);
    if (status != TFCBF_OK) {
        return status;
    }
    if (mixed_follow_dbl_safety_eval(xbar, t, 0, f, g, h, dh_dx, dh_dt) != TFCBF_OK) {
        return TFCBF_ERR_EVAL;
    }
    status = tfcbf_safety_solve(&mixed_follow_dbl_config, &mixed_follow_dbl_safety, xbar + 6, 1, work, c,
                                f, g, h, dh_dx, dh_dt, swork, iwork, u, eps);
    /* every input was finite: a non-finite intermediate of the QP is an overflow */
    return status == TFCBF_ERR_NONFINITE ? TFCBF_ERR_OVERFLOW : status;
}

