/*
 * unicycle_reach_stay_team.c - team description and plant of unicycle_reach_stay for the C harness (generated).
 * The plant includes the coupling of [coupling] (none), unknown to the controllers.
 */
#include "unicycle_reach_stay_team.h"

#include "unicycle_reach_stay.h"
#include "unicycle_reach_stay_plant.h"

static const int unicycle_reach_stay_u1_xbar_map[3] = {0, 1, 2};

static const tfcbf_agent_desc unicycle_reach_stay_agents[1] = {
    {.name = "u1", .n = 3, .m = 2, .nbar = 3, .xbar_map = unicycle_reach_stay_u1_xbar_map, .step = unicycle_reach_stay_u1_step},
};

static const tfcbf_real unicycle_reach_stay_x0[3] = {TFCBF_R(0.0), TFCBF_R(0.0), TFCBF_R(0.0)};

static int unicycle_reach_stay_plant_eval(const tfcbf_real *x, const tfcbf_real *u, tfcbf_real *xdot)
{
    tfcbf_real w[TFCBF_SZ_MAX(unicycle_reach_stay_plant_SZ_W, 1)];
    int iw[TFCBF_SZ_MAX(unicycle_reach_stay_plant_SZ_IW, 1)];
    const tfcbf_real *arg[TFCBF_SZ_MAX(unicycle_reach_stay_plant_SZ_ARG, 1)];
    tfcbf_real *res[TFCBF_SZ_MAX(unicycle_reach_stay_plant_SZ_RES, 1)];
    arg[0] = x;
    arg[1] = u;
    res[0] = xdot;
    return unicycle_reach_stay_plant(arg, res, iw, w, 0);
}

const tfcbf_team unicycle_reach_stay_team = {
    .name = "unicycle_reach_stay",
    .n_agents = 1,
    .nx = 3,
    .nu = 2,
    .x0 = unicycle_reach_stay_x0,
    .dt = TFCBF_R(0.01),
    .steps = 3000,
    .integrator = TFCBF_RK4,
    .agents = unicycle_reach_stay_agents,
    .plant = unicycle_reach_stay_plant_eval,
};
