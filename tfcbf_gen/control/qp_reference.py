r"""The per-agent QP of :mod:`tfcbf_gen.control.qp` through OSQP (the reference back end),
the choice of back end, and independent checks of a solution.

* :class:`OsqpQP`: the same QP through OSQP, set up once and updated per solve; the inputs
  are validated exactly as for :func:`~tfcbf_gen.control.qp.solve_tiny`, so bad input raises
  the same :class:`~tfcbf_gen.control.qp.QPError` with the same runtime status code.
* :func:`make_qp`: ``"tiny"`` (:class:`~tfcbf_gen.control.qp.TinyQP`, exact, as in the C)
  or ``"osqp"`` (:class:`OsqpQP`), both behind ``solve(a, c, q, p, lb, ub, unom=None)``.
* :func:`objective`, :func:`kkt_residual`, :func:`kkt_residuals`: the QP's cost and the
  relative residuals of its KKT conditions (docs/method.md §6.2, written out in
  :mod:`tfcbf_gen.control.qp`), for one solution or a batch.
"""

from __future__ import annotations

import contextlib
import io

import numpy as np

from .qp import _INF, STATUS_ERR_ARG, STATUS_OK, QPError, QPSolution, TinyQP, _prepare, _solution

__all__ = [
    "OsqpQP",
    "make_qp",
    "kkt_residual",
    "kkt_residuals",
    "objective",
]


# ----------------------------------------------------------------------------
# OSQP reference.


class OsqpQP:
    """The same QP through OSQP (1.x API), set up once and updated per solve.

    Variables ``z = (u, eps)``; ``P = diag(q, p)``, linear term ``(-q*unom, 0)``;
    constraint rows ``[a, 1] z >= c`` and the ``u`` box (infinite bounds are
    OSQP's ``OSQP_INFTY``). The row ``eps >= 0`` is left out on purpose: it is
    implied at the optimum (``eps = lam/p >= 0``; a negative ``eps`` could be
    raised to 0, staying feasible and lowering the cost), so the solution is the
    same, and with the row OSQP needed up to ~10^5 ADMM iterations on instances
    whose boxes saturate (measured with osqp 1.1.3) instead of ~10^2 without
    it. The sparsity pattern is fixed (``a_i`` stored even when 0), so every
    solve after the first is an ``update``, warm-started. A status other than
    "solved" raises :class:`QPError`; ``info`` holds OSQP's info of the last
    solve. OSQP prints "Polishing not needed ..." (through ``sys.stdout``)
    whatever ``verbose`` says; ``quiet`` discards ``sys.stdout`` output during
    each solve (process-wide while it runs, like any stdout redirection).

    OSQP's tolerances are absolute/relative residual tolerances, not a
    solution accuracy: on badly scaled data (e.g. ``a_i^2/q_i`` ~ 1e20) it may
    stop with max_iter; on moderately scaled data it agrees with
    :func:`tfcbf_gen.control.qp.solve_tiny` to ~1e-6 or better (tests/test_qp.py).
    """

    kind = "osqp"

    def __init__(self, m: int, *, eps_abs: float = 1e-10, eps_rel: float = 1e-10,
                 max_iter: int = 50_000, polishing: bool = True,
                 polish_refine_iter: int = 20, warm_starting: bool = True,
                 quiet: bool = True, **settings):
        if m <= 0:
            raise QPError(f"m must be positive, got {m}", STATUS_ERR_ARG)
        self.m = m
        self.quiet = quiet
        self.settings = {"eps_abs": eps_abs, "eps_rel": eps_rel, "max_iter": max_iter,
                         "polishing": polishing, "polish_refine_iter": polish_refine_iter,
                         "warm_starting": warm_starting, "verbose": False, **settings}
        self._solver = None
        self.info = None  # OSQP's info of the last solve (status, iter, prim_res, dual_res ...)
        # CSC pattern of A ((m+1) x (m+1)): column j < m holds rows 0 and j+1
        # (a_j and the box row of u_j); column m holds row 0 (eps).
        self._a_indices = np.array([r for j in range(m) for r in (0, j + 1)] + [0],
                                   dtype=np.int64)
        self._a_indptr = np.append(np.arange(0, 2 * m + 1, 2), 2 * m + 1).astype(np.int64)
        self._p_pattern = (np.arange(m + 1, dtype=np.int64), np.arange(m + 2, dtype=np.int64))

    def _data(self, a, c, q, p, lb, ub, un):
        m = self.m
        px = np.array(q + [p])
        lin = np.array([-q[i] * un[i] for i in range(m)] + [0.0])
        ax = np.ones(2 * m + 1)
        ax[0:2 * m:2] = a
        return px, lin, ax, np.array([c] + lb), np.array([_INF] + ub)

    def solve(self, a, c, q, p, lb, ub, unom=None) -> QPSolution:
        import osqp
        import scipy.sparse as sp

        m, a, c, q, p, lb, ub, un = _prepare(a, c, q, p, lb, ub, unom)
        if m != self.m:
            raise QPError(f"a has {m} entries, expected {self.m}", STATUS_ERR_ARG)
        px, lin, ax, lo, up = self._data(a, c, q, p, lb, ub, un)
        with _quiet_stdout(self.quiet):
            if self._solver is None:
                P = sp.csc_matrix((px, *self._p_pattern), shape=(m + 1, m + 1))
                A = sp.csc_matrix((ax, self._a_indices, self._a_indptr), shape=(m + 1, m + 1))
                solver = osqp.OSQP()
                solver.setup(P, lin, A, lo, up, **self.settings)
                self._solver = solver
            else:
                self._solver.update(q=lin, l=lo, u=up, Px=px, Ax=ax)
            res = self._solver.solve(raise_error=False)
        self.info = res.info
        if res.info.status_val != osqp.SolverStatus.OSQP_SOLVED:
            raise QPError(f"OSQP did not solve the QP: status {res.info.status!r} "
                          f"after {res.info.iter} iterations")
        x = np.asarray(res.x, dtype=float)
        return _solution(x[:m].tolist(), max(float(x[m]), 0.0), float(-res.y[0]), STATUS_OK)


class _Discard(io.TextIOBase):
    def write(self, s: str) -> int:
        return len(s)


def _quiet_stdout(enabled: bool):
    """Discard what OSQP's extension writes to ``sys.stdout`` (PySys_WriteStdout)."""
    return contextlib.redirect_stdout(_Discard()) if enabled else contextlib.nullcontext()


def make_qp(kind: str, m: int):
    """QP back end for ``m`` inputs: ``"tiny"`` (exact, as in the C) or
    ``"osqp"`` (reference). Both have ``solve(a, c, q, p, lb, ub, unom=None)``."""
    backends = {"tiny": TinyQP, "osqp": OsqpQP}
    if kind not in backends:
        raise ValueError(f"unknown QP back end {kind!r}; expected one of {sorted(backends)}")
    return backends[kind](m)


# ----------------------------------------------------------------------------
# Checks.


def objective(u, eps, q, p, unom=None):
    """1/2 sum_i q_i (u_i - unom_i)^2 + 1/2 p eps^2; ``u`` of shape ``(..., m)``
    (a batch gives an array, one instance a float)."""
    u = np.asarray(u, dtype=float)
    d = u - (0.0 if unom is None else np.asarray(unom, dtype=float))
    eps = np.asarray(eps, dtype=float)
    f = 0.5 * np.sum(np.asarray(q, dtype=float) * d * d, axis=-1) + 0.5 * np.asarray(p) * eps * eps
    return float(f) if np.ndim(f) == 0 else f


def kkt_residual(sol: QPSolution, a, c, q, p, lb, ub, unom=None) -> float:
    """Relative KKT residual of ``sol`` for the QP ``(a, c, q, p, lb, ub, unom)``
    (0 for the exact solution); see :func:`kkt_residuals`."""
    return float(kkt_residuals(sol.u, sol.eps, sol.lam, a, c, q, p, lb, ub, unom))


def kkt_residuals(u, eps, lam, a, c, q, p, lb, ub, unom=None):
    """Relative KKT residuals of a batch: ``u, a, q, lb, ub, unom`` of shape
    ``(..., m)``, ``eps, lam, c, p`` of shape ``(...)``.

    The maximum of natural residuals, each divided by the magnitude of the
    terms it is computed from (so ~1e-16 means exact up to rounding):

    * stationarity with box complementarity ``u - clip(unom + lam a/q, lb, ub)``
      and ``eps - max(lam, 0)/p``;
    * the constraint ``g = a.u + eps - c`` through ``min(lam * slope, g)``, which
      is 0 iff ``lam >= 0``, ``g >= 0`` and ``lam g = 0`` (``slope = sum a^2/q + 1/p``
      converts ``lam`` into units of ``c``);
    * primal feasibility of the box and of ``eps >= 0``.
    """
    tiny = 1e-300
    a = np.asarray(a, dtype=float)
    q, lb, ub = (np.broadcast_to(np.asarray(x, dtype=float), a.shape) for x in (q, lb, ub))
    un = np.zeros(a.shape) if unom is None else np.broadcast_to(np.asarray(unom, float), a.shape)
    u = np.asarray(u, dtype=float)
    eps, lam, c, p = (np.asarray(x, dtype=float) for x in (eps, lam, c, p))

    step = lam[..., None] * a / q
    scale_u = np.maximum(np.maximum(np.abs(u), np.abs(un)), np.maximum(np.abs(step), tiny))
    stat_u = np.abs(u - np.clip(un + step, lb, ub)) / scale_u
    box = np.maximum(np.maximum(lb - u, u - ub), 0.0) / scale_u
    eps_ref = np.maximum(lam, 0.0) / p
    scale_e = np.maximum(np.maximum(np.abs(eps), np.abs(eps_ref)), tiny)
    stat_eps = (np.abs(eps - eps_ref) + np.maximum(-eps, 0.0)) / scale_e

    g = np.sum(a * u, axis=-1) + eps - c
    lam_c = lam * (np.sum(a * a / q, axis=-1) + 1.0 / p)
    scale_c = np.maximum.reduce([np.abs(c), np.sum(np.abs(a * u), axis=-1), np.abs(eps),
                                 np.abs(lam_c), np.full(np.shape(g), tiny)])
    comp = np.abs(np.minimum(lam_c, g)) / scale_c
    r = np.maximum(np.maximum(np.max(stat_u, axis=-1), np.max(box, axis=-1)),
                   np.maximum(stat_eps, comp))
    return float(r) if np.ndim(r) == 0 else r
