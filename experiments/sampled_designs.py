"""Sampled-data designs of the task row, compared on specs x controller periods (README,
"Sampling").

    python3 experiments/sampled_designs.py            # a few minutes
    python3 experiments/sampled_designs.py --quick    # the test specs only
    python3 experiments/sampled_designs.py formation  # the specs whose name contains this

Designs (tfcbf_gen.control.controller has the maths of the first two):

* ``continuous``: the paper's constraint (CLF) imposed at the samples (spec option
  ``constraint = "continuous"``).
* ``sampled``: the default; the requirement is capped at ``theta w^2 / (dt L |v|^2)`` with
  ``L = |d2H/dx_k2|_F`` (the local Lipschitz constant of the gradient).
* ``directional``: the same cap with the curvature along the QP's direction only,
  ``kappa = -v^T (d2H/dx_k2) v`` (the second-order Taylor model of the one-step condition).
* ``previous``: the paper's row, the QP regularised toward the previous input,
  ``min 1/2 sum q_i u_i^2 + 1/2 r q_i (u_i - u_prev,i)^2`` (= a nominal input
  ``r/(1+r) u_prev`` with weights ``(1+r) q``; r = 10), which adds a state to the step.

Per (spec, dt) delta is resolved once with the default pipeline and shared by the designs.
Columns: worst agent's alternation fraction and longest run (tfcbf_gen.control.chatter), max |du|
after the first 10 % of the horizon, the smallest task robustness over the agents, the
smallest min H after the exact fixed time T of `bounds`, and the largest slack.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from pathlib import Path

import casadi as ca
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from tfcbf_gen.design import analysis
from tfcbf_gen import api
from tfcbf_gen.control import sim  # noqa: E402
from tfcbf_gen.api import build  # noqa: E402
from tfcbf_gen.control.chatter import team_chatter  # noqa: E402
from tfcbf_gen.control.controller import Controller  # noqa: E402
from tfcbf_gen.synthesis.fastfn import Evaluator  # noqa: E402
from tfcbf_gen.report.robustness import robustness  # noqa: E402
from tfcbf_gen.spec.load import load_spec  # noqa: E402

SPECS = [ROOT / "specs" / "paper_example.toml", ROOT / "specs" / "paper_example_04.toml",
         ROOT / "tests" / "specs" / "parked.toml", ROOT / "tests" / "specs" / "formation.toml",
         ROOT / "tests" / "specs" / "chain.toml", ROOT / "tests" / "specs" / "conflict.toml"]
RATES = (0.01, 0.005)
REG = 10.0


class Directional(Controller):
    """The cap with the curvature along v = g d only."""

    def __init__(self, barrier, delta, qp="tiny", dt=None, **kw):
        super().__init__(barrier, delta, qp, dt, **kw)
        ab = barrier
        xs = ca.SX.sym("x", ab.nbar)
        t, mask = ca.SX.sym("t"), ca.SX.sym("mask", ab.p)
        v = ca.SX.sym("v", ab.agent.model.n)
        gk = ab.function(xs, t, mask)[1]
        vhv = ca.dot(ca.gradient(ca.dot(gk, v), xs)[ab.own], v)
        self._dir = Evaluator(ca.Function("dir", [xs, t, mask, v], [vhv]))

    def task_row(self, xbar, t, mask):
        row = super().task_row(xbar, t, mask)  # continuous c in row.c_continuous
        _, g_ = self._dynamics(xbar[self.barrier.own])
        G = np.asarray(g_).reshape(self.m, self.n).T
        d = np.asarray(row.a) / np.asarray(self.q)
        w, v = float(np.dot(row.a, d)), G @ d
        kappa = -float(self._dir(xbar, t, mask, v)[0][0])
        c = row.c_continuous
        if kappa > 0.0:
            c = min(c, 0.5 * w * w / (self.dt * kappa))
        return dataclasses.replace(row, c=c)


class Previous(Controller):
    """The paper's row; the QP pulled toward the previous input."""

    def __init__(self, barrier, delta, qp="tiny", dt=None, **kw):
        super().__init__(barrier, delta, qp, dt, **kw)
        self.sampled = False  # the continuous row
        self.prev = [0.0] * self.m

    def solve(self, row):
        q = [(1.0 + REG) * qi for qi in self.q]
        unom = [REG / (1.0 + REG) * p for p in self.prev]
        sol = self.qp.solve(row.a, row.c, q, self.p, self.lb, self.ub, unom)
        self.prev = list(sol.u)
        return sol


def _continuous(spec):
    agents = tuple(dataclasses.replace(a, tuning=dataclasses.replace(a.tuning,
                                                                      constraint="continuous"))
                   for a in spec.agents)
    return dataclasses.replace(spec, agents=agents)


def run(spec, design_name, delta):
    if design_name == "continuous":
        spec = _continuous(spec)
    design = build(spec, policy="fixed")
    cls = {"directional": Directional, "previous": Previous}.get(design_name)
    if cls is None:
        return design, sim.simulate(design, delta)
    original = sim.Controller
    sim.Controller = cls
    try:
        return design, sim.simulate(design, delta)
    finally:
        sim.Controller = original


def row(path, dt, design_name, delta):
    spec = dataclasses.replace(load_spec(path), dt=dt)
    design, traj = run(spec, design_name, delta)
    ch = team_chatter(traj)
    rob = robustness(spec, traj)
    minh = math.inf
    for ab in design.agents:
        T = analysis.fixed_time_bounds(design, ab, delta[ab.agent.name])["exact"]["T"]
        H = traj.H[ab.agent.name][traj.t >= T]
        H = H[np.isfinite(H)]
        if H.size:
            minh = min(minh, float(H.min()))
    frac = max(c.fraction for c in ch.values())
    run_ = max(c.longest_run for c in ch.values())
    jump = max(c.max_jump for c in ch.values())
    robs = min(r.robustness for r in rob.values())
    sat = sum(r.satisfied for r in rob.values())
    eps = max(float(np.max(e)) for e in traj.eps.values())
    return (f"| {spec.name} | {dt:g} | {design_name} | {100 * frac:.1f} % | {run_} | "
            f"{jump:.3g} | {robs:.3g} ({sat}/{len(rob)}) | {minh:.3g} | {eps:.3g} |")


def main(argv):
    words = [a for a in argv if not a.startswith("--")]
    specs = SPECS[2:] if "--quick" in argv else SPECS
    if words:
        specs = [p for p in specs if any(w in p.stem for w in words)]
    print("| spec | dt | design | alternating periods (worst agent) | longest run | max |du| | "
          "min robustness (agents satisfied) | min H after T | max slack |")
    print("|---|---|---|---|---|---|---|---|---|")
    for path in specs:
        for dt in RATES:
            spec = dataclasses.replace(load_spec(path), dt=dt)
            delta = {k: v.value for k, v in api.deltas(build(spec, policy="fixed")).items()}
            for name in ("continuous", "previous", "directional", "sampled"):
                print(row(path, dt, name, delta), flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
