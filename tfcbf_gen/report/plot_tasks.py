"""Task regions for the paths figure: the discs that ``norm(e) <= c`` predicates describe.

A predicate ``norm(e) <= c`` of agent ``k`` whose vector ``e`` is ``s (p_k - centre)``
(``s = +-1``; ``centre`` made of constants and other agents' positions) asks ``p_k`` to be
in the disc of radius ``c`` around ``centre``.  An absolute goal (``norm(r1.p - g3) <= 2``)
has a fixed centre; a relative one (``norm(r1.p + g1 - r2.p) <= 2``) moves with the other
agents and is drawn where it was at the term's deadline ``t*``, together with the agent's
position then.  Predicates of any other shape have no disc and are not drawn.

The centre comes from CasADi: with ``J = de/dxbar``, the own-position block of ``J`` must be
``s I``; then ``centre = p_k - s e(xbar)`` at the states of ``t*``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Mapping

import numpy as np

from ..lang.printer import to_text
from ..lang.syntax import AgentRef, Call, Predicate, children
from ..spec.tasks import operator_psis

__all__ = ["Region", "task_regions", "draw_regions"]

if TYPE_CHECKING:  # pragma: no cover
    from ..synthesis.barrier import AgentBarrier, Design


@dataclass(frozen=True)
class Region:
    """One task disc: whose task, where, how large, and at which deadline."""

    agent: str
    centre: tuple[float, float]
    radius: float
    tstar: float
    relative: bool  # the centre depends on other agents (drawn as it was at t*)
    text: str  # the predicate as written
    position_at_tstar: tuple[float, float]


def _has_agent(node) -> bool:
    return isinstance(node, AgentRef) or any(_has_agent(c) for c in children(node))


def _disc(pred: Predicate):
    """``(e, c)`` of ``norm(e) <= c`` / ``c >= norm(e)``, or None."""
    lhs, rhs = (pred.lhs, pred.rhs) if pred.op == "<=" else (pred.rhs, pred.lhs)
    if isinstance(lhs, Call) and lhs.func == "norm" and not _has_agent(rhs):
        return lhs.args[0], rhs
    return None


def task_regions(design: "Design", t: np.ndarray,
                 states: Mapping[str, np.ndarray]) -> list[Region]:
    """Every disc of every agent's task; ``states[name]`` is that agent's (N, n) samples."""
    out: list[Region] = []
    for ab in design.agents:
        out += _agent_regions(design, ab, t, states)
    return out


def _agent_regions(design, ab: "AgentBarrier", t, states) -> list[Region]:
    import casadi as ca

    from ..synthesis.prepare import stacked_symbols
    from ..lang.expr import CasadiBackend, evaluate

    spec, agent = design.spec, ab.agent
    if "p" not in dict(agent.model.outputs) or len(agent.model.output_indices("p")) != 2:
        return []
    if any(n not in states for n in ab.neighbours):
        return []
    # the task as written, on the positions (not the tightened one on control points)
    xs, offsets, lookup = stacked_symbols(spec, ab.neighbours, physical=True)
    written = [p for op in agent.task.operators for psi in operator_psis(op) for p in psi]
    own_p = [ab.own.start + i for i in agent.model.output_indices("p")]
    backend = CasadiBackend()
    regions = []
    for j, d in enumerate(ab.terms):
        pred = written[j]  # lowering keeps the task's predicate order
        found = _disc(pred)
        if found is None:
            continue
        e_node, c_node = found
        e = evaluate(e_node, backend, lookup)
        if e.numel() != 2:
            continue
        J = ca.jacobian(e, xs)
        fn = ca.Function("e", [xs], [e, J, evaluate(c_node, backend, lookup)])
        i = min(int(np.searchsorted(t, d.tstar - 1e-9)), len(t) - 1)
        xbar = np.concatenate([np.asarray(states[n][i], dtype=float) for n in ab.neighbours])
        ev, Jv, cv = (np.asarray(v, dtype=float) for v in fn(xbar))
        block = Jv[:, own_p]
        sign = block[0, 0]
        if sign not in (1.0, -1.0) or not np.array_equal(block, sign * np.eye(2)):
            continue
        others = np.delete(Jv, own_p, axis=1)
        p_k = xbar[own_p]
        centre = p_k - sign * ev.ravel()
        if not np.all(np.isfinite(centre)):
            continue
        regions.append(Region(agent.name, (float(centre[0]), float(centre[1])),
                              float(cv.ravel()[0]), d.tstar, bool(np.any(others != 0.0)),
                              to_text(pred), (float(p_k[0]), float(p_k[1]))))
    return regions


def draw_regions(ax, regions: list[Region], colours: Mapping[str, str]) -> list:
    """Absolute goals as shaded discs; relative regions dotted, as they were at t*, with
    the agent's position then (x).  Returns the legend entries."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Circle
    for r in regions:
        colour = colours.get(r.agent, "0.4")
        if r.relative:
            ax.add_patch(Circle(r.centre, r.radius, fill=False, ls=":", lw=1.0, ec=colour,
                                alpha=0.8))
            ax.plot(*r.position_at_tstar, "x", color=colour, ms=6, mew=1.5)
        else:
            ax.add_patch(Circle(r.centre, r.radius, fc=colour, ec=colour, alpha=0.12, lw=1.2))
        ax.annotate(f"{r.agent} t*={r.tstar:g}", (r.centre[0], r.centre[1] + r.radius),
                    ha="center", va="bottom", fontsize=6, color=colour)
    entries = []
    if any(not r.relative for r in regions):
        entries.append(Line2D([], [], color="0.3", marker="o", ms=10, alpha=0.25, ls="none",
                              label="goal region"))
    if any(r.relative for r in regions):
        entries.append(Line2D([], [], color="0.3", ls=":", label="relative region at t*"))
        entries.append(Line2D([], [], color="0.3", marker="x", ls="none", label="agent at t*"))
    return entries
