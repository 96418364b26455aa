r"""Agents of relative degree two (``unicycle``, ``double_integrator``): what their tasks
become and what their limits must satisfy.

The barrier of a task that mentions such an agent works on its control point ``q``
(:meth:`tfcbf_gen.models.dynamics.Model.control_output`) instead of its position ``p``.
Each predicate is *tightened* here, once, by ``m = sum_a L_a o_a`` over the look-ahead
agents ``a`` it mentions (``L_a`` its Lipschitz constant in ``a.p``,
:mod:`tfcbf_gen.lang.lipschitz`; ``o_a >= |p_a - q_a|`` the model's offset):

    lhs <= rhs   ->   lhs <= rhs - m,        lhs >= rhs   ->   lhs >= rhs + m,

so that the tightened predicate at the control points implies the written one at the
positions (docs/method.md §8.3, eq. (8.3)).  The agent keeps the task as written
(``Agent.task``, what monitors judge) and carries the tightened one (``Agent.control_task``,
what the barrier enforces) with the margin of each predicate (``Agent.margins``).

A double integrator's offset ``tau v_max`` holds only if its speed stays below ``v_max``:
the velocity row (:func:`tfcbf_gen.models.dynamics.velocity_row`) needs a finite input box
around 0, ``|v(0)| <= v_max``, ``kappa_v dt <= 1`` and enough braking to be feasible on the
whole ball (checked here, :func:`_check_velocity_row`).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ..errors import Location, SpecError
from ..lang.expr import NUMPY, evaluate
from ..lang.lipschitz import Unbounded, is_constant, lipschitz
from ..lang.syntax import BinOp, Call, Num, Predicate, Task, Until
from .types import Agent


def apply(agents: tuple[Agent, ...], constants, dt: float) -> tuple[Agent, ...]:
    """The agents with ``control_task`` and ``margins`` set where a task mentions a
    look-ahead agent; the limits of every double integrator checked."""
    offsets = {a.name: a.model.offset for a in agents if a.model.lookahead}
    for a in agents:
        if a.model.kind == "double_integrator":
            _check_velocity_row(a, dt)
    if not offsets:
        return agents
    values = {k: np.asarray(v, dtype=float) for k, v in constants}

    def constant(node):
        return evaluate(node, NUMPY, lambda n: NUMPY.constant(values[n.name]))

    out = []
    for a in agents:
        where = f"agents[{a.index}].task"
        moving = frozenset(n for n in a.neighbours if n in offsets)
        if not moving:
            out.append(a)
            continue
        margins: list[float] = []

        def tighten(pred: Predicate) -> Predicate:
            h = BinOp("-", pred.rhs, pred.lhs) if pred.op == "<=" else BinOp("-", pred.lhs,
                                                                              pred.rhs)
            try:
                ls = lipschitz(h, moving, constant)
            except Unbounded as exc:
                start, end = exc.node.span
                raise SpecError(Location(where, a.task_text, start, max(end, start + 1)),
                                exc.why) from None
            m = math.fsum(ls[n] * offsets[n] for n in sorted(ls))
            margins.append(m)
            if m == 0.0:
                return pred
            _check_room(pred, m, constant, Location(where, a.task_text, *pred.span))
            if pred.op == ">=" and is_constant(pred.lhs):  # c >= norm(e): c - m >= norm(e),
                # the shape the squared form recognises
                return replace(pred, lhs=BinOp("-", pred.lhs, Num(m), pred.lhs.span))
            side = BinOp("-" if pred.op == "<=" else "+", pred.rhs, Num(m), pred.rhs.span)
            return replace(pred, rhs=side)

        ops = []
        for op in a.task.operators:
            if isinstance(op, Until):
                ops.append(replace(op, left=tuple(map(tighten, op.left)),
                                   right=tuple(map(tighten, op.right))))
            else:
                ops.append(replace(op, psi=tuple(map(tighten, op.psi))))
        out.append(replace(a, control_task=Task(tuple(ops), a.task.span),
                           margins=tuple(margins)))
    return tuple(out)


def _check_room(pred: Predicate, m: float, constant, loc: Location) -> None:
    """``norm(e) <= c`` tightened to ``norm(e) <= c - m`` must keep room: ``c > m`` (the
    squared form squares ``c - m``, so a negative one would pass unnoticed there)."""
    lhs, rhs = (pred.lhs, pred.rhs) if pred.op == "<=" else (pred.rhs, pred.lhs)
    if not (isinstance(lhs, Call) and lhs.func == "norm") or not is_constant(rhs):
        return
    c = float(np.asarray(constant(rhs), dtype=float).ravel()[0])
    if c - m <= 0.0:
        raise SpecError(loc, f"the look-ahead offsets tighten this predicate by {m:.6g} "
                             f"(docs/method.md §8.3), which leaves no room in a radius of "
                             f"{c:g}: enlarge the region, or shorten the look-ahead (l of a "
                             "unicycle, tau or v_max of a double integrator)")


def box_reach_squared(u_min, u_max) -> float:
    """``A^2 = sum_i max(-u_min_i, u_max_i)^2``: the largest ``|a|^2`` the box allows."""
    return math.fsum(max(-lo, hi) ** 2 for lo, hi in zip(u_min, u_max))


def _check_velocity_row(a: Agent, dt: float) -> None:
    """The velocity row of a double integrator is well posed (module docstring)."""
    model, where = a.model, f"agents[{a.index}]"
    v_max, kappa = model.param("v_max"), model.param("kappa_v")
    for i, (lo, hi) in enumerate(zip(a.u_min, a.u_max)):
        key = "u_max" if not (math.isfinite(hi) and hi > 0.0) else "u_min"
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise SpecError(f"{where}.{key}", "a double integrator needs a finite acceleration "
                                              "box (u_max, u_min): the velocity row keeps "
                                              "|v| <= v_max using the largest |a| it allows")
        if not lo < 0.0 < hi:
            raise SpecError(f"{where}.{key}", f"the acceleration box [{lo:g}, {hi:g}] of axis "
                                              f"{i} must contain 0 inside: the agent must be "
                                              "able to brake along every axis")
    if kappa * dt > 1.0:
        raise SpecError(f"{where}.params.kappa_v", f"kappa_v dt = {kappa * dt:g} > 1: the "
                                                   "velocity row keeps |v| <= v_max over a "
                                                   "period only for kappa_v dt <= 1")
    d = model.m
    v0 = a.x0[d:2 * d]
    if math.hypot(*v0) > v_max:
        raise SpecError(f"{where}.x0", f"the initial speed {math.hypot(*v0):.6g} exceeds "
                                       f"params.v_max = {v_max:g}")
    a_sq = box_reach_squared(a.u_min, a.u_max)
    brake = min(min(-lo, hi) for lo, hi in zip(a.u_min, a.u_max))
    # the row asks -2 v.a >= dt A^2 - kappa (v_max^2 - |v|^2); braking along -v reaches
    # -2 v.a = 2 |v| brake inside the box.  The shortfall dt A^2 - kappa (v_max^2 - s^2)
    # - 2 s brake is convex in s = |v|, so it is <= 0 on [0, v_max] iff it is at both ends
    if kappa * v_max * v_max < dt * a_sq:  # s = 0: at rest
        raise SpecError(f"{where}.params.kappa_v",
                        f"the velocity row cannot be met at rest: kappa_v v_max^2 = "
                        f"{kappa * v_max * v_max:g} is below dt A^2 = {dt * a_sq:g} (A^2 = "
                        f"{a_sq:g}, the largest |a|^2 of the box); raise kappa_v or v_max, "
                        "or shorten dt")
    if 2.0 * v_max * brake < dt * a_sq:  # s = v_max
        raise SpecError(f"{where}.params.v_max",
                        f"the velocity row cannot always be met at v_max = {v_max:g}: braking "
                        f"{brake:g} m/s^2 gives 2 v_max b = {2.0 * v_max * brake:g}, below "
                        f"dt A^2 = {dt * a_sq:g} (one period's worst acceleration); raise "
                        "v_max, or shorten dt")
