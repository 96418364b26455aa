/*
 * paper_example_team.c - team description and plant of paper_example for the C harness (generated).
 * The plant includes the coupling of [coupling] (repulsion), unknown to the controllers.
 */
#include "paper_example_team.h"

#include "paper_example.h"
#include "paper_example_plant.h"

static const int paper_example_r1_xbar_map[9] = {0, 1, 2, 3, 4, 5, 6, 7, 8};
static const int paper_example_r2_xbar_map[9] = {0, 1, 2, 3, 4, 5, 6, 7, 8};
static const int paper_example_r3_xbar_map[9] = {0, 1, 2, 3, 4, 5, 6, 7, 8};

static const tfcbf_agent_desc paper_example_agents[3] = {
    {.name = "r1", .n = 3, .m = 3, .nbar = 9, .xbar_map = paper_example_r1_xbar_map, .step = paper_example_r1_step},
    {.name = "r2", .n = 3, .m = 3, .nbar = 9, .xbar_map = paper_example_r2_xbar_map, .step = paper_example_r2_step},
    {.name = "r3", .n = 3, .m = 3, .nbar = 9, .xbar_map = paper_example_r3_xbar_map, .step = paper_example_r3_step},
};

static const tfcbf_real paper_example_x0[9] = {TFCBF_R(0.0), TFCBF_R(-3.0), TFCBF_R(0.0), TFCBF_R(-3.0), TFCBF_R(0.0), TFCBF_R(0.0), TFCBF_R(3.0), TFCBF_R(0.0), TFCBF_R(0.0)};

static int paper_example_plant_eval(const tfcbf_real *x, const tfcbf_real *u, tfcbf_real *xdot)
{
    tfcbf_real w[TFCBF_SZ_MAX(paper_example_plant_SZ_W, 1)];
    int iw[TFCBF_SZ_MAX(paper_example_plant_SZ_IW, 1)];
    const tfcbf_real *arg[TFCBF_SZ_MAX(paper_example_plant_SZ_ARG, 1)];
    tfcbf_real *res[TFCBF_SZ_MAX(paper_example_plant_SZ_RES, 1)];
    arg[0] = x;
    arg[1] = u;
    res[0] = xdot;
    return paper_example_plant(arg, res, iw, w, 0);
}

const tfcbf_team paper_example_team = {
    .name = "paper_example",
    .n_agents = 3,
    .nx = 9,
    .nu = 9,
    .x0 = paper_example_x0,
    .dt = TFCBF_R(0.01),
    .steps = 9000,
    .integrator = TFCBF_RK4,
    .agents = paper_example_agents,
    .plant = paper_example_plant_eval,
};
