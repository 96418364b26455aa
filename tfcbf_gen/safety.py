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

Sensing neighbourhood: every agent reads every agent's state (all pairs are checked; the
states enter ``xbar_k`` like the task neighbours).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from .barrier import AgentBarrier, stacked_symbols
from .fastfn import Evaluator
from .spec import Spec


@dataclass(frozen=True)
class SafetyRows:
    """The hard rows of one agent: what each constrains, its share, its CasADi function."""

    labels: tuple[str, ...]  # "pair r1-r2" / "obstacle 0"
    gains: tuple[float, ...]  # s_r kappa_k
    function: ca.Function  # (xbar, t) -> (h [R], dh_dx [R x n] column-major, dh_dt [R])

    @property
    def count(self) -> int:
        return len(self.labels)


def build_rows(spec: Spec, ab: AgentBarrier) -> SafetyRows | None:
    """Agent ``ab.agent``'s safety rows over its ``xbar`` (``ab.neighbours``)."""
    s = spec.safety
    if s is None:
        return None
    agent = ab.agent
    kappa = agent.safety_kappa if agent.safety_kappa is not None else s.kappa
    xs, offsets, _ = stacked_symbols(spec, ab.neighbours)

    def pos(name):
        off = offsets[ab.neighbours.index(name)]
        idx = spec.agent(name).model.output_indices("p")
        return ca.vertcat(*[xs[off + i] for i in idx])

    pk = pos(agent.name)
    hs, labels, gains = [], [], []
    if s.min_distance > 0:
        for other in ab.neighbours:
            if other != agent.name:
                hs.append(ca.sumsqr(pk - pos(other)) - s.min_distance ** 2)
                labels.append(f"pair {agent.name}-{other}")
                gains.append(0.5 * kappa)
    for i, o in enumerate(s.obstacles):
        hs.append(ca.sumsqr(pk - ca.DM(list(o.center))) - o.radius ** 2)
        labels.append(f"obstacle {i}")
        gains.append(kappa)
    if not hs:
        return None
    t = ca.SX.sym("t")
    h = ca.vertcat(*hs)
    own = xs[ab.own.start:ab.own.stop]
    fn = ca.Function(f"{spec.name}_{agent.name}_safety_rows", [xs, t],
                     [ca.densify(h), ca.densify(ca.jacobian(h, own)),
                      ca.densify(ca.jacobian(h, t))],
                     ["xbar", "t"], ["h", "dh_dx", "dh_dt"])
    return SafetyRows(tuple(labels), tuple(gains), fn)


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


def stalled(spec: Spec, positions: dict[str, np.ndarray], robust: dict[str, float],
            tail: float = 0.1, tol: float = 1e-3) -> list[str]:
    """Deadlock detection: agents whose task is violated (robustness < 0) and that moved
    less than ``tol`` over the last ``tail`` fraction of the horizon, i.e. stopped short of
    their goal (typically wedged between hard rows: a known property of CBF filters)."""
    out = []
    for name, p in positions.items():
        start = int(len(p) * (1.0 - tail))
        moved = float(np.max(np.linalg.norm(p[start:] - p[start], axis=1), initial=0.0))
        if robust.get(name, 0.0) < 0.0 and moved < tol:
            out.append(name)
    return out


def summary_lines(spec: Spec, positions: dict[str, np.ndarray],
                  robust: dict[str, float]) -> list[str]:
    """What ``simulate`` reports for a spec with [safety]."""
    sep, clear = min_separation(spec, positions)
    s = spec.safety
    lines = [f"safety: min pairwise distance {sep:.6g} (min_distance {s.min_distance:g}), "
             f"min obstacle clearance {clear:.6g} (>= 0 required), over the samples"]
    stuck = stalled(spec, positions, robust)
    if stuck:
        lines.append(f"safety: deadlock: {', '.join(stuck)} stopped short of the goal (task "
                     "violated, no motion over the last 10 % of the horizon); the tool does "
                     "not resolve deadlocks: break the symmetry (start, timing)")
    return lines


def positions(spec: Spec, data) -> dict[str, np.ndarray]:
    """Agent -> (N, dim) positions from a sim.Trajectory or a trajio.Table."""
    out = {}
    for a in spec.agents:
        idx = list(a.model.output_indices("p"))
        if hasattr(data, "x") and isinstance(data.x, dict):
            out[a.name] = np.asarray(data.x[a.name])[:, idx]
        else:
            out[a.name] = np.column_stack([np.asarray(data.column(f"{a.name}.x{i}"), float)
                                           for i in idx])
    return out


def report_safety(spec: Spec, data) -> None:
    """Write :func:`summary_lines` for a trajectory (Python or C) to stderr."""
    import sys

    from .robustness import robustness
    rob = {k: v.robustness for k, v in robustness(spec, data).items()}
    for line in summary_lines(spec, positions(spec, data), rob):
        sys.stderr.write(line + "\n")


def bounds_entry(spec: Spec, ab: AgentBarrier, entry: dict) -> None:
    """Amend ``bounds`` for a spec with [safety] (in place).

    The task guarantee (the fixed-time bound T, Prop. 1) assumes the QP can always meet the
    task row with the slack the analysis allows. A hard row can force more slack, so while
    one is active nothing is claimed for the task: ``satisfaction_guaranteed`` becomes
    false (the verdict without safety is kept as ``satisfaction_guaranteed_without_safety``).
    What still holds: the fixed-time bound is independent of the initial state, so if no
    hard row is active after some instant t_s, H >= -eps_max again by t_s + T; a deadline
    t*_j before t_s + T is not covered.  The safety claim itself: h_r >= 0 is forward
    invariant for the continuous loop while every step is feasible (status 0) and the plant
    has no [coupling]; for single integrators under ZOH also when kappa dt <= 1 (module
    docstring); for other models up to a sampling error that simulate measures.
    """
    rows = build_rows(spec, ab)
    kappa = ab.agent.safety_kappa if ab.agent.safety_kappa is not None else spec.safety.kappa
    g = entry["guarantee"]
    g["satisfaction_guaranteed_without_safety"] = g["satisfaction_guaranteed"]
    g["satisfaction_guaranteed"] = False
    T = entry["exact"]["T"]
    single = ab.agent.model.kind == "single_integrator"
    sampled = ("holds at and between samples (kappa dt <= 1)" if single and kappa * spec.dt <= 1
               else "continuous-time argument; the ZOH loop is checked by simulate, not proven")
    coupled = spec.coupling.model != "none"
    entry["safety"] = {
        "rows": list(rows.labels) if rows else [], "kappa": kappa, "kappa_dt": kappa * spec.dt,
        "task_claim": (f"no task guarantee while a hard row is active; after the last instant "
                       f"t_s with an active hard row, H >= -eps_max by t_s + T (T = {T:.4g} s)"),
        "safety_claim": ("not guaranteed: the plant coupling of [coupling] is unknown to the "
                         "controllers" if coupled else
                         f"h >= 0 forward invariant while every step has status 0; {sampled}"),
        "guaranteed": not coupled and single and kappa * spec.dt <= 1,
    }


def bounds_lines(e: dict) -> list[str]:
    s = e["safety"]
    return [f"  safety: {len(s['rows'])} hard rows, kappa {s['kappa']:g} (kappa dt = "
            f"{s['kappa_dt']:.3g}): {s['safety_claim']}",
            f"  task with safety: {s['task_claim']} (verdict without safety: "
            f"{'satisfaction' if e['guarantee']['satisfaction_guaranteed_without_safety'] else 'least violation'})"]


def check_lines(design) -> list[str]:
    """What ``check`` prints about [safety]."""
    s = design.spec.safety
    obs = ", ".join(f"centre {list(o.center)} radius {o.radius:g}" for o in s.obstacles)
    lines = [f"safety: min_distance {s.min_distance:g}, kappa {s.kappa:g}, obstacles: "
             f"{obs or 'none'}; every agent reads every agent's state (all pairs)"]
    for ab in design.agents:
        rows = build_rows(design.spec, ab)
        if rows is not None:
            lines.append(f"  {ab.agent.name}: {rows.count} hard rows ("
                         + ", ".join(f"{l} gain {g:g}" for l, g in zip(rows.labels, rows.gains))
                         + ")")
    return lines
