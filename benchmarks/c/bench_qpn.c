/*
 * bench_qpn.c - the multi-row QP (task row with slack, r hard rows, input box) through one
 * solver, on instances written by benchmarks/bench_qpn.py:
 *
 *     min 1/2 sum q_i u_i^2 + 1/2 p eps^2   s.t.  A_0 u + eps >= c_0,  A_k u >= c_k,
 *                                                  lb <= u <= ub,  eps >= 0
 *
 * Built once per solver with one of
 *   -DBENCH_OWN    tfcbf_qpn_solve (runtime/tfcbf_qpn.c)
 *   -DBENCH_DAQP   DAQP's daqp_quadprog (setup, which allocates, and solve per instance)
 *   -DBENCH_QRQP   CasADi's qrqp, code-generated (function "qrqp" in the generated file)
 *   -DBENCH_OSQP   OSQP's generated code (embedded mode 2; workspace prefix "bq_")
 *
 *   bench_qpn FILE BATCHES OUT   one checked pass (solutions to OUT: u, eps, status per
 *                                instance), a warm-up pass, then BATCHES timed passes;
 *                                prints "time median_ns=..." (per solve)
 *
 * Input file: int64 N, m, r; then per instance double A[(r+1) m] (row-major), c[r+1],
 * q[m], p, lb[m], ub[m] (+-inf allowed).
 */
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#define MAXM 16
#define MAXR 16
#define NZ (MAXM + MAXR + 1)

typedef struct {
    double A[(MAXR + 1) * MAXM], c[MAXR + 1], q[MAXM], p, lb[MAXM], ub[MAXM];
} instance;

static int64_t N, M, R;
static instance *inst;
static volatile double sink;

static void die(const char *what)
{
    fprintf(stderr, "bench_qpn: %s\n", what);
    exit(2);
}

static void load(const char *path)
{
    FILE *f = fopen(path, "rb");
    int64_t h[3], k;
    if (!f || fread(h, sizeof h[0], 3, f) != 3) die("cannot read the input file");
    N = h[0];
    M = h[1];
    R = h[2];
    if (M < 1 || M > MAXM || R < 0 || R > MAXR || N < 1) die("bad sizes");
    inst = (instance *)calloc((size_t)N, sizeof *inst);
    if (!inst) die("out of memory");
    for (k = 0; k < N; ++k) {
        instance *s = &inst[k];
        size_t na = (size_t)((R + 1) * M), nm = (size_t)M, nr = (size_t)(R + 1);
        if (fread(s->A, 8, na, f) != na || fread(s->c, 8, nr, f) != nr ||
            fread(s->q, 8, nm, f) != nm || fread(&s->p, 8, 1, f) != 1 ||
            fread(s->lb, 8, nm, f) != nm || fread(s->ub, 8, nm, f) != nm)
            die("truncated input file");
    }
    fclose(f);
}

static double now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e9 + (double)ts.tv_nsec;
}

/* ------------------------------------------------------------------ the solvers */

#ifdef BENCH_OWN
#include "tfcbf_qpn.h"
static double work[TFCBF_QPN_WORK_SIZE(MAXM, MAXR)];
static int iwork[TFCBF_QPN_IWORK_SIZE(MAXM, MAXR)];
static int solve(const instance *s, double *u, double *eps)
{
    double lam[MAXR + 1];
    int st = tfcbf_qpn_solve((int)M, (int)R, s->A, s->c, s->q, s->p, s->lb, s->ub, NULL,
                             work, iwork, u, eps, lam, NULL);
    return st;
}
#endif

#ifdef BENCH_DAQP
#include "api.h"
static int solve(const instance *s, double *u, double *eps)
{
    const int n = (int)M + 1, rows = (int)R + 1, m = n + rows;
    double H[NZ * NZ], f[NZ], A[(MAXR + 1) * NZ], bu[NZ + MAXR + 1], bl[NZ + MAXR + 1];
    double x[NZ], lam[NZ + MAXR + 1];
    int sense[NZ + MAXR + 1], i, k;
    DAQPProblem qp;
    DAQPResult res;
    memset(H, 0, sizeof H);
    for (i = 0; i < n; ++i) {
        H[i * n + i] = i < M ? s->q[i] : s->p;
        f[i] = 0.0;
        bl[i] = i < M ? (isinf(s->lb[i]) ? -DAQP_INF : s->lb[i]) : 0.0;
        bu[i] = i < M ? (isinf(s->ub[i]) ? DAQP_INF : s->ub[i]) : DAQP_INF;
    }
    for (k = 0; k < rows; ++k) {
        for (i = 0; i < n; ++i) {
            A[k * n + i] = i < M ? s->A[k * M + i] : (k == 0 ? 1.0 : 0.0);
        }
        bl[n + k] = s->c[k];
        bu[n + k] = DAQP_INF;
    }
    memset(sense, 0, sizeof sense);
    qp.n = n;
    qp.m = m;
    qp.ms = n;
    qp.H = H;
    qp.f = f;
    qp.A = A;
    qp.bupper = bu;
    qp.blower = bl;
    qp.sense = sense;
    qp.break_points = NULL;
    qp.nh = 0;
    qp.problem_type = 0;
    res.x = x;
    res.lam = lam;
    daqp_quadprog(&res, &qp, NULL);
    for (i = 0; i < M; ++i) u[i] = x[i];
    *eps = x[M];
    return res.exitflag == DAQP_EXIT_OPTIMAL ? 0 : res.exitflag;
}
#endif

#ifdef BENCH_QRQP
#include "qrqp_gen.h"
static double w_qrqp[200000];
static long long iw_qrqp[20000];
static int solve(const instance *s, double *u, double *eps)
{
    /* inputs h (diag nnz), g, a (dense, column-major), lba, uba, lbx, ubx, x0, lam_x0,
       lam_a0; outputs x, cost, lam_a, lam_x */
    const int n = (int)M + 1, rows = (int)R + 1;
    double h[NZ], g[NZ], a[(MAXR + 1) * NZ], lba[MAXR + 1], uba[MAXR + 1], lbx[NZ], ubx[NZ];
    double x0[NZ], lx0[NZ], la0[MAXR + 1], x[NZ], cost, lama[MAXR + 1], lamx[NZ];
    const double *arg[64];
    double *res[64];
    int i, k;
    for (i = 0; i < n; ++i) {
        h[i] = i < M ? s->q[i] : s->p;
        g[i] = 0.0;
        lbx[i] = i < M ? s->lb[i] : 0.0;
        ubx[i] = i < M ? s->ub[i] : INFINITY;
        x0[i] = 0.0;
        lx0[i] = 0.0;
        for (k = 0; k < rows; ++k) {
            a[i * rows + k] = i < M ? s->A[k * M + i] : (k == 0 ? 1.0 : 0.0);
        }
    }
    for (k = 0; k < rows; ++k) {
        lba[k] = s->c[k];
        uba[k] = INFINITY;
        la0[k] = 0.0;
    }
    arg[0] = h; arg[1] = g; arg[2] = a; arg[3] = lba; arg[4] = uba; arg[5] = lbx;
    arg[6] = ubx; arg[7] = x0; arg[8] = lx0; arg[9] = la0; arg[10] = NULL; arg[11] = NULL;
    res[0] = x; res[1] = &cost; res[2] = lama; res[3] = lamx;
    if (qrqp(arg, res, iw_qrqp, w_qrqp, 0)) return -1;
    for (i = 0; i < M; ++i) u[i] = x[i];
    *eps = x[M];
    return 0;
}
#endif

#ifdef BENCH_OSQP
#include "osqp.h"
#include "bq_workspace.h"
static int solve(const instance *s, double *u, double *eps)
{
    /* A: rows 0..r the general rows, then the m box rows; CSC by columns of z = (u, eps):
       column i < m holds rows 0..r (A_k,i) and row r+1+i (1); column m holds row 0 (1). */
    const int rows = (int)R + 1;
    OSQPFloat Ax[(MAXR + 2) * MAXM + 1], l[MAXR + 1 + MAXM], up[MAXR + 1 + MAXM];
    OSQPInt i, k, j = 0;
    for (i = 0; i < M; ++i) {
        for (k = 0; k < rows; ++k) Ax[j++] = s->A[k * M + i];
        Ax[j++] = 1.0;
    }
    Ax[j++] = 1.0;
    for (k = 0; k < rows; ++k) {
        l[k] = s->c[k];
        up[k] = OSQP_INFTY;
    }
    for (i = 0; i < M; ++i) {
        l[rows + i] = s->lb[i] < -OSQP_INFTY ? -OSQP_INFTY : s->lb[i];
        up[rows + i] = s->ub[i] > OSQP_INFTY ? OSQP_INFTY : s->ub[i];
    }
    osqp_update_data_mat(&bq_solver, OSQP_NULL, OSQP_NULL, 0, Ax, OSQP_NULL, j);
    osqp_update_data_vec(&bq_solver, OSQP_NULL, l, up);
    osqp_solve(&bq_solver);
    for (i = 0; i < M; ++i) u[i] = bq_solver.solution->x[i];
    *eps = bq_solver.solution->x[M] > 0.0 ? bq_solver.solution->x[M] : 0.0;
    return bq_solver.info->status_val == OSQP_SOLVED ? 0 : (int)bq_solver.info->status_val;
}
#endif

/* ------------------------------------------------------------------------ main */

static int cmp(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

int main(int argc, char **argv)
{
    double u[MAXM], eps, t0, *times;
    long batches, b;
    int64_t k;
    FILE *out;
    if (argc != 4) die("usage: bench_qpn FILE BATCHES OUT");
    load(argv[1]);
    batches = atol(argv[2]);
    if (batches < 1) die("BATCHES must be >= 1");
    out = fopen(argv[3], "wb");
    if (!out) die("cannot write OUT");
    for (k = 0; k < N; ++k) { /* checked pass */
        double st;
        st = (double)solve(&inst[k], u, &eps);
        fwrite(u, 8, (size_t)M, out);
        fwrite(&eps, 8, 1, out);
        fwrite(&st, 8, 1, out);
    }
    fclose(out);
    for (k = 0; k < N; ++k) { /* warm-up */
        solve(&inst[k], u, &eps);
    }
    times = (double *)malloc(sizeof(double) * (size_t)batches);
    if (!times) die("out of memory");
    for (b = 0; b < batches; ++b) {
        double acc = 0.0;
        t0 = now_ns();
        for (k = 0; k < N; ++k) {
            solve(&inst[k], u, &eps);
            acc += u[0];
        }
        times[b] = (now_ns() - t0) / (double)N;
        sink = acc;
    }
    qsort(times, (size_t)batches, sizeof times[0], cmp);
    printf("time median_ns=%.6g min_ns=%.6g\n", times[batches / 2], times[0]);
    free(times);
    return 0;
}
