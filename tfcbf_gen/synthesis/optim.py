"""Small concave maximisations (sup h_j, max_x H, mode non-emptiness) by IPOPT.

The smoothed norm ``sqrt(|e|^2 + s)`` has curvature ``1/sqrt(s)`` at ``e = 0``, which can
stall IPOPT's exact-Hessian steps; a solve that fails is retried with the L-BFGS Hessian.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from . import interrupt

BASE = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.tol": 1e-10,
        "ipopt.max_iter": 500}


def solvers(nlp: dict, name: str = "maximise"):
    """``hessian -> `` the IPOPT solver of ``nlp`` ("exact" or "limited-memory"), each
    built once, on first use."""
    cache: dict[str, ca.Function] = {}

    def get(hessian: str) -> ca.Function:
        if hessian not in cache:
            cache[hessian] = ca.nlpsol(name, "ipopt", nlp,
                                       dict(BASE, **{"ipopt.hessian_approximation": hessian}))
        return cache[hessian]
    return get


def solve(solver_for, args: dict) -> tuple[dict, bool]:
    """The exact-Hessian solve, then the L-BFGS one if it fails: (IPOPT's result, success).
    A Ctrl-C during a solve is raised after it (CasADi swallows it)."""
    res = None
    for hessian in ("exact", "limited-memory"):
        solver = solver_for(hessian)
        res = solver(**args)
        interrupt.check()
        if solver.stats()["success"]:
            return res, True
    return res, False


def _maximum(res: dict, success: bool):
    value = -float(res["f"])
    if not success and not math.isfinite(value):
        value = math.nan
    return value, np.asarray(res["x"], dtype=float).ravel(), success


def maximise(f: ca.SX, x: ca.SX, lbx, ubx, x0, g: ca.SX | None = None,
             p: ca.SX | None = None, pval=None):
    """max f(x) s.t. lbx <= x <= ubx, g(x) >= 0; returns (value, x*, success)."""
    nlp = {"x": x, "f": -f}
    if g is not None:
        nlp["g"] = g
    if p is not None:
        nlp["p"] = p
    args = {"x0": x0, "lbx": lbx, "ubx": ubx}
    if g is not None:
        args.update(lbg=0, ubg=np.inf)
    if p is not None:
        args["p"] = pval
    return _maximum(*solve(solvers(nlp), args))


class Maximiser:
    """:func:`maximise` for one parametrised problem solved many times: the IPOPT solvers
    (exact Hessian, then L-BFGS on failure) are built once, not per solve."""

    def __init__(self, f: ca.SX, x: ca.SX, p: ca.SX):
        self._solvers = solvers({"x": x, "f": -f, "p": p})

    def __call__(self, lbx, ubx, x0, pval):
        return _maximum(*solve(self._solvers, {"x0": x0, "lbx": lbx, "ubx": ubx, "p": pval}))
