"""What the commands report about ``[safety]``: ``simulate`` (minimum separation and
clearance, deadlock detection), ``bounds`` (what still holds for the task) and ``check``."""

from __future__ import annotations

import numpy as np

from ..synthesis.barrier import AgentBarrier
from ..synthesis.safety import build_rows, min_separation
from ..spec.types import Spec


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
