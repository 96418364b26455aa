r"""The per-agent controller step: barrier values -> task row (a, c) -> exact QP.

Continuous-time row (the paper's "QP based formulation", constraint (CLF);
``constraint = "continuous"``).  For agent ``k`` at time ``t``:

    a   = dH/dx_k g_k(x_k)                                 (1 x m)
    c   = delta_k - rho_k(H) - dH/dt - dH/dx_k f_k(x_k)
    rho_k(r) = alpha sgn(r) |r|^{1 + 1/mu} + beta sgn(r) |r|^{1 - 1/mu}     (eq. (rho))

and ``u_k, eps_k`` solve ``min 1/2 sum q_i u_i^2 + 1/2 p eps^2`` subject to
``a u + eps >= c``, ``eps >= 0`` and the input box (:mod:`tfcbf_gen.control.qp`).

Sampled-data row (the default, ``constraint = "sampled"``).  The loop is sampled with period
``dt`` and the input is held (zero-order hold).  The one-step condition on the ZOH flow,

    H(x_{i+1}, t_{i+1}) - H(x_i, t_i) >= dt (delta - rho(H(x_i, t_i)))             (D)

is the discrete counterpart of (CLF); to first order in the step it *is* (CLF).  What the
first order misses is the step crossing the top of the barrier: the row then asks for an
ascent that does not exist (the paper's remark after Theorem 1 fails with delta at the top,
``rho(H_max) + dH/dt < delta``), the held input carries the state past the maximiser, and
the next sample sees the gradient reversed -- an input that alternates every period.

Without active bounds the QP's answer is ``u = lam d`` along ``d = Q^{-1} a^T`` (``Q =
diag(q)``), which moves the own state along ``v = g d`` with ``w = a d = sum_i a_i^2/q_i``.
If ``dH/dx_k`` is ``L``-Lipschitz along the step, the directional derivative after moving
``s = dt lam`` is at least ``w - L |v|^2 s``: the step still ascends, and (D) linearised in
``u`` is a valid model, while ``lam <= w / (dt L |v|^2)``.  The row ``a u >= c`` asks for
``lam = c / w``.  The sampled row keeps ``a`` and caps the requirement at the fraction
``theta`` (``sampled_step``) of that range:

    c_s = min(c, theta w^2 / (dt L |v|^2))        (L |v|^2 > 0; c_s = c otherwise)    (S)

with ``L = |d^2 H / dx_k^2|_F`` evaluated at the sample (the Frobenius norm bounds the
spectral norm; it is the local value, standing in for the Lipschitz constant over the step).
All directions count, not only ``v``: at the centre of a ``norm`` disc (a cone) the
curvature along the radius is 0 while the tangential curvature is ``1/|e|``, so (S) gives
``c_s = theta |e| / dt`` and the state approaches the centre geometrically instead of jumping
over it (a cap with the curvature along ``v`` only does not help there; README, Sampling).
Far from the top (``c <= theta w^2 / (dt L |v|^2)``) the row is the paper's (CLF)
unchanged; ``c <= 0`` is never capped, so the curvature is only needed where ``c > 0``.  Here it
is evaluated only there; the generated C of a sampled agent evaluates it with the barrier in
one CasADi function (``<prefix>_curv``: the Hessian reuses the forward pass and the
gradient), whose H and derivatives are the same operations, hence the same values.
The QP keeps one linear row and stays exact.  What this implies for the sampled loop is
stated by :func:`tfcbf_gen.design.sampled.sampled_guarantee`.

The arithmetic here is written with Python floats in the order of the C step function
(``runtime/tfcbf_step.c``) so that the Python and C closed loops agree bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..synthesis.barrier import AgentBarrier
from ..design.fixedtime_paper import rho  # noqa: F401 - also controller.rho, as before
from ..errors import TfcbfError
from ..synthesis.fastfn import Evaluator
from ..models.dynamics import dynamics_function
from .qp import (STATUS_ERR_NONFINITE, STATUS_ERR_OVERFLOW, STATUS_ERR_TIME, STATUS_MESSAGES,
                 QPError)
from .qp_reference import make_qp
from ..synthesis.status import Status

STATUS_OK = Status.OK
# no active term: the task is discharged; u = the point of the input box closest to 0
STATUS_INACTIVE = Status.INACTIVE


def sampled_cap(c: float, w: float, vv: float, L: float, dt: float, theta: float) -> float:
    """(S): ``c_s = min(c, theta w^2 / (dt kappa))`` with ``kappa = L |v|^2`` (``vv = |v|^2``);
    ``c`` itself where ``kappa <= 0`` (or NaN).  Same operations as ``tfcbf_step_cap`` in C."""
    kappa = L * vv
    if kappa > 0.0:
        cap = theta * w * w / (dt * kappa)
        if c > cap:
            return cap
    return c


@dataclass(frozen=True)
class TaskRow:
    """The task constraint ``a u + eps >= c`` of one step and the barrier values behind it."""

    a: list[float]
    c: float
    H: float
    dH_dxbar: np.ndarray
    c_continuous: float  # the paper's (CLF) right-hand side before the sampled cap
    f: list[float]  # f_k(x_k) and g_k(x_k) (n x m, column-major) the row was formed with
    g: list[float]


@dataclass(frozen=True)
class StepResult:
    u: np.ndarray
    eps: float
    H: float
    dH_dxbar: np.ndarray
    status: int


class Controller:
    """Agent ``k``'s controller with its resolved ``delta`` and controller period ``dt``."""

    def __init__(self, barrier: AgentBarrier, delta: float, qp: str = "tiny",
                 dt: float | None = None, safety=None):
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
        self.sampled = t.constraint == "sampled"
        self.theta = t.sampled_step
        self.dt = float(dt) if dt is not None else barrier.dt
        if self.sampled and not (self.dt > 0.0):
            raise TfcbfError(f"agent {agent.name}: the sampled constraint needs the period dt")
        self.dynamics = dynamics_function(agent.model)
        self._barrier = Evaluator(barrier.function)
        self._dynamics = Evaluator(self.dynamics)
        self._curv = Evaluator(barrier.curvature) if self.sampled else None
        self.qp = make_qp(qp, self.m)
        self.safety = None  # hard rows ([safety], tfcbf_gen.synthesis.safety.SafetyRows) beside the task row
        if safety is not None:
            from .safety_step import SafetyStep
            self.safety = SafetyStep(safety, self.n, self.m, qp)

    def task_row(self, xbar: np.ndarray, t: float, mask: np.ndarray) -> TaskRow:
        """``(a, c)`` of the task row at ``(xbar, t)`` (continuous or sampled, see above)."""
        b = self.barrier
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
        for r in range(n):
            lf += dk[r] * f[r]
        c = self.delta - rho(H, self.alpha, self.beta, self.g1, self.g2) - dHdt - lf
        cs = c
        if self.sampled and c > 0.0 and math.isfinite(c):  # c <= 0 is never capped
            w = 0.0
            for i in range(self.m):
                w += a[i] * a[i] / self.q[i]
            vv = 0.0  # |v|^2, v = g d, d_i = a_i / q_i
            for r in range(n):
                s = 0.0
                for i in range(self.m):
                    s += g[i * n + r] * (a[i] / self.q[i])
                vv += s * s
            L = float(self._curv(xbar, t, mask)[3][0])
            cs = sampled_cap(c, w, vv, L, self.dt, self.theta)
        return TaskRow(a, cs, H, dbar, c, f, g)

    def solve(self, row: TaskRow):
        """The exact QP on the task row (kept apart from forming the row)."""
        return self.qp.solve(row.a, row.c, self.q, self.p, self.lb, self.ub)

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
            if self.safety is not None:  # the hard rows still hold; the task row is void
                f_, g_ = self._dynamics(xbar[b.own])
                u, eps, status = self.safety.solve(self, xbar, t, [0.0] * self.m, 0.0,
                                                   f_.tolist(), g_.tolist())
                status = STATUS_INACTIVE if status == STATUS_OK else status
                return StepResult(u, eps, math.inf, np.zeros(b.nbar), status)
            u0 = [lo if lo > 0.0 else (hi if hi < 0.0 else 0.0) for lo, hi in zip(self.lb, self.ub)]
            return StepResult(np.array(u0), 0.0, math.inf, np.zeros(b.nbar), STATUS_INACTIVE)
        row = self.task_row(xbar, t, mask)
        try:
            if self.safety is not None:  # the task row and the hard rows, one QP
                u, eps, status = self.safety.solve(self, xbar, t, row.a, row.c, row.f, row.g)
                return StepResult(u, eps, row.H, row.dH_dxbar, status)
            sol = self.solve(row)
        except QPError as exc:  # the inputs were finite: a non-finite value is an overflow
            if exc.status != STATUS_ERR_NONFINITE:
                raise
            what = STATUS_MESSAGES[STATUS_ERR_OVERFLOW]
            raise QPError(f"agent {b.agent.name} at t = {t}: {what} (H = {row.H!r}, "
                          f"c = {row.c!r})", STATUS_ERR_OVERFLOW) from None
        return StepResult(np.asarray(sol.u, dtype=float), float(sol.eps), row.H, row.dH_dxbar,
                          STATUS_OK)
