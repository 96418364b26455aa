r"""Global Lipschitz constants of an expression in some agents' positions.

A barrier that works on an agent's control point ``q`` instead of its position ``p``
(``|p - q| <= o``, :attr:`tfcbf_gen.models.dynamics.Model.offset`) enforces a predicate
on ``q``; what it guarantees on ``p`` follows from a Lipschitz bound.  If ``h`` is
``L_a``-Lipschitz in the position of agent ``a`` (Euclidean norms, the other arguments
held), moving one agent at a time gives

    h(p_1, ..., p_N) >= h(q_1, ..., q_N) - sum_a L_a |p_a - q_a|
                     >= h(q_1, ..., q_N) - sum_a L_a o_a,                       (8.3)

so the predicate tightened by ``m = sum_a L_a o_a`` and holding at the control points
implies the predicate at the positions (docs/method.md §8.3).

:func:`lipschitz` bounds ``L_a`` from the tree, rule by rule; each rule is a fact of
analysis, none is a local estimate:

* a sub-tree that mentions none of the agents: 0;
* ``a.p``: 1 (the identity);
* ``e[i]``, ``-e``, ``norm(e)``, ``sin(e)``, ``cos(e)``: the bound of ``e`` (each is
  1-Lipschitz; the smoothed norm ``sqrt(|e|^2 + s)`` of the barriers too);
* ``[e_0, e_1, ...]``: ``sqrt(sum_i L_i^2)``;  ``e_1 +- e_2``: ``L_1 + L_2``;
* ``c * e``, ``e * c``, ``dot(c, e)``: ``|c|_2 L_e`` with ``c`` constant;  ``e / c``: ``L_e / |c|``.

Anything else that mentions one of the agents (``sumsq``, ``sqrt``, ``exp``, ``log``,
powers, a product of two state-dependent factors) has no global bound; :func:`lipschitz`
returns the node that stops it, and the caller says so at its place.
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from .syntax import AgentRef, BinOp, Call, Expr, Index, Neg, Vector, children

ONE_LIPSCHITZ = ("norm", "sin", "cos")


class Unbounded(Exception):
    """No global Lipschitz bound: ``node`` is where the rules stop."""

    def __init__(self, node, why: str):
        super().__init__(why)
        self.node, self.why = node, why


def mentions(node, agents: frozenset[str]) -> bool:
    if isinstance(node, AgentRef):
        return node.agent in agents
    return any(mentions(c, agents) for c in children(node))


def lipschitz(node: Expr, agents: frozenset[str],
              constant: Callable[[Expr], np.ndarray]) -> dict[str, float]:
    """``{a: L_a}`` for every agent ``a`` of ``agents`` that ``node`` mentions (the
    position ``a.p`` being the argument); :class:`Unbounded` where no rule applies.
    ``constant(e)`` is the value of a sub-tree that mentions no agent at all."""
    if not mentions(node, agents):
        return {}
    if isinstance(node, AgentRef):
        if node.output != "p":
            raise Unbounded(node, f"'{node.agent}.{node.output}' of a look-ahead agent: its "
                                  f"tasks are written on the position {node.agent}.p")
        return {node.agent: 1.0}
    if isinstance(node, (Index, Neg)):
        return lipschitz(children(node)[0], agents, constant)
    if isinstance(node, Vector):
        parts = [lipschitz(e, agents, constant) for e in node.items]
        keys = {k for p in parts for k in p}
        return {k: math.sqrt(sum(p.get(k, 0.0) ** 2 for p in parts)) for k in keys}
    if isinstance(node, Call) and node.func in ONE_LIPSCHITZ:
        return lipschitz(node.args[0], agents, constant)
    if isinstance(node, BinOp) and node.op in "+-":
        return _add(lipschitz(node.left, agents, constant),
                    lipschitz(node.right, agents, constant))
    if isinstance(node, BinOp) and node.op == "*" or isinstance(node, Call) and node.func == "dot":
        left, right = (node.left, node.right) if isinstance(node, BinOp) else node.args
        for c, e in ((left, right), (right, left)):
            if is_constant(c):
                return _scale(lipschitz(e, agents, constant), _norm(constant(c)))
        raise Unbounded(node, "a product of two factors that both depend on states has no "
                              "global Lipschitz bound")
    if isinstance(node, BinOp) and node.op == "/" and is_constant(node.right):
        c = _norm(constant(node.right))
        if c > 0:
            return _scale(lipschitz(node.left, agents, constant), 1.0 / c)
    what = (f"{node.func}(...)" if isinstance(node, Call)
            else f"'{node.op}'" if isinstance(node, BinOp) else type(node).__name__)
    raise Unbounded(node, f"{what} of a look-ahead agent's position has no global Lipschitz "
                          "bound; write the predicate with affine terms, norm(affine) <= c, "
                          "or dot(c, p) <= b")


def is_constant(node) -> bool:
    """Whether ``node`` mentions no agent at all."""
    return not mentions(node, _ALL)


class _Everything(frozenset):
    def __contains__(self, item) -> bool:  # every agent
        return True


_ALL = _Everything()


def _norm(v) -> float:
    return float(np.linalg.norm(np.asarray(v, dtype=float).ravel()))


def _add(a: dict[str, float], b: dict[str, float]) -> dict[str, float]:
    return {k: a.get(k, 0.0) + b.get(k, 0.0) for k in a.keys() | b.keys()}


def _scale(a: dict[str, float], c: float) -> dict[str, float]:
    return {k: v * c for k, v in a.items()}

