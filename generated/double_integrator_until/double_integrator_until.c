/*
 * double_integrator_until.c - per-agent step functions and their constant data (generated).
 * The maths is in tfcbf_step.h and tfcbf_qp.h; the barrier functions in double_integrator_until_fns.c.
 */
#include "double_integrator_until.h"

#include "double_integrator_until_fns.h"
#include "tfcbf_step.h"
#include "tfcbf_safety.h"

/* A function the compiler must not inline (its frame must not join the caller's). */
#if defined(__GNUC__) || defined(__clang__)
#define TFCBF_NOINLINE __attribute__((noinline))
#else
#define TFCBF_NOINLINE
#endif

/* ---- agent d1 ------------------------------------------------------------------- */

static const tfcbf_real double_integrator_until_d1_input_weight[2] = {TFCBF_R(1.0), TFCBF_R(1.0)};
static const tfcbf_real double_integrator_until_d1_u_min[2] = {TFCBF_R(-1.5), TFCBF_R(-1.5)};
static const tfcbf_real double_integrator_until_d1_u_max[2] = {TFCBF_R(1.5), TFCBF_R(1.5)};
/* Step C: term j is active for t <= deactivation[j].  Terms: norm(d1.p - [1.5, 0.5]) <= 2.5 - 0.3; norm(d1.p - [3, 1]) <= 0.6 - 0.3; norm(d1.p - [3, 1]) <= 0.6 - 0.3 */
static const tfcbf_real double_integrator_until_d1_deactivation[3] = {TFCBF_R(12.0), TFCBF_R(12.0), TFCBF_R(30.0)};
/* Hard rows ([safety]): velocity d1 */
static const tfcbf_real double_integrator_until_d1_safety_gain[1] = {TFCBF_R(5.0)};
/* nominal input unom = N x_k, N row-major (m x n): a = -v / tau (tau = 0.3 s): dq/dt = 0, the control point held */
static const tfcbf_real double_integrator_until_d1_safety_nominal[8] = {TFCBF_R(0.0), TFCBF_R(0.0), TFCBF_R(-3.3333333333333335), TFCBF_R(0.0), TFCBF_R(0.0), TFCBF_R(0.0), TFCBF_R(0.0), TFCBF_R(-3.3333333333333335)};
static const tfcbf_safety_config double_integrator_until_d1_safety = {.r = 1, .gain = double_integrator_until_d1_safety_gain, .nominal = double_integrator_until_d1_safety_nominal};


const tfcbf_agent_config double_integrator_until_d1_config = {
    .n = 4,
    .m = 2,
    .p = 3,
    .alpha = TFCBF_R(0.7801695145160545),
    .beta = TFCBF_R(0.7801695145160545),
    .gamma1 = TFCBF_R(1.25),
    .gamma2 = TFCBF_R(0.75),
    .delta = TFCBF_R(0.0),
    .slack_weight = TFCBF_R(1000000.0),
    .input_weight = double_integrator_until_d1_input_weight,
    .u_min = double_integrator_until_d1_u_min,
    .u_max = double_integrator_until_d1_u_max,
    .deactivation = double_integrator_until_d1_deactivation,
    .sampled = 1,
    .dt = TFCBF_R(0.01),
    .theta = TFCBF_R(0.5),
    .guard = &TFCBF_REAL_TAG(double_integrator_until_fns),
};

/* Step C (the mask of active terms) and the CasADi evaluations of the barrier and the
 * dynamics into the step's scratch (layout in tfcbf_step.h), in a frame of their own that
 * is released before the QP runs: the step's worst-case stack is then its own frame plus
 * the larger of this chain and the QP's, not their sum.  The sampled row: double_integrator_until_d1_curv gives H, its derivatives and the
 * curvature L (into dt_L[1]) in one evaluation.
 * Returns TFCBF_OK, TFCBF_INACTIVE (no term active; nothing evaluated) or TFCBF_ERR_EVAL. */
static TFCBF_NOINLINE int double_integrator_until_d1_eval(const tfcbf_real *xbar, tfcbf_real t, tfcbf_real *H,
                                         tfcbf_real *scratch)
{
    tfcbf_real mask[3];
    tfcbf_real w[TFCBF_SZ_MAX(double_integrator_until_d1_safety_rows_SZ_W, TFCBF_SZ_MAX(double_integrator_until_d1_curv_SZ_W, TFCBF_SZ_MAX(double_integrator_until_d1_dyn_SZ_W, TFCBF_SZ_MAX(double_integrator_until_d1_barrier_SZ_W, 1))))];
    int iw[TFCBF_SZ_MAX(double_integrator_until_d1_safety_rows_SZ_IW, TFCBF_SZ_MAX(double_integrator_until_d1_curv_SZ_IW, TFCBF_SZ_MAX(double_integrator_until_d1_dyn_SZ_IW, TFCBF_SZ_MAX(double_integrator_until_d1_barrier_SZ_IW, 1))))];
    const tfcbf_real *arg[TFCBF_SZ_MAX(double_integrator_until_d1_safety_rows_SZ_ARG, TFCBF_SZ_MAX(double_integrator_until_d1_curv_SZ_ARG, TFCBF_SZ_MAX(double_integrator_until_d1_dyn_SZ_ARG, TFCBF_SZ_MAX(double_integrator_until_d1_barrier_SZ_ARG, 1))))];
    tfcbf_real *res[TFCBF_SZ_MAX(double_integrator_until_d1_safety_rows_SZ_RES, TFCBF_SZ_MAX(double_integrator_until_d1_curv_SZ_RES, TFCBF_SZ_MAX(double_integrator_until_d1_dyn_SZ_RES, TFCBF_SZ_MAX(double_integrator_until_d1_barrier_SZ_RES, 1))))];
    tfcbf_real *dt_L = scratch + TFCBF_STEP_DT_L(4, 2); /* dH/dt, then L */
    if (tfcbf_mask(3, double_integrator_until_d1_deactivation, t, mask) == 0) {
        return TFCBF_INACTIVE;
    }
    arg[0] = xbar;
    arg[1] = &t;
    arg[2] = mask;
    res[0] = H;
    res[1] = scratch + TFCBF_STEP_DH_DX(4, 2);
    res[2] = dt_L;
    res[3] = dt_L + 1;
    if (double_integrator_until_d1_curv(arg, res, iw, w, 0) != 0) {
        return TFCBF_ERR_EVAL;
    }
    arg[0] = xbar + 0;
    res[0] = scratch + TFCBF_STEP_F(4, 2);
    res[1] = scratch + TFCBF_STEP_G(4, 2);
    if (double_integrator_until_d1_dyn(arg, res, iw, w, 0) != 0) {
        return TFCBF_ERR_EVAL;
    }
    return TFCBF_OK;
}

/* The hard rows' functions h, dh/dx_k, dh/dt (and the dynamics when _eval did not run
 * them: no task term active), likewise in a frame of their own. */
static TFCBF_NOINLINE int double_integrator_until_d1_safety_eval(const tfcbf_real *xbar, tfcbf_real t,
                                                int need_dyn, tfcbf_real *f, tfcbf_real *g,
                                                tfcbf_real *h, tfcbf_real *dh_dx,
                                                tfcbf_real *dh_dt)
{
    tfcbf_real w[TFCBF_SZ_MAX(double_integrator_until_d1_safety_rows_SZ_W, TFCBF_SZ_MAX(double_integrator_until_d1_curv_SZ_W, TFCBF_SZ_MAX(double_integrator_until_d1_dyn_SZ_W, TFCBF_SZ_MAX(double_integrator_until_d1_barrier_SZ_W, 1))))];
    int iw[TFCBF_SZ_MAX(double_integrator_until_d1_safety_rows_SZ_IW, TFCBF_SZ_MAX(double_integrator_until_d1_curv_SZ_IW, TFCBF_SZ_MAX(double_integrator_until_d1_dyn_SZ_IW, TFCBF_SZ_MAX(double_integrator_until_d1_barrier_SZ_IW, 1))))];
    const tfcbf_real *arg[TFCBF_SZ_MAX(double_integrator_until_d1_safety_rows_SZ_ARG, TFCBF_SZ_MAX(double_integrator_until_d1_curv_SZ_ARG, TFCBF_SZ_MAX(double_integrator_until_d1_dyn_SZ_ARG, TFCBF_SZ_MAX(double_integrator_until_d1_barrier_SZ_ARG, 1))))];
    tfcbf_real *res[TFCBF_SZ_MAX(double_integrator_until_d1_safety_rows_SZ_RES, TFCBF_SZ_MAX(double_integrator_until_d1_curv_SZ_RES, TFCBF_SZ_MAX(double_integrator_until_d1_dyn_SZ_RES, TFCBF_SZ_MAX(double_integrator_until_d1_barrier_SZ_RES, 1))))];
    if (need_dyn) {
        arg[0] = xbar + 0;
        res[0] = f;
        res[1] = g;
        if (double_integrator_until_d1_dyn(arg, res, iw, w, 0) != 0) {
            return TFCBF_ERR_EVAL;
        }
    }
    arg[0] = xbar;
    arg[1] = &t;
    res[0] = h;
    res[1] = dh_dx;
    res[2] = dh_dt;
    return double_integrator_until_d1_safety_rows(arg, res, iw, w, 0) != 0 ? TFCBF_ERR_EVAL : TFCBF_OK;
}

int double_integrator_until_d1_step(const tfcbf_real *xbar, tfcbf_real t, tfcbf_real *u, tfcbf_real *eps,
                   tfcbf_real *H)
{
    tfcbf_real scratch[TFCBF_STEP_SCRATCH_SIZE(4, 2)];
    tfcbf_real *dt_L = scratch + TFCBF_STEP_DT_L(4, 2); /* dH/dt, then L */
    tfcbf_real *f = scratch + TFCBF_STEP_F(4, 2);
    tfcbf_real *g = scratch + TFCBF_STEP_G(4, 2);
    tfcbf_real *work = scratch + TFCBF_STEP_A(4, 2); /* the task row a */
    tfcbf_real h[1];
    tfcbf_real dh_dx[4];
    tfcbf_real dh_dt[1];
    tfcbf_real swork[TFCBF_SAFETY_WORK_SIZE(2, 1)];
    int iwork[TFCBF_SAFETY_IWORK_SIZE(2, 1)];
    tfcbf_real c;
    int i;
    int status;
    status = tfcbf_step_check(xbar, 4, t, u, eps, H);
    if (status != TFCBF_OK) {
        return status;
    }
    status = double_integrator_until_d1_eval(xbar, t, H, scratch);
    if (status == TFCBF_INACTIVE) {
        /* task discharged: task row a = 0, c = 0; the hard rows still hold */
        for (i = 0; i < 2; ++i) {
            work[i] = TFCBF_R(0.0);
        }
        *H = TFCBF_INF;
        if (double_integrator_until_d1_safety_eval(xbar, t, 1, f, g, h, dh_dx, dh_dt) != TFCBF_OK) {
            return TFCBF_ERR_EVAL;
        }
        return tfcbf_safety_solve(&double_integrator_until_d1_config, &double_integrator_until_d1_safety, xbar + 0, 0, work,
                                  TFCBF_R(0.0), f, g, h, dh_dx, dh_dt, swork, iwork, u, eps);
    }
    if (status != TFCBF_OK) {
        return status;
    }
    status = tfcbf_step_task_row(&double_integrator_until_d1_config, *H, scratch + TFCBF_STEP_DH_DX(4, 2),
                                 dt_L[0], double_integrator_until_d1_config.sampled ? dt_L[1] : TFCBF_R(0.0),
                                 f, g, work, &c);
    if (status != TFCBF_OK) {
        return status;
    }
    if (double_integrator_until_d1_safety_eval(xbar, t, 0, f, g, h, dh_dx, dh_dt) != TFCBF_OK) {
        return TFCBF_ERR_EVAL;
    }
    status = tfcbf_safety_solve(&double_integrator_until_d1_config, &double_integrator_until_d1_safety, xbar + 0, 1, work, c,
                                f, g, h, dh_dx, dh_dt, swork, iwork, u, eps);
    /* every input was finite: a non-finite intermediate of the QP is an overflow */
    return status == TFCBF_ERR_NONFINITE ? TFCBF_ERR_OVERFLOW : status;
}

