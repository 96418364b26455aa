/*
 * mixed_follow_team.c - team description and plant of mixed_follow for the C harness (generated).
 * The plant includes the coupling of [coupling] (none), unknown to the controllers.
 */
#include "mixed_follow_team.h"

#include "mixed_follow.h"
#include "mixed_follow_plant.h"

static const int mixed_follow_lead_xbar_map[10] = {0, 1, 2, 3, 4, 5, 6, 7, 8, 9};
static const int mixed_follow_uni_xbar_map[10] = {0, 1, 2, 3, 4, 5, 6, 7, 8, 9};
static const int mixed_follow_dbl_xbar_map[10] = {0, 1, 2, 3, 4, 5, 6, 7, 8, 9};

static const tfcbf_agent_desc mixed_follow_agents[3] = {
    {.name = "lead", .n = 3, .m = 3, .nbar = 10, .xbar_map = mixed_follow_lead_xbar_map, .step = mixed_follow_lead_step},
    {.name = "uni", .n = 3, .m = 2, .nbar = 10, .xbar_map = mixed_follow_uni_xbar_map, .step = mixed_follow_uni_step},
    {.name = "dbl", .n = 4, .m = 2, .nbar = 10, .xbar_map = mixed_follow_dbl_xbar_map, .step = mixed_follow_dbl_step},
};

static const tfcbf_real mixed_follow_x0[10] = {TFCBF_R(0.0), TFCBF_R(0.0), TFCBF_R(0.0), TFCBF_R(-1.0), TFCBF_R(0.8), TFCBF_R(0.0), TFCBF_R(-1.0), TFCBF_R(-0.8), TFCBF_R(0.0), TFCBF_R(0.0)};

static int mixed_follow_plant_eval(const tfcbf_real *x, const tfcbf_real *u, tfcbf_real *xdot)
{
    tfcbf_real w[TFCBF_SZ_MAX(mixed_follow_plant_SZ_W, 1)];
    int iw[TFCBF_SZ_MAX(mixed_follow_plant_SZ_IW, 1)];
    const tfcbf_real *arg[TFCBF_SZ_MAX(mixed_follow_plant_SZ_ARG, 1)];
    tfcbf_real *res[TFCBF_SZ_MAX(mixed_follow_plant_SZ_RES, 1)];
    arg[0] = x;
    arg[1] = u;
    res[0] = xdot;
    return mixed_follow_plant(arg, res, iw, w, 0);
}

const tfcbf_team mixed_follow_team = {
    .name = "mixed_follow",
    .n_agents = 3,
    .nx = 10,
    .nu = 7,
    .x0 = mixed_follow_x0,
    .dt = TFCBF_R(0.01),
    .steps = 4000,
    .integrator = TFCBF_RK4,
    .agents = mixed_follow_agents,
    .plant = mixed_follow_plant_eval,
};
