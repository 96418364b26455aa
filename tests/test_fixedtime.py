"""Tests of tfcbf_gen.design.fixedtime_paper and tfcbf_gen.design.fixedtime_exact: the
paper's closed forms, their errata and the exact bounds.

Every time bound is checked against an independent ODE integration of the comparison
system ``Vdot = -a1 V^b1 - a2 V^b2 + a3`` (scipy ``solve_ivp``, DOP853, rtol 1e-11).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from tfcbf_gen.design.fixedtime_exact import (design_gains, exact_bounds, time_to_reach,
                                              ultimate_bound)
from tfcbf_gen.design.fixedtime_paper import (BRANCH_ABOVE, BRANCH_BELOW, BRANCH_EQUAL,
                                              BRANCH_NONPOSITIVE, corrected_equality_branch,
                                              corrected_first_branch, equality_branch,
                                              paper_bounds, paper_branch)

CASE_A = (1.0, 1.0, 4.0, 0.9741)  # alpha, beta, mu, delta  (paper, Section IV)
CASE_B = (0.4, 0.4, 4.0, 0.9713)


def simulate(a1, a2, mu, a3, V0, Vt, linear_a3=False, sign=1.0, t_after=0.0):
    """Hitting time of ``V = Vt`` from ``V0``; with ``t_after`` also max V afterwards.

    ``linear_a3``: the paper's linearised system ``... + a3 V`` (``sign=-1``: ``- a3 V``).
    """
    b1, b2 = 1.0 + 1.0 / mu, 1.0 - 1.0 / mu

    def rhs(t, y):
        V = max(y[0], 0.0)
        drive = sign * a3 * V if linear_a3 else a3
        return [-(a1 * V**b1 + a2 * V**b2) + drive]

    def event(t, y):
        return y[0] - Vt

    event.terminal, event.direction = True, -1
    opts = dict(method="DOP853", rtol=1e-11, atol=1e-12 * Vt if Vt > 0 else 1e-15)
    sol = solve_ivp(rhs, (0.0, 1e7), [V0], events=event, **opts)
    assert sol.status == 1 and len(sol.t_events[0]) == 1, sol.message
    t_hit = float(sol.t_events[0][0])
    if t_after <= 0.0:
        return t_hit, None
    after = solve_ivp(rhs, (0.0, t_after), [Vt], **opts)
    return t_hit, float(np.max(after.y[0]))


def rel(x, y):
    return abs(x - y) / abs(y)


# ----------------------------------------------------------------- the paper's two cases


def test_case_a_paper_numbers_as_printed():
    p = paper_bounds(*CASE_A)
    assert p.branch == "delta<2sqrt(ab)" == BRANCH_BELOW
    assert round(p.eps_max, 3) == 0.487  # the paper prints -0.487 (as a *lower* bound of H)
    assert round(p.eps_max, 5) == 0.48705
    assert round(p.T, 3) == 9.524
    assert round(p.k1, 5) == 0.87337 and round(p.k2, 5) == -0.55766


def test_case_a_exact_numbers_and_simulation():
    e = exact_bounds(*CASE_A)
    assert round(e.V_star, 4) == 0.4789
    assert round(e.target, 4) == 0.5268 and e.target == 1.1 * e.V_star
    assert round(e.T, 3) == 4.674  # time to 1.1 V*
    t_487 = exact_bounds(*CASE_A, target=0.487).T
    assert round(t_487, 2) == 5.59
    assert round(exact_bounds(*CASE_A, 1.01).T, 3) == 5.860  # docs/method.md §5.1: 5.86 s
    assert e.V_star < 0.487 < paper_bounds(*CASE_A).eps_max  # V* is tighter than 0.48705
    # independent check: simulate from a large V0; the tail beyond V0 is accounted for
    a1, a2, mu, a3 = CASE_A
    V0 = 1e40
    t_sim, _ = simulate(a1, a2, mu, a3, V0, 0.487)
    assert rel(t_sim, t_487 - time_to_reach(*CASE_A, math.inf, V0)) < 1e-8
    assert t_487 - t_sim < mu / (a1 * V0 ** (1 / mu))  # tail <= integral of 1/(a1 V^b1)
    assert paper_bounds(*CASE_A).T > t_487  # the printed T holds here (loosely)


def test_case_b_paper_numbers_as_printed():
    p = paper_bounds(*CASE_B)
    assert p.branch == "delta>2sqrt(ab)" == BRANCH_ABOVE
    assert round(p.b, 5) == 0.52558 and round(p.c, 5) == 1.90267
    assert round(p.eps_max, 3) == 13.106  # = c^mu; the paper prints 13.09
    assert p.eps_max == pytest.approx(p.c**4, rel=1e-14)
    assert round(p.T, 3) == 4.671
    # 13.09 belongs to delta ~ 0.97114, not to 0.9713
    assert round(paper_bounds(0.4, 0.4, 4.0, 0.97114).eps_max, 2) == 13.09
    assert round(paper_bounds(0.4, 0.4, 4.0, 0.9713).eps_max, 2) == 13.11
    # the proof's (negative-root) convention gives a negative "bound"
    b, c, a1, mu = -p.c, -p.b, 0.4, 4.0
    assert round(mu / (a1 * (c - b)) * math.log(abs(1 + c) / abs(1 + b)), 3) == -4.671


def test_case_b_printed_first_branch_is_the_sign_flipped_system_and_invalid():
    a1, a2, mu, a3 = CASE_B
    p = paper_bounds(*CASE_B)
    # T as printed = time of Vdot = -a1 V^b1 - a2 V^b2 - a3 V from infinity down to V = 1
    V0 = 1e60
    t_flip, _ = simulate(a1, a2, mu, a3, V0, 1.0, linear_a3=True, sign=-1.0)
    assert abs(p.T - t_flip) < 1e-9 * p.T + mu / (a1 * V0 ** (1 / mu))
    # ... but the comparison system needs longer to reach the paper's own D
    t_D = exact_bounds(*CASE_B, target=p.eps_max).T
    assert round(t_D, 2) == 4.90 and t_D > p.T
    t_sim, _ = simulate(a1, a2, mu, a3, V0, p.eps_max)
    assert t_sim > p.T


def test_case_b_exact_numbers_and_simulation():
    a1, a2, mu, a3 = CASE_B
    e = exact_bounds(*CASE_B)
    assert round(e.V_star, 4) == 1.2127
    assert round(e.T, 2) == 10.26
    assert round(exact_bounds(*CASE_B, 1.01).T, 2) == 13.09
    V0 = 1e40
    t_sim, _ = simulate(a1, a2, mu, a3, V0, e.target)
    assert rel(t_sim, e.T - time_to_reach(*CASE_B, math.inf, V0)) < 1e-8
    assert t_sim < e.T < t_sim + mu / (a1 * V0 ** (1 / mu))
    assert e.V_star < paper_bounds(*CASE_B).eps_max / 10  # the paper's bound is ~11x looser


# ----------------------------------------------------------------- random parameter sets


def _random_sets(n, seed):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        mu = rng.uniform(1.2, 10.0)
        a1, a2 = rng.uniform(0.05, 5.0, 2)
        yield float(mu), float(a1), float(a2), float(rng.uniform(-1.0, 5.0))


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_exact_T_against_ode_random(seed):
    for mu, a1, a2, a3 in _random_sets(55, seed):
        tag = f"mu={mu!r}, a1={a1!r}, a2={a2!r}, a3={a3!r}"
        e = exact_bounds(a1, a2, mu, a3)
        assert (e.V_star == 0.0) == (a3 <= 0.0), tag
        if a3 > 0.0:
            f_star = a1 * e.V_star ** (1 + 1 / mu) + a2 * e.V_star ** (1 - 1 / mu)
            assert rel(f_star, a3) < 1e-14, tag
        Vt = e.target
        # (1) from 1e8: hitting time = the finite-start integral, and below the bound
        t_sim, _ = simulate(a1, a2, mu, a3, 1e8, Vt)
        assert t_sim <= e.T * (1 + 1e-9), tag
        assert rel(t_sim, time_to_reach(a1, a2, mu, a3, 1e8, Vt)) < 1e-7, tag
        # (2) from far away: within 1 % of T, the tail beyond V0 bounded analytically
        V0 = max(1e8, (mu / (a1 * 1e-3 * e.T)) ** mu, (2 * max(a3, 0) / a2) ** (mu / (mu - 1)))
        V0 = min(V0, 1e280)
        tail_bound = mu / (a1 * V0 ** (1 / mu))  # valid once a2 V0^b2 >= a3
        assert tail_bound < 0.01 * e.T, tag
        t_after = max(1.0, e.T) if a3 > 0 else 0.0
        t_sim, v_max_after = simulate(a1, a2, mu, a3, V0, Vt, t_after=t_after)
        assert e.T - tail_bound - 1e-9 * e.T <= t_sim <= e.T * (1 + 1e-9), tag
        assert t_sim >= 0.99 * e.T, tag
        if a3 > 0.0:  # (3) {V <= V_t} is forward invariant
            assert v_max_after <= Vt * (1 + 1e-9), tag
        # (4) from just above the target (near-singular end of the integral)
        V_near = Vt * 1.001 if Vt > 0 else 1e-3
        t_sim, _ = simulate(a1, a2, mu, a3, V_near, Vt)
        assert rel(t_sim, time_to_reach(a1, a2, mu, a3, V_near, Vt)) < 1e-7, tag


def test_targets_close_to_v_star_against_ode():
    for mu, a1, a2, a3 in _random_sets(20, 7):
        a3 = abs(a3) + 0.1
        for factor in (1.0001, 1.01):
            e = exact_bounds(a1, a2, mu, a3, factor)
            t_sim, _ = simulate(a1, a2, mu, a3, 10.0 * e.target, e.target)
            ref = time_to_reach(a1, a2, mu, a3, 10.0 * e.target, e.target)
            assert rel(t_sim, ref) < 1e-7, (mu, a1, a2, a3, factor)


# (a1, a2, mu, a3, target_factor or None, T); T by 40-digit mpmath quadrature of the same
# integral, for the same double-precision target: scripts/quadrature_refs.py (its --check
# is test_quadrature_references_are_reproduced below)
HARD_CASES = [
    (3.3849168113818493, 13.079109947847344, 1.6394300783663507, -0.00011852667879823742, None,
     0.38703103108491897),
    (8.128619740877346, 169.22110259047406, 1.3966019802785778, 0.037510834688106814,
     1.0028093824242168, 0.059156465584328519),
    (0.4, 0.4, 4.0, 0.9713, 1.000001, 24.456382637107049),
    (1.0, 1.0, 4.0, 0.9741, 1.0001, 8.2315195309063935),
    (0.05, 5.0, 1.2, 0.01, 1.001, 3.772916884912625),
    (2.0, 0.5, 10.0, -0.9, None, 5.0708462104134499),
    (1.0, 1.0, 1.05, 3.0, 1.00001, 4.4591381285531346),
]


@pytest.mark.parametrize("a1, a2, mu, a3, factor, T_ref", HARD_CASES)
def test_quadrature_against_high_precision_reference(a1, a2, mu, a3, factor, T_ref):
    e = exact_bounds(a1, a2, mu, a3, factor) if factor else exact_bounds(a1, a2, mu, a3)
    assert rel(e.T, T_ref) < 1e-10


def test_zero_disturbance_closed_form_and_quadrature():
    for mu, a1, a2, _ in _random_sets(30, 11):
        closed = mu * math.pi / (2 * math.sqrt(a1 * a2))
        e = exact_bounds(a1, a2, mu, 0.0)
        assert e == exact_bounds(a1, a2, mu, 0.0, target=0.0)
        assert (e.V_star, e.target, e.T) == (0.0, 0.0, closed)
        assert paper_bounds(a1, a2, mu, 0.0).T == pytest.approx(closed, rel=1e-15)
        # with a3 = 0 the integral has an antiderivative: mu/sqrt(a1 a2) atan(s sqrt(a1/a2))
        for lo, hi in ((1e-12, math.inf), (0.3, 7.0), (2.0, 1e9), (1e-6, 0.5)):
            s_lo, s_hi = lo ** (1 / mu), hi ** (1 / mu)
            exact = mu / math.sqrt(a1 * a2) * (
                math.atan(s_hi * math.sqrt(a1 / a2)) - math.atan(s_lo * math.sqrt(a1 / a2))
            )
            assert rel(time_to_reach(a1, a2, mu, 0.0, hi, lo), exact) < 1e-12


def test_negative_disturbance_is_faster_than_the_closed_form():
    for mu, a1, a2, a3 in _random_sets(30, 12):
        a3 = -abs(a3) - 1e-3
        e = exact_bounds(a1, a2, mu, a3)
        assert e.V_star == 0.0 and e.target == 0.0
        assert e.T < paper_bounds(a1, a2, mu, a3).T == mu * math.pi / (2 * math.sqrt(a1 * a2))


def test_time_to_reach_edges_and_additivity():
    a = CASE_B
    V_star = ultimate_bound(*a)
    assert time_to_reach(*a, 5.0, 5.0) == 0.0 and time_to_reach(*a, 2.0, 3.0) == 0.0
    assert time_to_reach(*a, 5.0, V_star) == math.inf
    assert time_to_reach(*a, 5.0, 0.5 * V_star) == math.inf
    t1, t2 = time_to_reach(*a, math.inf, 3.0), time_to_reach(*a, 3.0, 1.3)
    assert rel(time_to_reach(*a, math.inf, 1.3), t1 + t2) < 1e-12
    assert exact_bounds(*a, target=1.3).T == time_to_reach(*a, math.inf, 1.3)


# ----------------------------------------------------------------- corrected branches


def test_corrected_first_branch_reference_numbers():
    for k, T, D in ((1.1, 15.31, 19.19), (1.01, 31.19, 13.64)):
        cb = corrected_first_branch(*CASE_B, k=k)
        assert round(cb.T, 2) == T and round(cb.D_bound, 2) == D
        # valid but loose: the comparison system is ~3x (k=1.1) to ~6x (k=1.01) faster
        assert exact_bounds(*CASE_B, target=cb.D_bound).T < cb.T / 3


def test_corrected_first_branch_random_by_simulation():
    rng = np.random.default_rng(5)
    n_small_root = 0
    for _ in range(40):
        mu = float(rng.uniform(1.2, 10.0))
        a1, a2 = (float(x) for x in np.exp(rng.uniform(math.log(0.05), math.log(20.0), 2)))
        a3 = float(rng.uniform(1.02, 3.0)) * 2 * math.sqrt(a1 * a2)
        k = float(rng.uniform(1.01, 2.0))
        tag = (mu, a1, a2, a3, k)
        cb = corrected_first_branch(a1, a2, mu, a3, k)
        p = paper_bounds(a1, a2, mu, a3, k)
        assert cb.s_target == max(1.0, k * p.c), tag
        V0 = 1e60
        tail = mu / (a1 * V0 ** (1 / mu)) * 1.01
        # the bound holds for the true comparison system ...
        t_true, _ = simulate(a1, a2, mu, a3, V0, cb.D_bound)
        assert t_true <= cb.T, tag
        # ... and is exactly the time of the linearised system (+ a3 V) it was derived from
        t_lin, _ = simulate(a1, a2, mu, a3, V0, cb.D_bound, linear_a3=True)
        assert -1e-9 * cb.T <= cb.T - t_lin <= tail + 1e-9 * cb.T, tag
        if p.c < 1.0:  # the paper's D = {V <= c^mu} lies below V*: never reached
            n_small_root += 1
            assert ultimate_bound(a1, a2, mu, a3) > p.eps_max, tag
    assert n_small_root > 0


def test_equality_branch():
    # equal gains: k c = k >= 1, the printed bound holds
    for mu in (1.5, 4.0, 10.0):
        for k in (1.05, 1.5):
            a = 0.7
            eb = equality_branch(a, a, mu, k)
            p = paper_bounds(a, a, mu, 2 * a, k)
            assert p.branch == BRANCH_EQUAL
            assert (p.T, p.eps_max) == pytest.approx((eb.T, eb.D_bound), rel=1e-14)
            assert eb == corrected_equality_branch(a, a, mu, k)
            t_sim, _ = simulate(a, a, mu, 2 * a, 1e60, eb.D_bound)
            assert t_sim <= eb.T
    # unequal gains with k sqrt(a2/a1) < 1: the printed D lies below V* (never reached)
    a1, a2, mu, k = 4.0, 1.0, 2.0, 1.1
    eb = equality_branch(a1, a2, mu, k)
    assert eb.D_bound == pytest.approx(0.3025) and eb.T == pytest.approx(10.0)
    assert ultimate_bound(a1, a2, mu, 4.0) > 0.84 > eb.D_bound
    cb = corrected_equality_branch(a1, a2, mu, k)
    assert (cb.T, cb.D_bound) == (1.0, 1.0)
    t_sim, _ = simulate(a1, a2, mu, 4.0, 1e60, cb.D_bound)
    assert t_sim <= cb.T


def test_third_branch_bounds_time_to_unit_level_not_to_D():
    rng = np.random.default_rng(9)
    for _ in range(60):
        mu = float(rng.uniform(1.05, 10.0))
        a1, a2 = (float(x) for x in np.exp(rng.uniform(math.log(0.05), math.log(20.0), 2)))
        a3 = float(rng.uniform(0.01, 0.99)) * 2 * math.sqrt(a1 * a2)
        p = paper_bounds(a1, a2, mu, a3)
        assert p.branch == BRANCH_BELOW
        assert ultimate_bound(a1, a2, mu, a3) <= p.eps_max < 1.0  # AM-GM
        t_sim, _ = simulate(a1, a2, mu, a3, 1e60, 1.0)
        assert t_sim <= p.T, (mu, a1, a2, a3)  # what the proof shows: {V <= 1} within T
    # the printed T is the time of the linearised system (+ a3 V) from infinity to V = 0;
    # in s = V^(1/mu) that system reads  sdot = -(a1 s^2 - a3 s + a2) / mu
    for a1, a2, mu, a3 in ((1.0, 1.0, 4.0, 0.9741), (0.3, 2.0, 2.5, 1.2), (5.0, 0.1, 6.0, 0.5)):
        p = paper_bounds(a1, a2, mu, a3)

        def s_rhs(t, y):
            return [-(a1 * y[0] ** 2 - a3 * y[0] + a2) / mu]

        def at_zero(t, y):
            return y[0]

        at_zero.terminal = True
        sol = solve_ivp(s_rhs, (0.0, 1e4), [1e12], events=at_zero, method="DOP853",
                        rtol=1e-12, atol=1e-14)
        t_lin = float(sol.t_events[0][0]) + mu / (a1 * 1e12)  # + tail beyond s0
        assert rel(t_lin, p.T) < 1e-8, (a1, a2, mu, a3)
    # unequal gains: D is reached later than T, or only asymptotically (AM-GM equality)
    a1, a2, mu = 1.0, 0.2, 1.5
    p = paper_bounds(a1, a2, mu, 0.27)
    assert round(p.T, 2) == 6.61
    assert exact_bounds(a1, a2, mu, 0.27, target=p.eps_max).T > 2 * p.T
    t_sim, _ = simulate(a1, a2, mu, 0.27, 1e60, p.eps_max)
    assert t_sim > 2 * p.T
    a3_crit = 2 * math.sqrt(a1 * a2) * (a2 / a1) ** (mu / 2)
    V_star = ultimate_bound(a1, a2, mu, a3_crit)
    assert rel(V_star, paper_bounds(a1, a2, mu, a3_crit).eps_max) < 1e-12


def test_third_branch_equal_gains_ratio_below_one_but_approaching_it():
    # empirical (not proven): with alpha = beta the printed T exceeded the true time to D on
    # this grid; the ratio tends to 1 as delta -> 0 (where both equal mu pi / (2 a))
    for mu in (1.5, 2.0, 4.0, 10.0):
        ratios = []
        for q in np.geomspace(1e-4, 0.999, 60):
            p = paper_bounds(1.0, 1.0, mu, 2 * q)
            ratios.append(time_to_reach(1.0, 1.0, mu, 2 * q, math.inf, p.eps_max) / p.T)
        assert max(ratios) < 1.0
        assert ratios[0] == max(ratios)  # largest at the smallest delta
    p = paper_bounds(1.0, 1.0, 4.0, 2e-12)
    assert time_to_reach(1.0, 1.0, 4.0, 2e-12, math.inf, p.eps_max) / p.T > 0.99


# ----------------------------------------------------------------- branch selection


def test_branch_selection_and_equality_tolerance():
    two = 2 * math.sqrt(0.3 * 1.7)
    assert paper_branch(0.3, 1.7, 3.0, two * (1 + 5e-13)) == BRANCH_EQUAL
    assert paper_branch(0.3, 1.7, 3.0, two * (1 - 5e-13)) == BRANCH_EQUAL
    assert paper_branch(0.3, 1.7, 3.0, two * (1 + 1e-11)) == BRANCH_ABOVE
    assert paper_branch(0.3, 1.7, 3.0, two * (1 - 1e-11)) == BRANCH_BELOW
    assert paper_branch(0.3, 1.7, 3.0, 0.0) == BRANCH_NONPOSITIVE == "delta<=0"
    p = paper_bounds(0.3, 1.7, 3.0, -2.0)
    assert (p.branch, p.eps_max, p.k1, p.b) == ("delta<=0", 0.0, None, None)
    assert paper_bounds(1.0, 1.0, 4.0, 2.0, k=1.5).eps_max == pytest.approx(1.5**4)


# ----------------------------------------------------------------- design


def test_gain_monotonicity_paper_mu_and_counterexample_near_one():
    ss = np.geomspace(0.02, 50.0, 120)
    for a3 in (0.1, 0.9741, 5.0):
        T = [exact_bounds(s, s, 4.0, a3).T for s in ss]
        V = [ultimate_bound(s, s, 4.0, a3) for s in ss]
        assert np.all(np.diff(T) < 0) and np.all(np.diff(V) < 0)
    for a3 in (-1.0, -0.1):
        assert np.all(np.diff([exact_bounds(s, s, 1.2, a3).T for s in ss]) < 0)
    # docs/method.md §5.3 says T decreases in s; not for mu close to 1 (confirmed by simulation)
    lo, hi = exact_bounds(0.77, 0.77, 1.2, 1.0), exact_bounds(1.19, 1.19, 1.2, 1.0)
    assert lo.T < 3.31 < 3.50 < hi.T
    assert simulate(1.19, 1.19, 1.2, 1.0, 1e40, hi.target)[0] > lo.T


def test_design_gains_round_trip():
    rng = np.random.default_rng(3)
    for _ in range(25):
        mu = float(rng.uniform(1.2, 10.0))
        a3 = float(rng.uniform(-1.0, 5.0))
        eps_des = float(rng.uniform(0.05, 3.0))
        T_des = float(rng.uniform(0.5, 30.0))
        s, s2 = design_gains(mu, a3, eps_des, T_des)
        assert s == s2 > 0.0
        e = exact_bounds(s, s, mu, a3)
        assert e.target <= eps_des and e.T <= T_des, (mu, a3, eps_des, T_des)
        # minimal: a slightly smaller gain misses one of the two targets
        e_less = exact_bounds(s * (1 - 1e-9), s * (1 - 1e-9), mu, a3)
        assert e_less.target > eps_des or e_less.T > T_des, (mu, a3, eps_des, T_des)
    # alpha = beta = mu pi / (2 T) for a3 = 0 (docs/method.md §1.5)
    s, _ = design_gains(4.0, 0.0, 0.0, 2 * math.pi)
    assert s == pytest.approx(1.0, rel=1e-12)


def test_design_gains_impossible_requests():
    with pytest.raises(ValueError, match="eps_des must be > 0"):
        design_gains(4.0, 0.5, 0.0, 5.0)
    with pytest.raises(ValueError, match="T_des must be > 0"):
        design_gains(4.0, 0.5, 1.0, 0.0)
    with pytest.raises(ValueError, match="mu must be > 1"):
        design_gains(1.0, 0.5, 1.0, 5.0)


# ----------------------------------------------------------------- validation


@pytest.mark.parametrize(
    "args, match",
    [
        ((1.0, 1.0, 1.0, 0.5), "mu must be > 1"),
        ((1.0, 1.0, 0.5, 0.5), "mu must be > 1"),
        ((0.0, 1.0, 4.0, 0.5), "alpha"),
        ((1.0, -1.0, 4.0, 0.5), "beta"),
        ((math.nan, 1.0, 4.0, 0.5), "alpha must be finite"),
        ((1.0, 1.0, math.inf, 0.5), "mu must be finite"),
        ((1.0, 1.0, 4.0, math.nan), "delta"),
        ((True, 1.0, 4.0, 0.5), "alpha must be a real number"),
        (("x", 1.0, 4.0, 0.5), "alpha must be a real number"),
    ],
)
def test_invalid_arguments(args, match):
    for fn in (paper_bounds, exact_bounds, ultimate_bound, paper_branch):
        with pytest.raises(ValueError, match=match):
            fn(*args)


def test_invalid_k_target_and_branch():
    with pytest.raises(ValueError, match="k .* must be > 1"):
        paper_bounds(*CASE_A, k=1.0)
    with pytest.raises(ValueError, match="target_factor must be > 1"):
        exact_bounds(*CASE_A, 1.0)
    with pytest.raises(ValueError, match="must exceed the ultimate bound"):
        exact_bounds(*CASE_A, target=0.4)
    with pytest.raises(ValueError, match="level >= 0"):
        time_to_reach(*CASE_A, 1.0, -1.0)
    with pytest.raises(ValueError, match="needs delta > 2 sqrt"):
        corrected_first_branch(*CASE_A)
    with pytest.raises(ValueError, match="k .* must be > 1"):
        equality_branch(1.0, 1.0, 4.0, 0.9)


@pytest.mark.slow
def test_quadrature_references_are_reproduced():
    """scripts/quadrature_refs.py recomputes every T_ref of HARD_CASES with mpmath (40
    digits) and finds them equal to 1e-15 (relative)."""
    import subprocess
    import sys
    from pathlib import Path
    script = Path(__file__).resolve().parents[1] / "scripts" / "quadrature_refs.py"
    proc = subprocess.run([sys.executable, str(script), "--check"], capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert proc.stdout.count("ok ") == len(HARD_CASES)
