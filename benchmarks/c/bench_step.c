/*
 * bench_step.c - time the generated per-agent step functions and the exact QP
 * (tfcbf_qp_solve) on inputs recorded along the Python closed loop.
 *
 *   bench_step time  FILE BATCHES         median ns per call over BATCHES timed batches
 *                                         (one batch = one pass over an agent's samples),
 *                                         after one checked pass and one warm-up pass
 *   bench_step count FILE step|qp K N     exactly N calls for agent K (cycling over its
 *                                         samples), for instruction counts under callgrind;
 *                                         N = 0 measures the fixed overhead
 *
 * Built by benchmarks/bench.py with -O2 against a generated controller folder:
 *   -DTFCBF_TEAM_HEADER='"<name>_team.h"' -DTFCBF_TEAM=<name>_team
 * The step functions are called through the team table (one indirect call per step).
 */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "bench_data.h"
#include "tfcbf_qp.h"
#include "tfcbf_team.h"
#include TFCBF_TEAM_HEADER

#define MAX_M 64

static const tfcbf_team *team = &TFCBF_TEAM;
static volatile double sink;

static int run_steps(const tfcbf_agent_desc *ad, const bench_agent *a, long n)
{
    double u[MAX_M], eps, H, acc = 0.0;
    long i;
    int64_t s = 0;
    int bad = 0;
    for (i = 0; i < n; ++i) {
        const double *row = a->steps + s * a->step_stride;
        bad |= ad->step(row + 1, row[0], u, &eps, &H) < 0;
        acc += u[0];
        if (++s == a->S) s = 0;
    }
    sink = acc;
    return bad;
}

static int run_qps(const bench_agent *a, long n)
{
    double u[MAX_M], work[TFCBF_QP_WORK_SIZE(MAX_M)], eps, lam, acc = 0.0;
    long i;
    int64_t s = 0;
    int m = (int)a->m, bad = 0;
    for (i = 0; i < n; ++i) {
        const double *row = a->qps + s * a->qp_stride;
        bad |= tfcbf_qp_solve(m, row, row[m], a->q, a->p, a->lb, a->ub, 0, work, u, &eps,
                              &lam) != 0;
        acc += u[0];
        if (++s == a->Q) s = 0;
    }
    sink = acc;
    return bad;
}

/* Median, 10th and 90th percentile and minimum of ns per call over `batches` batches. */
static void time_batches(int is_qp, const tfcbf_agent_desc *ad, const bench_agent *a,
                         int batches, double out[4])
{
    double *ns = (double *)malloc(sizeof(double) * (size_t)batches);
    long per = (long)(is_qp ? a->Q : a->S);
    int b;
    if (!ns) bench_die("out of memory");
    if (is_qp) run_qps(a, per); else run_steps(ad, a, per); /* warm-up */
    for (b = 0; b < batches; ++b) {
        double t0 = bench_now_ns();
        if (is_qp) run_qps(a, per); else run_steps(ad, a, per);
        ns[b] = (bench_now_ns() - t0) / (double)per;
    }
    out[0] = bench_median(ns, batches);
    out[1] = ns[batches / 10];
    out[2] = ns[(batches * 9) / 10 < batches ? (batches * 9) / 10 : batches - 1];
    out[3] = ns[0];
    free(ns);
}

static int time_mode(const bench_data *d, int batches)
{
    int64_t k, s;
    int i;
    for (k = 0; k < d->n_agents; ++k) {
        const tfcbf_agent_desc *ad = &team->agents[k];
        const bench_agent *a = &d->agents[k];
        double u[MAX_M], work[TFCBF_QP_WORK_SIZE(MAX_M)], eps, H, lam, r[4];
        double du = 0.0, deps = 0.0, dH = 0.0, dlam = 0.0;
        int m = (int)a->m, bad = 0;
        long active = 0;
        /* checked pass: the C outputs against the Python ones on the same inputs */
        for (s = 0; s < a->S; ++s) {
            const double *row = a->steps + s * a->step_stride;
            const double *py = row + 1 + a->nbar;
            bad += ad->step(row + 1, row[0], u, &eps, &H) < 0;
            for (i = 0; i < m; ++i) du = du > bench_absdiff(u[i], py[i]) ? du : bench_absdiff(u[i], py[i]);
            deps = deps > bench_absdiff(eps, py[m]) ? deps : bench_absdiff(eps, py[m]);
            dH = dH > bench_absdiff(H, py[m + 1]) ? dH : bench_absdiff(H, py[m + 1]);
        }
        time_batches(0, ad, a, batches, r);
        printf("step %s median_ns=%.6g p10_ns=%.6g p90_ns=%.6g min_ns=%.6g calls=%ld "
               "max_du=%.6g max_deps=%.6g max_dH=%.6g errors=%d\n", ad->name, r[0], r[1], r[2],
               r[3], (long)a->S, du, deps, dH, bad);
        du = deps = 0.0;
        bad = 0;
        for (s = 0; s < a->Q; ++s) {
            const double *row = a->qps + s * a->qp_stride;
            const double *py = row + m + 1;
            bad += tfcbf_qp_solve(m, row, row[m], a->q, a->p, a->lb, a->ub, 0, work, u, &eps,
                                  &lam) != 0;
            for (i = 0; i < m; ++i) du = du > bench_absdiff(u[i], py[i]) ? du : bench_absdiff(u[i], py[i]);
            deps = deps > bench_absdiff(eps, py[m]) ? deps : bench_absdiff(eps, py[m]);
            dlam = dlam > bench_absdiff(lam, py[m + 1]) ? dlam : bench_absdiff(lam, py[m + 1]);
            active += lam > 0.0;
        }
        time_batches(1, ad, a, batches, r);
        printf("qp %s median_ns=%.6g p10_ns=%.6g p90_ns=%.6g min_ns=%.6g calls=%ld "
               "max_du=%.6g max_deps=%.6g max_dlam=%.6g active=%ld errors=%d\n", ad->name,
               r[0], r[1], r[2], r[3], (long)a->Q, du, deps, dlam, active, bad);
    }
    return 0;
}

int main(int argc, char **argv)
{
    bench_data d;
    int64_t i;
    if (argc < 3) {
        fprintf(stderr, "usage: %s time FILE BATCHES | count FILE step|qp K N\n", argv[0]);
        return 2;
    }
    d = bench_load(argv[2]);
    if (d.n_agents != team->n_agents) bench_die("the input file is for another team");
    for (i = 0; i < d.n_agents; ++i) {
        if (d.agents[i].m > MAX_M || d.agents[i].m != team->agents[i].m ||
            d.agents[i].nbar != team->agents[i].nbar) {
            bench_die("the input file does not match the team's dimensions");
        }
    }
    if (strcmp(argv[1], "time") == 0 && argc == 4) {
        int batches = atoi(argv[3]);
        if (batches < 1) bench_die("BATCHES must be >= 1");
        return time_mode(&d, batches);
    }
    if (strcmp(argv[1], "count") == 0 && argc == 6) {
        int k = atoi(argv[4]);
        long n = atol(argv[5]);
        if (k < 0 || k >= d.n_agents) bench_die("agent index out of range");
        if (strcmp(argv[3], "step") == 0) return run_steps(&team->agents[k], &d.agents[k], n);
        if (strcmp(argv[3], "qp") == 0) return run_qps(&d.agents[k], n);
    }
    fprintf(stderr, "usage: %s time FILE BATCHES | count FILE step|qp K N\n", argv[0]);
    return 2;
}
