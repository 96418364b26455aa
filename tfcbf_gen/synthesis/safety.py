r"""Safety CBFs: hard rows of the per-agent QP that keep agents apart and off obstacles.

For agent ``k`` with position ``p_k`` (its output ``p``), ``[safety]`` gives the functions

    pair (k, j), j != k:   h_kj(x) = |p_k - p_j|^2 - d^2            (d = min_distance)
    obstacle o:            h_ko(x) = |p_k - c_o|^2 - r_o^2,

built symbolically in CasADi with ``dh/dx_k`` and ``dh/dt`` (zero for these static sets,
kept for moving ones), so the C evaluates exactly what Python does.  The squared form is
smooth everywhere and its gradient ``2 (p_k - p_j)`` has length ``2 d`` on the boundary.

Each function gives the hard row (a CBF condition ``dh/dt >= -kappa h``, Ames et al.)

    a_r = dh_r/dx_k g_k,   c_r = -s_r kappa_k h_r - dh_r/dt - dh_r/dx_k f_k,
    a_r . u_k >= c_r,

with ``s_r = 1`` for an obstacle and ``s_r = 1/2`` for a pair: *reciprocal* sharing.  Agent
``k`` only asks of its own motion ``dh/dx_k xdot_k >= -(kappa_k/2) h``; agent ``j`` runs the
same rule on its side, and the two add up to ``dh/dt >= -((kappa_k + kappa_j)/2) h``, so
``h`` stays >= 0 when both rows hold (both agents feasible), with no message beyond the
states.  Each agent accounts for its own drift ``f_k``; the plant-only coupling of
``[coupling]`` is unknown to the controllers, so with ``coupling.model != "none"`` nothing
is guaranteed (``bounds`` says so).

Sampling (ZOH, period dt).  For single integrators ``h`` along a held input is the convex
quadratic ``h(tau) = h + tau hdot + tau^2 |u_k - u_j|^2 >= h (1 - kappa tau)``, so
``kappa dt <= 1`` keeps ``h >= 0`` between samples too.  For other models (the
omnidirectional robot's velocity turns with theta over the period) the bound holds up to
``O(dt^2)``; the tests measure it.

Look-ahead agents (docs/method.md §8.4).  A unicycle's or double integrator's position has
relative degree two, so a row on ``p`` would have ``a_r = 0`` where it matters.  Its rows
are written on the control point ``q`` with the distances grown by the offsets
``o >= |p - q|``: ``|q_k - q_j| >= d + o_k + o_j`` implies ``|p_k - p_j| >= d``, and
``|q_k - c| >= r + o_k`` implies ``|p_k - c| >= r`` (the triangle inequality).  Both agents
of a pair evaluate the same ``h_kj``.  A double integrator also has its velocity row
(:func:`tfcbf_gen.models.dynamics.velocity_row`, label ``velocity <name>``), which keeps
``|v| <= v_max`` between samples exactly and so makes ``o = tau v_max`` a bound.

Sensing neighbourhood: every agent reads every agent's state (all pairs are checked; the
states enter ``xbar_k`` like the task neighbours).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from .barrier import AgentBarrier
from .prepare import stacked_symbols
from .fastfn import Evaluator
from ..models.dynamics import velocity_row
from ..spec.lookahead import box_reach_squared
from ..spec.types import Spec


@dataclass(frozen=True)
class SafetyRows:
    """The hard rows of one agent: what each constrains, its share, its CasADi function."""

    labels: tuple[str, ...]  # "pair r1-r2" / "obstacle 0" / "velocity d1"
    gains: tuple[float, ...]  # s_r kappa_k
    function: ca.Function  # (xbar, t) -> (h [R], dh_dx [R x n] column-major, dh_dt [R])
    # the QP's nominal input unom = N x_k, N (m x n) row-major; None: unom = 0
    nominal: tuple[float, ...] | None = None
    nominal_doc: str = ""

    @property
    def count(self) -> int:
        return len(self.labels)


def build_rows(spec: Spec, ab: AgentBarrier) -> SafetyRows | None:
    """Agent ``ab.agent``'s hard rows over its ``xbar`` (``ab.neighbours``): ``[safety]``
    pairs and obstacles, and a double integrator's velocity row; None if it has none."""
    s = spec.safety
    agent = ab.agent
    xs, offsets, _ = stacked_symbols(spec, ab.neighbours)

    def block(name):
        off = offsets[ab.neighbours.index(name)]
        return xs[off:off + spec.agent(name).model.n]

    def point(name):  # the control point: p, or q of a look-ahead model (docs/method.md §8.4)
        return spec.agent(name).model.control_output("p", block(name))

    hs, labels, gains = [], [], []
    if s is not None:
        kappa = agent.safety_kappa if agent.safety_kappa is not None else s.kappa
        pk, ok = point(agent.name), agent.model.offset
        if s.min_distance > 0:
            for other in ab.neighbours:
                if other != agent.name:
                    d = s.min_distance + ok + spec.agent(other).model.offset
                    hs.append(ca.sumsqr(pk - point(other)) - d ** 2)
                    labels.append(f"pair {agent.name}-{other}")
                    gains.append(0.5 * kappa)
        for i, o in enumerate(s.obstacles):
            hs.append(ca.sumsqr(pk - ca.DM(list(o.center))) - (o.radius + ok) ** 2)
            labels.append(f"obstacle {i}")
            gains.append(kappa)
    nominal, nominal_doc = None, ""
    if agent.model.kind == "double_integrator":
        model = agent.model
        nominal, nominal_doc = _hold_control_point(model), (
            f"a = -v / tau (tau = {model.param('tau'):g} s): dq/dt = 0, the control point held")
        kv, slack = velocity_row(model, spec.dt, box_reach_squared(agent.u_min, agent.u_max))
        v = ca.vertcat(*[block(agent.name)[i] for i in model.output_indices("v")])
        hs.append(model.param("v_max") ** 2 - ca.sumsqr(v) - slack)
        labels.append(f"velocity {agent.name}")
        gains.append(kv)
    if not hs:
        return None
    t = ca.SX.sym("t")
    h = ca.vertcat(*hs)
    own = xs[ab.own.start:ab.own.stop]
    fn = ca.Function(f"{spec.name}_{agent.name}_safety_rows", [xs, t],
                     [ca.densify(h), ca.densify(ca.jacobian(h, own)),
                      ca.densify(ca.jacobian(h, t))],
                     ["xbar", "t"], ["h", "dh_dx", "dh_dt"])
    return SafetyRows(tuple(labels), tuple(gains), fn, nominal, nominal_doc)


def _hold_control_point(model) -> tuple[float, ...]:
    """A double integrator's nominal input ``a = -v / tau`` as ``N x`` (m x n, row-major):
    the input that holds its control point (``dq/dt = v + tau a = 0``), so that the QP,
    which stays closest to it, brakes the body once the task rows are slack instead of
    letting it coast (docs/method.md §8.2).  Then ``dp/dt = (q - p) / tau``: p settles
    on q with time constant tau."""
    d, n = model.m, model.n
    N = [0.0] * (d * n)
    for i in range(d):
        N[i * n + d + i] = -1.0 / model.param("tau")
    return tuple(N)


class RowEvaluator:
    """Python twin of ``tfcbf_safety_rows`` (runtime/tfcbf_safety.c): the rows (A_r, c_r)
    from h, dh/dx_k, dh/dt and f_k, g_k, in the C's operation order."""

    def __init__(self, rows: SafetyRows, n: int, m: int):
        self.rows, self.n, self.m = rows, n, m
        self._fn = Evaluator(rows.function)

    def __call__(self, xbar, t, f, g):
        h_, dh_, dt_ = self._fn(xbar, t)
        h, dh, dt = h_.tolist(), dh_.tolist(), dt_.tolist()
        R, n, m = self.rows.count, self.n, self.m
        A, c = [], []
        for r in range(R):
            for i in range(m):
                s = 0.0
                for l in range(n):
                    s += dh[l * R + r] * g[i * n + l]
                A.append(s)
            lf = 0.0
            for l in range(n):
                lf += dh[l * R + r] * f[l]
            c.append(-self.rows.gains[r] * h[r] - dt[r] - lf)
        return A, c, h


def min_separation(spec: Spec, positions: dict[str, np.ndarray]) -> tuple[float, float]:
    """(min pairwise distance, min obstacle clearance |p - c| - radius) over samples."""
    names = list(positions)
    sep, clear = np.inf, np.inf
    for i in range(len(names)):
        for j in range(i + 1, len(names)):
            d = np.linalg.norm(positions[names[i]] - positions[names[j]], axis=1)
            sep = min(sep, float(d.min()))
        for o in (spec.safety.obstacles if spec.safety else ()):
            d = np.linalg.norm(positions[names[i]] - np.asarray(o.center), axis=1) - o.radius
            clear = min(clear, float(d.min()))
    return sep, clear
