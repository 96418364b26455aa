/*
 * tfcbf_team.h - description of a whole team for a closed-loop simulator (the C harness).
 * Firmware does not need this: it calls one agent's step function directly.
 */
#ifndef TFCBF_TEAM_H
#define TFCBF_TEAM_H

#include "tfcbf_types.h"

#ifdef __cplusplus
extern "C" {
#endif

/* One agent's control step: xbar (the stacked states of V_k) and t in; u, eps, H out. */
typedef int (*tfcbf_step_fn)(const tfcbf_real *xbar, tfcbf_real t, tfcbf_real *u,
                             tfcbf_real *eps, tfcbf_real *H);

/* The team's plant: xdot = F(x, u), coupling included; returns 0 on success. */
typedef int (*tfcbf_plant_fn)(const tfcbf_real *x, const tfcbf_real *u, tfcbf_real *xdot);

enum tfcbf_integrator { TFCBF_EULER = 0, TFCBF_RK4 = 1 };

typedef struct tfcbf_agent_desc {
    const char *name;
    int n;                /* states */
    int m;                /* inputs */
    int nbar;             /* stacked states of V_k */
    const int *xbar_map;  /* nbar indices into the team state x */
    tfcbf_step_fn step;
} tfcbf_agent_desc;

typedef struct tfcbf_team {
    const char *name;
    int n_agents;
    int nx;               /* team state size, agents stacked in spec order */
    int nu;               /* team input size, likewise */
    const tfcbf_real *x0; /* nx entries */
    tfcbf_real dt;        /* controller period; the input is held over it */
    long steps;           /* periods in the horizon: samples t = i dt, i = 0 .. steps */
    int integrator;       /* enum tfcbf_integrator */
    const tfcbf_agent_desc *agents;
    tfcbf_plant_fn plant;
} tfcbf_team;

#ifdef __cplusplus
}
#endif

#endif /* TFCBF_TEAM_H */
