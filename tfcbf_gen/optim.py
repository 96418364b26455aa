"""Small concave maximisations (sup h_j, max_x H, mode non-emptiness) by IPOPT.

The smoothed norm ``sqrt(|e|^2 + s)`` has curvature ``1/sqrt(s)`` at ``e = 0``, which can
stall IPOPT's exact-Hessian steps; a solve that fails is retried with the L-BFGS Hessian.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from . import interrupt

_BASE = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.tol": 1e-10,
         "ipopt.max_iter": 500}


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
    res = None
    for hessian in ("exact", "limited-memory"):
        solver = ca.nlpsol("maximise", "ipopt", nlp,
                           dict(_BASE, **{"ipopt.hessian_approximation": hessian}))
        res = solver(**args)
        interrupt.check()  # CasADi swallows a Ctrl-C during the solve
        if solver.stats()["success"]:
            return -float(res["f"]), np.asarray(res["x"], dtype=float).ravel(), True
    value = -float(res["f"])
    return (value if math.isfinite(value) else math.nan,
            np.asarray(res["x"], dtype=float).ravel(), False)


class Maximiser:
    """:func:`maximise` for one parametrised problem solved many times: the IPOPT solvers
    (exact Hessian, then L-BFGS on failure) are built once, not per solve."""

    def __init__(self, f: ca.SX, x: ca.SX, p: ca.SX):
        self._nlp = {"x": x, "f": -f, "p": p}
        self._solvers: dict[str, ca.Function] = {}

    def _solver(self, hessian: str) -> ca.Function:
        if hessian not in self._solvers:
            self._solvers[hessian] = ca.nlpsol(
                "maximise", "ipopt", self._nlp,
                dict(_BASE, **{"ipopt.hessian_approximation": hessian}))
        return self._solvers[hessian]

    def __call__(self, lbx, ubx, x0, pval):
        res = None
        for hessian in ("exact", "limited-memory"):
            solver = self._solver(hessian)
            res = solver(x0=x0, lbx=lbx, ubx=ubx, p=pval)
            if solver.stats()["success"]:
                return -float(res["f"]), np.asarray(res["x"], dtype=float).ravel(), True
        value = -float(res["f"])
        return (value if math.isfinite(value) else math.nan,
                np.asarray(res["x"], dtype=float).ravel(), False)
