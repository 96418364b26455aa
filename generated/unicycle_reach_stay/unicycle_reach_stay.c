/*
 * unicycle_reach_stay.c - per-agent step functions and their constant data (generated).
 * The maths is in tfcbf_step.h and tfcbf_qp.h; the barrier functions in unicycle_reach_stay_fns.c.
 */
#include "unicycle_reach_stay.h"

#include "unicycle_reach_stay_fns.h"
#include "tfcbf_step.h"
#include "tfcbf_safety.h"

/* A function the compiler must not inline (its frame must not join the caller's). */
#if defined(__GNUC__) || defined(__clang__)
#define TFCBF_NOINLINE __attribute__((noinline))
#else
#define TFCBF_NOINLINE
#endif

/* ---- agent u1 ------------------------------------------------------------------- */

static const tfcbf_real unicycle_reach_stay_u1_input_weight[2] = {TFCBF_R(1.0), TFCBF_R(1.0)};
static const tfcbf_real unicycle_reach_stay_u1_u_min[2] = {TFCBF_R(-0.5), TFCBF_R(-2.0)};
static const tfcbf_real unicycle_reach_stay_u1_u_max[2] = {TFCBF_R(1.0), TFCBF_R(2.0)};
/* Step C: term j is active for t <= deactivation[j].  Terms: norm(u1.p - [4, 2]) <= 0.4 - 0.1; norm(u1.p - [4, 2]) <= 0.4 - 0.1 */
static const tfcbf_real unicycle_reach_stay_u1_deactivation[2] = {TFCBF_R(20.0), TFCBF_R(30.0)};
/* Hard rows ([safety]): obstacle 0 */
static const tfcbf_real unicycle_reach_stay_u1_safety_gain[1] = {TFCBF_R(2.0)};
static const tfcbf_safety_config unicycle_reach_stay_u1_safety = {.r = 1, .gain = unicycle_reach_stay_u1_safety_gain};


const tfcbf_agent_config unicycle_reach_stay_u1_config = {
    .n = 3,
    .m = 2,
    .p = 2,
    .alpha = TFCBF_R(0.6950260750511296),
    .beta = TFCBF_R(0.6950260750511296),
    .gamma1 = TFCBF_R(1.25),
    .gamma2 = TFCBF_R(0.75),
    .delta = TFCBF_R(0.0),
    .slack_weight = TFCBF_R(1000000.0),
    .input_weight = unicycle_reach_stay_u1_input_weight,
    .u_min = unicycle_reach_stay_u1_u_min,
    .u_max = unicycle_reach_stay_u1_u_max,
    .deactivation = unicycle_reach_stay_u1_deactivation,
    .sampled = 1,
    .dt = TFCBF_R(0.01),
    .theta = TFCBF_R(0.5),
    .guard = &TFCBF_REAL_TAG(unicycle_reach_stay_fns),
};

/* Step C (the mask of active terms) and the CasADi evaluations of the barrier and the
 * dynamics into the step's scratch (layout in tfcbf_step.h), in a frame of their own that
 * is released before the QP runs: the step's worst-case stack is then its own frame plus
 * the larger of this chain and the QP's, not their sum.  The sampled row: unicycle_reach_stay_u1_curv gives H, its derivatives and the
 * curvature L (into dt_L[1]) in one evaluation.
 * Returns TFCBF_OK, TFCBF_INACTIVE (no term active; nothing evaluated) or TFCBF_ERR_EVAL. */
static TFCBF_NOINLINE int unicycle_reach_stay_u1_eval(const tfcbf_real *xbar, tfcbf_real t, tfcbf_real *H,
                                         tfcbf_real *scratch)
{
    tfcbf_real mask[2];
    tfcbf_real w[TFCBF_SZ_MAX(unicycle_reach_stay_u1_safety_rows_SZ_W, TFCBF_SZ_MAX(unicycle_reach_stay_u1_curv_SZ_W, TFCBF_SZ_MAX(unicycle_reach_stay_u1_dyn_SZ_W, TFCBF_SZ_MAX(unicycle_reach_stay_u1_barrier_SZ_W, 1))))];
    int iw[TFCBF_SZ_MAX(unicycle_reach_stay_u1_safety_rows_SZ_IW, TFCBF_SZ_MAX(unicycle_reach_stay_u1_curv_SZ_IW, TFCBF_SZ_MAX(unicycle_reach_stay_u1_dyn_SZ_IW, TFCBF_SZ_MAX(unicycle_reach_stay_u1_barrier_SZ_IW, 1))))];
    const tfcbf_real *arg[TFCBF_SZ_MAX(unicycle_reach_stay_u1_safety_rows_SZ_ARG, TFCBF_SZ_MAX(unicycle_reach_stay_u1_curv_SZ_ARG, TFCBF_SZ_MAX(unicycle_reach_stay_u1_dyn_SZ_ARG, TFCBF_SZ_MAX(unicycle_reach_stay_u1_barrier_SZ_ARG, 1))))];
    tfcbf_real *res[TFCBF_SZ_MAX(unicycle_reach_stay_u1_safety_rows_SZ_RES, TFCBF_SZ_MAX(unicycle_reach_stay_u1_curv_SZ_RES, TFCBF_SZ_MAX(unicycle_reach_stay_u1_dyn_SZ_RES, TFCBF_SZ_MAX(unicycle_reach_stay_u1_barrier_SZ_RES, 1))))];
    tfcbf_real *dt_L = scratch + TFCBF_STEP_DT_L(3, 2); /* dH/dt, then L */
    if (tfcbf_mask(2, unicycle_reach_stay_u1_deactivation, t, mask) == 0) {
        return TFCBF_INACTIVE;
    }
    arg[0] = xbar;
    arg[1] = &t;
    arg[2] = mask;
    res[0] = H;
    res[1] = scratch + TFCBF_STEP_DH_DX(3, 2);
    res[2] = dt_L;
    res[3] = dt_L + 1;
    if (unicycle_reach_stay_u1_curv(arg, res, iw, w, 0) != 0) {
        return TFCBF_ERR_EVAL;
    }
    arg[0] = xbar + 0;
    res[0] = scratch + TFCBF_STEP_F(3, 2);
    res[1] = scratch + TFCBF_STEP_G(3, 2);
    if (unicycle_reach_stay_u1_dyn(arg, res, iw, w, 0) != 0) {
        return TFCBF_ERR_EVAL;
    }
    return TFCBF_OK;
}

/* The hard rows' functions h, dh/dx_k, dh/dt (and the dynamics when _eval did not run
 * them: no task term active), likewise in a frame of their own. */
static TFCBF_NOINLINE int unicycle_reach_stay_u1_safety_eval(const tfcbf_real *xbar, tfcbf_real t,
                                                int need_dyn, tfcbf_real *f, tfcbf_real *g,
                                                tfcbf_real *h, tfcbf_real *dh_dx,
                                                tfcbf_real *dh_dt)
{
    tfcbf_real w[TFCBF_SZ_MAX(unicycle_reach_stay_u1_safety_rows_SZ_W, TFCBF_SZ_MAX(unicycle_reach_stay_u1_curv_SZ_W, TFCBF_SZ_MAX(unicycle_reach_stay_u1_dyn_SZ_W, TFCBF_SZ_MAX(unicycle_reach_stay_u1_barrier_SZ_W, 1))))];
    int iw[TFCBF_SZ_MAX(unicycle_reach_stay_u1_safety_rows_SZ_IW, TFCBF_SZ_MAX(unicycle_reach_stay_u1_curv_SZ_IW, TFCBF_SZ_MAX(unicycle_reach_stay_u1_dyn_SZ_IW, TFCBF_SZ_MAX(unicycle_reach_stay_u1_barrier_SZ_IW, 1))))];
    const tfcbf_real *arg[TFCBF_SZ_MAX(unicycle_reach_stay_u1_safety_rows_SZ_ARG, TFCBF_SZ_MAX(unicycle_reach_stay_u1_curv_SZ_ARG, TFCBF_SZ_MAX(unicycle_reach_stay_u1_dyn_SZ_ARG, TFCBF_SZ_MAX(unicycle_reach_stay_u1_barrier_SZ_ARG, 1))))];
    tfcbf_real *res[TFCBF_SZ_MAX(unicycle_reach_stay_u1_safety_rows_SZ_RES, TFCBF_SZ_MAX(unicycle_reach_stay_u1_curv_SZ_RES, TFCBF_SZ_MAX(unicycle_reach_stay_u1_dyn_SZ_RES, TFCBF_SZ_MAX(unicycle_reach_stay_u1_barrier_SZ_RES, 1))))];
    if (need_dyn) {
        arg[0] = xbar + 0;
        res[0] = f;
        res[1] = g;
        if (unicycle_reach_stay_u1_dyn(arg, res, iw, w, 0) != 0) {
            return TFCBF_ERR_EVAL;
        }
    }
    arg[0] = xbar;
    arg[1] = &t;
    res[0] = h;
    res[1] = dh_dx;
    res[2] = dh_dt;
    return unicycle_reach_stay_u1_safety_rows(arg, res, iw, w, 0) != 0 ? TFCBF_ERR_EVAL : TFCBF_OK;
}

int unicycle_reach_stay_u1_step(const tfcbf_real *xbar, tfcbf_real t, tfcbf_real *u, tfcbf_real *eps,
                   tfcbf_real *H)
{
    tfcbf_real scratch[TFCBF_STEP_SCRATCH_SIZE(3, 2)];
    tfcbf_real *dt_L = scratch + TFCBF_STEP_DT_L(3, 2); /* dH/dt, then L */
    tfcbf_real *f = scratch + TFCBF_STEP_F(3, 2);
    tfcbf_real *g = scratch + TFCBF_STEP_G(3, 2);
    tfcbf_real *work = scratch + TFCBF_STEP_A(3, 2); /* the task row a */
    tfcbf_real h[1];
    tfcbf_real dh_dx[3];
    tfcbf_real dh_dt[1];
    tfcbf_real swork[TFCBF_SAFETY_WORK_SIZE(2, 1)];
    int iwork[TFCBF_SAFETY_IWORK_SIZE(2, 1)];
    tfcbf_real c;
    int i;
    int status;
    status = tfcbf_step_check(xbar, 3, t, u, eps, H);
    if (status != TFCBF_OK) {
        return status;
    }
    status = unicycle_reach_stay_u1_eval(xbar, t, H, scratch);
    if (status == TFCBF_INACTIVE) {
        /* task discharged: task row a = 0, c = 0; the hard rows still hold */
        for (i = 0; i < 2; ++i) {
            work[i] = TFCBF_R(0.0);
        }
        *H = TFCBF_INF;
        if (unicycle_reach_stay_u1_safety_eval(xbar, t, 1, f, g, h, dh_dx, dh_dt) != TFCBF_OK) {
            return TFCBF_ERR_EVAL;
        }
        return tfcbf_safety_solve(&unicycle_reach_stay_u1_config, &unicycle_reach_stay_u1_safety, xbar + 0, 0, work,
                                  TFCBF_R(0.0), f, g, h, dh_dx, dh_dt, swork, iwork, u, eps);
    }
    if (status != TFCBF_OK) {
        return status;
    }
    status = tfcbf_step_task_row(&unicycle_reach_stay_u1_config, *H, scratch + TFCBF_STEP_DH_DX(3, 2),
                                 dt_L[0], unicycle_reach_stay_u1_config.sampled ? dt_L[1] : TFCBF_R(0.0),
                                 f, g, work, &c);
    if (status != TFCBF_OK) {
        return status;
    }
    if (unicycle_reach_stay_u1_safety_eval(xbar, t, 0, f, g, h, dh_dx, dh_dt) != TFCBF_OK) {
        return TFCBF_ERR_EVAL;
    }
    status = tfcbf_safety_solve(&unicycle_reach_stay_u1_config, &unicycle_reach_stay_u1_safety, xbar + 0, 1, work, c,
                                f, g, h, dh_dx, dh_dt, swork, iwork, u, eps);
    /* every input was finite: a non-finite intermediate of the QP is an overflow */
    return status == TFCBF_ERR_NONFINITE ? TFCBF_ERR_OVERFLOW : status;
}

