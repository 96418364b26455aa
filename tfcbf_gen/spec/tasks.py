"""The task of an ``[[agents]]`` table: parsed, resolved against the declared agents and
constants, interval-checked, and every predicate proved concave (the paper's Assumption 2)."""

from __future__ import annotations

import numpy as np

from ..errors import Location, SpecError
from ..lang.curvature import Curvature, Scope, analyse
from ..lang.parser import parse_task
from ..lang.printer import to_text
from ..lang.syntax import BinOp, Eventually, Predicate, Task, Until
from .formulas import check_constants, check_literals
from .validate import in_range, string


def predicate_function(pred: Predicate):
    """``h`` with ``pred <=> h >= 0``: ``rhs - lhs`` for ``<=``, ``lhs - rhs`` for ``>=``."""
    if pred.op == "<=":
        return BinOp("-", pred.rhs, pred.lhs, pred.span)
    return BinOp("-", pred.lhs, pred.rhs, pred.span)


def operator_psis(op):
    return (op.left, op.right) if isinstance(op, Until) else (op.psi,)


def read_task(a: dict, where: str, me: str, constants, outputs, horizon: float):
    w = f"{where}.task"
    if "task" not in a:
        raise SpecError(w, "missing: every agent needs one STL task")
    text = string(a["task"], w)
    task = parse_task(text, w)
    scope = Scope(w, text, constants={k: np.asarray(v, dtype=float) for k, v in constants},
                  agents=outputs)
    deps: set[str] = set()
    for op in task.operators:
        iv = op.interval
        loc = Location(w, text, *iv.span)
        for end in (iv.a, iv.b):
            if end >= 0:
                in_range(end, "time", loc)
        if not 0 <= iv.a <= iv.b:
            raise SpecError(loc, f"the interval [{iv.a:g},{iv.b:g}] needs 0 <= a <= b")
        if iv.b > horizon:
            raise SpecError(loc, f"the interval ends at {iv.b:g}, after the horizon {horizon:g}")
        for psi in operator_psis(op):
            for pred in psi:
                deps |= _check_predicate(pred, scope)
    if me not in deps:
        raise SpecError(w, f"the task of agent '{me}' does not depend on its own state, so its "
                           f"controller cannot influence it; mention {me}.p or {me}.x")
    return task, text, deps


def _check_predicate(pred: Predicate, scope: Scope) -> set[str]:
    check_literals(pred, scope)
    for side in (pred.lhs, pred.rhs):
        if analyse(side, scope).shape != 0:
            raise scope.error(side, "a predicate compares two scalars; this side is a vector "
                                    "(use norm(...), a component [i], or dot(...))")
        check_constants(side, scope)
    h = predicate_function(pred)
    info = analyse(h, scope)
    if not info.agents:
        raise scope.error(pred, "the predicate does not depend on any agent's state")
    if not info.curvature.is_concave:
        raise scope.error(pred, f"the predicate function h = {to_text(h)} is "
                                f"{info.curvature.value}, not concave; the barrier construction "
                                "needs concave predicate functions (the paper's Assumption 2). "
                                + _concavity_hint(pred, info.curvature))
    return set(info.agents)


def _concavity_hint(pred: Predicate, curv: Curvature) -> str:
    if curv is Curvature.CONVEX:
        return ("For example norm(e) >= c describes the outside of a ball, which is not convex; "
                "keep such constraints out of tasks (collision avoidance belongs in the plant "
                "coupling or a separate barrier).")
    return "Rewrite it with affine terms, norm(affine) <= c, or sqrt/log of concave terms."


def check_tstar(task: Task, tstar: float, where: str) -> None:
    for op in task.operators:
        if isinstance(op, (Eventually, Until)) and not op.interval.a <= tstar <= op.interval.b:
            raise SpecError(where, f"t* = {tstar:g} lies outside [{op.interval.a:g},"
                                   f"{op.interval.b:g}] of {to_text(op)}")
