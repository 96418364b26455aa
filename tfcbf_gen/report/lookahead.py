"""What ``check`` and ``bounds`` say about agents of relative degree two (docs/method.md §8):
the control point each look-ahead agent is steered by, the offset it costs, the tightened
task the barrier enforces, and what that guarantees for the task as written."""

from __future__ import annotations

from ..lang.printer import to_text
from ..lang.syntax import AgentRef, children
from ..spec.types import Spec
from ..synthesis.barrier import AgentBarrier


def control_point_text(model) -> str:
    """The control point of a look-ahead model and its offset, in words."""
    if model.kind == "unicycle":
        l = model.param("l")
        return f"q = p + l (cos theta, sin theta), l = {l:g} m; |p - q| = {l:g} m"
    tau, v_max = model.param("tau"), model.param("v_max")
    return (f"q = p + tau v, tau = {tau:g} s; |p - q| <= tau v_max = {tau * v_max:g} m "
            f"(velocity row |v| <= v_max = {v_max:g} m/s, kappa_v {model.param('kappa_v'):g})")


def tightened_by(spec: Spec, agent) -> list[str]:
    """The look-ahead agents the task of ``agent`` mentions (whose offsets its margins
    contain), in spec order; [safety] may widen the neighbourhood beyond them."""
    found: set[str] = set()

    def walk(node):
        if isinstance(node, AgentRef):
            found.add(node.agent)
        for c in children(node):
            walk(c)

    walk(agent.task)
    return [a.name for a in spec.agents if a.name in found and a.model.lookahead]


def check_lines(spec: Spec, ab: AgentBarrier) -> list[str]:
    """``check``'s lines for one agent: its control point, the enforced task."""
    agent, lines = ab.agent, []
    if agent.model.lookahead:
        lines.append(f"  look-ahead (relative degree two): {control_point_text(agent.model)}")
    if agent.control_task is not None:
        others = [n for n in tightened_by(spec, agent) if n != agent.name]
        lines.append("  enforced at the control points (each look-ahead agent's p read as its q"
                     + (f"; also {', '.join(others)}" if others else "")
                     + f"): {to_text(agent.control_task)}")
        lines.append("  predicate margins: "
                     + ", ".join(f"{m:.6g}" for m in agent.margins))
    return lines


def bounds_entry(spec: Spec, ab: AgentBarrier, entry: dict) -> None:
    """Amend ``bounds`` (in place) for an agent whose task mentions a look-ahead agent or
    that is one itself: the control points its margins account for, the enforced task,
    what it implies at the positions, and for a double integrator the velocity row."""
    agent = ab.agent
    if agent.control_task is None and not agent.model.lookahead:
        return
    squared = agent.barrier.predicate_form == "squared"
    names = tightened_by(spec, agent)
    if agent.model.lookahead and agent.name not in names:
        names.insert(0, agent.name)
    info = {
        "control_points": {n: control_point_text(spec.agent(n).model) for n in names},
        "offsets": {n: spec.agent(n).model.offset for n in names},
        "enforced_task": to_text(agent.enforced_task),
        "margins": list(agent.margins),
        "claim": ("every statement above is about the enforced task at the control points; "
                  "it implies the task as written at the positions p: each predicate holds "
                  "at p wherever its tightened form holds at q (eq. (8.3))"
                  + ("" if squared else ", and h_j(p) >= h_j,enforced(q) at all times")),
    }
    g = entry["guarantee"]
    if agent.model.kind == "double_integrator":
        key = "satisfaction_guaranteed_without_velocity_row"
        g[key] = g.get("satisfaction_guaranteed_without_safety", g["satisfaction_guaranteed"])
        g["satisfaction_guaranteed"] = False
        info["velocity_row"] = ("|v| <= v_max holds at and between samples while every step "
                                "has status 0 (kappa_v dt <= 1); the row can override the task "
                                "row, so task satisfaction is not claimed while it is active")
    entry["lookahead"] = info


def bounds_lines(e: dict) -> list[str]:
    info = e["lookahead"]
    lines = [f"  look-ahead {n}: {t}" for n, t in info["control_points"].items()]
    if info["margins"] and any(m > 0 for m in info["margins"]):
        lines.append("  enforced task: " + info["enforced_task"])
    lines.append("  look-ahead claim: " + info["claim"])
    if "velocity_row" in info:
        g = e["guarantee"]
        lines.append("  velocity row: " + info["velocity_row"] + " (verdict without it: "
                     + ("satisfaction" if g["satisfaction_guaranteed_without_velocity_row"]
                        else "least violation") + ")")
    return lines

