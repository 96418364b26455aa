"""Canonical text of tasks and expressions: ``parse(print(tree)) == tree``.

Parentheses are written exactly where the tree needs them, so printing is the inverse of
parsing (spans aside).  Numbers print as integers when they are integral, otherwise with
``repr`` (the shortest text that reads back as the same double).
"""

from __future__ import annotations

from functools import singledispatch

from .syntax import (AgentRef, Always, BinOp, Call, Eventually, Expr, Index, Interval, Name,
                     Neg, Num, Predicate, Psi, Task, Until, Vector)

_BINARY_PREC = {"+": 1, "-": 1, "*": 2, "/": 2, "^": 4}
_NEG_PREC = 3
_ATOM_PREC = 6


def format_number(value: float) -> str:
    if value == int(value) and abs(value) < 1e15:
        return str(int(value))
    return repr(float(value))


def _prec(node: Expr) -> int:
    if isinstance(node, BinOp):
        return _BINARY_PREC[node.op]
    if isinstance(node, Neg):
        return _NEG_PREC
    if isinstance(node, Num) and node.value < 0:
        return _NEG_PREC
    return _ATOM_PREC


def _wrap(node: Expr, parens: bool) -> str:
    text = to_text(node)
    return f"({text})" if parens else text


@singledispatch
def to_text(node) -> str:
    raise TypeError(f"cannot print {type(node).__name__}")


@to_text.register
def _(node: Num) -> str:
    return format_number(node.value)


@to_text.register
def _(node: Name) -> str:
    return node.name


@to_text.register
def _(node: AgentRef) -> str:
    return f"{node.agent}.{node.output}"


@to_text.register
def _(node: Index) -> str:
    return f"{_wrap(node.base, _prec(node.base) < _ATOM_PREC)}[{node.index}]"


@to_text.register
def _(node: Vector) -> str:
    return "[" + ", ".join(to_text(item) for item in node.items) + "]"


@to_text.register
def _(node: Neg) -> str:
    return "-" + _wrap(node.operand, _prec(node.operand) < _NEG_PREC)


@to_text.register
def _(node: BinOp) -> str:
    p = _BINARY_PREC[node.op]
    if node.op == "^":  # right-associative
        left = _wrap(node.left, _prec(node.left) <= p)
        right = _wrap(node.right, _prec(node.right) < _NEG_PREC)
        return f"{left}^{right}"
    left = _wrap(node.left, _prec(node.left) < p)
    right = _wrap(node.right, _prec(node.right) <= p)
    return f"{left} {node.op} {right}"


@to_text.register
def _(node: Call) -> str:
    return f"{node.func}(" + ", ".join(to_text(a) for a in node.args) + ")"


@to_text.register
def _(node: Predicate) -> str:
    return f"{to_text(node.lhs)} {node.op} {to_text(node.rhs)}"


def psi_text(psi: Psi) -> str:
    return " & ".join(to_text(p) for p in psi)


@to_text.register
def _(node: Interval) -> str:
    return f"[{format_number(node.a)},{format_number(node.b)}]"


@to_text.register
def _(node: Always) -> str:
    return f"G{to_text(node.interval)}({psi_text(node.psi)})"


@to_text.register
def _(node: Eventually) -> str:
    return f"F{to_text(node.interval)}({psi_text(node.psi)})"


@to_text.register
def _(node: Until) -> str:
    return f"({psi_text(node.left)}) U{to_text(node.interval)} ({psi_text(node.right)})"


@to_text.register
def _(node: Task) -> str:
    return " & ".join(to_text(op) for op in node.operators)
