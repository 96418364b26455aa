"""Evaluation of expressions: the tree folded with a backend.

:func:`evaluate` folds the tree with a *backend*: CasADi SX for barriers and dynamics,
numpy arrays (one row per sample) for the robustness monitor.  Names, shapes and curvature
are checked beforehand by :func:`tfcbf_gen.lang.curvature.analyse`.

Nothing is evaluated as Python code: each node type maps to one backend method.
"""

from __future__ import annotations

import operator
from functools import singledispatch
from typing import Callable

import numpy as np

from .syntax import AgentRef, BinOp, Call, Expr, Index, Name, Neg, Num, Vector


class Backend:
    """How each operation is carried out; the tree walk is shared (:func:`evaluate`)."""

    def num(self, v: float): return v
    def vector(self, items): raise NotImplementedError
    def index(self, v, i: int): raise NotImplementedError
    def call(self, name: str, args): raise NotImplementedError


class NumpyBackend(Backend):
    """2-D arrays: one row per sample (or a single row for a constant), one column per
    vector component (a scalar has one column), so that constants, per-sample scalars and
    per-sample vectors broadcast against each other without ambiguity."""

    @staticmethod
    def constant(value) -> np.ndarray:
        """A constant (float or 1-D vector) as a single row."""
        return np.asarray(value, dtype=float).reshape(1, -1)

    @staticmethod
    def samples(columns) -> np.ndarray:
        """Per-sample values, (N,) for a scalar or (N, n) for a vector, as rows."""
        a = np.asarray(columns, dtype=float)
        return a.reshape(a.shape[0], -1)

    def num(self, v):
        return np.full((1, 1), float(v))

    def vector(self, items):
        return np.concatenate(np.broadcast_arrays(*items), axis=1)

    def index(self, v, i):
        return v[:, i:i + 1]

    def call(self, name, args):
        a = args
        if name == "norm":
            return np.sqrt(np.sum(a[0] ** 2, axis=1, keepdims=True))
        if name == "sumsq":
            return np.sum(a[0] ** 2, axis=1, keepdims=True)
        if name == "dot":
            return np.sum(a[0] * a[1], axis=1, keepdims=True)
        return {"sqrt": np.sqrt, "exp": np.exp, "log": np.log, "sin": np.sin,
                "cos": np.cos}[name](a[0])


class CasadiBackend(Backend):
    """CasADi SX column vectors.  ``norm`` is smoothed, ``sqrt(|e|^2 + smoothing)``, so that
    barriers stay C^1 where ``e = 0`` (docs/method.md §1.1); ``smoothing = 0`` gives the plain
    norm."""

    def __init__(self, smoothing: float = 0.0):
        import casadi as ca
        self.ca = ca
        self.smoothing = smoothing

    def num(self, v):
        return self.ca.SX(v)

    def vector(self, items):
        return self.ca.vertcat(*items)

    def index(self, v, i):
        return v[i]

    def call(self, name, args):
        ca = self.ca
        if name == "norm":
            return ca.sqrt(ca.sumsqr(args[0]) + self.smoothing) if self.smoothing else ca.norm_2(args[0])
        if name == "sumsq":
            return ca.sumsqr(args[0])
        if name == "dot":
            return ca.dot(args[0], args[1])
        return {"sqrt": ca.sqrt, "exp": ca.exp, "log": ca.log, "sin": ca.sin,
                "cos": ca.cos}[name](args[0])


NUMPY = NumpyBackend()


@singledispatch
def evaluate(node: Expr, backend: Backend, lookup: Callable[[Expr], object]):
    """Fold ``node`` with ``backend``; ``lookup`` gives the value of a Name or AgentRef."""
    raise TypeError(f"not an expression node: {type(node).__name__}")


@evaluate.register
def _e_num(node: Num, backend: Backend, lookup):
    return backend.num(node.value)


@evaluate.register(Name)
@evaluate.register(AgentRef)
def _e_lookup(node, backend: Backend, lookup):
    return lookup(node)


@evaluate.register
def _e_index(node: Index, backend: Backend, lookup):
    return backend.index(evaluate(node.base, backend, lookup), node.index)


@evaluate.register
def _e_vector(node: Vector, backend: Backend, lookup):
    return backend.vector([evaluate(i, backend, lookup) for i in node.items])


@evaluate.register
def _e_neg(node: Neg, backend: Backend, lookup):
    return -evaluate(node.operand, backend, lookup)


@evaluate.register
def _e_call(node: Call, backend: Backend, lookup):
    return backend.call(node.func, [evaluate(a, backend, lookup) for a in node.args])


_BINOPS = {"+": operator.add, "-": operator.sub, "*": operator.mul, "/": operator.truediv,
           "^": operator.pow}


@evaluate.register
def _e_binop(node: BinOp, backend: Backend, lookup):
    return _BINOPS[node.op](evaluate(node.left, backend, lookup),
                            evaluate(node.right, backend, lookup))

