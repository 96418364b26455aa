"""Solver dispatch of a step with hard safety rows (Python twin of ``tfcbf_safety_solve`` in
runtime/tfcbf_safety.c).

Fast path: the one-row exact QP (the task row alone, :func:`tfcbf_gen.control.qp.solve_tiny`); if
its input already satisfies every hard row, it is the optimum of the full QP (the rows are
inactive, multipliers 0, KKT unchanged).  Otherwise the multi-row exact QP
(:func:`tfcbf_gen.control.qpn.solve_rows`) with the task row first.
"""

from __future__ import annotations

import numpy as np

from ..errors import TfcbfError
from .qpn import solve_rows
from ..synthesis.safety import RowEvaluator, SafetyRows


class SafetyStep:
    def __init__(self, rows: SafetyRows, n: int, m: int, qp: str = "tiny"):
        self.rows = rows
        self.evaluate = RowEvaluator(rows, n, m)
        self.m = m
        if qp != "tiny":
            raise TfcbfError("the OSQP back end has no hard rows; specs with [safety] or a "
                             "double integrator (its velocity row) use the exact QP (drop "
                             "--qp osqp)")

    def solve(self, ctrl, xbar, t, a, c, f, g):
        """(u, eps, status) for the task row (a, c) plus the hard rows at (xbar, t); ``f``,
        ``g`` are the agent's dynamics at x_k, as the task row used them."""
        A, cs, _ = self.evaluate(xbar, t, f, g)
        m = self.m
        unom = None
        if self.rows.nominal is not None:  # unom = N x_k, in the C's order
            x = xbar[ctrl.barrier.own].tolist()
            N, n = self.rows.nominal, len(x)
            unom = []
            for i in range(m):
                s = 0.0
                for l in range(n):
                    s += N[i * n + l] * x[l]
                unom.append(s)
        sol = ctrl.qp.solve(a, c, ctrl.q, ctrl.p, ctrl.lb, ctrl.ub, unom)
        u = sol.u.tolist()
        ok = True
        for r in range(self.rows.count):
            s = 0.0
            for i in range(m):
                s += A[r * m + i] * u[i]
            if not s >= cs[r]:
                ok = False
                break
        if ok:
            return np.asarray(sol.u, dtype=float), float(sol.eps), 0
        full = solve_rows(np.array([list(a)] + [A[r * m:(r + 1) * m]
                                                for r in range(self.rows.count)]),
                          [c] + cs, ctrl.q, ctrl.p, ctrl.lb, ctrl.ub, unom)
        return np.array(full.u, dtype=float), float(full.eps), int(full.status)
