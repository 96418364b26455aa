r"""The per-agent controller step: barrier values -> QP data -> exact QP (the paper's QP).

For agent ``k`` at time ``t`` (the paper's "QP based formulation", constraint (CLF)):

    a   = dH/dx_k g_k(x_k)                                 (1 x m)
    c   = delta_k - rho_k(H) - dH/dt - dH/dx_k f_k(x_k)
    rho_k(r) = alpha sgn(r) |r|^{1 + 1/mu} + beta sgn(r) |r|^{1 - 1/mu}     (eq. (rho))

and ``u_k, eps_k`` solve ``min 1/2 sum q_i u_i^2 + 1/2 p eps^2`` subject to
``a u + eps >= c``, ``eps >= 0`` and the input box (:mod:`tfcbf_gen.qp`).

The arithmetic here is written with Python floats in the order of the C step function
(``runtime/tfcbf_step.c``) so that the Python and C closed loops agree to rounding.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .barrier import AgentBarrier
from .fastfn import Evaluator
from .models import dynamics_function
from .qp import (STATUS_ERR_NONFINITE, STATUS_ERR_OVERFLOW, STATUS_ERR_TIME, STATUS_MESSAGES,
                 QPError, make_qp)

STATUS_OK = 0
STATUS_INACTIVE = 1  # no active term: the task is discharged, u = 0


def rho(r: float, alpha: float, beta: float, g1: float, g2: float) -> float:
    """The fixed-time term of eq. (rho), with sgn(0) = 0; +-inf where C's pow overflows
    (Python's math.pow raises instead)."""
    try:
        if r > 0.0:
            return alpha * math.pow(r, g1) + beta * math.pow(r, g2)
        if r < 0.0:
            s = -r
            return -(alpha * math.pow(s, g1) + beta * math.pow(s, g2))
    except OverflowError:
        return math.inf if r > 0.0 else -math.inf
    return 0.0


@dataclass(frozen=True)
class StepResult:
    u: np.ndarray
    eps: float
    H: float
    dH_dxbar: np.ndarray
    status: int


class Controller:
    """Agent ``k``'s controller with its resolved ``delta``."""

    def __init__(self, barrier: AgentBarrier, delta: float, qp: str = "tiny"):
        agent = barrier.agent
        self.barrier = barrier
        self.delta = float(delta)
        t = agent.tuning
        self.alpha, self.beta = t.alpha, t.beta
        self.g1, self.g2 = 1.0 + 1.0 / t.mu, 1.0 - 1.0 / t.mu
        self.p = t.slack_weight
        self.q = list(agent.input_weight)
        self.lb, self.ub = list(agent.u_min), list(agent.u_max)
        self.n, self.m = agent.model.n, agent.model.m
        self.dynamics = dynamics_function(agent.model)
        self._barrier = Evaluator(barrier.function)
        self._dynamics = Evaluator(self.dynamics)
        self.qp = make_qp(qp, self.m)

    def step(self, xbar: np.ndarray, t: float) -> StepResult:
        b = self.barrier
        if not math.isfinite(t) or not np.all(np.isfinite(xbar)):  # as the C step's entry
            raise QPError(f"agent {b.agent.name} at t = {t}: non-finite time or state",
                          STATUS_ERR_NONFINITE)
        if t < 0.0:
            raise QPError(f"agent {b.agent.name}: t = {t} < 0; the controller is defined for "
                          "t >= 0", STATUS_ERR_TIME)
        mask = b.mask(t)
        if not mask.any():  # task discharged: the input closest to 0 in the box
            u0 = [lo if lo > 0.0 else (hi if hi < 0.0 else 0.0) for lo, hi in zip(self.lb, self.ub)]
            return StepResult(np.array(u0), 0.0, math.inf, np.zeros(b.nbar), STATUS_INACTIVE)
        H_, dk_, dbar_, dt_ = self._barrier(xbar, t, mask)
        H, dHdt = float(H_[0]), float(dt_[0])
        dk = dk_.tolist()
        dbar = dbar_.copy()
        f_, g_ = self._dynamics(xbar[b.own])
        f = f_.tolist()
        g = g_.tolist()  # n x m, column-major
        n = self.n
        a = []
        for i in range(self.m):
            s = 0.0
            for r in range(n):
                s += dk[r] * g[i * n + r]
            a.append(s)
        lf = 0.0
        for r in range(self.n):
            lf += dk[r] * f[r]
        c = self.delta - rho(H, self.alpha, self.beta, self.g1, self.g2) - dHdt - lf
        try:
            sol = self.qp.solve(a, c, self.q, self.p, self.lb, self.ub)
        except QPError as exc:  # the inputs were finite: a non-finite value is an overflow
            if exc.status != STATUS_ERR_NONFINITE:
                raise
            what = STATUS_MESSAGES[STATUS_ERR_OVERFLOW]
            raise QPError(f"agent {b.agent.name} at t = {t}: {what} (H = {H!r}, c = {c!r})",
                          STATUS_ERR_OVERFLOW) from None
        return StepResult(np.asarray(sol.u, dtype=float), float(sol.eps), H, dbar, STATUS_OK)
