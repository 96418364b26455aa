"""Tests of the per-agent QP: tfcbf_gen.control.qp (exact solver), tfcbf_gen.control.qp_reference
(OSQP reference, KKT check) and the C runtime (tfcbf_qp.c, tfcbf_status.c).

What is checked, on 100,002 random instances (16,667 for each m = 1..6) of a deliberately
hostile family (scales 1e-8 .. 1e6 mixed within one instance, a = 0 and a_i = 0, c <= 0,
active/inactive/degenerate boxes, infinite bounds, unom != 0, p from 1e-8 to 1e8):

* solve_tiny satisfies the KKT conditions to <= 1e-10 relative (all instances);
* its objective equals that of an independent exact reference, the enumeration of all
  2 * 3^m active sets (vectorised over instances; all instances for m <= 4, 5,000 each
  for m = 5, 6), to 1e-9 relative;
* it is never worse than OSQP by more than 1e-9 relative, on all instances where OSQP
  reports "solved" (OSQP stops at max_iter on ~25% of this family, where a_i^2/q_i
  reaches 1e20; those are counted, not compared), and on 3,000 instances at robot scale,
  where OSQP must solve every one and agree with the exact solution within the accuracy
  its own residuals allow;
* the C solver, compiled with the warning flags as errors by every compiler on the
  machine, agrees with solve_tiny bit for bit on all instances, and returns the same
  error codes on bad input;
* the C objects reference no allocation, stdio or exit symbols; the float build
  compiles with -Wdouble-promotion -Werror and is accurate to float precision.

Measured on the 2-core development machine: the whole file takes ~25 s of CPU time (32 s
wall clock at a load average of 8); OSQP on 100,002 instances is ~18 s of that.
"""

from __future__ import annotations

import ctypes
import itertools
import math
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import cbuild
from tfcbf_gen.control import qp, qp_reference
from tfcbf_gen.spec import validate
from tfcbf_gen.control.qp import QPError, solve_tiny
from tfcbf_gen.control.qp_reference import OsqpQP, kkt_residuals, make_qp, objective
from tfcbf_gen.spec.load import load_spec

INF = math.inf
N_PER_M = 16_667
MS = (1, 2, 3, 4, 5, 6)
FIELDS = ("a", "c", "q", "p", "lb", "ub", "unom")


# ---------------------------------------------------------------------------------------
# Instance families (vectorised).


def _logu(rng, lo, hi, size):
    return 10.0 ** rng.uniform(lo, hi, size)


def _scale(rng, n):
    """Per-instance scale: 1, 1e-8, 1e6 or log-uniform in [1e-8, 1e6]."""
    k = rng.integers(0, 4, n)
    return np.choose(k, [np.ones(n), np.full(n, 1e-8), np.full(n, 1e6), _logu(rng, -8, 6, n)])


def hostile_family(rng, n, m):
    sa, su, sq = _scale(rng, n), _scale(rng, n), _scale(rng, n)
    a = sa[:, None] * rng.standard_normal((n, m))
    a[rng.random((n, m)) < 0.15] = 0.0
    a[rng.random(n) < 0.03] = 0.0
    q = sq[:, None] * _logu(rng, -1, 1, (n, m))
    q[rng.random(n) < 0.2] = 1.0
    p = np.choose(rng.integers(0, 4, n),
                  [np.ones(n), _logu(rng, -8, 8, n), _logu(rng, 3, 6, n), np.full(n, 1e6)])
    x1 = su[:, None] * rng.standard_normal((n, m))
    x2 = su[:, None] * rng.standard_normal((n, m))
    lb, ub = np.minimum(x1, x2), np.maximum(x1, x2)
    same = rng.random((n, m)) < 0.05
    ub[same] = lb[same]
    lb[rng.random((n, m)) < 0.25] = -INF
    ub[rng.random((n, m)) < 0.25] = INF
    nobox = rng.random(n) < 0.1
    lb[nobox], ub[nobox] = -INF, INF
    unom = 1.5 * su[:, None] * rng.standard_normal((n, m))
    unom[rng.random(n) < 0.3] = 0.0
    phi0 = np.sum(a * np.clip(unom, lb, ub), axis=1)
    cs = np.sum(np.abs(a), axis=1) * su + _logu(rng, -8, 0, n)
    z = np.abs(rng.standard_normal(n))
    c = np.choose(rng.integers(0, 7, n), [
        phi0 + z * cs,                          # active
        phi0 - z * cs,                          # inactive
        -z * cs,                                # c <= 0
        np.zeros(n),                            # c = 0
        phi0,                                   # exactly on the boundary
        phi0 + _logu(rng, 0, 4, n) * cs,        # beyond what the box can give
        rng.standard_normal(n) * _logu(rng, -8, 6, n),
    ])
    return dict(a=a, c=c, q=q, p=p, lb=lb, ub=ub, unom=unom)


def robot_family(rng, n, m):
    """Moderate scales, as in a closed loop of the paper's robots."""
    a = rng.standard_normal((n, m)) * _logu(rng, -2, 2, (n, 1))
    a[rng.random((n, m)) < 0.15] = 0.0
    q = _logu(rng, -1, 1, (n, m))
    p = _logu(rng, 0, 6, n)
    x1, x2 = rng.standard_normal((n, m)), rng.standard_normal((n, m))
    lb, ub = np.minimum(x1, x2), np.maximum(x1, x2)
    lb[rng.random((n, m)) < 0.25] = -INF
    ub[rng.random((n, m)) < 0.25] = INF
    unom = rng.standard_normal((n, m))
    unom[rng.random(n) < 0.3] = 0.0
    phi0 = np.sum(a * np.clip(unom, lb, ub), axis=1)
    c = phi0 + rng.standard_normal(n) * np.sum(np.abs(a), axis=1)
    return dict(a=a, c=c, q=q, p=p, lb=lb, ub=ub, unom=unom)


def _args(d, k):
    return [d[f][k] for f in FIELDS]


def solve_all(d):
    """solve_tiny on every instance of a group; unom = 0 rows are passed as None (NULL in C)."""
    rows = {f: d[f].tolist() for f in FIELDS}
    n, m = d["a"].shape
    u = np.empty((n, m))
    eps = np.empty(n)
    lam = np.empty(n)
    for k in range(n):
        un = rows["unom"][k]
        s = solve_tiny(rows["a"][k], rows["c"][k], rows["q"][k], rows["p"][k],
                       rows["lb"][k], rows["ub"][k], un if any(un) else None)
        u[k], eps[k], lam[k] = s.u, s.eps, s.lam
    return u, eps, lam


@pytest.fixture(scope="module")
def family():
    rng = np.random.default_rng(20240611)
    return {m: hostile_family(rng, N_PER_M, m) for m in MS}


@pytest.fixture(scope="module")
def tiny(family):
    return {m: solve_all(d) for m, d in family.items()}


def fscale(u, eps, q, p, unom):
    """Magnitude against which objective values are compared: the first-order change of
    the objective under relative perturbations of u, unom and eps. A plain relative test
    would be meaningless when u - unom is small against u (cancellation in u - unom)."""
    return (np.sum(q * np.abs(u - unom) * (np.abs(u) + np.abs(unom)), axis=-1)
            + p * eps * eps + 1e-300)


# ---------------------------------------------------------------------------------------
# Exact reference by active-set enumeration.


def brute_force(d, rtol=1e-12):
    """Minimum objective over all 2 * 3^m candidate active sets (u_i at lb, at ub or free;
    constraint active or not), each solved in closed form and kept if feasible. Exact: the
    optimum is one of the candidates and every kept candidate is feasible (to rtol)."""
    a, c, q, p, lb, ub, un = (d[f] for f in FIELDS)
    n, m = a.shape
    best = np.full(n, INF)
    cscale = np.abs(c) + 1e-300
    for pattern in itertools.product((0, 1, 2), repeat=m):
        st_ = np.array(pattern)
        at_lb, at_ub, free = st_ == 0, st_ == 1, st_ == 2
        fixed = np.where(at_lb, lb, np.where(at_ub, ub, 0.0))
        ok = np.all(np.isfinite(fixed), axis=1)
        fixed = np.where(np.isfinite(fixed), fixed, 0.0)
        # constraint inactive: free inputs at unom, eps = 0
        u = np.where(free, un, fixed)
        g = np.sum(a * u, axis=1)
        feas = ok & _in_box(u, lb, ub, rtol) & (g >= c - rtol * (cscale + np.sum(np.abs(a * u), 1)))
        f = objective(u, np.zeros(n), q, p, un)
        best = np.where(feas & (f < best), f, best)
        # constraint active: lam from a.u(lam) + lam/p = c
        num = c - np.sum(a * np.where(free, un, fixed), axis=1)
        den = np.sum(np.where(free, a * a / q, 0.0), axis=1) + 1.0 / p
        lam = num / den
        u = np.where(free, un + lam[:, None] * a / q, fixed)
        feas = ok & (lam >= 0.0) & _in_box(u, lb, ub, rtol)
        f = objective(u, lam / p, q, p, un)
        best = np.where(feas & (f < best), f, best)
    return best


def _in_box(u, lb, ub, rtol):
    tol = rtol * np.abs(u)
    return np.all((u >= lb - tol) & (u <= ub + tol), axis=1)


# ---------------------------------------------------------------------------------------
# Python: hand-checked cases.


def test_unbounded_closed_form():
    a, c, p = [0.3, -2.0, 1.5], 2.5, 1e4
    s = solve_tiny(a, c, 1.0, p, -INF, INF)
    lam = c / (sum(x * x for x in a) + 1.0 / p)
    assert s.status == 0
    assert s.lam == pytest.approx(lam, rel=1e-15)
    np.testing.assert_allclose(s.u, lam * np.array(a), rtol=1e-15)
    assert s.eps == pytest.approx(lam / p, rel=1e-15)


def test_inactive_returns_clipped_nominal():
    s = solve_tiny([1.0, 1.0], -1.0, [1.0, 2.0], 10.0, [-1.0, 0.5], [1.0, 2.0], [3.0, 0.0])
    assert s.lam == 0.0 and s.eps == 0.0
    assert s.u.tolist() == [1.0, 0.5]


def test_zero_row_puts_everything_on_the_slack():
    s = solve_tiny([0.0, 0.0, 0.0], 2.0, 1.0, 7.0, -1.0, 1.0, [0.1, -0.2, 0.3])
    assert s.lam == pytest.approx(2.0 * 7.0, rel=1e-15)
    assert s.eps == pytest.approx(2.0, rel=1e-15)
    assert s.u.tolist() == [0.1, -0.2, 0.3]


def test_saturated_box_and_breakpoints():
    # u_0 saturates at 1 first (breakpoint lam = 1), then u_1 at 2 (lam = 4); c beyond both
    a, q, p = [1.0, 0.5], [1.0, 1.0], 1.0
    s = solve_tiny(a, 10.0, q, p, [-1.0, -2.0], [1.0, 2.0])
    assert s.u.tolist() == [1.0, 2.0]
    assert s.lam == pytest.approx(8.0, rel=1e-15)  # 1 + 1 + lam = 10
    # c inside the second segment: phi = 1 + 0.25 lam + lam = 2 -> lam = 0.8 (u_0 free too)
    s = solve_tiny(a, 1.125, q, p, [-1.0, -2.0], [1.0, 2.0])
    assert s.lam == pytest.approx(1.125 / 2.25, rel=1e-15)


def test_fixed_input_and_duplicate_breakpoints():
    a = [1.0, 1.0, 1.0, -1.0]
    lb, ub = [0.5, -1.0, -1.0, 0.0], [0.5, 1.0, 1.0, 0.0]
    s = solve_tiny(a, 3.0, 1.0, 1e6, lb, ub)
    assert s.u.tolist() == [0.5, 1.0, 1.0, 0.0]
    assert s.eps == pytest.approx(0.5, rel=1e-12)
    assert qp_reference.kkt_residual(s, a, 3.0, 1.0, 1e6, lb, ub) < 1e-15


def test_overflowing_breakpoint_is_ignored():
    a, q = [1e-300, 1.0], [1e10, 1.0]
    s = solve_tiny(a, 0.5, q, 1.0, -1.0, 1.0)
    assert math.isfinite(s.lam) and qp_reference.kkt_residual(s, a, 0.5, q, 1.0, -1.0, 1.0) < 1e-15


BAD_INPUTS = [
    # (description, (a, c, q, p, lb, ub, unom), status)
    ("nan in a", ([1.0, math.nan], 1.0, 1.0, 1.0, -1.0, 1.0, None), qp.STATUS_ERR_NONFINITE),
    ("inf in a", ([INF, 0.0], 1.0, 1.0, 1.0, -1.0, 1.0, None), qp.STATUS_ERR_NONFINITE),
    ("inf c", ([1.0], INF, 1.0, 1.0, -1.0, 1.0, None), qp.STATUS_ERR_NONFINITE),
    ("nan c", ([1.0], math.nan, 1.0, 1.0, -1.0, 1.0, None), qp.STATUS_ERR_NONFINITE),
    ("inf p", ([1.0], 1.0, 1.0, INF, -1.0, 1.0, None), qp.STATUS_ERR_NONFINITE),
    ("nan unom", ([1.0], 1.0, 1.0, 1.0, -1.0, 1.0, [math.nan]), qp.STATUS_ERR_NONFINITE),
    ("inf q", ([1.0], 1.0, INF, 1.0, -1.0, 1.0, None), qp.STATUS_ERR_NONFINITE),
    ("q = 0", ([1.0, 1.0], 1.0, [1.0, 0.0], 1.0, -1.0, 1.0, None), qp.STATUS_ERR_WEIGHT),
    ("q < 0", ([1.0], 1.0, -1.0, 1.0, -1.0, 1.0, None), qp.STATUS_ERR_WEIGHT),
    ("p = 0", ([1.0], 1.0, 1.0, 0.0, -1.0, 1.0, None), qp.STATUS_ERR_WEIGHT),
    ("p < 0", ([1.0], 1.0, 1.0, -2.0, -1.0, 1.0, None), qp.STATUS_ERR_WEIGHT),
    ("lb > ub", ([1.0], 1.0, 1.0, 1.0, 1.0, -1.0, None), qp.STATUS_ERR_BOUNDS),
    ("lb = +inf", ([1.0], 1.0, 1.0, 1.0, INF, INF, None), qp.STATUS_ERR_BOUNDS),
    ("ub = -inf", ([1.0], 1.0, 1.0, 1.0, -INF, -INF, None), qp.STATUS_ERR_BOUNDS),
    ("nan bound", ([1.0], 1.0, 1.0, 1.0, math.nan, 1.0, None), qp.STATUS_ERR_BOUNDS),
    ("overflow", ([0.0], 1e300, 1.0, 1e300, -1.0, 1.0, None), qp.STATUS_ERR_NUMERIC),
]


@pytest.mark.parametrize("what,args,status", BAD_INPUTS, ids=[b[0] for b in BAD_INPUTS])
def test_python_rejects_bad_input(what, args, status):
    with pytest.raises(QPError) as err:
        solve_tiny(*args)
    assert err.value.status == status


def test_python_rejects_bad_shapes():
    for args in (([], 1.0, 1.0, 1.0, -1.0, 1.0), ([1.0, 2.0], 1.0, [1.0], 1.0, -1.0, 1.0)):
        with pytest.raises(QPError) as err:
            solve_tiny(*args)
        assert err.value.status == qp.STATUS_ERR_ARG
    with pytest.raises(QPError):
        make_qp("tiny", 2).solve([1.0], 1.0, 1.0, 1.0, -1.0, 1.0)
    with pytest.raises(ValueError, match="unknown QP back end"):
        make_qp("cvxopt", 2)


def test_make_qp_backends_agree():
    args = ([0.4, -1.2, 0.7], 1.3, [1.0, 2.0, 0.5], 1e3, [-1.0, -0.5, -INF], [1.0, 0.5, 0.2],
            [0.1, 0.0, -0.3])
    s_tiny = make_qp("tiny", 3).solve(*args)
    s_osqp = make_qp("osqp", 3).solve(*args)
    np.testing.assert_allclose(s_osqp.u, s_tiny.u, atol=1e-8)
    assert s_osqp.lam == pytest.approx(s_tiny.lam, rel=1e-6)


def _num(lo_exp, hi_exp, positive=False):
    """0 or +-mantissa * 10^e: spans the scales without drawing subnormal data (a result
    in the subnormal range, e.g. lam ~ 1e-314 for c = 1e-300, has lost relative precision
    by construction; that is not a defect of the solver)."""
    mag = st.builds(lambda x, e: x * 10.0 ** e, st.floats(1.0, 10.0), st.integers(lo_exp, hi_exp))
    if positive:
        return mag
    return st.just(0.0) | mag | mag.map(lambda x: -x)


@settings(max_examples=300, deadline=None)
@given(st.integers(1, 6).flatmap(lambda m: st.tuples(
    st.lists(_num(-8, 6), min_size=m, max_size=m),
    _num(-8, 8),
    st.lists(_num(-8, 6, positive=True), min_size=m, max_size=m),
    _num(-8, 8, positive=True),
    st.lists(st.tuples(_num(-8, 6) | st.just(-INF), _num(-8, 6) | st.just(INF)),
             min_size=m, max_size=m),
    st.lists(_num(-8, 6), min_size=m, max_size=m))))
def test_kkt_property(data):
    a, c, q, p, bounds, un = data
    lb = [min(x) for x in bounds]
    ub = [max(x) for x in bounds]
    s = solve_tiny(a, c, q, p, lb, ub, un)
    assert qp_reference.kkt_residual(s, a, c, q, p, lb, ub, un) <= 1e-10


# ---------------------------------------------------------------------------------------
# Python: the random family.


def test_tiny_kkt_on_family(family, tiny):
    worst = 0.0
    for m, d in family.items():
        u, eps, lam = tiny[m]
        r = kkt_residuals(u, eps, lam, *(d[f] for f in FIELDS))
        k = int(np.argmax(r))
        assert r[k] <= 1e-10, f"m={m}, instance {k}: KKT residual {r[k]:.3e}, {_args(d, k)}"
        worst = max(worst, float(r[k]))
    print(f"worst KKT residual over {len(MS) * N_PER_M} instances: {worst:.2e}")


def test_tiny_matches_active_set_enumeration(family, tiny):
    # all instances for m <= 4; the first 5,000 for m = 5, 6 (2 * 3^m candidates each:
    # the full groups would take ~8 s more)
    for m, d in family.items():
        n = N_PER_M if m <= 4 else 5_000
        d = {f: x[:n] for f, x in d.items()}
        u, eps = tiny[m][0][:n], tiny[m][1][:n]
        f_tiny = objective(u, eps, d["q"], d["p"], d["unom"])
        f_ref = brute_force(d)
        rel = np.abs(f_tiny - f_ref) / fscale(u, eps, d["q"], d["p"], d["unom"])
        k = int(np.argmax(rel))
        assert rel[k] <= 1e-9, f"m={m}, instance {k}: objective {f_tiny[k]!r} vs {f_ref[k]!r}"


def _osqp_compare(d, max_iter, exact=None):
    """OSQP on every instance of d, against the exact solutions (u, eps) (computed if not
    given). Returns (number OSQP solved, number it failed on, worst relative objective
    excess of the exact solution over OSQP's, worst input error of OSQP in units of the
    error its own dual residual allows: max_i q_i |u_osqp_i - u_i| / (10 dual_res +
    1e-9 q_i (1 + |u_i|)); about 1 at most for a strongly convex QP with diagonal P)."""
    n, m = d["a"].shape
    if exact is None:
        exact = solve_all(d)
    u_ex, eps_ex = exact[0], exact[1]
    f_ex = objective(u_ex, eps_ex, d["q"], d["p"], d["unom"])
    scale = fscale(u_ex, eps_ex, d["q"], d["p"], d["unom"])
    solver = OsqpQP(m, max_iter=max_iter)
    solved = failed = 0
    worst_f = worst_u = 0.0
    for k in range(n):
        a, c, q, p, lb, ub, un = args = _args(d, k)
        try:
            so = solver.solve(*args)
        except QPError:
            failed += 1
            continue
        solved += 1
        # OSQP's point made feasible (it meets its own tolerances only), then compared
        uo = np.clip(so.u, lb, ub)
        eo = max(so.eps, c - float(a @ uo), 0.0)
        f_o = objective(uo, eo, q, p, un)
        worst_f = max(worst_f, (f_ex[k] - f_o) / max(abs(f_o), scale[k]))
        bound = 10.0 * solver.info.dual_res + 1e-9 * q * (1.0 + np.abs(u_ex[k]))
        worst_u = max(worst_u, float(np.max(q * np.abs(so.u - u_ex[k]) / bound)))
    return solved, failed, worst_f, worst_u


def test_tiny_never_worse_than_osqp(family, tiny):
    # All 100,002 instances. OSQP with max_iter = 2,000 solves ~76% of this family (the
    # rest stop at max_iter on badly scaled data and are counted, not compared); measured
    # 14-18 s on 2 cores. max_iter = 4,000 solves ~78% in ~21 s and
    # 20,000 ~83% in ~48 s, so the cap buys time, not coverage.
    total_solved = total_failed = 0
    for m, d in family.items():
        solved, failed, worst_f, _ = _osqp_compare(d, 2_000, tiny[m])
        assert worst_f <= 1e-9, f"m={m}: tiny worse than OSQP by {worst_f:.3e} relative"
        total_solved += solved
        total_failed += failed
    print(f"OSQP solved {total_solved} of {total_solved + total_failed} instances")
    assert total_solved >= 0.65 * (total_solved + total_failed), (total_solved, total_failed)


def test_osqp_reference_at_robot_scale():
    rng = np.random.default_rng(7)
    for m in (2, 3, 4, 6):
        d = robot_family(rng, 750, m)
        solved, failed, worst_f, worst_u = _osqp_compare(d, 50_000)
        assert failed == 0, f"m={m}: OSQP failed on {failed} of 750"
        assert worst_f <= 1e-9, f"m={m}: tiny worse than OSQP by {worst_f:.3e} relative"
        # OSQP's tolerances bound its residuals, not its error: with a large slack weight the
        # multiplier (~1e7) makes the dual residual allowed by eps_rel ~1e-4, and the inputs
        # of OSQP are then off by that much (seen: 2.4e-4 on a component with a_i = 0).
        assert worst_u <= 1.0, f"m={m}: OSQP's inputs off by {worst_u:.2f} x its dual residual"


# ---------------------------------------------------------------------------------------
# C runtime.

QP_SOURCES = ("tfcbf_qp.c", "tfcbf_status.c")

BATCH_C = r"""
#include <stddef.h>
#include "tfcbf_qp.h"

/* Every instance through tfcbf_qp_solve, or with row != 0 through tfcbf_qp_solve_row
 * (unom then unused: NULL; weights and box trusted). */
int tfcbf_test_batch(int n, int m, const tfcbf_real *a, const tfcbf_real *c,
                     const tfcbf_real *q, const tfcbf_real *p, const tfcbf_real *lb,
                     const tfcbf_real *ub, const tfcbf_real *unom, const int *use_unom,
                     tfcbf_real *u, tfcbf_real *eps, tfcbf_real *lam, int *status, int row);

int tfcbf_test_batch(int n, int m, const tfcbf_real *a, const tfcbf_real *c,
                     const tfcbf_real *q, const tfcbf_real *p, const tfcbf_real *lb,
                     const tfcbf_real *ub, const tfcbf_real *unom, const int *use_unom,
                     tfcbf_real *u, tfcbf_real *eps, tfcbf_real *lam, int *status, int row)
{
    tfcbf_real work[TFCBF_QP_WORK_SIZE(16)];
    int k;
    if (m > 16) {
        return -1;
    }
    for (k = 0; k < n; ++k) {
        size_t o = (size_t)k * (size_t)m;
        status[k] = row ? tfcbf_qp_solve_row(m, a + o, c[k], q + o, p[k], lb + o, ub + o, work,
                                             u + o, eps + k, lam + k)
                        : tfcbf_qp_solve(m, a + o, c[k], q + o, p[k], lb + o, ub + o,
                                         use_unom[k] ? unom + o : NULL, work, u + o,
                                         eps + k, lam + k);
    }
    return 0;
}
"""


class CLib:
    def __init__(self, path, real):
        self.lib = ctypes.CDLL(str(path))
        self.real = real
        ct = ctypes.c_float if real == np.float32 else ctypes.c_double
        ptr = ctypes.POINTER(ct)
        self.ptr = ptr
        self.ct = ct
        arr = np.ctypeslib.ndpointer(dtype=real, flags="C_CONTIGUOUS")
        iarr = np.ctypeslib.ndpointer(dtype=np.intc, flags="C_CONTIGUOUS")
        f = self.lib.tfcbf_test_batch
        f.argtypes = ([ctypes.c_int, ctypes.c_int] + [arr] * 7 + [iarr] + [arr] * 3 + [iarr]
                      + [ctypes.c_int])
        f.restype = ctypes.c_int
        g = self.lib.tfcbf_qp_solve
        g.argtypes = [ctypes.c_int, ptr, ct, ptr, ct, ptr, ptr, ptr, ptr, ptr, ptr, ptr]
        g.restype = ctypes.c_int
        h = self.lib.tfcbf_status_message
        h.argtypes = [ctypes.c_int]
        h.restype = ctypes.c_char_p

    def batch(self, d, row=False):
        """Every instance through tfcbf_qp_solve, or (row) through tfcbf_qp_solve_row, which
        does not use unom (NULL)."""
        n, m = d["a"].shape
        cv = {f: np.ascontiguousarray(d[f], dtype=self.real) for f in FIELDS}
        use = np.ascontiguousarray(np.any(d["unom"] != 0.0, axis=1), dtype=np.intc)
        u = np.zeros((n, m), dtype=self.real)
        eps = np.zeros(n, dtype=self.real)
        lam = np.zeros(n, dtype=self.real)
        status = np.zeros(n, dtype=np.intc)
        rc = self.lib.tfcbf_test_batch(n, m, *(cv[f] for f in FIELDS), use, u, eps, lam, status,
                                       int(row))
        assert rc == 0
        return u, eps, lam, status

    def solve(self, m, a, c, q, p, lb, ub, unom, sentinel=-7.25):
        """One call; None for a pointer argument passes NULL. Returns (status, u, eps, lam)."""
        def vec(x):
            if x is None:
                return None
            x = np.asarray(x, dtype=float)
            x = np.broadcast_to(x, (max(m, 1),)) if x.ndim == 0 else x
            return (self.ct * len(x))(*x.tolist())
        u = (self.ct * max(m, 1))(*([sentinel] * max(m, 1)))
        eps, lam = self.ct(sentinel), self.ct(sentinel)
        work = (self.ct * max(2 * m, 1))()
        rc = self.lib.tfcbf_qp_solve(m, vec(a), c, vec(q), p, vec(lb), vec(ub), vec(unom), work,
                                     u, ctypes.byref(eps), ctypes.byref(lam))
        return rc, list(u), eps.value, lam.value


def _build(tmp_path_factory, cc, real_float):
    tmp = tmp_path_factory.mktemp("cqp")
    (tmp / "batch.c").write_text(BATCH_C)
    sources = cbuild.runtime_sources(*QP_SOURCES) + [tmp / "batch.c"]
    defines = ["TFCBF_REAL_FLOAT"] if real_float else []
    path = cbuild.build_shared(sources, tmp / "libtfcbfqp.so", cc=cc, defines=defines)
    return CLib(path, np.float32 if real_float else np.float64)


@pytest.fixture(scope="module")
def clibs(tmp_path_factory):
    """The double build by every compiler found (gcc and clang when present). No compiler
    is an error, not a skip."""
    return {cc: _build(tmp_path_factory, cc, False) for cc in cbuild.all_compilers()}


def test_compiler_available():
    cc = cbuild.find_cc()  # raises CompilerNotFound: the C tests must not pass without one
    assert cc


def _bits(x):
    return np.ascontiguousarray(x, dtype=np.float64).view(np.uint64)


def test_c_bitwise_equal_to_python(clibs, family, tiny):
    for cc, lib in clibs.items():
        for m, d in family.items():
            u, eps, lam, status = lib.batch(d)
            assert np.all(status == 0), f"{cc}, m={m}: status {np.unique(status)}"
            pu, peps, plam = tiny[m]
            for name, cval, pval in (("u", u, pu), ("eps", eps, peps), ("lam", lam, plam)):
                diff = np.nonzero((_bits(cval) != _bits(pval)).reshape(len(pval), -1)
                                  .any(axis=1))[0]
                assert diff.size == 0, (f"{cc}, m={m}: {name} differs in {diff.size} instances, "
                                        f"first {diff[0]}: C {cval[diff[0]]!r} vs Python "
                                        f"{pval[diff[0]]!r}; {_args(d, diff[0])}")


def test_c_solve_row_is_solve_without_the_weight_and_box_check(clibs, family):
    """tfcbf_qp_solve_row (the step's entry: weights and box are checked constant data)
    computes what tfcbf_qp_solve computes with unom = NULL, bit for bit, statuses included;
    bad rows are still rejected."""
    for cc, lib in clibs.items():
        for m, d in family.items():
            d0 = dict(d, unom=np.zeros_like(d["unom"]))
            # bad rows among them: NaN, +inf in a; -inf, NaN in c
            d0["a"] = d0["a"].copy()
            d0["c"] = d0["c"].copy()
            d0["a"][0, 0], d0["a"][1, -1] = math.nan, INF
            d0["c"][2], d0["c"][3] = -INF, math.nan
            ref = lib.batch(d0)
            got = lib.batch(d0, row=True)
            assert list(ref[3][:4]) == [qp.STATUS_ERR_NONFINITE] * 4, (cc, m, ref[3][:4])
            assert np.array_equal(got[3], ref[3]), (cc, m)
            ok = ref[3] == 0
            for r, g in zip(ref[:3], got[:3]):
                r, g = r.reshape(len(ok), -1)[ok], g.reshape(len(ok), -1)[ok]
                assert np.array_equal(_bits(r), _bits(g)), (cc, m)


def test_controller_weights_and_boxes_pass_the_qp_check_in_float_and_double():
    """What tfcbf_qp_solve_row trusts: every input weight, slack weight and box the spec
    language accepts (validate.RANGES, MAX_MAGNITUDE, lb <= ub) passes the QP's own check
    in double and rounded to float (positive normal weights, a non-empty box), and so does
    every agent of the shipped and test specs."""
    def as_float(v):
        return float(np.float32(v))

    q_lo, q_hi = validate.RANGES["input_weight"]
    p_lo, p_hi = validate.RANGES["slack_weight"]
    big = validate.MAX_MAGNITUDE
    boxes = [(-big, big), (big, big), (-big, -big), (-INF, INF), (-INF, -big), (big, INF),
             (1.0, 1.0 + 1e-15), (-1e-300, 1e-300)]
    for to in (float, as_float):
        for q, pw, (lb, ub) in itertools.product((q_lo, q_hi), (p_lo, p_hi), boxes):
            assert qp.check_weights_box(1, [to(q)], to(pw), [to(lb)], [to(ub)],
                                        [0.0]) == qp.STATUS_OK, (q, pw, lb, ub)
    assert qp.check_weights_box(1, [0.0], 1.0, [0.0], [1.0], [0.0]) != qp.STATUS_OK
    root = cbuild.ROOT
    paths = sorted((root / "specs").glob("*.toml")) + sorted((root / "tests" / "specs")
                                                             .glob("*.toml"))
    assert len(paths) >= 6
    for path in paths:
        for a in load_spec(path).agents:
            m = a.model.m
            for to in (float, as_float):
                st_ = qp.check_weights_box(m, [to(v) for v in a.input_weight],
                                           to(a.tuning.slack_weight), [to(v) for v in a.u_min],
                                           [to(v) for v in a.u_max], [0.0] * m)
                assert st_ == qp.STATUS_OK, (path.name, a.name)


def test_c_special_cases_bitwise(clibs):
    cases = [
        ([0.3, -2.0, 1.5], 2.5, [1.0] * 3, 1e4, [-INF] * 3, [INF] * 3, None),
        ([0.0, 0.0, 0.0], 2.0, [1.0] * 3, 7.0, [-1.0] * 3, [1.0] * 3, [0.1, -0.2, 0.3]),
        ([1.0, 0.5], 10.0, [1.0, 1.0], 1.0, [-1.0, -2.0], [1.0, 2.0], None),
        ([1.0, 1.0, 1.0, -1.0], 3.0, [1.0] * 4, 1e6, [0.5, -1.0, -1.0, 0.0],
         [0.5, 1.0, 1.0, 0.0], None),
        ([1e-300, 1.0], 0.5, [1e10, 1.0], 1.0, [-1.0, -1.0], [1.0, 1.0], None),
        ([-0.0, 2.0], -0.0, [1.0, 1.0], 1.0, [-0.0, -1.0], [0.0, 1.0], [-0.0, 0.0]),
    ]
    for cc, lib in clibs.items():
        for a, c, q, p, lb, ub, un in cases:
            s = solve_tiny(a, c, q, p, lb, ub, un)
            rc, u, eps, lam = lib.solve(len(a), a, c, q, p, lb, ub, un)
            assert rc == 0
            assert _bits(u).tolist() == _bits(s.u).tolist(), (cc, a, u, s.u)
            assert _bits([eps, lam]).tolist() == _bits([s.eps, s.lam]).tolist(), (cc, a)


@pytest.mark.parametrize("what,args,status", BAD_INPUTS, ids=[b[0] for b in BAD_INPUTS])
def test_c_error_codes_match_python(clibs, what, args, status):
    a, c, q, p, lb, ub, un = args
    for cc, lib in clibs.items():
        rc, u, eps, lam = lib.solve(len(a), a, c, q, p, lb, ub, un)
        assert rc == status, (cc, what, rc)
        if status != qp.STATUS_ERR_NUMERIC:  # outputs untouched on rejected input
            assert u == [-7.25] * len(a) and eps == -7.25 and lam == -7.25, (cc, what)


def test_c_null_and_dimension_errors(clibs):
    good = dict(a=[1.0, 2.0], c=1.0, q=[1.0, 1.0], p=1.0, lb=[-1.0, -1.0], ub=[1.0, 1.0])
    for cc, lib in clibs.items():
        assert lib.solve(0, **good, unom=None)[0] == qp.STATUS_ERR_ARG
        assert lib.solve(-3, **good, unom=None)[0] == qp.STATUS_ERR_ARG
        for key in ("a", "q", "lb", "ub"):
            bad = dict(good, **{key: None})
            assert lib.solve(2, **bad, unom=None)[0] == qp.STATUS_ERR_ARG, (cc, key)
        f = lib.lib.tfcbf_qp_solve
        u = (lib.ct * 2)()
        w = (lib.ct * 4)()
        e, lm = lib.ct(), lib.ct()
        arr = (lib.ct * 2)(1.0, 1.0)
        args = [2, arr, 1.0, arr, 1.0, (lib.ct * 2)(-1.0, -1.0), arr, None]
        assert f(*args, None, u, ctypes.byref(e), ctypes.byref(lm)) == qp.STATUS_ERR_ARG
        assert f(*args, w, None, ctypes.byref(e), ctypes.byref(lm)) == qp.STATUS_ERR_ARG
        assert f(*args, w, u, None, ctypes.byref(lm)) == qp.STATUS_ERR_ARG
        assert f(*args, w, u, ctypes.byref(e), None) == qp.STATUS_ERR_ARG
        assert f(*args, w, u, ctypes.byref(e), ctypes.byref(lm)) == qp.STATUS_OK


def test_status_codes_and_messages_match_header(clibs):
    header = (cbuild.RUNTIME_DIR / "tfcbf_types.h").read_text()
    enum = dict((name, int(val)) for name, val in
                re.findall(r"\bTFCBF_([A-Z_]+)\s*=\s*(-?\d+)", header))
    python = {name[len("STATUS_"):]: getattr(qp, name) for name in dir(qp)
              if name.startswith("STATUS_") and name != "STATUS_MESSAGES"}
    assert enum == python
    for cc, lib in clibs.items():
        for code, text in qp.STATUS_MESSAGES.items():
            assert lib.lib.tfcbf_status_message(code).decode() == text, (cc, code)
        assert lib.lib.tfcbf_status_message(12345).decode() == "unknown status"


FORBIDDEN = re.compile(
    r"^_*(malloc|calloc|realloc|free|aligned_alloc|posix_memalign|printf|fprintf|sprintf|"
    r"snprintf|vprintf|vfprintf|puts|fputs|putchar|fputc|fwrite|fopen|stdout|stderr|exit|"
    r"_Exit|abort|atexit|assert_fail|assert)(@.*)?$")


@pytest.mark.parametrize("real_float", [False, True], ids=["double", "float"])
def test_c_objects_warning_free_and_no_forbidden_symbols(tmp_path, real_float):
    defines = ["TFCBF_REAL_FLOAT"] if real_float else []
    compilers = cbuild.all_compilers()
    for cc in compilers:
        for opt in ("-O0", "-O2", "-Os"):
            for src in cbuild.runtime_sources(*QP_SOURCES):
                obj = cbuild.compile_object(src, tmp_path / f"{src.stem}.o", cc=cc,
                                            defines=defines, opt=opt)
                undefined = cbuild.undefined_symbols(obj)
                bad = [s for s in undefined if FORBIDDEN.match(s)]
                assert not bad, f"{cc} {opt} {src.name}: references {bad}"
                # the float build must not call double libm functions either
                if real_float:
                    assert not [s for s in undefined if re.match(r"^(sqrt|fabs|pow|exp|log)$", s)]


def test_c_float_build_accuracy(tmp_path_factory):
    # -DTFCBF_REAL_FLOAT with -Wdouble-promotion -Werror (in cbuild.WARNING_FLAGS)
    rng = np.random.default_rng(11)
    for cc in cbuild.all_compilers():
        lib = _build(tmp_path_factory, cc, True)
        for m in (1, 3, 6):
            d = robot_family(rng, 2_000, m)
            d32 = {f: d[f].astype(np.float32).astype(np.float64) for f in FIELDS}
            u, eps, lam, status = lib.batch(d32)
            assert np.all(status == 0)
            r = kkt_residuals(u.astype(float), eps.astype(float), lam.astype(float),
                              *(d32[f] for f in FIELDS))
            # measured worst ~2e-7 (a few float ulps)
            assert np.max(r) <= 1e-6, f"{cc}, m={m}: float KKT residual {np.max(r):.2e}"
