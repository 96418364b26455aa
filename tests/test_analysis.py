"""tfcbf_gen.design.analysis: delta estimates, round_up, fixed-time bounds, rho and non-emptiness.

Expected values are derived independently: gradient norms of the predicates by hand
(sqrt(2) for ||p_i - p_j + c||, 1 for ||p_i - c||, |w| for w . x <= c), a reference
round-up in exact decimal arithmetic, the paper's closed forms recomputed from the formulas
of Lemma 1 / Proposition 1, and trajectory gradients re-evaluated from the simulated states.
"""

from __future__ import annotations

import dataclasses
import math
import time
from decimal import ROUND_CEILING, Decimal
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tfcbf_gen.design import analysis
from tfcbf_gen.control.closed_loop import delta_trajectory, resolve_deltas
from tfcbf_gen.design.analysis import (delta_analytic, delta_sampled, fixed_time_bounds,
                                       nonempty, rho_condition, round_up)
from builds import build_fixed
from tfcbf_gen.control.chatter import team_chatter
from tfcbf_gen.control.sim import simulate
from tfcbf_gen.spec.load import load_spec, parse_spec
from tfcbf_gen.control import closed_loop

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "specs" / "paper_example.toml"
PAPER_04 = ROOT / "specs" / "paper_example_04.toml"


def spec_text(task_a: str, task_b: str = "F[1,4](norm(b.p - [-1, 0]) <= 1)", *,
              c_tilde=1.0, gradient="full", form="norm", horizon=6.0, extra_defaults="",
              extra_barrier="", method="trajectory", xa=(2.0, 2.0), xb=(-2.0, -1.0),
              u_max=None) -> str:
    umax = f"u_max = {u_max}" if u_max is not None else ""
    return f"""
name = "an"
[time]
horizon = {horizon}
dt = 0.01
[defaults]
c_tilde = {c_tilde}
{extra_defaults}
[barrier]
predicate_form = "{form}"
{extra_barrier}
[analysis]
delta_method = "{method}"
delta_gradient = "{gradient}"
[[agents]]
name = "a"
model = "single_integrator"
params = {{ dim = 2 }}
x0 = [{xa[0]}, {xa[1]}]
{umax}
task = "{task_a}"
[[agents]]
name = "b"
model = "single_integrator"
params = {{ dim = 2 }}
x0 = [{xb[0]}, {xb[1]}]
{umax}
task = "{task_b}"
"""


def design(*args, **kw):
    return build_fixed(parse_spec(spec_text(*args, **kw)))


def ref_round_up(x: float, digits: int = 4) -> float:
    """Smallest decimal with ``digits`` significant digits whose double is >= x.

    Exact decimal arithmetic on the binary value of x gives the ceiling ``d``; the decimal
    one unit below can still round to a double >= x (x = 1.1 is 1.1000000000000000888 in
    binary, and float("1.1") == x), so it is taken when it does."""
    d = Decimal(x)  # the exact binary value
    e = d.adjusted() - (digits - 1)
    q = Decimal(1).scaleb(e)
    up = (d / q).to_integral_value(rounding=ROUND_CEILING) * q
    below = up - q
    return float(below) if below > 0 and float(below) >= x else float(up)


# ------------------------------------------------------------------------------ round_up


@given(st.floats(min_value=1e-300, max_value=1e300, allow_nan=False, allow_infinity=False))
@settings(max_examples=400, deadline=None)
def test_round_up_properties(x):
    r = round_up(x)
    assert r >= x
    # at most four significant digits
    digits = Decimal(repr(r)).normalize().as_tuple().digits
    assert len(digits) <= 4
    assert round_up(r) == r  # idempotent
    assert r == ref_round_up(x)  # and the smallest such number


@pytest.mark.parametrize("x,expected", [(math.sqrt(2), 1.415), (1.0, 1.0), (0.97405, 0.9741),
                                        (1.00001, 1.001), (9.99951, 10.0), (12345.1, 12350.0),
                                        (0.98994949, 0.99)])
def test_round_up_examples(x, expected):
    assert round_up(x) == expected


def test_round_up_leaves_non_positive_and_non_finite_alone():
    assert round_up(0.0) == 0.0 and round_up(-2.5) == -2.5 and round_up(math.inf) == math.inf


# ------------------------------------------------------------------------ delta analytic


def test_analytic_delta_pairwise_norms_is_sqrt2_ctilde():
    """d/dxbar (c - ||p_a - p_b + g||) = (u, -u) with |u| = 1: norm sqrt(2)."""
    d = build_fixed(load_spec(PAPER))  # every agent has pairwise terms
    for ab in d.agents:
        assert delta_analytic(d, ab).value == 1.415
    for ct in (1.0, 0.7, 2.5):
        d = design("G[1,5](norm(a.p - b.p) <= 2)", c_tilde=ct)
        assert delta_analytic(d, d.agent("a")).value == ref_round_up(ct * math.sqrt(2))
    assert delta_analytic(d, d.agent("a")).value == 3.536  # 2.5 sqrt 2 = 3.5355...


def test_analytic_delta_single_agent_terms_is_ctilde():
    for ct in (1.0, 0.5, 3.0):
        d = design("G[1,5](norm(a.p - [1, 2]) <= 2) & F[2,5](norm(a.p) <= 1)", c_tilde=ct)
        assert delta_analytic(d, d.agent("a")).value == ct
        assert delta_analytic(d, d.agent("b")).value == ct


def test_analytic_delta_neighbour_block_is_one_for_pairwise_terms():
    d = design("G[1,5](norm(a.p - b.p) <= 2)", gradient="neighbours")
    assert delta_analytic(d, d.agent("a")).value == 1.0
    # a single-agent term has no neighbour block at all
    d = design("G[1,5](norm(a.p - [1, 2]) <= 2)", gradient="neighbours")
    assert delta_analytic(d, d.agent("a")).value == 0.0
    # mixed: the pairwise term dominates
    d = design("G[1,5](norm(a.p - b.p) <= 2) & F[2,5](norm(a.p) <= 1)", gradient="neighbours",
               c_tilde=0.3)
    assert delta_analytic(d, d.agent("a")).value == 0.3


def test_analytic_delta_affine_predicates_is_the_gradient_norm():
    d = design("G[1,5](a.p[0] + 2 * a.p[1] <= 3)")
    assert delta_analytic(d, d.agent("a")).value == ref_round_up(math.sqrt(5))  # 2.237
    d = design("G[1,5](3 * a.p[0] - 4 * b.p[1] >= -1)", c_tilde=2.0)
    assert delta_analytic(d, d.agent("a")).value == 10.0  # 2 * |(3, -4)|
    d = design("G[1,5](3 * a.p[0] - 4 * b.p[1] >= -1)", gradient="neighbours")
    assert delta_analytic(d, d.agent("a")).value == 4.0


def test_analytic_delta_is_unavailable_for_squared_predicates():
    d = design("G[1,5](norm(a.p - b.p) <= 2)", form="squared")
    est = delta_analytic(d, d.agent("a"))
    assert est.value is None and "no a-priori" in est.note


# ------------------------------------------------------------------------ delta sampled


@pytest.mark.parametrize("path", [PAPER, "small"])
def test_sampled_delta_is_below_the_analytic_bound(path):
    d = build_fixed(load_spec(path)) if path != "small" else design(
        "G[1,5](norm(a.p - b.p) <= 2) & F[2,5](norm(a.p - [1, 1]) <= 1)")
    for ab in d.agents:
        s, a = delta_sampled(d, ab).value, delta_analytic(d, ab).value
        assert 0.0 < s <= a, (ab.agent.name, s, a)


def test_sampled_delta_exists_for_squared_predicates():
    """|dH/dxbar| <= max_j |dh_j| = 2 sqrt(2) |p_a - p_b| <= 2 sqrt 2 * 12 sqrt 2 = 48 on
    the [-6, 6]^2 box: the sample maximum must be positive and below that."""
    d = design("G[1,5](norm(a.p - b.p) <= 2)", form="squared")
    s = delta_sampled(d, d.agent("a")).value
    assert 0.0 < s <= 48.0


# --------------------------------------------------------------------- delta trajectory


def _max_grad_from_states(d, traj, ab):
    """C~ max_t |dH/dxbar| re-evaluated from the simulated states (not traj.grad_norm)."""
    cols = np.arange(ab.nbar)
    if d.spec.analysis.delta_gradient == "neighbours":
        cols = np.setdiff1d(cols, np.arange(ab.own.start, ab.own.stop))
    X = np.hstack([traj.x[n] for n in ab.neighbours])
    worst = 0.0
    for i, t in enumerate(traj.t):
        mask = ab.mask(float(t))
        if not mask.any():
            continue
        g = np.asarray(ab.function(X[i], float(t), mask)[2], dtype=float).ravel()[cols]
        worst = max(worst, float(np.linalg.norm(g)))
    return ab.agent.tuning.c_tilde * worst


def _fixed_point(d):
    est, traj, it = delta_trajectory(d)
    deltas = {k: v.value for k, v in est.items()}
    again = simulate(d, deltas)
    for ab in d.agents:
        name = ab.agent.name
        assert round_up(_max_grad_from_states(d, again, ab)) == deltas[name], (
            name, deltas[name], _max_grad_from_states(d, again, ab))
    return est, it


def test_trajectory_delta_is_a_fixed_point_small():
    d = design("G[1,3](norm(a.p - b.p) <= 2) & F[2,3](norm(a.p - [1, 1]) <= 1)",
               task_b="F[1,3](norm(b.p - [-1, 0]) <= 1)", horizon=3.0, u_max=3.0)
    est, it = _fixed_point(d)
    assert all("fixed point" in e.note for e in est.values())
    # the full gradient of a pairwise norm term is sqrt 2 at most (a bound, not reached
    # exactly since b has a single-agent term only: its delta is 1 at most)
    assert 0 < est["a"].value <= 1.415 and 0 < est["b"].value <= 1.0


def test_trajectory_delta_neighbour_block_fixed_point():
    d = design("G[1,3](norm(a.p - b.p) <= 2) & F[2,3](norm(a.p - [1, 1]) <= 1)",
               task_b="F[1,3](norm(b.p - [-1, 0]) <= 1)", horizon=3.0, gradient="neighbours",
               u_max=3.0)
    est, _ = _fixed_point(d)
    assert 0 < est["a"].value <= 1.0


@pytest.mark.slow
def test_trajectory_delta_is_a_fixed_point_paper():
    t0 = time.perf_counter()
    d = build_fixed(load_spec(PAPER))
    est, _ = _fixed_point(d)
    for e in est.values():  # between the neighbour-block bound 1 and the full bound sqrt 2
        assert 0.9 <= e.value <= 1.415
    assert time.perf_counter() - t0 < 60


def test_resolve_deltas_methods():
    text = spec_text("G[1,5](norm(a.p - b.p) <= 2)", method="analytic")
    d = build_fixed(parse_spec(text))
    out = resolve_deltas(d)
    assert {k: v.value for k, v in out.items()} == {"a": 1.415, "b": 1.0}
    d = build_fixed(parse_spec(spec_text("G[1,5](norm(a.p - b.p) <= 2)", method="analytic",
                                   form="squared")))
    with pytest.raises(Exception, match="sampled"):
        resolve_deltas(d)
    d = build_fixed(parse_spec(spec_text("G[1,5](norm(a.p - b.p) <= 2)", method="analytic",
                                   extra_defaults="delta = 0.25")))
    assert {k: (v.method, v.value) for k, v in resolve_deltas(d).items()} == {
        "a": ("fixed", 0.25), "b": ("fixed", 0.25)}


# ------------------------------------------------------------------ fixed-time bounds


def test_fixed_time_bounds_paper_case_alpha_beta_1():
    """delta = 0.9741 < 2 sqrt(ab) = 2: eps_max = delta / (2 sqrt(ab)) = 0.48705 and
    T = mu/(a1 k1) (pi/2 - atan k2), k1 = sqrt((4 a1 a2 - a3^2)/(4 a1^2)),
    k2 = -a3/sqrt(4 a1 a2 - a3^2) (Lemma 1, third branch)."""
    d = build_fixed(load_spec(PAPER))
    delta, mu = 0.9741, 4.0
    k1 = math.sqrt((4 - delta**2) / 4)
    k2 = -delta / math.sqrt(4 - delta**2)
    T = mu / k1 * (math.pi / 2 - math.atan(k2))
    for ab in d.agents:
        b = fixed_time_bounds(d, ab, delta)
        assert b["paper"]["branch"] == "delta<2sqrt(ab)"
        assert b["paper"]["eps_max"] == pytest.approx(0.48705, rel=1e-12)
        assert b["paper"]["T"] == pytest.approx(T, rel=1e-12)
        assert round(b["paper"]["T"], 3) == 9.524  # docs/method.md §5.1
        _check_exact(b, 1.0, 1.0, mu, delta, d.spec.analysis.target_factor)
        assert round(b["exact"]["V_star"], 4) == 0.4789  # docs/method.md §5.1 (tighter than 0.487)
        assert "paper_corrected" not in b


def test_fixed_time_bounds_paper_case_alpha_beta_04():
    """delta = 0.9713 > 2 sqrt(ab) = 0.8: eps_max = r2^mu, r2 the larger root of
    0.4 s^2 - 0.9713 s + 0.4 (Proposition 1), = 13.106; V* = 1.2127 (docs/method.md §5.1)."""
    d = build_fixed(load_spec(PAPER_04))
    delta, mu = 0.9713, 4.0
    r2 = (delta + math.sqrt(delta**2 - 4 * 0.4 * 0.4)) / (2 * 0.4)
    for ab in d.agents:
        b = fixed_time_bounds(d, ab, delta)
        assert b["paper"]["branch"] == "delta>2sqrt(ab)"
        assert b["paper"]["eps_max"] == pytest.approx(r2**mu, rel=1e-12)
        assert round(b["paper"]["eps_max"], 3) == 13.106
        _check_exact(b, 0.4, 0.4, mu, delta, d.spec.analysis.target_factor)
        assert round(b["exact"]["V_star"], 4) == 1.2127
        corr = b["paper_corrected"]
        s1 = max(1.0, corr["k"] * r2)
        assert corr["eps_max"] == pytest.approx(s1**mu, rel=1e-12)


def _check_exact(b, alpha, beta, mu, delta, factor):
    """V* solves alpha V^b1 + beta V^b2 = delta; target = factor V*; T by quadrature."""
    from scipy.integrate import quad
    V = b["exact"]["V_star"]
    b1, b2 = 1 + 1 / mu, 1 - 1 / mu
    assert alpha * V**b1 + beta * V**b2 == pytest.approx(delta, rel=1e-12)
    Vt = b["exact"]["target"]
    assert Vt == pytest.approx(factor * V, rel=1e-14)
    # T = int_{Vt}^inf dV / f(V); substitute V = Vt / w^mu (w in (0, 1]) to get a finite range
    f = lambda v: alpha * v**b1 + beta * v**b2 - delta  # noqa: E731
    T, _ = quad(lambda w: Vt * mu * w ** (-mu - 1) / f(Vt * w**-mu), 0.0, 1.0,
                epsabs=0, epsrel=1e-11, limit=200)
    assert b["exact"]["T"] == pytest.approx(T, rel=1e-8)


# ------------------------------------------------------------------ rho and non-empty


def test_rho_condition_passes_for_the_paper_example():
    d = build_fixed(load_spec(PAPER))
    for ab in d.agents:
        c = rho_condition(d, ab)
        assert c.passed and c.margin > 0, (ab.agent.name, c)


def test_rho_condition_fails_for_tiny_gains_and_a_fast_gamma():
    """alpha = beta = 1e-3 and F[0.2,0.2] from gamma_0 = -r: at t ~ 0 the top of the barrier
    is H_max ~ r - gamma(0) = 2 r = 2 while gamma'(0) = l (g_inf - g_0) = 1.5 l r with
    l = 1.05 ln(3)/0.2 = 5.8; rho(2) ~ 4e-3 is far below 8.7."""
    d = design("F[0.2,0.2](norm(a.p - [1, 1]) <= 1)",
               task_b="F[0.2,0.2](norm(b.p - [-1, 0]) <= 1)",
               extra_defaults="alpha = 1e-3\nbeta = 1e-3")
    for ab in d.agents:
        c = rho_condition(d, ab)
        assert not c.passed and c.margin < 0, (ab.agent.name, c)
        term = ab.terms[0]
        l = term.decay
        assert l == pytest.approx(1.05 * math.log(3.0) / 0.2, rel=1e-6)
    # the same task with the paper's gains passes
    d = design("F[0.2,0.2](norm(a.p - [1, 1]) <= 1)",
               task_b="F[0.2,0.2](norm(b.p - [-1, 0]) <= 1)",
               extra_defaults="alpha = 5.0\nbeta = 5.0")
    assert all(rho_condition(d, ab).passed for ab in d.agents)


def test_nonempty_passes_for_the_paper_example():
    d = build_fixed(load_spec(PAPER))
    for ab in d.agents:
        c = nonempty(d, ab)
        assert c.passed and c.margin > 0, (ab.agent.name, c)


def test_nonempty_fails_for_conflicting_predicates():
    """Discs of radius 1 around (0, 0) and (5, 0) do not intersect: no xbar has both
    h_j > gamma_inf_j (= r_j / 2)."""
    fixed = dict(extra_defaults="eta = 5.0",
                 extra_barrier="gamma_inf_fraction = 0.5\ngamma0_fraction = -1.0")
    d = design("G[1,5](norm(a.p - [0, 0]) <= 1 & norm(a.p - [5, 0]) <= 1)", **fixed)
    c = nonempty(d, d.agent("a"))
    assert not c.passed and c.margin < 0, c
    # the best point is the midpoint (2.5, 0) (symmetry and concavity): h_j = 1 - 2.5 = -1.5,
    # gamma_inf = 0.5, so the smooth minimum there is -2 - ln(2)/eta
    assert c.margin == pytest.approx(-2.0 - math.log(2) / 5, abs=1e-4)
    assert nonempty(d, d.agent("b")).passed
    # overlapping discs, centres 0.4 apart: at the midpoint h_j = 0.8 > gamma_inf + ln(2)/eta
    # = 0.5 + 0.139, so the margin is about 0.3 - 0.139 > 0
    d = design("G[1,5](norm(a.p - [0, 0]) <= 1 & norm(a.p - [0.4, 0]) <= 1)", **fixed)
    c = nonempty(d, d.agent("a"))
    assert c.passed and c.margin == pytest.approx(0.3 - math.log(2) / 5, abs=1e-4)
    # centres 1 apart: the midpoint has h_j = 0.5 = gamma_inf, the margin is -ln(2)/eta
    d = design("G[1,5](norm(a.p - [0, 0]) <= 1 & norm(a.p - [1, 0]) <= 1)", **fixed)
    c = nonempty(d, d.agent("a"))
    assert not c.passed and c.margin == pytest.approx(-math.log(2) / 5, abs=1e-4)


def test_bounds_go_through_the_controller_rho():
    """rho of the controller is the paper's eq. (rho), used by rho_condition."""
    r = analysis.rho
    assert r(2.0, 1.0, 1.0, 1.25, 0.75) == pytest.approx(2**1.25 + 2**0.75)
    assert r(-2.0, 1.0, 1.0, 1.25, 0.75) == pytest.approx(-(2**1.25 + 2**0.75))
    assert r(0.0, 1.0, 1.0, 1.25, 0.75) == 0.0


def test_rho_condition_with_delta_predicts_the_oscillating_agents():
    """With alpha = beta = 0.4 the QP constraint cannot hold at the top of r1's and r2's
    barriers without slack (rho(H_max) < delta); with the paper's constraint those two
    agents' sampled loops oscillate, r3's does not; the sampled row (the default) removes
    the oscillation.  With alpha = beta = 1 every agent passes."""
    for path, expected in ((PAPER, {"r1": True, "r2": True, "r3": True}),
                           (PAPER_04, {"r1": False, "r2": False, "r3": True})):
        d = build_fixed(load_spec(path))
        deltas = closed_loop.resolve_deltas(d)
        for ab in d.agents:
            tops = analysis.barrier_tops(d, ab)
            plain = analysis.rho_condition(d, ab, tops=tops)
            strict = analysis.rho_condition(d, ab, deltas[ab.agent.name].value, tops=tops)
            assert plain.passed
            assert strict.margin == pytest.approx(plain.margin - deltas[ab.agent.name].value)
            assert strict.passed is expected[ab.agent.name], (path.name, ab.agent.name, strict)
        if path is PAPER_04:
            spec = load_spec(path)
            ct = dataclasses.replace(spec, agents=tuple(dataclasses.replace(
                a, tuning=dataclasses.replace(a.tuning, constraint="continuous"))
                for a in spec.agents))
            traj = simulate(build_fixed(ct), {k: v.value for k, v in deltas.items()})
            late = traj.t > 30
            jumps = {n: float(np.max(np.abs(np.diff(traj.u[n][late], axis=0))))
                     for n in traj.u}
            assert jumps["r1"] > 50 and jumps["r2"] > 10 and jumps["r3"] < 1, jumps
            sampled = team_chatter(simulate(d, {k: v.value for k, v in deltas.items()}))
            assert all(c.fraction <= 0.01 for c in sampled.values()), sampled
