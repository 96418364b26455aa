/*
 * bench_data.h - reader for the recorded benchmark inputs (written by benchmarks/bench.py).
 *
 * Layout (native byte order), per file:
 *   int64 magic 0x31424354 ("TCB1"), int64 n_agents
 *   per agent:
 *     int64 nbar, m, S (step samples), Q (QP instances)
 *     double q[m], p, lb[m], ub[m]                 (the QP's constant data; +-inf allowed)
 *     S x double { t, xbar[nbar], u[m], eps, H }   (step inputs and the Python outputs)
 *     Q x double { a[m], c, u[m], eps, lam }       (QP data and the exact Python solution)
 * Header-only (static functions) so that each benchmark program is one translation unit.
 */
#ifndef BENCH_DATA_H
#define BENCH_DATA_H

#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#define BENCH_MAGIC 0x31424354LL

typedef struct bench_agent {
    int64_t nbar, m, S, Q;
    double *q, p, *lb, *ub;
    double *steps; /* S rows of step_stride doubles */
    double *qps;   /* Q rows of qp_stride doubles */
    int64_t step_stride, qp_stride;
} bench_agent;

typedef struct bench_data {
    int64_t n_agents;
    bench_agent *agents;
} bench_data;

static void bench_die(const char *what)
{
    fprintf(stderr, "bench: %s\n", what);
    exit(2);
}

static void bench_read(FILE *f, void *dst, size_t size, size_t count)
{
    if (count && fread(dst, size, count, f) != count) bench_die("truncated input file");
}

static double *bench_doubles(FILE *f, int64_t count)
{
    double *p = (double *)malloc(sizeof(double) * (size_t)(count > 0 ? count : 1));
    if (!p) bench_die("out of memory");
    bench_read(f, p, sizeof(double), (size_t)count);
    return p;
}

static bench_data bench_load(const char *path)
{
    bench_data d;
    int64_t hdr[2], k;
    FILE *f = fopen(path, "rb");
    if (!f) bench_die("cannot open the input file");
    bench_read(f, hdr, sizeof(int64_t), 2);
    if (hdr[0] != BENCH_MAGIC) bench_die("bad magic in the input file");
    d.n_agents = hdr[1];
    d.agents = (bench_agent *)calloc((size_t)d.n_agents, sizeof(bench_agent));
    if (!d.agents) bench_die("out of memory");
    for (k = 0; k < d.n_agents; ++k) {
        bench_agent *a = &d.agents[k];
        int64_t dims[4];
        double *pp;
        bench_read(f, dims, sizeof(int64_t), 4);
        a->nbar = dims[0];
        a->m = dims[1];
        a->S = dims[2];
        a->Q = dims[3];
        a->q = bench_doubles(f, a->m);
        pp = bench_doubles(f, 1);
        a->p = pp[0];
        free(pp);
        a->lb = bench_doubles(f, a->m);
        a->ub = bench_doubles(f, a->m);
        a->step_stride = 1 + a->nbar + a->m + 2;
        a->qp_stride = a->m + 1 + a->m + 2;
        a->steps = bench_doubles(f, a->S * a->step_stride);
        a->qps = bench_doubles(f, a->Q * a->qp_stride);
    }
    fclose(f);
    return d;
}

static double bench_now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e9 + (double)ts.tv_nsec;
}

static int bench_cmp(const void *x, const void *y)
{
    double a = *(const double *)x, b = *(const double *)y;
    return (a > b) - (a < b);
}

/* Sorts v in place; returns the median. */
static double bench_median(double *v, int n)
{
    qsort(v, (size_t)n, sizeof(double), bench_cmp);
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

static double bench_absdiff(double x, double y)
{
    if (x == y) return 0.0; /* also equal infinities */
    return x > y ? x - y : y - x;
}

#endif /* BENCH_DATA_H */
