"""Checking an expression: names, shapes and curvature (a DCP-style check).

:func:`analyse` checks that every name is known, that shapes agree (scalars, vectors of
n components), and derives curvature by the rules of disciplined convex programming: agent
outputs are affine in the states (they select state components), ``norm``/``sumsq`` of an
affine vector are convex, ``sqrt``/``log`` of a concave expression are concave, ``exp`` of a
convex one is convex, scaling by a constant keeps or flips curvature, and sums join.
Anything the rules cannot prove is UNKNOWN.  The paper's Assumption 2 needs every predicate
function to be concave.  Constant factors are evaluated with :mod:`.expr`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum
from functools import singledispatch
from typing import Mapping

import numpy as np

from ..errors import Location, SpecError
from .expr import NUMPY, evaluate
from .syntax import FUNCTIONS, AgentRef, BinOp, Call, Expr, Index, Name, Neg, Num, Vector


class Curvature(Enum):
    CONST = "constant"
    AFFINE = "affine"
    CONVEX = "convex"
    CONCAVE = "concave"
    UNKNOWN = "of unknown curvature"

    def negate(self) -> "Curvature":
        return {Curvature.CONVEX: Curvature.CONCAVE,
                Curvature.CONCAVE: Curvature.CONVEX}.get(self, self)

    def join(self, other: "Curvature") -> "Curvature":
        """Curvature of a sum."""
        if self is Curvature.CONST:
            return other
        if other is Curvature.CONST or other is self:
            return self
        if Curvature.UNKNOWN in (self, other):
            return Curvature.UNKNOWN
        if self is Curvature.AFFINE:
            return other
        if other is Curvature.AFFINE:
            return self
        return Curvature.UNKNOWN  # convex + concave

    @property
    def is_concave(self) -> bool:
        return self in (Curvature.CONST, Curvature.AFFINE, Curvature.CONCAVE)

    @property
    def is_convex(self) -> bool:
        return self in (Curvature.CONST, Curvature.AFFINE, Curvature.CONVEX)


@dataclass(frozen=True)
class Scope:
    """What names mean where an expression is written.

    ``constants``: name -> value (a float or a 1-D array);
    ``agents``: agent -> output -> size (0 for a scalar output);
    ``variables``: name -> size of affine variables (the states inside a custom model).
    """

    where: str
    text: str
    constants: Mapping[str, np.ndarray] = field(default_factory=dict)
    agents: Mapping[str, Mapping[str, int]] = field(default_factory=dict)
    variables: Mapping[str, int] = field(default_factory=dict)

    def error(self, node, what: str) -> SpecError:
        start, end = node.span
        return SpecError(Location(self.where, self.text, start, max(end, start + 1)), what)


@dataclass(frozen=True)
class Info:
    shape: int  # 0 = scalar, n >= 1 = vector of n components
    curvature: Curvature
    agents: frozenset[str]


def _shape_name(shape: int) -> str:
    return "a scalar" if shape == 0 else f"a vector of {shape} components"


@singledispatch
def analyse(node: Expr, scope: Scope) -> Info:
    """Check ``node`` against ``scope``; return its shape, curvature and the agents it reads.
    One function per node type (registered below), like every walk over the tree that
    depends on the node's type (printer.to_text, robustness, evaluate)."""
    raise TypeError(f"not an expression node: {type(node).__name__}")


@analyse.register
def _a_num(node: Num, scope: Scope) -> Info:
    return Info(0, Curvature.CONST, frozenset())


@analyse.register
def _a_name(node: Name, scope: Scope) -> Info:
    if node.name in scope.variables:
        return Info(scope.variables[node.name], Curvature.AFFINE, frozenset())
    if node.name in scope.constants:
        value = np.asarray(scope.constants[node.name])
        return Info(value.size if value.ndim else 0, Curvature.CONST, frozenset())
    if node.name in scope.agents:
        outputs = ", ".join(f"{node.name}.{o}" for o in sorted(scope.agents[node.name]))
        raise scope.error(node, f"'{node.name}' is an agent; use one of its outputs: {outputs}")
    known = sorted(scope.constants) + sorted(scope.variables)
    hint = f"; known names: {', '.join(known)}" if known else ""
    raise scope.error(node, f"unknown name '{node.name}'{hint}")


@analyse.register
def _a_agent(node: AgentRef, scope: Scope) -> Info:
    if node.agent not in scope.agents:
        known = ", ".join(sorted(scope.agents)) or "none"
        raise scope.error(node, f"unknown agent '{node.agent}' (declared agents: {known})")
    outputs = scope.agents[node.agent]
    if node.output not in outputs:
        known = ", ".join(sorted(outputs))
        raise scope.error(node, f"agent '{node.agent}' has no output '{node.output}' "
                                f"(its outputs: {known})")
    return Info(outputs[node.output], Curvature.AFFINE, frozenset({node.agent}))


@analyse.register
def _a_index(node: Index, scope: Scope) -> Info:
    base = analyse(node.base, scope)
    if base.shape == 0:
        raise scope.error(node, "only vectors can be indexed; this is a scalar")
    if node.index >= base.shape:
        raise scope.error(node, f"index {node.index} is out of range for "
                                f"{_shape_name(base.shape)} (indices start at 0)")
    return Info(0, base.curvature, base.agents)


@analyse.register
def _a_vector(node: Vector, scope: Scope) -> Info:
    infos = [analyse(item, scope) for item in node.items]
    curv = Curvature.CONST
    for item, info in zip(node.items, infos):
        if info.shape != 0:
            raise scope.error(item, "vector components must be scalars")
        curv = curv.join(info.curvature)
    return Info(len(infos), curv, frozenset().union(*(i.agents for i in infos)))


@analyse.register
def _a_neg(node: Neg, scope: Scope) -> Info:
    inner = analyse(node.operand, scope)
    return Info(inner.shape, inner.curvature.negate(), inner.agents)


def _scaled(info: Info, factor) -> Curvature:
    """Curvature of ``factor * e`` for a constant scalar or vector ``factor``."""
    f = np.asarray(factor, dtype=float)
    if np.all(f == 0):
        return Curvature.CONST
    if np.all(f >= 0):
        return info.curvature
    if np.all(f <= 0):
        return info.curvature.negate()
    # components of both signs: only affine (and constant) expressions stay so
    return info.curvature if info.curvature in (Curvature.CONST, Curvature.AFFINE) \
        else Curvature.UNKNOWN


@analyse.register
def _a_binop(node: BinOp, scope: Scope) -> Info:
    left, right = analyse(node.left, scope), analyse(node.right, scope)
    agents = left.agents | right.agents
    op = node.op
    if op in "+-":
        if left.shape != right.shape:
            raise scope.error(node, f"cannot add {_shape_name(left.shape)} and "
                                    f"{_shape_name(right.shape)}" if op == "+" else
                              f"cannot subtract {_shape_name(right.shape)} from "
                              f"{_shape_name(left.shape)}")
        rc = right.curvature if op == "+" else right.curvature.negate()
        return Info(left.shape, left.curvature.join(rc), agents)
    if op == "*":
        if left.shape and right.shape:
            raise scope.error(node, "'*' needs a scalar on one side; use dot(a, b) for the "
                                    "inner product of two vectors")
        shape = left.shape or right.shape
        if left.curvature is Curvature.CONST:
            return Info(shape, _scaled(right, constant_value(node.left, scope)), agents)
        if right.curvature is Curvature.CONST:
            return Info(shape, _scaled(left, constant_value(node.right, scope)), agents)
        return Info(shape, Curvature.UNKNOWN, agents)
    if op == "/":
        if right.shape:
            raise scope.error(node.right, "the divisor must be a scalar")
        if right.curvature is Curvature.CONST:
            divisor = _const_scalar(node.right, scope)
            if divisor == 0:
                raise scope.error(node.right, "division by zero")
            return Info(left.shape, _scaled(left, 1.0 / divisor), agents)
        return Info(left.shape, Curvature.UNKNOWN, agents)
    # power
    if left.shape or right.shape:
        raise scope.error(node, "'^' takes scalars; use sumsq(v) for the squared norm of a vector")
    if right.curvature is not Curvature.CONST:  # c^x is not constant (and e^x unknown)
        return Info(0, Curvature.UNKNOWN, agents)
    exponent = _const_scalar(node.right, scope)
    if left.curvature is Curvature.CONST:
        return Info(0, Curvature.CONST, agents)
    if exponent == 1:
        return Info(0, left.curvature, agents)
    if exponent == 0:
        return Info(0, Curvature.CONST, agents)
    if left.curvature is Curvature.AFFINE and exponent >= 2 and exponent % 2 == 0:
        return Info(0, Curvature.CONVEX, agents)
    return Info(0, Curvature.UNKNOWN, agents)


@analyse.register
def _a_call(node: Call, scope: Scope) -> Info:
    if node.func not in FUNCTIONS:
        known = ", ".join(sorted(FUNCTIONS))
        raise scope.error(node, f"unknown function '{node.func}' (available: {known})")
    if len(node.args) != FUNCTIONS[node.func]:
        raise scope.error(node, f"{node.func}() takes {FUNCTIONS[node.func]} argument(s), "
                                f"got {len(node.args)}")
    args = [analyse(a, scope) for a in node.args]
    agents = frozenset().union(*(a.agents for a in args))
    f, curv = node.func, [a.curvature for a in args]
    if f in ("norm", "sumsq"):
        if curv[0] is Curvature.CONST:
            return Info(0, Curvature.CONST, agents)
        return Info(0, Curvature.CONVEX if curv[0] is Curvature.AFFINE else Curvature.UNKNOWN,
                    agents)
    if f == "dot":
        if args[0].shape != args[1].shape or args[0].shape == 0:
            raise scope.error(node, "dot() takes two vectors of the same size, got "
                                    f"{_shape_name(args[0].shape)} and {_shape_name(args[1].shape)}")
        if node.args[0] == node.args[1] and curv[0] is Curvature.AFFINE:
            return Info(0, Curvature.CONVEX, agents)  # dot(e, e) = |e|^2
        if Curvature.CONST in curv:
            other = curv[1] if curv[0] is Curvature.CONST else curv[0]
            return Info(0, Curvature.AFFINE if other is Curvature.AFFINE else
                        (Curvature.CONST if other is Curvature.CONST else Curvature.UNKNOWN),
                        agents)
        return Info(0, Curvature.UNKNOWN, agents)
    shape = args[0].shape  # elementwise functions
    c = curv[0]
    if c is Curvature.CONST:
        return Info(shape, Curvature.CONST, agents)
    if f in ("sqrt", "log"):  # concave and nondecreasing
        return Info(shape, Curvature.CONCAVE if c.is_concave else Curvature.UNKNOWN, agents)
    if f == "exp":  # convex and nondecreasing
        return Info(shape, Curvature.CONVEX if c.is_convex else Curvature.UNKNOWN, agents)
    return Info(shape, Curvature.UNKNOWN, agents)  # sin, cos


def constant_value(node: Expr, scope: Scope) -> np.ndarray:
    """The value of a constant expression: a 1-D array of its components (finite)."""
    with np.errstate(all="ignore"):
        value = evaluate(node, NUMPY, lambda n: NUMPY.constant(scope.constants[n.name])).ravel()
    if not np.all(np.isfinite(value)):
        raise scope.error(node, "this constant expression has no finite value "
                                f"({', '.join(str(v) for v in value)})")
    return value



def _const_scalar(node: Expr, scope: Scope) -> float:
    return constant_value(node, scope).item()
