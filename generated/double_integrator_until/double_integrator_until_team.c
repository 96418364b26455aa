/*
 * double_integrator_until_team.c - team description and plant of double_integrator_until for the C harness (generated).
 * The plant includes the coupling of [coupling] (none), unknown to the controllers.
 */
#include "double_integrator_until_team.h"

#include "double_integrator_until.h"
#include "double_integrator_until_plant.h"

static const int double_integrator_until_d1_xbar_map[4] = {0, 1, 2, 3};

static const tfcbf_agent_desc double_integrator_until_agents[1] = {
    {.name = "d1", .n = 4, .m = 2, .nbar = 4, .xbar_map = double_integrator_until_d1_xbar_map, .step = double_integrator_until_d1_step},
};

static const tfcbf_real double_integrator_until_x0[4] = {TFCBF_R(0.0), TFCBF_R(0.0), TFCBF_R(0.0), TFCBF_R(0.0)};

static int double_integrator_until_plant_eval(const tfcbf_real *x, const tfcbf_real *u, tfcbf_real *xdot)
{
    tfcbf_real w[TFCBF_SZ_MAX(double_integrator_until_plant_SZ_W, 1)];
    int iw[TFCBF_SZ_MAX(double_integrator_until_plant_SZ_IW, 1)];
    const tfcbf_real *arg[TFCBF_SZ_MAX(double_integrator_until_plant_SZ_ARG, 1)];
    tfcbf_real *res[TFCBF_SZ_MAX(double_integrator_until_plant_SZ_RES, 1)];
    arg[0] = x;
    arg[1] = u;
    res[0] = xdot;
    return double_integrator_until_plant(arg, res, iw, w, 0);
}

const tfcbf_team double_integrator_until_team = {
    .name = "double_integrator_until",
    .n_agents = 1,
    .nx = 4,
    .nu = 2,
    .x0 = double_integrator_until_x0,
    .dt = TFCBF_R(0.01),
    .steps = 3000,
    .integrator = TFCBF_RK4,
    .agents = double_integrator_until_agents,
    .plant = double_integrator_until_plant_eval,
};
