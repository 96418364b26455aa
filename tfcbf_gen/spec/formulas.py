"""The numbers of a formula (a task, a custom model's ``f`` and ``g``): each number written
in it within its range (validate.RANGES["number"]), and each constant sub-expression, which
CasADi folds into one literal of the generated C, within float's range."""

from __future__ import annotations

import numpy as np

from ..errors import Location
from ..lang.curvature import Scope, constant_value
from ..lang.syntax import AgentRef, Name, Num, children
from .validate import in_range

#: the largest magnitude of a constant sub-expression of a formula (``exp(60)``, ``1e9^3``):
#: CasADi writes its value into the generated C as one literal, which the float build must
#: hold (float's largest number is 3.4e38), with room for the factors CasADi's derivatives
#: multiply it by
CONSTANT_LIMIT = 1e30


def check_literals(node, scope: Scope) -> None:
    """Every number written in the formula ``node`` within RANGES["number"]."""
    if isinstance(node, Num):
        in_range(node.value, "number", Location(scope.where, scope.text, *node.span))
    for child in children(node):
        check_literals(child, scope)


def check_constants(node, scope: Scope) -> None:
    """Every constant sub-expression (one without a state) of the expression ``node``, which
    :func:`analyse` has accepted, of magnitude at most CONSTANT_LIMIT."""
    found: list = []
    if _constant(node, scope, found) and not isinstance(node, (Num, Name)):
        found.append(node)
    for sub in found:
        value = constant_value(sub, scope)
        big = float(np.max(np.abs(value))) if value.size else 0.0
        if big > CONSTANT_LIMIT:
            raise scope.error(sub, f"this constant expression is {big:.4g} in magnitude, above "
                                   f"the limit {CONSTANT_LIMIT:g}: the generated C holds its "
                                   "value as one literal, which the float build (largest "
                                   "number 3.4e38) must hold too")


def _constant(node, scope: Scope, found: list) -> bool:
    """Is ``node`` constant?  Appends its maximal constant sub-expressions (not single
    numbers or constant names, which are checked where they are written) to ``found``."""
    kids = children(node)
    flags = [_constant(k, scope, found) for k in kids]
    const = (not isinstance(node, AgentRef) and all(flags)
             and not (isinstance(node, Name) and node.name in scope.variables))
    if not const:
        found.extend(k for k, f in zip(kids, flags) if f and not isinstance(k, (Num, Name)))
    return const
