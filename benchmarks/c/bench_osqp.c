/*
 * bench_osqp.c - the per-agent QP through OSQP's own embedded code generation (osqp 1.x,
 * embedded mode 2 = "matrices"), on the QP instances recorded along the Python closed loop.
 *
 * Same QP as tfcbf_gen.control.qp_reference.OsqpQP: z = (u, eps), P = diag(q, p), linear term 0, rows
 * [a 1] z >= c and the u box; the CSC pattern of A stores a_i at A->x[2 i].  Per instance
 * the a_i are written with osqp_update_data_mat (which refactors the KKT matrix) and the
 * lower bounds (c, lb) with osqp_update_data_vec; then osqp_solve, warm-started from the
 * previous instance (instances in trajectory order).
 *
 *   bench_osqp time  FILE BATCHES    checked pass (accuracy, iterations, statuses), warm-up,
 *                                    then BATCHES timed passes: median ns per solve
 *   bench_osqp count FILE K N        exactly N solves for agent K (for callgrind)
 *
 * bench_osqp_solvers.h (written by bench.py) includes the generated workspaces and lists
 * one OSQPSolver per agent in BENCH_SOLVERS.
 */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "bench_data.h"
#include "osqp.h"
#include "bench_osqp_solvers.h"

#define MAX_M 64

static volatile double sink;

static double clamp_inf(double v)
{
    if (v > OSQP_INFTY) return OSQP_INFTY;
    if (v < -OSQP_INFTY) return -OSQP_INFTY;
    return v;
}

/* Load instance s into the solver and solve it; returns osqp_solve's exit flag. */
static OSQPInt solve_one(OSQPSolver *solver, const bench_agent *a, int64_t s)
{
    static OSQPInt idx[MAX_M];
    OSQPFloat ax[MAX_M], l[MAX_M + 1];
    const double *row = a->qps + s * a->qp_stride;
    OSQPInt m = (OSQPInt)a->m, i, flag;
    for (i = 0; i < m; ++i) {
        idx[i] = 2 * i;
        ax[i] = row[i];
        l[i + 1] = clamp_inf(a->lb[i]);
    }
    l[0] = row[m];
    flag = osqp_update_data_mat(solver, OSQP_NULL, OSQP_NULL, 0, ax, idx, m);
    if (flag) return flag;
    flag = osqp_update_data_vec(solver, OSQP_NULL, l, OSQP_NULL);
    if (flag) return flag;
    return osqp_solve(solver);
}

static int run(OSQPSolver *solver, const bench_agent *a, long n)
{
    long i;
    int64_t s = 0;
    int bad = 0;
    double acc = 0.0;
    for (i = 0; i < n; ++i) {
        bad |= solve_one(solver, a, s) != 0;
        acc += solver->solution->x[0];
        if (++s == a->Q) s = 0;
    }
    sink = acc;
    return bad;
}

static int time_mode(const bench_data *d, int batches)
{
    int64_t k, s;
    double *ns = (double *)malloc(sizeof(double) * (size_t)batches);
    if (!ns) bench_die("out of memory");
    for (k = 0; k < d->n_agents; ++k) {
        OSQPSolver *solver = BENCH_SOLVERS[k];
        const bench_agent *a = &d->agents[k];
        int m = (int)a->m, i, b, errors = 0;
        long solved = 0, inaccurate = 0, other = 0, iters = 0, max_iter = 0;
        double du = 0.0, deps = 0.0, med;
        for (s = 0; s < a->Q; ++s) {
            const double *py = a->qps + s * a->qp_stride + m + 1;
            const OSQPFloat *x = solver->solution->x;
            double eps;
            errors += solve_one(solver, a, s) != 0;
            for (i = 0; i < m; ++i) du = du > bench_absdiff(x[i], py[i]) ? du : bench_absdiff(x[i], py[i]);
            eps = x[m] > 0.0 ? x[m] : 0.0;
            deps = deps > bench_absdiff(eps, py[m]) ? deps : bench_absdiff(eps, py[m]);
            if (solver->info->status_val == OSQP_SOLVED) ++solved;
            else if (solver->info->status_val == OSQP_SOLVED_INACCURATE) ++inaccurate;
            else ++other;
            iters += (long)solver->info->iter;
            if ((long)solver->info->iter > max_iter) max_iter = (long)solver->info->iter;
        }
        run(solver, a, (long)a->Q); /* warm-up */
        for (b = 0; b < batches; ++b) {
            double t0 = bench_now_ns();
            run(solver, a, (long)a->Q);
            ns[b] = (bench_now_ns() - t0) / (double)a->Q;
        }
        med = bench_median(ns, batches);
        printf("osqp %lld median_ns=%.6g p10_ns=%.6g p90_ns=%.6g min_ns=%.6g calls=%ld "
               "max_du=%.6g max_deps=%.6g mean_iter=%.6g max_iter=%ld solved=%ld "
               "inaccurate=%ld other=%ld errors=%d\n", (long long)k, med, ns[batches / 10],
               ns[(batches * 9) / 10 < batches ? (batches * 9) / 10 : batches - 1], ns[0],
               (long)a->Q, du, deps, (double)iters / (double)(a->Q > 0 ? a->Q : 1), max_iter,
               solved, inaccurate, other, errors);
    }
    free(ns);
    return 0;
}

int main(int argc, char **argv)
{
    bench_data d;
    int64_t k;
    if (argc < 3) {
        fprintf(stderr, "usage: %s time FILE BATCHES | count FILE K N\n", argv[0]);
        return 2;
    }
    d = bench_load(argv[2]);
    if (d.n_agents != BENCH_N_SOLVERS) bench_die("the input file is for another team");
    for (k = 0; k < d.n_agents; ++k) {
        if (d.agents[k].m > MAX_M) bench_die("too many inputs");
    }
    if (strcmp(argv[1], "time") == 0 && argc == 4) {
        int batches = atoi(argv[3]);
        if (batches < 1) bench_die("BATCHES must be >= 1");
        return time_mode(&d, batches);
    }
    if (strcmp(argv[1], "count") == 0 && argc == 5) {
        int kk = atoi(argv[3]);
        if (kk < 0 || kk >= d.n_agents) bench_die("agent index out of range");
        return run(BENCH_SOLVERS[kk], &d.agents[kk], atol(argv[4]));
    }
    fprintf(stderr, "usage: %s time FILE BATCHES | count FILE K N\n", argv[0]);
    return 2;
}
