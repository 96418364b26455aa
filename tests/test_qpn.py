"""Tests of the multi-row QP (tfcbf_gen.control.qpn and runtime/tfcbf_qpn.c).

100,000 random instances (tests/qpn_family.py: m = 1..6 inputs, r = 0..10 hard rows,
mixed scales, zero, duplicated and contradictory rows, infinite, one-sided and fixed
bounds) are solved by the C solver built with gcc and with clang (one ctypes call per
batch). Checked:

* gcc and clang agree bit for bit on every instance; the Python twin agrees bit for bit
  on a sample of 4,000 (pure-Python arithmetic is ~0.1-1 ms per instance);
* KKT residuals of the problem solved (main QP for status 0, fallback for status 2);
* infeasibility (status 2) against an independent LP feasibility test (scipy's HiGHS);
* the solution against OSQP on feasible instances, and against the one-row exact solver
  (tfcbf_gen.control.qp.solve_tiny) for r = 0;
* the status is always defined and the outputs always finite.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import cbuild
import qpn_family as F
from tfcbf_gen.control.qp import QPError, solve_tiny
from tfcbf_gen.control.qpn import STATUS_INFEASIBLE, iteration_cap, solve_rows

SHAPES = [(m, r) for m in range(1, 7) for r in (0, 1, 2, 3, 5, 8, 10)]
N_TOTAL = 100_002
PER_SHAPE = N_TOTAL // len(SHAPES) + 1


@pytest.fixture(scope="module")
def libs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("qpn")
    return {cc: F.build_batch(tmp, cc) for cc in cbuild.all_compilers()}


@pytest.fixture(scope="module")
def solved(libs):
    rng = np.random.default_rng(12)
    out = []
    for m, r in SHAPES:
        d = F.family(rng, PER_SHAPE, m, r)
        res = {cc: lib.solve(d) for cc, lib in libs.items()}
        out.append((m, r, d, res))
    return out


def _bits(x):
    return np.ascontiguousarray(x, dtype=np.float64).view(np.uint64)


def test_instance_count(solved):
    assert sum(len(d["p"]) for _, _, d, _ in solved) >= 100_000


def test_gcc_and_clang_bitwise_equal(solved, libs):
    if len(libs) < 2:
        pytest.fail(f"need gcc and clang, found {list(libs)}")
    for m, r, d, res in solved:
        (a, b) = res.values()
        for x, y in zip(a, b):
            assert np.array_equal(_bits(x), _bits(y)) if x.dtype == float else \
                np.array_equal(x, y), (m, r)


def test_python_bitwise_equal_to_c(solved):
    rng = np.random.default_rng(3)
    checked = 0
    for m, r, d, res in solved:
        u, eps, lam, status, iters = next(iter(res.values()))
        for k in rng.choice(len(d["p"]), size=4000 // len(SHAPES) + 1, replace=False):
            try:
                sol = solve_rows(*F.instance(d, k))
            except QPError as exc:
                assert exc.status == status[k], (m, r, k)
                continue
            assert sol.status == status[k], (m, r, k)
            assert np.array_equal(_bits(sol.u), _bits(u[k])), (m, r, k)
            assert _bits(sol.eps) == _bits(eps[k]), (m, r, k)
            assert np.array_equal(_bits(sol.lam), _bits(lam[k])), (m, r, k)
            assert sol.iters == iters[k]
            checked += 1
    assert checked > 3500


def test_outputs_defined_and_iterations_below_cap(solved):
    for m, r, d, res in solved:
        u, eps, lam, status, iters = next(iter(res.values()))
        assert set(np.unique(status)) <= {0, 2}, (m, r)
        assert np.all(np.isfinite(u)) and np.all(np.isfinite(eps)) and np.all(np.isfinite(lam))
        assert np.all(u >= d["lb"]) and np.all(u <= d["ub"])
        n_con = r + 1 + 2 * (m + r)
        assert iters.max() <= iteration_cap(m + r, n_con)


def test_kkt_residuals(solved):
    all_res = []
    for m, r, d, res in solved:
        u, eps, lam, status, _ = next(iter(res.values()))
        ok = status >= 0
        sub = {f: d[f][ok] for f in F.FIELDS}
        all_res.append(F.kkt(sub, u[ok], eps[ok], lam[ok], status[ok]))
    res = np.concatenate(all_res)
    # measured on this family (README): median 1.5e-16, 96 % <= 1e-12, 99 % <= 2e-10,
    # 99.9 % <= 4e-8, max 3e-5. The tail is the conditioning of the instance, not the
    # method: nearly dependent active rows with multipliers of 1e8 .. 1e10 (slack weights
    # up to 1e6 against q ~ 1), where any backward-stable method amplifies rounding.
    assert np.median(res) < 1e-15
    assert np.mean(res <= 1e-12) > 0.95
    assert np.quantile(res, 0.999) < 1e-7
    assert res.max() < 1e-4


def test_single_row_agrees_with_breakpoint_solver(solved):
    for m, r, d, res in solved:
        if r != 0:
            continue
        u, eps, lam, status, _ = next(iter(res.values()))
        for k in range(0, len(d["p"]), 7):
            A, c, q, p, lb, ub, un = F.instance(d, k)
            t = solve_tiny(A[0], c[0], q, p, lb, ub, un)
            scale = 1.0 + np.abs(t.u).max()
            assert np.abs(t.u - u[k]).max() <= 1e-9 * scale, (m, k)
            assert abs(t.eps - eps[k]) <= 1e-9 * (1.0 + abs(t.eps)), (m, k)


def test_infeasibility_against_lp(solved):
    from scipy.optimize import linprog
    rng = np.random.default_rng(5)
    disagree = total = 0
    for m, r, d, res in solved:
        if r == 0:
            continue
        _, _, _, status, _ = next(iter(res.values()))
        for k in rng.choice(len(d["p"]), size=40, replace=False):
            if status[k] < 0:
                continue
            A, c, q, p, lb, ub, un = F.instance(d, k)
            lp = linprog(np.zeros(m), A_ub=-A[1:], b_ub=-c[1:], bounds=list(zip(lb, ub)),
                         method="highs")
            total += 1
            disagree += (lp.status == 2) != (status[k] == STATUS_INFEASIBLE)
    # nearly infeasible instances (margins at the LP's tolerance) may go either way
    assert disagree <= 0.01 * total, (disagree, total)


def _osqp(A, c, q, p, lb, ub, un):
    import osqp
    import scipy.sparse as sp
    rows, m = A.shape
    P = sp.diags(np.append(q, p)).tocsc()
    lin = np.append(-q * un, 0.0)
    G = np.zeros((rows + m, m + 1))
    G[:rows, :m] = A
    G[0, m] = 1.0
    G[rows:, :m] = np.eye(m)
    lo = np.concatenate([c, lb])
    hi = np.concatenate([np.full(rows, np.inf), ub])
    s = osqp.OSQP()
    s.setup(P, lin, sp.csc_matrix(G), lo, hi, eps_abs=1e-10, eps_rel=1e-10, max_iter=50_000,
            polishing=True, verbose=False)
    res = s.solve(raise_error=False)
    return res.info.status_val == osqp.SolverStatus.OSQP_SOLVED, np.asarray(res.x)


def test_agrees_with_osqp(solved, capsys):
    rng = np.random.default_rng(9)
    compared = 0
    for m, r, d, res in solved:
        u, eps, _, status, _ = next(iter(res.values()))
        for k in rng.choice(np.flatnonzero(status == 0), size=12, replace=False):
            ok, x = _osqp(*F.instance(d, k))
            if not ok:
                continue
            compared += 1
            scale = 1.0 + max(np.abs(u[k]).max(), abs(eps[k]))
            assert np.abs(x[:m] - u[k]).max() <= 1e-5 * scale, (m, r, k)
    capsys.readouterr()  # OSQP's "polishing not needed" chatter
    assert compared > 300


def test_bad_input_codes_match():
    A = np.array([[1.0, 0.0], [0.0, 1.0]])
    with pytest.raises(QPError) as e:
        solve_rows(A, [0.0, math.nan], 1.0, 1.0, -1.0, 1.0)
    assert e.value.status == -2
    with pytest.raises(QPError) as e:
        solve_rows(A, [0.0, 0.0], [1.0, 0.0], 1.0, -1.0, 1.0)
    assert e.value.status == -3
    with pytest.raises(QPError) as e:
        solve_rows(A, [0.0, 0.0], 1.0, 1.0, 1.0, -1.0)
    assert e.value.status == -4


def test_infeasible_box_gives_least_violation():
    # u in [-1, 1], hard row u >= 2: infeasible; fallback: min 1/2 u^2 + 1/2 p s^2,
    # u + s >= 2, u <= 1: u = 1, s = 1 (closed form), task eps = max(0, c0 - a0 u)
    sol = solve_rows([[1.0], [1.0]], [3.0, 2.0], 1.0, 100.0, -1.0, 1.0)
    assert sol.status == STATUS_INFEASIBLE
    assert sol.u.tolist() == [1.0]
    assert sol.eps == 2.0
    assert math.isclose(sol.lam[1], 100.0, rel_tol=1e-14)  # lam = p s


@pytest.mark.parametrize("real_float", [False, True], ids=["double", "float"])
def test_c_objects_warning_free_and_no_forbidden_symbols(tmp_path, real_float):
    """tfcbf_qpn.c and tfcbf_safety.c: -Werror with the runtime's warning flags (float:
    also -Wdouble-promotion, no double libm call), no allocation, stdio or exit."""
    import re
    forbidden = re.compile(r"^(malloc|calloc|realloc|free|printf|fprintf|puts|putchar|"
                           r"exit|abort|_exit|fopen|fwrite|sprintf|snprintf)$")
    defines = ["TFCBF_REAL_FLOAT"] if real_float else []
    for cc in cbuild.all_compilers():
        for src in cbuild.runtime_sources("tfcbf_qpn.c", "tfcbf_qpn_core.c", "tfcbf_safety.c"):
            obj = cbuild.compile_object(src, tmp_path / f"{src.stem}.o", cc=cc,
                                        defines=defines, opt="-O2")
            undefined = cbuild.undefined_symbols(obj)
            assert not [s for s in undefined if forbidden.match(s)], (cc, src.name, undefined)
            if real_float:
                assert not [s for s in undefined if re.match(r"^(sqrt|fabs|pow|exp|log)$", s)]
