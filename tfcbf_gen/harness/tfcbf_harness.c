/*
 * tfcbf_harness.c - closed-loop simulator in C for a generated controller folder.
 *
 * The same scheme as the Python harness (tfcbf_gen/control/sim.py): at t_i = i dt every agent
 * reads the states of its V_k, runs its step function and holds u_k over [t_i, t_i + dt);
 * the team plant xdot = F(x, u) (coupling included) is integrated over the period with one
 * classical RK4 step (or Euler), with the same operation order as the Python code.
 *
 * Output: the trajectory CSV (docs/pipeline.md §5.1) on stdout, or in the file given as the
 * first argument, %.17g, which reads back to the same doubles.  The header spells the
 * columns of tfcbf_gen/io/columns.py (t, then A.x<i>, A.u<i>, A.H, A.eps per agent); the tests
 * compare it with that module.
 *
 * Build: see Makefile here (TFCBF_TEAM_HEADER names the generated team header and
 * TFCBF_TEAM its tfcbf_team object).
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "tfcbf_team.h"
#include TFCBF_TEAM_HEADER

#define MAX_TEAM_STATES 1024
#define MAX_AGENT_STATES 1024

static const tfcbf_team *team = &TFCBF_TEAM;

static int plant(const tfcbf_real *x, const tfcbf_real *u, tfcbf_real *xdot)
{
    return team->plant(x, u, xdot);
}

static int rk4(tfcbf_real *x, const tfcbf_real *u, tfcbf_real dt)
{
    static tfcbf_real k1[MAX_TEAM_STATES], k2[MAX_TEAM_STATES], k3[MAX_TEAM_STATES],
        k4[MAX_TEAM_STATES], tmp[MAX_TEAM_STATES];
    /* the RK4 weights in double also in a float build (as before; the casts only say so) */
    const tfcbf_real h2 = (tfcbf_real)(dt / 2.0);
    int i, nx = team->nx;
    if (plant(x, u, k1)) return 1;
    for (i = 0; i < nx; ++i) tmp[i] = x[i] + h2 * k1[i];
    if (plant(tmp, u, k2)) return 1;
    for (i = 0; i < nx; ++i) tmp[i] = x[i] + h2 * k2[i];
    if (plant(tmp, u, k3)) return 1;
    for (i = 0; i < nx; ++i) tmp[i] = x[i] + dt * k3[i];
    if (plant(tmp, u, k4)) return 1;
    for (i = 0; i < nx; ++i)
        x[i] = (tfcbf_real)(x[i] + (dt / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
    return 0;
}

static int euler(tfcbf_real *x, const tfcbf_real *u, tfcbf_real dt)
{
    static tfcbf_real k1[MAX_TEAM_STATES];
    int i;
    if (plant(x, u, k1)) return 1;
    for (i = 0; i < team->nx; ++i) x[i] = x[i] + dt * k1[i];
    return 0;
}

static void header(FILE *out)
{
    int k, i;
    fputs("t", out);
    for (k = 0; k < team->n_agents; ++k) {
        const tfcbf_agent_desc *a = &team->agents[k];
        for (i = 0; i < a->n; ++i) fprintf(out, ",%s.x%d", a->name, i);
        for (i = 0; i < a->m; ++i) fprintf(out, ",%s.u%d", a->name, i);
        fprintf(out, ",%s.H,%s.eps", a->name, a->name);
    }
    fputc('\n', out);
}

static void number(FILE *out, double v)
{
    fprintf(out, ",%.17g", v);
}

int main(int argc, char **argv)
{
    static tfcbf_real x[MAX_TEAM_STATES], u[MAX_TEAM_STATES], xbar[MAX_AGENT_STATES];
    FILE *out = stdout;
    long step;
    int k, i;
    if (team->nx > MAX_TEAM_STATES || team->nu > MAX_TEAM_STATES) {
        fprintf(stderr, "harness: team too large (%d states, %d inputs)\n", team->nx, team->nu);
        return 2;
    }
    if (argc > 1 && strcmp(argv[1], "-") != 0) {
        out = fopen(argv[1], "w");
        if (!out) {
            perror(argv[1]);
            return 2;
        }
    }
    memcpy(x, team->x0, sizeof(tfcbf_real) * (size_t)team->nx);
    header(out);
    for (step = 0; step <= team->steps; ++step) {
        const tfcbf_real t = (tfcbf_real)step * team->dt;
        int xoff = 0, uoff = 0;
        fprintf(out, "%.17g", (double)t);
        for (k = 0; k < team->n_agents; ++k) {
            const tfcbf_agent_desc *a = &team->agents[k];
            tfcbf_real eps, H;
            int status;
            for (i = 0; i < a->nbar; ++i) xbar[i] = x[a->xbar_map[i]];
            status = a->step(xbar, t, u + uoff, &eps, &H);
            if (status < 0) {
                fprintf(stderr, "harness: agent %s at t = %g: %s\n", a->name, (double)t,
                        tfcbf_status_message(status));
                return 1;
            }
            for (i = 0; i < a->n; ++i) number(out, x[xoff + i]);
            for (i = 0; i < a->m; ++i) number(out, u[uoff + i]);
            number(out, H);
            number(out, eps);
            xoff += a->n;
            uoff += a->m;
        }
        fputc('\n', out);
        if (step < team->steps) {
            int bad = team->integrator == TFCBF_RK4 ? rk4(x, u, team->dt) : euler(x, u, team->dt);
            if (bad) {
                fprintf(stderr, "harness: plant evaluation failed at t = %g\n", (double)t);
                return 1;
            }
        }
    }
    /* a full disk shows up here at the latest: never exit 0 with a short file */
    if (fflush(out) != 0 || ferror(out) || (out != stdout && fclose(out) != 0)) {
        perror("harness: writing the trajectory");
        return 2;
    }
    return 0;
}
