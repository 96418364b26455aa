/*
 * paper_example.c - per-agent step functions and their constant data (generated).
 * The maths is in tfcbf_step.h and tfcbf_qp.h; the barrier functions in paper_example_fns.c.
 */
#include "paper_example.h"

#include "paper_example_fns.h"
#include "tfcbf_step.h"

/* A function the compiler must not inline (its frame must not join the caller's). */
#if defined(__GNUC__) || defined(__clang__)
#define TFCBF_NOINLINE __attribute__((noinline))
#else
#define TFCBF_NOINLINE
#endif

/* ---- agent r1 ------------------------------------------------------------------- */

static const tfcbf_real paper_example_r1_input_weight[3] = {TFCBF_R(1.0), TFCBF_R(1.0), TFCBF_R(1.0)};
static const tfcbf_real paper_example_r1_u_min[3] = {TFCBF_R(-200.0), TFCBF_R(-200.0), TFCBF_R(-200.0)};
static const tfcbf_real paper_example_r1_u_max[3] = {TFCBF_R(200.0), TFCBF_R(200.0), TFCBF_R(200.0)};
/* Step C: term j is active for t <= deactivation[j].  Terms: norm(r1.p + g1 - r2.p) <= 2; norm(r1.p + g2 - r3.p) <= 7.7; norm(r1.p - g3) <= 2 */
static const tfcbf_real paper_example_r1_deactivation[3] = {TFCBF_R(90.0), TFCBF_R(35.0), TFCBF_R(90.0)};

const tfcbf_agent_config paper_example_r1_config = {
    .n = 3,
    .m = 3,
    .p = 3,
    .alpha = TFCBF_R(1.0),
    .beta = TFCBF_R(1.0),
    .gamma1 = TFCBF_R(1.25),
    .gamma2 = TFCBF_R(0.75),
    .delta = TFCBF_R(1.345),
    .slack_weight = TFCBF_R(1000000.0),
    .input_weight = paper_example_r1_input_weight,
    .u_min = paper_example_r1_u_min,
    .u_max = paper_example_r1_u_max,
    .deactivation = paper_example_r1_deactivation,
    .sampled = 1,
    .dt = TFCBF_R(0.01),
    .theta = TFCBF_R(0.5),
    .guard = &TFCBF_REAL_TAG(paper_example_fns),
};

/* Step C (the mask of active terms) and the CasADi evaluations of the barrier and the
 * dynamics into the step's scratch (layout in tfcbf_step.h), in a frame of their own that
 * is released before the QP runs: the step's worst-case stack is then its own frame plus
 * the larger of this chain and the QP's, not their sum.  The sampled row: paper_example_r1_curv gives H, its derivatives and the
 * curvature L (into dt_L[1]) in one evaluation.
 * Returns TFCBF_OK, TFCBF_INACTIVE (no term active; nothing evaluated) or TFCBF_ERR_EVAL. */
static TFCBF_NOINLINE int paper_example_r1_eval(const tfcbf_real *xbar, tfcbf_real t, tfcbf_real *H,
                                         tfcbf_real *scratch)
{
    tfcbf_real mask[3];
    tfcbf_real w[TFCBF_SZ_MAX(paper_example_r1_curv_SZ_W, TFCBF_SZ_MAX(paper_example_r1_dyn_SZ_W, TFCBF_SZ_MAX(paper_example_r1_barrier_SZ_W, 1)))];
    int iw[TFCBF_SZ_MAX(paper_example_r1_curv_SZ_IW, TFCBF_SZ_MAX(paper_example_r1_dyn_SZ_IW, TFCBF_SZ_MAX(paper_example_r1_barrier_SZ_IW, 1)))];
    const tfcbf_real *arg[TFCBF_SZ_MAX(paper_example_r1_curv_SZ_ARG, TFCBF_SZ_MAX(paper_example_r1_dyn_SZ_ARG, TFCBF_SZ_MAX(paper_example_r1_barrier_SZ_ARG, 1)))];
    tfcbf_real *res[TFCBF_SZ_MAX(paper_example_r1_curv_SZ_RES, TFCBF_SZ_MAX(paper_example_r1_dyn_SZ_RES, TFCBF_SZ_MAX(paper_example_r1_barrier_SZ_RES, 1)))];
    tfcbf_real *dt_L = scratch + TFCBF_STEP_DT_L(3, 3); /* dH/dt, then L */
    if (tfcbf_mask(3, paper_example_r1_deactivation, t, mask) == 0) {
        return TFCBF_INACTIVE;
    }
    arg[0] = xbar;
    arg[1] = &t;
    arg[2] = mask;
    res[0] = H;
    res[1] = scratch + TFCBF_STEP_DH_DX(3, 3);
    res[2] = dt_L;
    res[3] = dt_L + 1;
    if (paper_example_r1_curv(arg, res, iw, w, 0) != 0) {
        return TFCBF_ERR_EVAL;
    }
    arg[0] = xbar + 0;
    res[0] = scratch + TFCBF_STEP_F(3, 3);
    res[1] = scratch + TFCBF_STEP_G(3, 3);
    if (paper_example_r1_dyn(arg, res, iw, w, 0) != 0) {
        return TFCBF_ERR_EVAL;
    }
    return TFCBF_OK;
}

int paper_example_r1_step(const tfcbf_real *xbar, tfcbf_real t, tfcbf_real *u, tfcbf_real *eps,
                   tfcbf_real *H)
{
    tfcbf_real scratch[TFCBF_STEP_SCRATCH_SIZE(3, 3)];
    int status = tfcbf_step_check(xbar, 9, t, u, eps, H);
    if (status == TFCBF_OK) {
        status = paper_example_r1_eval(xbar, t, H, scratch);
    }
    return tfcbf_step_finish(&paper_example_r1_config, status, scratch, u, eps, H);
}
/* ---- agent r2 ------------------------------------------------------------------- */

/* input_weight: equal to paper_example_r1_input_weight */
/* u_min: equal to paper_example_r1_u_min */
/* u_max: equal to paper_example_r1_u_max */
/* Step C: term j is active for t <= deactivation[j].  Terms: norm(r2.p - g1 - r1.p) <= 2; norm(r2.p - g4) <= 4; norm(r2.p + g1 - r3.p) <= 5 */
/* deactivation: equal to paper_example_r1_deactivation */

const tfcbf_agent_config paper_example_r2_config = {
    .n = 3,
    .m = 3,
    .p = 3,
    .alpha = TFCBF_R(1.0),
    .beta = TFCBF_R(1.0),
    .gamma1 = TFCBF_R(1.25),
    .gamma2 = TFCBF_R(0.75),
    .delta = TFCBF_R(1.415),
    .slack_weight = TFCBF_R(1000000.0),
    .input_weight = paper_example_r1_input_weight,
    .u_min = paper_example_r1_u_min,
    .u_max = paper_example_r1_u_max,
    .deactivation = paper_example_r1_deactivation,
    .sampled = 1,
    .dt = TFCBF_R(0.01),
    .theta = TFCBF_R(0.5),
    .guard = &TFCBF_REAL_TAG(paper_example_fns),
};

/* Step C (the mask of active terms) and the CasADi evaluations of the barrier and the
 * dynamics into the step's scratch (layout in tfcbf_step.h), in a frame of their own that
 * is released before the QP runs: the step's worst-case stack is then its own frame plus
 * the larger of this chain and the QP's, not their sum.  The sampled row: paper_example_r2_curv gives H, its derivatives and the
 * curvature L (into dt_L[1]) in one evaluation.
 * Returns TFCBF_OK, TFCBF_INACTIVE (no term active; nothing evaluated) or TFCBF_ERR_EVAL. */
static TFCBF_NOINLINE int paper_example_r2_eval(const tfcbf_real *xbar, tfcbf_real t, tfcbf_real *H,
                                         tfcbf_real *scratch)
{
    tfcbf_real mask[3];
    tfcbf_real w[TFCBF_SZ_MAX(paper_example_r2_curv_SZ_W, TFCBF_SZ_MAX(paper_example_r2_dyn_SZ_W, TFCBF_SZ_MAX(paper_example_r2_barrier_SZ_W, 1)))];
    int iw[TFCBF_SZ_MAX(paper_example_r2_curv_SZ_IW, TFCBF_SZ_MAX(paper_example_r2_dyn_SZ_IW, TFCBF_SZ_MAX(paper_example_r2_barrier_SZ_IW, 1)))];
    const tfcbf_real *arg[TFCBF_SZ_MAX(paper_example_r2_curv_SZ_ARG, TFCBF_SZ_MAX(paper_example_r2_dyn_SZ_ARG, TFCBF_SZ_MAX(paper_example_r2_barrier_SZ_ARG, 1)))];
    tfcbf_real *res[TFCBF_SZ_MAX(paper_example_r2_curv_SZ_RES, TFCBF_SZ_MAX(paper_example_r2_dyn_SZ_RES, TFCBF_SZ_MAX(paper_example_r2_barrier_SZ_RES, 1)))];
    tfcbf_real *dt_L = scratch + TFCBF_STEP_DT_L(3, 3); /* dH/dt, then L */
    if (tfcbf_mask(3, paper_example_r1_deactivation, t, mask) == 0) {
        return TFCBF_INACTIVE;
    }
    arg[0] = xbar;
    arg[1] = &t;
    arg[2] = mask;
    res[0] = H;
    res[1] = scratch + TFCBF_STEP_DH_DX(3, 3);
    res[2] = dt_L;
    res[3] = dt_L + 1;
    if (paper_example_r2_curv(arg, res, iw, w, 0) != 0) {
        return TFCBF_ERR_EVAL;
    }
    arg[0] = xbar + 3;
    res[0] = scratch + TFCBF_STEP_F(3, 3);
    res[1] = scratch + TFCBF_STEP_G(3, 3);
    if (paper_example_r2_dyn(arg, res, iw, w, 0) != 0) {
        return TFCBF_ERR_EVAL;
    }
    return TFCBF_OK;
}

int paper_example_r2_step(const tfcbf_real *xbar, tfcbf_real t, tfcbf_real *u, tfcbf_real *eps,
                   tfcbf_real *H)
{
    tfcbf_real scratch[TFCBF_STEP_SCRATCH_SIZE(3, 3)];
    int status = tfcbf_step_check(xbar, 9, t, u, eps, H);
    if (status == TFCBF_OK) {
        status = paper_example_r2_eval(xbar, t, H, scratch);
    }
    return tfcbf_step_finish(&paper_example_r2_config, status, scratch, u, eps, H);
}
/* ---- agent r3 ------------------------------------------------------------------- */

/* input_weight: equal to paper_example_r1_input_weight */
/* u_min: equal to paper_example_r1_u_min */
/* u_max: equal to paper_example_r1_u_max */
/* Step C: term j is active for t <= deactivation[j].  Terms: norm(r3.p - g2 - r1.p) <= 7.7; norm(r3.p - g5) <= 5; norm(r3.p - g1 - r2.p) <= 5 */
static const tfcbf_real paper_example_r3_deactivation[3] = {TFCBF_R(35.0), TFCBF_R(60.0), TFCBF_R(90.0)};

const tfcbf_agent_config paper_example_r3_config = {
    .n = 3,
    .m = 3,
    .p = 3,
    .alpha = TFCBF_R(1.0),
    .beta = TFCBF_R(1.0),
    .gamma1 = TFCBF_R(1.25),
    .gamma2 = TFCBF_R(0.75),
    .delta = TFCBF_R(1.415),
    .slack_weight = TFCBF_R(1000000.0),
    .input_weight = paper_example_r1_input_weight,
    .u_min = paper_example_r1_u_min,
    .u_max = paper_example_r1_u_max,
    .deactivation = paper_example_r3_deactivation,
    .sampled = 1,
    .dt = TFCBF_R(0.01),
    .theta = TFCBF_R(0.5),
    .guard = &TFCBF_REAL_TAG(paper_example_fns),
};

/* Step C (the mask of active terms) and the CasADi evaluations of the barrier and the
 * dynamics into the step's scratch (layout in tfcbf_step.h), in a frame of their own that
 * is released before the QP runs: the step's worst-case stack is then its own frame plus
 * the larger of this chain and the QP's, not their sum.  The sampled row: paper_example_r3_curv gives H, its derivatives and the
 * curvature L (into dt_L[1]) in one evaluation.
 * Returns TFCBF_OK, TFCBF_INACTIVE (no term active; nothing evaluated) or TFCBF_ERR_EVAL. */
static TFCBF_NOINLINE int paper_example_r3_eval(const tfcbf_real *xbar, tfcbf_real t, tfcbf_real *H,
                                         tfcbf_real *scratch)
{
    tfcbf_real mask[3];
    tfcbf_real w[TFCBF_SZ_MAX(paper_example_r3_curv_SZ_W, TFCBF_SZ_MAX(paper_example_r3_dyn_SZ_W, TFCBF_SZ_MAX(paper_example_r3_barrier_SZ_W, 1)))];
    int iw[TFCBF_SZ_MAX(paper_example_r3_curv_SZ_IW, TFCBF_SZ_MAX(paper_example_r3_dyn_SZ_IW, TFCBF_SZ_MAX(paper_example_r3_barrier_SZ_IW, 1)))];
    const tfcbf_real *arg[TFCBF_SZ_MAX(paper_example_r3_curv_SZ_ARG, TFCBF_SZ_MAX(paper_example_r3_dyn_SZ_ARG, TFCBF_SZ_MAX(paper_example_r3_barrier_SZ_ARG, 1)))];
    tfcbf_real *res[TFCBF_SZ_MAX(paper_example_r3_curv_SZ_RES, TFCBF_SZ_MAX(paper_example_r3_dyn_SZ_RES, TFCBF_SZ_MAX(paper_example_r3_barrier_SZ_RES, 1)))];
    tfcbf_real *dt_L = scratch + TFCBF_STEP_DT_L(3, 3); /* dH/dt, then L */
    if (tfcbf_mask(3, paper_example_r3_deactivation, t, mask) == 0) {
        return TFCBF_INACTIVE;
    }
    arg[0] = xbar;
    arg[1] = &t;
    arg[2] = mask;
    res[0] = H;
    res[1] = scratch + TFCBF_STEP_DH_DX(3, 3);
    res[2] = dt_L;
    res[3] = dt_L + 1;
    if (paper_example_r3_curv(arg, res, iw, w, 0) != 0) {
        return TFCBF_ERR_EVAL;
    }
    arg[0] = xbar + 6;
    res[0] = scratch + TFCBF_STEP_F(3, 3);
    res[1] = scratch + TFCBF_STEP_G(3, 3);
    if (paper_example_r3_dyn(arg, res, iw, w, 0) != 0) {
        return TFCBF_ERR_EVAL;
    }
    return TFCBF_OK;
}

int paper_example_r3_step(const tfcbf_real *xbar, tfcbf_real t, tfcbf_real *u, tfcbf_real *eps,
                   tfcbf_real *H)
{
    tfcbf_real scratch[TFCBF_STEP_SCRATCH_SIZE(3, 3)];
    int status = tfcbf_step_check(xbar, 9, t, u, eps, H);
    if (status == TFCBF_OK) {
        status = paper_example_r3_eval(xbar, t, H, scratch);
    }
    return tfcbf_step_finish(&paper_example_r3_config, status, scratch, u, eps, H);
}

