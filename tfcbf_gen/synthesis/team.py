r"""Team-level conflicts: can the tasks of all agents hold together, on all agents' states?

Each agent checks its own barrier in its own ``xbar_k`` (non-emptiness, :mod:`tfcbf_gen.design.analysis`);
two agents whose tasks contradict each other through a shared neighbour pass those checks.
Here the lowered terms of *every* agent are checked jointly.  At an instant ``tau`` the
terms that must hold are

    G-kind (always) terms with  t*_j <= tau <= s_j,     F-kind (eventually) terms with t*_j = tau,

and the required set only grows at the deadlines t*_j, so checking tau in {t*_j} covers
every instant.  For each such tau, and for each group of agents linked by their tasks, one
concave program (the predicates h_j are concave, the paper's Assumption 2)

    z*(tau) = max_{x, z}  z    s.t.  h_j(x) >= z  (j required at tau),   x in the domain box

is solved by IPOPT.  ``z* < 0`` means no state of the team satisfies the required
predicates together at ``tau``: a conflict, short by ``-z*``.  Its terms are those with a
positive multiplier (the active constraints that hold the optimum down).  If the program
with *all* terms is feasible, every subset is, and one solve settles the group.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from . import optim
from .prepare import PreparedAgent, domain_box, stacked_symbols
from ..lang.expr import CasadiBackend, evaluate
from ..spec.types import Spec

# The smoothed norm sqrt(|e|^2 + s) is nearly a kink at e = 0 for the predicates' own
# s = 1e-9, and IPOPT fails on max z s.t. h_j >= z when the optimum sits there (a disc's
# centre).  These programs use SMOOTHING = 1e-4 instead: each norm grows by at most
# sqrt(SMOOTHING) = 0.01, so h_j moves down by at most 0.01 per norm, z* is under-estimated
# by at most that, and a conflict is claimed only when z* < -TOLERANCE.
SMOOTHING = 1e-4
TOLERANCE = 0.01


@dataclass(frozen=True)
class Conflict:
    agents: tuple[str, ...]
    terms: tuple[str, ...]  # "agent: predicate"
    time: float  # the first instant from which the terms cannot hold together
    shortfall: float  # -z*: how much the most violated predicate misses at best

    @property
    def message(self) -> str:
        return (f"the tasks of {', '.join(self.agents)} cannot hold together from t = "
                f"{self.time:g}: {'; '.join(self.terms)} (at best short by "
                f"{self.shortfall:.4g})")

    def as_json(self) -> dict:
        return {"agents": list(self.agents), "terms": list(self.terms), "time": self.time,
                "shortfall": self.shortfall, "message": self.message}


def _groups(spec: Spec) -> list[tuple[str, ...]]:
    """Agents linked by their tasks (connected components of the V_k relation)."""
    parent = {a.name: a.name for a in spec.agents}

    def root(n: str) -> str:
        while parent[n] != n:
            parent[n] = parent[parent[n]]
            n = parent[n]
        return n

    for a in spec.agents:
        for n in a.neighbours:
            parent[root(n)] = root(a.name)
    groups: dict[str, list[str]] = {}
    for a in spec.agents:
        groups.setdefault(root(a.name), []).append(a.name)
    return [tuple(g) for g in groups.values()]


def required(kind: str, tstar: float, off: float, tau: float) -> bool:
    if kind == "always":
        return tstar <= tau <= off
    return tstar == tau


def epigraph(h: ca.SX, xs: ca.SX, lo, hi, z_max: float) -> tuple[float, np.ndarray, np.ndarray]:
    """``max z s.t. h_j(x) >= z, lo <= x <= hi``: (min_j h_j at the point found, the point,
    the multipliers).  ``z`` is boxed in ``[z_min, z_max]`` (``z_max >= max z``, e.g. the least
    sup h_j; ``z_min = min(-1e6, z_max - 1)``, below it even for a predicate that can never
    hold): unbounded, IPOPT's exact-Hessian steps can run z off to infinity."""
    z = ca.SX.sym("z")
    finite = np.isfinite(lo) & np.isfinite(hi)
    x0 = np.zeros(len(lo))
    x0[finite] = 0.5 * (lo[finite] + hi[finite])
    res, _ = optim.solve(optim.solvers({"x": ca.vertcat(xs, z), "f": -z, "g": h - z}, "team"),
                         {"x0": np.append(x0, min(0.0, z_max)), "lbx": np.append(lo, min(-1e6, z_max - 1.0)),
                          "ubx": np.append(hi, z_max), "lbg": 0.0, "ubg": np.inf})
    x = np.asarray(res["x"], dtype=float).ravel()[:-1]
    z_at = float(np.min(np.asarray(ca.Function("h", [xs], [h])(x), dtype=float)))
    return z_at, x, -np.asarray(res["lam_g"], dtype=float).ravel()


def smooth_predicates(spec: Spec, prep: PreparedAgent) -> tuple[ca.SX, tuple]:
    """The predicate functions of ``prep`` with SMOOTHING, on fresh symbols of its xbar."""
    xs, _, lookup = stacked_symbols(spec, prep.names)
    return xs, tuple(evaluate(e, CasadiBackend(SMOOTHING), lookup) for e in prep.exprs)


def conflicts(spec: Spec, preps: dict[str, PreparedAgent]) -> tuple[Conflict, ...]:
    """Every team-level conflict of ``spec`` (empty when the tasks can hold together)."""
    found: list[Conflict] = []
    for group in _groups(spec):
        xs, _, lookup = stacked_symbols(spec, group)
        lo, hi = domain_box(spec, group)
        rows = []  # (agent, text, kind, t*, s, h, sup h)
        for name in group:
            prep = preps[name]
            backend = CasadiBackend(SMOOTHING)
            for term, e, r in zip(prep.terms, prep.exprs, prep.r):
                rows.append((name, term.text, term.kind, term.tstar, term.deactivation,
                             evaluate(e, backend, lookup), r))
        z_all, _, _ = epigraph(ca.vertcat(*[r[5] for r in rows]), xs, lo, hi,
                               min(r[6] for r in rows))
        if z_all >= -TOLERANCE:
            continue
        last: tuple | None = None
        for tau in sorted({r[3] for r in rows}):
            req = [r for r in rows if required(r[2], r[3], r[4], tau)]
            z, _, lam = epigraph(ca.vertcat(*[r[5] for r in req]), xs, lo, hi,
                                 min(r[6] for r in req))
            if z >= -TOLERANCE:
                last = None
                continue
            active = [r for r, m in zip(req, lam) if m > 1e-6 * max(1.0, float(lam.max()))]
            key = tuple((r[0], r[1]) for r in active)
            if key == last:
                continue
            last = key
            found.append(Conflict(tuple(dict.fromkeys(r[0] for r in active)),
                                  tuple(f"{r[0]}: {r[1]}" for r in active), float(tau), -z))
    return tuple(found)


def joint_room(spec: Spec, prep: PreparedAgent, r_des: list[float]):
    """Rule 1: (M, hhat_j, where).  At every deadline tau in {t*_j} the terms that must hold
    (always-terms with t*_j <= tau <= s_j, eventually-terms with t*_j = tau; see
    :func:`required`) give ``R(tau) = max_x min_j (h_j(x) - r_des_j)``; ``M`` is the least
    ``R`` and ``hhat_j`` the least ``h_j`` at the maximisers of the instants that need ``j``.
    The programs use the predicates smoothed with SMOOTHING; the values are
    the true ``h_j`` at the maximiser found (a feasible point, so ``R`` is not overstated)."""
    xs, hs = smooth_predicates(spec, prep)
    M, hhat, where = math.inf, [math.inf] * len(prep.terms), ""
    for tau in sorted({t.tstar for t in prep.terms}):
        act = [j for j, t in enumerate(prep.terms)
               if required(t.kind, t.tstar, t.deactivation, tau)]
        g = ca.vertcat(*[hs[j] - r_des[j] for j in act])
        _, xo, _ = epigraph(g, xs, prep.lower, prep.upper,
                            min(prep.r[j] - r_des[j] for j in act))
        hv = np.asarray(prep.h_function(xo), dtype=float).ravel()
        value = min(float(hv[j]) - r_des[j] for j in act)
        for j in act:
            hhat[j] = min(hhat[j], float(hv[j]))
        if value < M:
            M, where = value, f"at t = {tau:g}"
    return M, hhat, where
