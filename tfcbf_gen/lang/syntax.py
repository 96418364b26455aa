"""The abstract syntax of tasks and expressions: one immutable tree, many consumers.

The task language is the paper's STL fragment (Section II-D, "Problem formulation"):

    psi ::= nu | psi' & psi''                              (conjunction of predicates)
    phi ::= G[a,b] psi | F[a,b] psi | psi' U[a,b] psi'' | phi' & phi''

A predicate ``nu`` is ``expr <= expr`` or ``expr >= expr``.  The barrier builder, the
robustness monitor and the printer all read this tree; none of them mutates it.

Every node carries its source span (``span``), excluded from equality, so that a printed
and re-parsed tree compares equal to the original.
"""

from __future__ import annotations

from dataclasses import dataclass, field

Span = tuple[int, int]
NO_SPAN: Span = (0, 0)


def _span() -> Span:
    return field(default=NO_SPAN, compare=False, repr=False)  # type: ignore[return-value]


# --------------------------------------------------------------------------- expressions


@dataclass(frozen=True)
class Num:
    value: float
    span: Span = _span()


@dataclass(frozen=True)
class Name:
    """A name from ``[constants]`` (or, inside a custom model, a state or parameter)."""

    name: str
    span: Span = _span()


@dataclass(frozen=True)
class AgentRef:
    """``agent.output``: a named output of an agent (``r1.p``); ``agent.x`` is the state."""

    agent: str
    output: str
    span: Span = _span()


@dataclass(frozen=True)
class Index:
    """``base[i]``: one component of a vector, 0-based."""

    base: "Expr"
    index: int
    span: Span = _span()


@dataclass(frozen=True)
class Vector:
    """``[e0, e1, ...]``: a column vector of scalars."""

    items: tuple["Expr", ...]
    span: Span = _span()


@dataclass(frozen=True)
class Neg:
    operand: "Expr"
    span: Span = _span()


@dataclass(frozen=True)
class BinOp:
    op: str  # one of + - * / ^
    left: "Expr"
    right: "Expr"
    span: Span = _span()


@dataclass(frozen=True)
class Call:
    func: str
    args: tuple["Expr", ...]
    span: Span = _span()


Expr = Num | Name | AgentRef | Index | Vector | Neg | BinOp | Call

# ------------------------------------------------------------------------------ formulas


@dataclass(frozen=True)
class Predicate:
    """``lhs <= rhs`` or ``lhs >= rhs``; its predicate function is ``h = rhs - lhs`` or
    ``h = lhs - rhs`` respectively, true iff ``h >= 0``."""

    lhs: Expr
    op: str  # "<=" or ">="
    rhs: Expr
    span: Span = _span()


Psi = tuple[Predicate, ...]  # a conjunction of predicates (psi in the fragment)


@dataclass(frozen=True)
class Interval:
    a: float
    b: float
    span: Span = _span()


@dataclass(frozen=True)
class Always:
    interval: Interval
    psi: Psi
    span: Span = _span()


@dataclass(frozen=True)
class Eventually:
    interval: Interval
    psi: Psi
    span: Span = _span()


@dataclass(frozen=True)
class Until:
    """``(left) U[a,b] (right)``."""

    left: Psi
    interval: Interval
    right: Psi
    span: Span = _span()


Operator = Always | Eventually | Until


@dataclass(frozen=True)
class Task:
    """``phi = op_1 & op_2 & ...``: a conjunction of temporal operators."""

    operators: tuple[Operator, ...]
    span: Span = _span()


def children(node) -> tuple:
    """The direct sub-trees of any node (formulas and expressions), in source order."""
    if isinstance(node, Task):
        return node.operators
    if isinstance(node, (Always, Eventually)):
        return node.psi
    if isinstance(node, Until):
        return node.left + node.right
    if isinstance(node, Predicate):
        return (node.lhs, node.rhs)
    if isinstance(node, Index):
        return (node.base,)
    if isinstance(node, Neg):
        return (node.operand,)
    if isinstance(node, BinOp):
        return (node.left, node.right)
    if isinstance(node, Call):
        return node.args
    if isinstance(node, Vector):
        return node.items
    return ()


# Functions an expression may call, with their number of arguments.
FUNCTIONS: dict[str, int] = {
    "norm": 1,
    "sumsq": 1,
    "dot": 2,
    "sqrt": 1,
    "exp": 1,
    "log": 1,
    "sin": 1,
    "cos": 1,
}

# Words that may not name an agent, a constant, a state or an output.
RESERVED: frozenset[str] = frozenset(FUNCTIONS) | {"G", "F", "U", "t", "and", "or", "not",
                                                   "true", "false", "inf", "nan"}
