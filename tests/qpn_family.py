"""Random multi-row QP instances, the C batch solver of tfcbf_qpn.c through ctypes, and
vectorised KKT residuals: shared by tests/test_qpn.py and benchmarks/bench_qpn.py."""

from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np

import cbuild

INF = np.inf
FIELDS = ("A", "c", "q", "p", "lb", "ub", "unom")

BATCH_C = r"""
#include <stddef.h>
#include "tfcbf_qpn.h"
int tfcbf_qpn_batch(int n, int m, int r, const tfcbf_real *A, const tfcbf_real *c,
                    const tfcbf_real *q, const tfcbf_real *p, const tfcbf_real *lb,
                    const tfcbf_real *ub, const tfcbf_real *unom, tfcbf_real *work,
                    int *iwork, tfcbf_real *u, tfcbf_real *eps, tfcbf_real *lam,
                    int *status, int *iters)
{
    int k;
    for (k = 0; k < n; ++k) {
        size_t om = (size_t)k * (size_t)m, orr = (size_t)k * (size_t)(r + 1);
        status[k] = tfcbf_qpn_solve(m, r, A + orr * (size_t)m, c + orr, q + om, p[k],
                                    lb + om, ub + om, unom + om, work, iwork, u + om,
                                    eps + k, lam + orr, iters + k);
    }
    return 0;
}
"""


def family(rng, n: int, m: int, r: int) -> dict[str, np.ndarray]:
    """n instances with m inputs and r hard rows: mixed scales, zero and duplicated rows,
    degenerate (lb = ub) and infinite bounds, nominal inputs, and contradictory rows
    (a row and its negation with c_k + c_j > 0: infeasible in any box) in ~10 %."""
    scale = 10.0 ** rng.uniform(-2, 2, size=(n, r + 1, 1))
    A = rng.normal(size=(n, r + 1, m)) * scale
    A[rng.random((n, r + 1)) < 0.05] = 0.0
    c = rng.normal(size=(n, r + 1)) * scale[..., 0] * rng.uniform(0, 1, size=(n, 1))
    c[:, 1:] -= np.abs(rng.normal(size=(n, r))) * scale[:, 1:, 0] * 0.5  # mostly feasible
    if r >= 2:
        dup = rng.random(n) < 0.15  # a duplicated hard row (degenerate active set)
        A[dup, 2] = A[dup, 1]
        c[dup, 2] = c[dup, 1]
        bad = rng.random(n) < 0.10  # contradictory pair
        A[bad, 2] = -A[bad, 1]
        c[bad, 2] = -c[bad, 1] + np.abs(rng.normal(size=bad.sum())) + 0.1
    q = 10.0 ** rng.uniform(-1, 1, size=(n, m))
    p = 10.0 ** rng.uniform(0, 6, size=n)
    half = 10.0 ** rng.uniform(-1, 1, size=(n, m))
    centre = rng.normal(size=(n, m)) * 0.3
    lb, ub = centre - half, centre + half
    kind = rng.random((n, m))
    lb[kind < 0.15], ub[kind < 0.15] = -INF, INF
    one = (kind >= 0.15) & (kind < 0.25)
    ub[one] = INF
    fixed = (kind >= 0.25) & (kind < 0.30)
    ub[fixed] = lb[fixed]
    unom = np.where(rng.random((n, m)) < 0.5, 0.0, rng.normal(size=(n, m)) * 2.0)
    return {"A": A, "c": c, "q": q, "p": p, "lb": lb, "ub": ub, "unom": unom}


def instance(d, k):
    return tuple(d[f][k] for f in FIELDS)


class CBatch:
    """tfcbf_qpn_solve over a batch, through one ctypes call (double build)."""

    def __init__(self, path: Path):
        self.lib = ctypes.CDLL(str(path))
        arr = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")
        iarr = np.ctypeslib.ndpointer(dtype=np.intc, flags="C_CONTIGUOUS")
        f = self.lib.tfcbf_qpn_batch
        f.argtypes = [ctypes.c_int] * 3 + [arr] * 8 + [iarr] + [arr] * 3 + [iarr] * 2
        f.restype = ctypes.c_int

    def solve(self, d):
        n, rows, m = d["A"].shape
        r = rows - 1
        nz = m + r + 1
        work = np.zeros((r + 1) * nz + 2 * nz * nz + 11 * nz + 2 * (r + 1))
        iwork = np.zeros(nz, dtype=np.intc)
        u = np.zeros((n, m))
        eps = np.zeros(n)
        lam = np.zeros((n, rows))
        status = np.zeros(n, dtype=np.intc)
        iters = np.zeros(n, dtype=np.intc)
        cv = [np.ascontiguousarray(d[f], dtype=np.float64) for f in FIELDS]
        self.lib.tfcbf_qpn_batch(n, m, r, *cv, work, iwork, u, eps, lam, status, iters)
        return u, eps, lam, status, iters


def build_batch(tmp: Path, cc: str) -> CBatch:
    tmp.mkdir(parents=True, exist_ok=True)
    (tmp / "qpn_batch.c").write_text(BATCH_C)
    sources = (cbuild.runtime_sources("tfcbf_qpn.c", "tfcbf_qpn_core.c", "tfcbf_qp.c",
                                      "tfcbf_status.c")
               + [tmp / "qpn_batch.c"])
    name = Path(cc).name
    return CBatch(cbuild.build_shared(sources, tmp / f"libqpn_{name}.so", cc=cc))


def kkt(d, u, eps, lam, status):
    """Relative KKT residuals per instance of the problem that was solved: the main QP for
    status 0, the fallback (task row dropped, hard rows softened with weight p) for 2."""
    A, c, q, p, lb, ub, un = (d[f] for f in FIELDS)
    fb = status == 2
    w = np.where(fb[:, None], 0.0, 1.0)  # the task row takes part only in the main QP
    lam_eff = lam.copy()
    lam_eff[:, 0] *= w[:, 0]
    step = np.einsum("nrm,nr->nm", A, lam_eff) / q
    tiny = 1e-300
    scale_u = np.maximum.reduce([np.abs(u), np.abs(un), np.abs(step), np.full(u.shape, tiny)])
    stat = np.abs(u - np.clip(un + step, lb, ub)) / scale_u
    box = np.maximum(np.maximum(lb - u, u - ub), 0.0) / scale_u
    # slacks: eps on row 0 (main), s_k = lam_k / p on the hard rows (fallback)
    slack = np.zeros(lam.shape)
    slack[:, 0] = np.where(fb, 0.0, eps)
    slack[:, 1:] = np.where(fb[:, None], lam[:, 1:] / p[:, None], 0.0)
    eps_ref = lam[:, 0] / p
    stat_eps = np.where(fb, 0.0, np.abs(eps - eps_ref) / np.maximum(np.abs(eps_ref), tiny))
    g = np.einsum("nrm,nm->nr", A, u) + slack - c
    conv = np.einsum("nrm,nm->nr", A * A, 1.0 / q)
    conv[:, 0] += np.where(fb, 0.0, 1.0 / p)
    conv[:, 1:] += np.where(fb[:, None], 1.0 / p[:, None], 0.0)
    lam_c = lam * conv
    sc = np.maximum.reduce([np.abs(c), np.einsum("nrm,nm->nr", np.abs(A), np.abs(u)),
                            np.abs(slack), np.abs(lam_c), np.full(c.shape, tiny)])
    comp = np.abs(np.minimum(lam_c, g)) / sc
    comp[:, 0] = np.where(fb, 0.0, comp[:, 0])
    return np.maximum.reduce([stat.max(axis=1), box.max(axis=1), stat_eps, comp.max(axis=1),
                              np.maximum(-lam, 0.0).max(axis=1) / np.maximum(
                                  np.abs(lam).max(axis=1), tiny)])
