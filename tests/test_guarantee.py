"""``analysis.guarantee``: the satisfied / least-violation verdict of ``bounds``.

After ``T`` the closed loop keeps ``H >= -level``; with ``b_j >= H`` that gives
``h_j(t*_j) >= gamma_j(t*_j) - level`` at each deadline ``t*_j``.  Satisfaction is guaranteed
iff no deadline comes before ``T`` (a deadline at ``T`` itself is covered) and every
``gamma_j(t*_j) - level >= 0``.  The deadlines' gamma values are recomputed here from the
printed Step-A formula, ``gamma(t) = (gamma_0 - gamma_inf) e^{-l t} + gamma_inf``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tfcbf_gen.design import fixedtime_exact
from tfcbf_gen.design.analysis import fixed_time_bounds, guarantee
from builds import build_fixed
from tfcbf_gen.spec.load import parse_spec

SPEC = """\
name = "verdict"
[time]
horizon = 10.0
dt = 0.01
[defaults]
delta = 0.5
alpha = 4.0
beta = 4.0
[barrier]
r_des = 0.3
gamma_inf_fraction = 0.5
[analysis]
delta_method = "fixed"
domain = { lower = [-4.0, -4.0], upper = [4.0, 4.0] }
[constants]
ga = [1.0, 0.5]
[[agents]]
name = "a"
model = "single_integrator"
params = { dim = 2 }
x0 = [0.0, -1.0]
task = "F[2,4](norm(a.p - ga) <= 1) & G[5,8](norm(a.p) <= 3)"
"""


@pytest.fixture(scope="module")
def ab(tmp_path_factory):
    spec = parse_spec(SPEC, str(tmp_path_factory.mktemp("g") / "verdict.toml"))
    design = build_fixed(spec)
    return design, design.agent("a")


def gamma_at_deadlines(ab) -> list[float]:
    out = []
    for d in ab.terms:
        assert d.family == "exponential"
        g0, gi, l, ts = d.gamma_0, d.gamma_inf, d.decay, d.tstar
        out.append(gi if g0 == gi else (g0 - gi) * math.exp(-l * ts) + gi)
    return out


def test_deadlines_and_gammas_of_the_spec(ab):
    _, a = ab
    assert sorted(d.tstar for d in a.terms) == [3.0, 5.0]  # F: midpoint, G: its start
    # r_des is met at each deadline: gamma(t*) >= r_des (the decay rule of Step A)
    assert min(gamma_at_deadlines(a)) >= 0.3 - 1e-12


def test_a_case_on_each_side_of_the_margin(ab):
    _, a = ab
    worst = min(gamma_at_deadlines(a))
    # exactly at the margin: h_j(t*) >= 0 is still satisfaction (the same float formula
    # as Step A's gamma, so the margin is exactly 0.0)
    at = guarantee(a, 1.0, worst)
    assert at["worst_margin"] == 0.0 and at["satisfaction_guaranteed"] is True
    below = guarantee(a, 1.0, worst - 0.05)
    assert below["satisfaction_guaranteed"] is True
    assert below["worst_margin"] == pytest.approx(0.05, abs=1e-12)
    above = guarantee(a, 1.0, math.nextafter(worst, math.inf))
    assert above["satisfaction_guaranteed"] is False and above["worst_margin"] < 0
    assert above["deadlines_before_T"] == []
    assert guarantee(a, 1.0, worst + 0.05)["worst_margin"] == pytest.approx(-0.05, abs=1e-12)


def test_a_deadline_before_T_removes_the_guarantee(ab):
    _, a = ab
    first = min(d.tstar for d in a.terms)
    ok = guarantee(a, first, -10.0)  # T at the deadline: covered
    assert ok["deadlines_before_T"] == [] and ok["satisfaction_guaranteed"] is True
    assert ok["first_deadline"] == first and ok["T"] == first
    late = guarantee(a, math.nextafter(first, math.inf), -10.0)
    assert len(late["deadlines_before_T"]) == 1 and late["satisfaction_guaranteed"] is False
    assert late["worst_margin"] > 0  # the margins alone would have guaranteed it
    both = guarantee(a, 6.0, -10.0)
    assert len(both["deadlines_before_T"]) == 2 and both["satisfaction_guaranteed"] is False


def test_bounds_report_the_verdict_of_their_own_T_and_level(ab):
    design, a = ab
    b = fixed_time_bounds(design, a, 0.5)
    # the deadlines are compared with the comparison time from the actual V(0) = -H(x0, 0)
    t = a.agent.tuning
    x0bar = np.concatenate([np.asarray(design.spec.agent(n).x0) for n in a.neighbours])
    V0 = max(0.0, -a.evaluate(x0bar, 0.0)[0])
    T0 = fixedtime_exact.time_to_reach(t.alpha, t.beta, t.mu, 0.5, V0, b["exact"]["target"])
    assert b["guarantee"] == guarantee(a, b["exact"]["T"], b["exact"]["target"],
                                       min(T0, b["exact"]["T"]))
    assert b["guarantee"]["T_from_x0"] <= b["guarantee"]["T"]
    # delta 0.5 with alpha = beta = 4: level 1.1 V* < 0.3 = r_des and T < 3 s -> guaranteed
    assert b["exact"]["target"] < 0.3 and b["exact"]["T"] < 3.0
    assert b["guarantee"]["satisfaction_guaranteed"] is True
    # a larger delta raises the level above r_des: only least violation
    b2 = fixed_time_bounds(design, a, 8.0)
    assert b2["exact"]["target"] > 0.3 + 1e-3
    assert b2["guarantee"]["satisfaction_guaranteed"] is False
