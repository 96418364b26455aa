"""The model part of an ``[[agents]]`` table: built-in models and custom ``f``/``g``."""

from __future__ import annotations

import re
from typing import Any

import numpy as np

from ..models import dynamics as models
from ..errors import SpecError
from ..lang.curvature import Scope, analyse
from ..models.dynamics import Model
from ..lang.parser import parse_expr
from .formulas import check_constants, check_literals
from .validate import (check_keys, choice, identifier, in_range, integer, number, positive,
                       string, table)


def read_model(a: dict, where: str, constants) -> Model:
    kind = choice(a.get("model", ""), f"{where}.model",
                   ("omnidirectional", "single_integrator", "unicycle", "double_integrator",
                    "custom"))
    params = table(a.get("params", {}), f"{where}.params")
    if kind != "custom":
        for key in ("states", "inputs", "outputs", "f", "g"):
            if key in a:
                raise SpecError(f"{where}.{key}", f"only a 'custom' model takes '{key}'")
        return _builtin(kind, params, f"{where}.params")
    return _custom_model(a, where, params, constants)


def _builtin(kind: str, params: dict, where: str) -> Model:
    expected = models.BUILTIN_PARAMS[kind]
    check_keys(params, where, set(expected))
    defaults = models.BUILTIN_DEFAULTS.get(kind, {})
    values = {}
    for key in expected:
        if key not in params:
            if key in defaults:
                values[key] = defaults[key]
                continue
            needed = [k for k in expected if k not in defaults]
            raise SpecError(f"{where}.{key}", f"missing: the {kind} model needs "
                                              f"{', '.join(needed)}")
        if key == "dim":  # a whole number
            rng = "di_dim" if kind == "double_integrator" else "dim"
            values[key] = float(integer(params[key], rng, f"{where}.{key}"))
        else:
            values[key] = in_range(positive(params[key], f"{where}.{key}"), key,
                                   f"{where}.{key}")
    return models.builtin(kind, values)


def _name_list(v: Any, where: str, what: str) -> tuple[str, ...]:
    if not isinstance(v, list) or not v:
        raise SpecError(where, f"expected a non-empty list of {what} names")
    out = tuple(identifier(s, f"{where}[{i}]", f"{what} name") for i, s in enumerate(v))
    if len(set(out)) != len(out):
        raise SpecError(where, f"{what} names must be distinct")
    return out


def _custom_model(a: dict, where: str, params: dict, constants) -> Model:
    for key in ("states", "inputs", "f", "g"):
        if key not in a:
            raise SpecError(f"{where}.{key}", "missing: a custom model needs states, inputs, f, g")
    states = _name_list(a["states"], f"{where}.states", "state")
    inputs = _name_list(a["inputs"], f"{where}.inputs", "input")
    if set(states) & set(inputs):
        raise SpecError(f"{where}.inputs", "a name is both a state and an input")
    pvals = tuple(sorted((identifier(k, f"{where}.params.{k}", "parameter name"),
                          in_range(number(v, f"{where}.params.{k}"), "number",
                                   f"{where}.params.{k}")) for k, v in params.items()))
    outputs_raw = table(a.get("outputs", {}), f"{where}.outputs")
    outputs = []
    for key in sorted(outputs_raw):
        w = f"{where}.outputs.{key}"
        identifier(key, w, "output name")
        if key == "x":
            raise SpecError(w, "'x' is the whole state; choose another output name")
        v = outputs_raw[key]
        comps = [v] if isinstance(v, str) else v
        if not isinstance(comps, list) or not comps:
            raise SpecError(w, "expected a state name or a list of state names")
        idx = []
        for j, s in enumerate(comps):
            if s not in states:
                raise SpecError(f"{w}[{j}]", f"{s!r} is not a state of this model "
                                             f"(states: {', '.join(states)})")
            idx.append(states.index(s))
        outputs.append((key, tuple(idx)))
    n, m = len(states), len(inputs)
    scope_consts = {k: np.asarray(v, dtype=float) for k, v in constants}
    scope_consts.update({k: np.asarray(v) for k, v in pvals})

    def expression(text: Any, w: str):
        s = string(text, w)
        node = parse_expr(s, w)
        scope = Scope(w, s, constants=scope_consts, variables={x: 0 for x in states})
        check_literals(node, scope)
        try:
            info = analyse(node, scope)
        except SpecError as exc:
            for u in inputs:
                if re.search(rf"\b{re.escape(u)}\b", s):
                    raise SpecError(w, f"'{u}' is an input: the model is control-affine, inputs "
                                       "enter only through g") from None
            raise exc
        if info.shape != 0:
            raise SpecError(w, "each entry of f and g must be a scalar expression")
        check_constants(node, scope)
        return node

    f_raw = a["f"]
    if not isinstance(f_raw, list) or len(f_raw) != n:
        raise SpecError(f"{where}.f", f"expected a list of {n} expressions (one per state)")
    f = tuple(expression(e, f"{where}.f[{i}]") for i, e in enumerate(f_raw))
    g_raw = a["g"]
    if not isinstance(g_raw, list) or len(g_raw) != n:
        raise SpecError(f"{where}.g", f"expected {n} rows (one per state) of {m} expressions")
    g = []
    for i, row in enumerate(g_raw):
        if not isinstance(row, list) or len(row) != m:
            raise SpecError(f"{where}.g[{i}]", f"expected a row of {m} expressions (one per input)")
        g.append(tuple(expression(e, f"{where}.g[{i}][{j}]") for j, e in enumerate(row)))
    return Model("custom", states, inputs, tuple(outputs), pvals, f, tuple(g), tuple(constants))


def check_full_row_rank(model: Model, x0, where: str, rows: tuple[int, ...] = ()) -> None:
    """The paper's Assumption 4 on a custom model, at x0 and on random states: the rows of
    ``g`` of the states the tasks read (``rows``; all states when the tasks read ``x`` or
    every state) have full row rank, so that ``dH/dx g = 0`` only where ``dH/dx = 0`` for
    every barrier built on them.  All of ``g``'s rows when ``rows`` covers the state:
    relative degree one everywhere; a subset: the outputs the tasks use are of relative
    degree one (the other states follow as internal dynamics)."""
    if model.kind != "custom":
        return  # built-ins: g is invertible (omni: det != 0 for R, L > 0) or the identity,
        # or the construction of docs/method.md section 8 gives the control point full reach
    import casadi as ca
    x = ca.SX.sym("x", model.n)
    f, g = model.dynamics(x)
    fn = ca.Function("g", [x], [g])
    every = not rows or len(rows) == model.n
    sel = list(range(model.n)) if every else list(rows)
    rng = np.random.default_rng(0)
    points = [np.asarray(x0)] + [np.asarray(x0) + rng.normal(scale=1.0, size=model.n)
                                 for _ in range(16)]
    for p in points:
        G = np.asarray(fn(p), dtype=float).reshape(model.n, model.m)
        if not np.all(np.isfinite(G)):
            raise SpecError(f"{where}.g", f"g is not finite at x = {p.tolist()}")
        if np.linalg.matrix_rank(G[sel, :]) < len(sel):
            at = "x0" if p is points[0] else f"x = {np.round(p, 3).tolist()}"
            if every:
                raise SpecError(f"{where}.g", f"g does not have full row rank at {at} (the "
                                              f"paper's Assumption 4: dH/dx g = 0 only where "
                                              f"dH/dx = 0); it needs at least as many inputs "
                                              f"as states")
            names = ", ".join(model.states[i] for i in sel)
            zero = not np.any(G[sel, :])
            raise SpecError(f"{where}.g", f"the rows of g of the states the tasks read "
                                          f"({names}) do not have full row rank at {at} (the "
                                          f"paper's Assumption 4 on those outputs: each must "
                                          f"be of relative degree one)"
                                          + ("; the input reaches them only through other "
                                             "states (relative degree two): the built-in "
                                             "unicycle and double_integrator models carry a "
                                             "look-ahead construction for that "
                                             "(docs/method.md section 8)" if zero else ""))
