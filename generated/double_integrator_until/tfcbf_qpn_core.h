/*
 * tfcbf_qpn_core.h - internal interface between tfcbf_qpn.c and tfcbf_qpn_core.c (the
 * dual active-set core); not part of the public API.
 */
#ifndef TFCBF_QPN_CORE_H
#define TFCBF_QPN_CORE_H

#include "tfcbf_types.h"

/*
 * n variables with diagonal weights d > 0, nominal zn, bounds zl <= z <= zu (+-inf
 * allowed), ng general rows G z >= b (G row-major, n per row). Constraint j: j < ng the
 * row G[j]; ng <= j < ng + n the lower bound of z_(j - ng); then the upper bounds.
 */
typedef struct tfcbf_qpn_problem {
    int n, ng;
    const tfcbf_real *G, *b, *d, *zn, *zl, *zu;
} tfcbf_qpn_problem;

/* The one-row problem of the main QP (row 0 of A, c), for the warm start. */
typedef struct tfcbf_qpn_warm {
    int m;
    const tfcbf_real *A, *c, *q, *lb, *ub, *unom;
    tfcbf_real p;
} tfcbf_qpn_warm;

#define TFCBF_QPN_CORE_INFEASIBLE 1
#define TFCBF_QPN_CORE_NUMERIC 2

/*
 * Solve; wd NULL: cold start. work: 2 n^2 + 6 n entries; W: n. Writes z (n) and lamg
 * (ng multipliers of the general rows); adds the iterations to *iters. Returns 0,
 * TFCBF_QPN_CORE_INFEASIBLE or TFCBF_QPN_CORE_NUMERIC.
 */
int tfcbf_qpn_dense(const tfcbf_qpn_problem *P, const tfcbf_qpn_warm *wd, tfcbf_real *work,
                    int *W, tfcbf_real *z, tfcbf_real *lamg, long *iters);

#endif /* TFCBF_QPN_CORE_H */
