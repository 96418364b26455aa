"""Barrier synthesis and fixed-time analysis: Steps A-C of tfcbf_gen.synthesis.barrier.

Reference values are derived here, not read back from the code under test:

* the predicate functions ``h_j`` are written out by hand in numpy (norm form
  ``c - sqrt(|e|^2 + 1e-9)``, squared form ``c^2 - |e|^2``, affine forms);
* ``H`` is recomputed as ``-(1/eta) logsumexp(-eta b)`` over the active terms with
  ``scipy.special.logsumexp`` (overflow-free), ``b_j = h_j - gamma_j(t)``;
* derivatives are checked against central finite differences;
* ``sup h_j`` of a ball predicate is its radius (or radius^2), of an affine predicate its
  maximum over the analysis box.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.special import logsumexp

from tfcbf_gen import api
from builds import build_fixed
from tfcbf_gen.spec.load import load_spec, parse_spec

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "specs" / "paper_example.toml"
SMOOTH = 1e-9  # [barrier].smoothing default: norm(e) = sqrt(|e|^2 + 1e-9)

# Central differences: the error is h^2/6 |f'''| (truncation) + u |f| / h (rounding,
# u = 1.1e-16).  With h = 1e-6 (times max(1, |x_i|)) and the sizes met here (|H| <= ~1e3,
# |f'''| <= ~1e6 for the squared predicates with eta = 5, where the smooth minimum bends on a
# scale 1/(eta |grad b|) ~ 1e-2), both parts stay below ~2e-7 absolutely; with the gradient
# scale max(1, |grad|) the relative error is < 1e-7 (measured: < 3e-9).  RTOL = 1e-6 leaves
# a 10x margin over the estimate and is still far below any real mistake (a wrong weight or
# a missing term changes the gradient at the 1e-2..1 level).
FD_STEP = 1e-6
RTOL = 1e-6


# ----------------------------------------------------------------------------- specs


def small_text(gamma="exponential", form="squared", init="fixed_time", eta=5.0,
               xa=(0.5, -1.0), xb=(-2.0, 1.5), r_des=0.0, horizon=10.0, fixed=True):
    """Two single integrators; agent a has a conjunction inside one G, an F and an until.
    ``fixed``: gamma_inf by the fixed rule (fraction 0.5 of sup h), else by the design step."""
    frac = "gamma_inf_fraction = 0.5" if fixed else ""
    return f"""
name = "small"
[time]
horizon = {horizon}
dt = 0.01
[defaults]
eta = {eta}
[barrier]
gamma = "{gamma}"
predicate_form = "{form}"
init = "{init}"
r_des = {r_des}
{frac}
[[agents]]
name = "a"
model = "single_integrator"
params = {{ dim = 2 }}
x0 = [{xa[0]}, {xa[1]}]
task = '''
G[2,8](norm(a.p - b.p) <= 1.5 & a.p[0] >= -4) & F[3,9](norm(a.p - [2, 1]) <= 1)
& (norm(a.p) <= 5) U[4,6] (norm(a.p - b.p) <= 2)
'''
[[agents]]
name = "b"
model = "single_integrator"
params = {{ dim = 2 }}
x0 = [{xb[0]}, {xb[1]}]
task = "F[1,5](norm(b.p - [-1, 0]) <= 1) & G[0,10](b.p[1] <= 3)"
"""


def small(**kw):
    return build_fixed(parse_spec(small_text(**kw)))


def _nrm(e, form):
    s = float(np.dot(e, e))
    return s if form == "squared" else math.sqrt(s + SMOOTH)


def small_h(agent: str, xbar: np.ndarray, form: str) -> np.ndarray:
    """The h_j of the small spec, by hand (task order; until: psi1 then psi2)."""
    sq = form == "squared"
    c = (lambda r: r * r) if sq else (lambda r: r)
    if agent == "a":
        pa, pb = xbar[0:2], xbar[2:4]
        return np.array([c(1.5) - _nrm(pa - pb, form), pa[0] + 4.0,
                         c(1.0) - _nrm(pa - np.array([2.0, 1.0]), form),
                         c(5.0) - _nrm(pa, form), c(2.0) - _nrm(pa - pb, form)])
    pb = xbar[0:2]
    return np.array([c(1.0) - _nrm(pb - np.array([-1.0, 0.0]), form), 3.0 - pb[1]])


def small_sup(agent: str, form: str) -> np.ndarray:
    """sup h_j over the default box [-6, 6]^2 (the centres lie inside the box)."""
    ball = (lambda r: r * r) if form == "squared" else (lambda r: r - math.sqrt(SMOOTH))
    if agent == "a":
        return np.array([ball(1.5), 6.0 + 4.0, ball(1.0), ball(5.0), ball(2.0)])
    return np.array([ball(1.0), 3.0 + 6.0])


G = {"g1": np.array([0.8, 0.0]), "g2": np.array([0.0, -0.8]), "g3": np.array([-1.2, 1.2]),
     "g4": np.array([1.2, 1.2]), "g5": np.array([1.2, -1.2])}


def paper_h(agent: str, xbar: np.ndarray, form: str = "norm") -> np.ndarray:
    """The paper's three formulas (Section IV), xbar = (p1, th1, p2, th2, p3, th3)."""
    p1, p2, p3 = xbar[0:2], xbar[3:5], xbar[6:8]
    n = lambda e, r: r - _nrm(e, "norm")  # noqa: E731
    if agent == "r1":
        return np.array([n(p1 + G["g1"] - p2, 2), n(p1 + G["g2"] - p3, 7.7), n(p1 - G["g3"], 2)])
    if agent == "r2":
        return np.array([n(p2 - G["g1"] - p1, 2), n(p2 - G["g4"], 4), n(p2 + G["g1"] - p3, 5)])
    return np.array([n(p3 - G["g2"] - p1, 7.7), n(p3 - G["g5"], 5), n(p3 - G["g1"] - p2, 5)])


@pytest.fixture(scope="module")
def paper():
    return build_fixed(load_spec(PAPER))


# --------------------------------------------------------------------------- helpers


def H_of(ab, x, t, mask=None):
    mask = ab.mask(t) if mask is None else mask
    return float(ab.function(x, t, mask)[0])


def reference_H(ab, x, t, h=None):
    """-(1/eta) ln sum_{active} exp(-eta b_j), b_j = h_j - gamma_j(t), evaluated stably."""
    h = np.asarray(ab.h_function(x), dtype=float).ravel() if h is None else h
    b = np.array([h[j] - d.gamma(t) for j, d in enumerate(ab.terms)])
    act = ab.mask(t) > 0
    return -logsumexp(-ab.eta * b[act]) / ab.eta, b[act]


def random_state(rng, ab, lo=-6.0, hi=6.0):
    """A random xbar: positions in the box, theta (the omni robot's third state) in [-pi, pi]."""
    sizes = np.diff(list(ab.offsets) + [ab.nbar])
    blocks = []
    for n in sizes:
        blk = rng.uniform(lo, hi, size=n)
        if n == 3:
            blk[2] = rng.uniform(-math.pi, math.pi)
        blocks.append(blk)
    return np.concatenate(blocks)


def random_time(rng, ab, horizon):
    """t in [0, horizon] while some term is active (t <= last switch), at least 1e-3 away
    from switching instants and from t* (the kinks of linear gamma)."""
    avoid = list(ab.switching) + [d.tstar for d in ab.terms]
    while True:
        t = float(rng.uniform(0.0, min(horizon, ab.switching[-1])))
        if all(abs(t - s) > 1e-3 for s in avoid):
            return t


def fd_gradient(f, x):
    g = np.empty_like(x)
    for i in range(x.size):
        h = FD_STEP * max(1.0, abs(x[i]))
        xp, xm = x.copy(), x.copy()
        xp[i] += h
        xm[i] -= h
        g[i] = (f(xp) - f(xm)) / (xp[i] - xm[i])
    return g


def close(fd, ad, what):
    scale = max(1.0, float(np.max(np.abs(ad))))
    err = float(np.max(np.abs(np.atleast_1d(fd) - np.atleast_1d(ad))))
    assert err <= RTOL * scale, f"{what}: |FD - AD| = {err:.3e} > {RTOL:g} * {scale:.3g}"


def designs():
    """(label, design, horizon) of the paper example and the small variants."""
    out = [("paper", build_fixed(load_spec(PAPER)), 90.0)]
    for gamma in ("exponential", "linear"):
        for form in ("squared", "norm"):
            out.append((f"small-{gamma}-{form}", small(gamma=gamma, form=form), 10.0))
    out.append(("small-designed", api.build(parse_spec(small_text(form="norm", fixed=False))),
                10.0))
    return out


DESIGNS = designs()
IDS = [d[0] for d in DESIGNS]


# -------------------------------------------------------------------- h and H values


def test_h_function_matches_hand_written_predicates(paper):
    rng = np.random.default_rng(11)
    for ab in paper.agents:
        for _ in range(20):
            x = random_state(rng, ab)
            got = np.asarray(ab.h_function(x), dtype=float).ravel()
            np.testing.assert_allclose(got, paper_h(ab.agent.name, x), rtol=1e-13, atol=1e-13)
    for form in ("squared", "norm"):
        d = small(form=form)
        for ab in d.agents:
            for _ in range(20):
                x = random_state(rng, ab)
                got = np.asarray(ab.h_function(x), dtype=float).ravel()
                np.testing.assert_allclose(got, small_h(ab.agent.name, x, form),
                                           rtol=1e-13, atol=1e-12)


@pytest.mark.parametrize("label,design,horizon", DESIGNS, ids=IDS)
def test_H_is_the_log_sum_exp_of_the_active_terms_and_its_bounds(label, design, horizon):
    """H = -(1/eta) ln sum exp(-eta b_j) and min b - ln(p)/eta <= H <= min b (theory §3.1)."""
    rng = np.random.default_rng(3)
    for ab in design.agents:
        for _ in range(60):
            x = random_state(rng, ab)
            t = random_time(rng, ab, horizon)
            H = H_of(ab, x, t)
            ref, b = reference_H(ab, x, t)
            scale = max(1.0, float(np.max(np.abs(b))))
            assert abs(H - ref) <= 1e-12 * scale, (label, ab.agent.name, t, H, ref)
            p = b.size
            tol = 1e-12 * scale
            assert b.min() - math.log(p) / ab.eta - tol <= H <= b.min() + tol, (
                label, ab.agent.name, t, H, b)


# ------------------------------------------------------------------ derivatives (FD)


@pytest.mark.parametrize("label,design,horizon", DESIGNS, ids=IDS)
def test_derivatives_against_central_differences(label, design, horizon):
    rng = np.random.default_rng(7)
    for ab in design.agents:
        for _ in range(30):
            x = random_state(rng, ab)
            t = random_time(rng, ab, horizon)
            mask = ab.mask(t)
            H, dk, dbar, dt = (np.asarray(v, dtype=float).ravel()
                               for v in ab.function(x, t, mask))
            # dH/dxbar
            fd = fd_gradient(lambda z: H_of(ab, z, t, mask), x)
            close(fd, dbar, f"{label} {ab.agent.name} dH/dxbar at t={t:.4g}")
            # dH/dx_k is the own block of dH/dxbar, and matches its own differences
            np.testing.assert_array_equal(dk, dbar[ab.own])
            fdk = fd_gradient(lambda z: H_of(ab, np.concatenate(
                [x[:ab.own.start], z, x[ab.own.stop:]]), t, mask), x[ab.own].copy())
            close(fdk, dk, f"{label} {ab.agent.name} dH/dx_k at t={t:.4g}")
            # dH/dt: partial derivative with the mode (mask) held fixed
            ht = FD_STEP * max(1.0, t)
            fdt = (H_of(ab, x, t + ht, mask) - H_of(ab, x, t - ht, mask)) / (2 * ht)
            close(np.array([fdt]), dt, f"{label} {ab.agent.name} dH/dt at t={t:.4g}")
            # dH/dt = -sum_j w_j gamma_j'(t) <= 0: every gamma is non-decreasing
            assert dt[0] <= 1e-15, (label, ab.agent.name, t, dt)


# --------------------------------------------------------------------------- overflow


@pytest.mark.parametrize("form", ["squared", "norm"])
def test_far_apart_agents_do_not_overflow(form):
    """Agents 1e3 m apart with eta = 10: -eta b_j ~ 1e4..1e7, the naive formula overflows."""
    d = small(form=form, eta=10.0)
    ab = d.agent("a")
    x = np.array([1000.0, 0.0, 0.0, 0.0])
    for t in (0.0, 3.3, 5.5):
        H, dk, dbar, dt = (np.asarray(v, dtype=float).ravel() for v in ab.function(
            x, t, ab.mask(t)))
        ref, b = reference_H(ab, x, t)
        with np.errstate(over="ignore"):
            naive = -np.log(np.sum(np.exp(-ab.eta * b))) / ab.eta
        assert not np.isfinite(naive)  # the regime is really the overflowing one
        assert np.isfinite(H) and np.all(np.isfinite(dbar)) and np.isfinite(dt[0])
        assert abs(H[0] - ref) <= 1e-12 * abs(ref), (H, ref)
        assert b.min() - math.log(b.size) / ab.eta <= H[0] <= b.min()
        # the gradient is the softmax-weighted sum of the dh_j (FD: H is smooth there)
        fd = fd_gradient(lambda z: H_of(ab, z, t), x)
        scale = float(np.max(np.abs(dbar)))
        assert float(np.max(np.abs(fd - dbar))) <= 1e-6 * scale, (fd, dbar)


# -------------------------------------------------------------------------- switching


@pytest.mark.parametrize("label,design,horizon", DESIGNS, ids=IDS)
def test_switching_only_raises_H_and_mask_is_closed_on_the_left(label, design, horizon):
    rng = np.random.default_rng(5)
    for ab in design.agents:
        deact = [d.term.deactivation for d in ab.terms]
        assert ab.switching == tuple(sorted(set(deact)))
        for j, s in enumerate(deact):
            for t in np.linspace(0.0, s, 7):  # active on [0, s_j], both ends included
                assert ab.mask(float(t))[j] == 1.0, (label, ab.agent.name, j, t)
            assert ab.mask(s)[j] == 1.0
            assert ab.mask(math.nextafter(s, math.inf))[j] == 0.0
        for s in ab.switching:
            tiny = 1e-9
            for _ in range(25):
                x = random_state(rng, ab)
                before, after = ab.mask(s), ab.mask(s + tiny)
                if not after.any():
                    continue  # no term left: the task is discharged (controller idles)
                assert np.all(after <= before) and np.any(after < before)
                # same time, fewer terms: H can only go up (log-sum over a subset)
                H_full = H_of(ab, x, s + tiny, before)
                H_less = H_of(ab, x, s + tiny, after)
                assert H_less >= H_full, (label, ab.agent.name, s, H_full, H_less)
                # across the switch: up to the continuous decrease |dH/dt| * tiny
                H_s = H_of(ab, x, s)
                dHdt = float(ab.function(x, s, before)[3])
                slack = abs(dHdt) * tiny * 2 + 1e-12 * (1 + abs(H_s))
                assert H_less >= H_s - slack, (label, ab.agent.name, s, H_s, H_less)


def test_paper_switching_instants(paper):
    """Paper rule: every term is removed at the end of its interval (Section II-C)."""
    assert paper.agent("r1").switching == (35.0, 90.0)
    assert paper.agent("r2").switching == (35.0, 90.0)
    assert paper.agent("r3").switching == (35.0, 60.0, 90.0)


# ------------------------------------------------------------------- gamma schedules


@pytest.mark.parametrize("label,design,horizon", DESIGNS, ids=IDS)
def test_gamma_schedule_properties(label, design, horizon):
    ts = np.linspace(0.0, horizon, 4001)
    for ab in design.agents:
        opts = ab.agent.barrier
        for d in ab.terms:
            what = f"{label} {ab.agent.name} {d.h_text}"
            g = np.array([d.gamma(float(t)) for t in ts])
            assert np.all(np.diff(g) >= -1e-14), what  # non-decreasing
            assert d.gamma(d.tstar) >= opts.r_des - 1e-12, what  # deadline met
            assert d.gamma_inf < d.r, what  # C(t) stays non-empty
            assert d.gamma_0 <= d.gamma_inf, what
            assert abs(g[-1] - d.gamma_inf) <= abs(d.gamma_inf - d.gamma_0) + 1e-12
            if d.tstar == 0.0:
                assert np.all(g == d.gamma_inf), what  # t* = 0: constant gamma
                assert d.gamma_0 == d.gamma_inf and d.decay == 0.0


@pytest.mark.parametrize("form", ["squared", "norm"])
def test_sup_h_is_the_radius_or_the_box_maximum(form):
    d = small(form=form)
    for ab in d.agents:
        r = np.array([t.r for t in ab.terms])
        np.testing.assert_allclose(r, small_sup(ab.agent.name, form), rtol=1e-7, atol=1e-7)


def test_paper_sup_h(paper):
    for ab in paper.agents:
        radii = {"r1": (2, 7.7, 2), "r2": (2, 4, 5), "r3": (7.7, 5, 5)}[ab.agent.name]
        np.testing.assert_allclose([t.r for t in ab.terms],
                                   [c - math.sqrt(SMOOTH) for c in radii], rtol=1e-8)
        for t in ab.terms:  # the paper spec's gamma_inf = r/2, gamma_0 = -r
            assert t.gamma_inf == pytest.approx(0.5 * t.r, rel=1e-12)
            if t.tstar > 0:
                assert t.gamma_0 == pytest.approx(-t.r, rel=1e-12)


def test_exponential_decay_is_the_smallest_meeting_r_des_times_the_factor():
    """gamma(t*) = r_des solved for l: (g0 - ginf) e^{-l t*} + ginf = r_des; the spec's
    decay_factor (1.05 by default) scales that l, so l/1.05 lands exactly on r_des."""
    d = small(gamma="exponential", r_des=0.05)
    for ab in d.agents:
        for t in ab.terms:
            if t.tstar == 0 or t.gamma_0 >= 0.05:
                continue
            l = t.decay / ab.agent.barrier.decay_factor
            at = (t.gamma_0 - t.gamma_inf) * math.exp(-l * t.tstar) + t.gamma_inf
            assert at == pytest.approx(0.05, abs=1e-12)
            assert t.gamma(t.tstar) > 0.05


def test_fixed_time_parameters_do_not_depend_on_x0():
    one = small(init="fixed_time", xa=(0.5, -1.0), xb=(-2.0, 1.5))
    two = small(init="fixed_time", xa=(5.0, 5.0), xb=(-5.0, -5.0))
    for a1, a2 in zip(one.agents, two.agents):
        for d1, d2 in zip(a1.terms, a2.terms):
            assert (d1.gamma_0, d1.gamma_inf, d1.decay, d1.tstar) == (
                d2.gamma_0, d2.gamma_inf, d2.decay, d2.tstar)


LINDEMANN = """
name = "lind"
[time]
horizon = 10.0
dt = 0.01
[barrier]
init = "{init}"
[[agents]]
name = "a"
model = "single_integrator"
params = {{ dim = 2 }}
x0 = [{xa}]
task = "G[2,8](norm(a.p - b.p) <= 1.5) & F[3,9](norm(a.p - [2, 1]) <= 1)"
[[agents]]
name = "b"
model = "single_integrator"
params = {{ dim = 2 }}
x0 = [{xb}]
task = "F[1,5](norm(b.p - [-1, 0]) <= 1) & F[2,6](norm(b.p - a.p) <= 3)"
"""


def _lind(init, xa, xb):
    return build_fixed(parse_spec(LINDEMANN.format(init=init, xa=xa, xb=xb)))


def test_lindemann_mode_depends_on_x0_and_starts_inside():
    """Rule 2 of docs/method.md §1.4: gamma_0 <= h(x0) - ln(p)/eta - margin gives
    H(xbar0, 0) >= margin > 0, whatever x0 (all t* > 0 here)."""
    for xa, xb in (("5.0, 5.0", "-5.0, -5.0"), ("0.5, -1.0", "-2.0, 1.5"),
                   ("-1.0, 0.0", "-1.0, 0.5")):
        d = _lind("lindemann", xa, xb)
        ft = _lind("fixed_time", xa, xb)
        x0 = {a.name: np.asarray(a.x0) for a in d.spec.agents}
        for ab in d.agents:
            xbar = ab.xbar(x0)
            H0 = H_of(ab, xbar, 0.0)
            assert H0 >= ab.agent.barrier.lindemann_margin - 1e-9, (xa, xb, ab.agent.name, H0)
        if xa == "5.0, 5.0":  # far from every goal: the fixed-time design starts outside
            for ab in ft.agents:
                assert H_of(ab, ab.xbar(x0), 0.0) < 0
    g0 = {xa: [t.gamma_0 for t in _lind("lindemann", xa, "-5.0, -5.0").agent("a").terms]
          for xa in ("5.0, 5.0", "0.5, -1.0")}
    assert g0["5.0, 5.0"] != g0["0.5, -1.0"]


def test_t_star_zero_with_violating_x0_is_reported():
    """G[0,10](b.p[1] <= 3) with b.p[1] = 5 at t = 0: constant gamma, a warning."""
    d = small(xb=(-2.0, 5.0))
    ab = d.agent("b")
    term = ab.terms[1]
    assert term.tstar == 0.0 and term.gamma_0 == term.gamma_inf
    assert any("b.p[1] <= 3" in w and "least violation" in w for w in d.warnings)
    x0 = ab.xbar({a.name: np.asarray(a.x0) for a in d.spec.agents})
    assert H_of(ab, x0, 0.0) < 0  # cannot start inside


SHARED = """
name = "shared"
[time]
horizon = 12.0
dt = 0.01
[[agents]]
name = "a"
model = "single_integrator"
params = {{ dim = 2 }}
x0 = [0.0, 0.0]
task = "{ta}"
[[agents]]
name = "b"
model = "single_integrator"
params = {{ dim = 2 }}
x0 = [3.0, 0.0]
task = "{tb}"
"""


def _shared(ta, tb):
    return build_fixed(parse_spec(SHARED.format(ta=ta, tb=tb)))


def test_shared_eventually_gets_one_t_star():
    d = _shared("F[2,10](norm(a.p - b.p) <= 1)", "F[4,12](1 >= norm(b.p - a.p))")
    ta, tb = d.agent("a").terms[0].tstar, d.agent("b").terms[0].tstar
    assert ta == tb
    assert 4.0 <= ta <= 10.0  # inside both intervals
    assert ta == 7.0  # the "mid" rule on the intersection [4, 10]
    # the same predicate with disjoint intervals: no common t*, each keeps its own midpoint
    d = _shared("F[1,3](norm(a.p - b.p) <= 1)", "F[5,7](norm(b.p - a.p) <= 1)")
    assert (d.agent("a").terms[0].tstar, d.agent("b").terms[0].tstar) == (2.0, 6.0)
    # a different predicate (radius 2) is not merged
    d = _shared("F[2,10](norm(a.p - b.p) <= 1)", "F[4,12](norm(b.p - a.p) <= 2)")
    assert (d.agent("a").terms[0].tstar, d.agent("b").terms[0].tstar) == (6.0, 8.0)


# ----------------------------------------------------------------------------- until


def test_until_is_lowered_to_always_and_eventually_deactivated_at_t_star():
    text = SHARED.format(ta="(norm(a.p) <= 5) U[4,6] (norm(a.p - [1, 1]) <= 1 & a.p[1] >= -2)",
                         tb="F[1,5](norm(b.p - [-1, 0]) <= 1)")
    d = build_fixed(parse_spec(text))
    ab = d.agent("a")
    left = [t for t in ab.terms if t.term.role == "U:left"]
    right = [t for t in ab.terms if t.term.role == "U:right"]
    assert len(left) == 1 and len(right) == 2
    ts = right[0].tstar
    assert 4.0 <= ts <= 6.0 and all(t.tstar == ts for t in right)
    # G[0,t*] psi1: must hold from t = 0 (constant gamma), removed at t*
    assert left[0].term.kind == "always" and left[0].tstar == 0.0
    assert left[0].gamma(0.0) == left[0].gamma(ts) == left[0].gamma_inf
    # F[t*,t*] psi2: gamma(t*) >= r_des
    assert all(t.term.kind == "eventually" and t.gamma(ts) >= 0.0 for t in right)
    assert all(t.term.deactivation == ts for t in left + right)
    assert ab.switching == (ts,)
    assert np.all(ab.mask(ts) == 1.0)
    assert np.all(ab.mask(math.nextafter(ts, math.inf)) == 0.0)


def test_until_sharing_its_eventually_moves_both_parts():
    """psi2 of a's until is the same predicate as b's F: the common t* (mid of [6, 8])
    must also end a's G[0,t*] psi1 part (both parts of the until share one t*)."""
    d = _shared("(norm(a.p) <= 5) U[4,8] (norm(a.p - b.p) <= 1 & norm(a.p - [0, 1]) <= 3)",
                "F[6,10](norm(b.p - a.p) <= 1)")
    a, b = d.agent("a"), d.agent("b")
    ts = b.terms[0].tstar
    assert ts == 7.0
    for t in a.terms:
        assert t.term.deactivation == ts, (t.term.role, t.term.deactivation)
        if t.term.role == "U:right":
            assert t.tstar == ts
    assert a.switching == (ts,)


def test_shared_eventually_keeps_a_numeric_t_star_that_fits_both():
    """A numeric eventually_time is an explicit choice: when it lies in the intersection of
    the two intervals it becomes the common t* (instead of the 'mid' rule)."""
    text = SHARED.format(ta="F[2,10](norm(a.p - b.p) <= 1)", tb="F[4,12](norm(b.p - a.p) <= 1)")
    text = text.replace('name = "a"', 'name = "a"\neventually_time = 5.0', 1)
    d = build_fixed(parse_spec(text))
    assert d.agent("a").terms[0].tstar == d.agent("b").terms[0].tstar == 5.0
