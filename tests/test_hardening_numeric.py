"""Issue 13, the numerical and behavioural items: QP overflow status in C and Python
(item 6), Ctrl-C (item 7), undetermined robustness (item 8), parameters that pass check
also run (item 10), step edge cases (item 11), messages (item 12), period cap and progress
(item 13)."""

from __future__ import annotations

import ctypes
import json
import math
import re
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import cbuild
from tfcbf_gen import api
from tfcbf_gen.io import folders
from tfcbf_gen.control import qp
from builds import build_fixed
from tfcbf_gen.control.controller import Controller
from tfcbf_gen.errors import SpecError
from tfcbf_gen.spec.load import parse_spec
from tfcbf_gen.harness.folder import controller_files

CLI = [sys.executable, "-m", "tfcbf_gen"]
ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "specs" / "paper_example.toml"

ONE = """
name = "{name}"
[time]
horizon = 4.0
dt = 0.05
[defaults]
delta = 0.1
{defaults}
[barrier]
{barrier}
[analysis]
delta_method = "fixed"
[[agents]]
name = "a"
model = "single_integrator"
params = {{ dim = 2 }}
x0 = [0.0, 0.0]
u_max = 2.0
task = "{task}"
"""
TASK = "G[0,1](a.p[0] >= -1) & F[0,3](a.p[0] >= 1)"


def one(name="one", defaults="", barrier="", task=TASK) -> str:
    return ONE.format(name=name, defaults=defaults, barrier=barrier, task=task)


def run(*args, cwd=None, **kw):
    return subprocess.run(CLI + [str(a) for a in args], capture_output=True, text=True,
                          cwd=cwd, env=cbuild.tfcbf_env(), **kw)


# ------------------------------------------------------------------------------ item 6


@pytest.fixture(scope="module")
def cqp(tmp_path_factory):
    out = tmp_path_factory.mktemp("qp") / "libqp.so"
    cbuild.build_shared(cbuild.runtime_sources("tfcbf_qp.c", "tfcbf_status.c"), out,
                        include_dirs=[cbuild.RUNTIME_DIR])
    lib = ctypes.CDLL(str(out))
    dp = ctypes.POINTER(ctypes.c_double)
    lib.tfcbf_qp_solve.argtypes = [ctypes.c_int, dp, ctypes.c_double, dp, ctypes.c_double,
                                   dp, dp, dp, dp, dp, dp, dp]
    lib.tfcbf_status_message.restype = ctypes.c_char_p

    def solve(a, c, q, p, lb, ub):
        m = len(a)
        arr = lambda v: (ctypes.c_double * m)(*v)  # noqa: E731
        u, work = (ctypes.c_double * m)(), (ctypes.c_double * (2 * m))()
        eps, lam = ctypes.c_double(), ctypes.c_double()
        st_ = lib.tfcbf_qp_solve(m, arr(a), c, arr(q), p, arr(lb), arr(ub), None, work, u,
                                 ctypes.byref(eps), ctypes.byref(lam))
        return st_, list(u), eps.value, lam.value
    solve.message = lambda s: lib.tfcbf_status_message(s).decode()
    return solve


def _py(a, c, q, p, lb, ub):
    try:
        s = qp.solve_tiny(a, c, q, p, lb, ub)
        return qp.STATUS_OK, s.u.tolist(), s.eps, s.lam
    except qp.QPError as exc:
        return exc.status, None, None, None


@pytest.mark.parametrize("a, c, q, p", [
    ([1.0], 1.0, [1.0], 5e-324),          # 1/p overflows
    ([1.3e155], 1.0, [1.0], 1e6),         # a_i^2 overflows
    ([1e-5, 1.0], 1.0, [1e-320, 1.0], 1.0),  # a_i^2/q_i with a subnormal q_i
])
def test_item6_qp_overflow_is_a_distinct_status(cqp, a, c, q, p):
    inf = [math.inf] * len(a)
    status, *_ = cqp(a, c, q, p, [-x for x in inf], inf)
    assert status == qp.STATUS_ERR_OVERFLOW == -7
    assert _py(a, c, q, p, [-x for x in inf], inf)[0] == status
    assert cqp.message(status) == qp.STATUS_MESSAGES[status]


def _bits(values) -> list[bytes]:
    """The IEEE encodings of every number in ``values`` (scalars or vectors)."""
    return [struct.pack("<d", x) for v in values for x in np.ravel(v).tolist()]


_mag = st.builds(lambda s, e: s * 10.0 ** e, st.sampled_from([-1.0, 1.0, 1.7]),
                 st.integers(-320, 307))


@settings(max_examples=300, deadline=None)
@given(st.integers(1, 3).flatmap(lambda m: st.tuples(
    st.lists(_mag, min_size=m, max_size=m), _mag,
    st.lists(_mag.map(abs), min_size=m, max_size=m), _mag.map(abs))))
def test_item6_ok_always_meets_the_constraint_and_c_agrees(cqp, data):
    """Extreme magnitudes: whenever the status is OK, a.u + eps >= c holds (checked in
    exact rational arithmetic), and C and Python agree bit for bit on status and output."""
    from fractions import Fraction
    a, c, q, p = data
    m = len(a)
    lb, ub = [-math.inf] * m, [math.inf] * m
    cs = cqp(a, c, q, p, lb, ub)
    ps = _py(a, c, q, p, lb, ub)
    assert cs[0] == ps[0]
    if cs[0] == qp.STATUS_OK:
        assert _bits(cs[1:]) == _bits(ps[1:])  # bit for bit: -0.0 is not 0.0
        u, eps = cs[1], cs[2]
        g = sum(Fraction(ai) * Fraction(ui) for ai, ui in zip(a, u)) + Fraction(eps) - Fraction(c)
        scale = abs(Fraction(c)) + Fraction(eps) + sum(abs(Fraction(ai) * Fraction(ui))
                                                       for ai, ui in zip(a, u))
        assert g >= -Fraction(1, 10**8) * scale


# ----------------------------------------------------------------------------- item 10


@pytest.mark.parametrize("line, where", [
    ("slack_weight = 1e-320", "defaults.slack_weight"),
    ("input_weight = 1e-320", "defaults.input_weight"),
    ("eta = 1e-300", "defaults.eta"),
])
def test_item10_weights_outside_their_range_are_refused(line, where):
    with pytest.raises(SpecError, match="outside the accepted range") as info:
        parse_spec(one(defaults=line))
    assert info.value.location.path == where


@pytest.mark.parametrize("line, where", [
    ("r_des = 1e7", "barrier.r_des"),
    ("r_des = [0.5, 1e7]", "barrier.r_des[1]"),  # a list entry is checked like a scalar
])
def test_item10_r_des_outside_its_range_is_refused_also_in_a_list(line, where):
    with pytest.raises(SpecError, match="outside the accepted range") as info:
        parse_spec(one(barrier=line))
    assert info.value.location.path == where


def test_item10_gamma0_fraction_minus_1e300_is_refused():
    with pytest.raises(SpecError, match="outside the accepted range"):
        parse_spec(one(barrier="gamma0_fraction = -1e300"))
    with pytest.raises(SpecError, match="outside the accepted range"):
        parse_spec(one(barrier="smoothing = 1e-300"))


@pytest.mark.parametrize("defaults, barrier", [
    ("", "gamma0_fraction = -1000.0"), ("slack_weight = 1e-6", ""), ("slack_weight = 1e12", ""),
    ("input_weight = 1e-6", ""), ("input_weight = 1e6", ""), ("eta = 1e-3", ""),
    ("eta = 1e6", ""), ("alpha = 1e6\nbeta = 1e6", ""), ("", "decay_factor = 1000.0"),
    ("", "smoothing = 1e-12"), ("", "smoothing = 1.0"),
])
def test_item10_every_range_edge_simulates_and_generates(defaults, barrier, tmp_path):
    spec = parse_spec(one(defaults=defaults, barrier=barrier))
    design = build_fixed(spec)
    traj = api.simulate(design, delta={"a": 0.1})
    assert np.all(np.isfinite(traj.x["a"])) and np.all(np.isfinite(traj.u["a"]))
    d = api.deltas(design)
    files = controller_files(design, d)
    literals = re.findall(r"TFCBF_R\(([^)]*)\)", files["one.c"].decode())
    assert literals and all(math.isfinite(float(v)) for v in literals)
    json.loads(files["manifest.json"], parse_constant=lambda c: pytest.fail(f"{c} in manifest"))


# ----------------------------------------------------------------------------- item 11


def _step_lib(tmp_path, text):
    spec = parse_spec(text)
    design = build_fixed(spec)
    folder = tmp_path / "gen"
    folders.write_folder(controller_files(design, api.deltas(design)), folder)
    cc = cbuild.find_cc()
    objs = cbuild.compile_generated(folder, spec.name, tmp_path / "obj", cc=cc, extra=["-fPIC"],
                                    sources=cbuild.generated_sources(folder, spec.name)[
                                        "controller"])
    so = tmp_path / "libstep.so"
    cbuild.run([cc, "-shared", "-o", so, *objs.values(), "-lm"])
    lib = ctypes.CDLL(str(so))
    f = getattr(lib, f"{spec.name}_a_step")
    dp = ctypes.POINTER(ctypes.c_double)
    f.argtypes = [dp, ctypes.c_double, dp, dp, dp]

    def c_step(xbar, t):
        u = (ctypes.c_double * 2)()
        eps, H = ctypes.c_double(), ctypes.c_double()
        return f((ctypes.c_double * 2)(*xbar), t, u, ctypes.byref(eps), ctypes.byref(H)), H.value

    ctrl = Controller(design.agents[0], 0.1)

    def py_step(xbar, t):
        try:
            r = ctrl.step(np.asarray(xbar, dtype=float), t)
            return r.status, r.H
        except qp.QPError as exc:
            return exc.status, None
    return c_step, py_step, design


def test_item11_step_edge_cases_have_defined_statuses(tmp_path):
    c_step, py_step, design = _step_lib(tmp_path, one(name="edge"))
    nan = math.nan
    cases = [  # (xbar, t, status)
        ([0.0, 0.0], -1.0, qp.STATUS_ERR_TIME),          # negative t refused
        ([0.0, 0.0], -1e4, qp.STATUS_ERR_TIME),          # was -2 "non-finite input"
        ([nan, nan], 10.0, qp.STATUS_ERR_NONFINITE),     # a NaN state after the horizon
        ([0.0, nan], 0.5, qp.STATUS_ERR_NONFINITE),      # a NaN in a component h ignores
        ([0.0, 0.0], nan, qp.STATUS_ERR_NONFINITE),
        ([1e300, 0.0], 0.5, qp.STATUS_ERR_OVERFLOW),     # finite input, rho(H) overflows
        ([0.0, 0.0], 10.0, qp.STATUS_INACTIVE),
        ([0.0, 0.0], 0.5, qp.STATUS_OK),
    ]
    for xbar, t, status in cases:
        c, p = c_step(xbar, t), py_step(xbar, t)
        assert c[0] == p[0] == status, (xbar, t, c, p)
        if status == qp.STATUS_OK:
            assert c[1] == p[1]


def test_item11_a_discharged_term_cannot_override_the_mask(tmp_path):
    """At t = 2 the G[0,1] term on p1 is discharged; with p1 = -2e20 its h ~ -2e20 would, as
    h + 1e20, dominate the smooth minimum (H ~ -1e20).  Masked as the constant BIG it does
    not: H is exactly that of the one active term, h2 - gamma2(t) with h2 = p0 - 1."""
    task = "G[0,1](a.p[1] >= -1) & F[0,3](a.p[0] >= 1)"
    c_step, py_step, design = _step_lib(tmp_path, one(name="mask", task=task))
    ab = design.agents[0]
    assert ab.mask(2.0).tolist() == [0.0, 1.0]
    H, *_ = ab.evaluate(np.array([0.0, -2e20]), 2.0)
    assert H == (0.0 - 1.0) - float(ab.terms[1].gamma(2.0))
    assert c_step([0.0, -2e20], 2.0)[1] == H == py_step([0.0, -2e20], 2.0)[1]


# ------------------------------------------------------------------------------ item 7


def _interrupt(args, after: float, cwd=None):
    proc = subprocess.Popen(CLI + [str(a) for a in args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=cwd, env=cbuild.tfcbf_env(
                                TFCBF_CACHE=str(cwd / "fresh-cache")))
    time.sleep(after)
    proc.send_signal(signal.SIGINT)
    t0 = time.monotonic()
    out, err = proc.communicate(timeout=60)
    return proc.returncode, time.monotonic() - t0, err


@pytest.mark.parametrize("after", [1.5, 4.0])
def test_item7_ctrl_c_during_bounds_exits_130(tmp_path, after):
    code, secs, err = _interrupt(["bounds", PAPER], after, cwd=tmp_path)
    assert code == 130, err
    assert secs < 10 and "Traceback" not in err and "interrupted" in err


def test_item7_ctrl_c_during_simulate_leaves_nothing_half_written(tmp_path):
    code, _, err = _interrupt(["simulate", PAPER, "-o", "out/t.csv"], 3.0, cwd=tmp_path)
    assert code == 130, err
    out = tmp_path / "out"
    assert not out.exists() or list(out.iterdir()) == []


# ------------------------------------------------------------------------------ item 8


def test_item8_cut_trajectory_is_undetermined(tmp_path):
    spec = tmp_path / "one.toml"
    spec.write_text(one())
    csv = tmp_path / "t.csv"
    assert run("simulate", spec, "-o", csv).returncode == 0
    lines = csv.read_text().splitlines()
    cut = tmp_path / "cut.csv"
    cut.write_text("\n".join(lines[:41]) + "\n")  # t = 0 .. 2 of 4 s: F[0,3] not covered
    proc = run("robustness", spec, cut, "--json")
    doc = json.loads(proc.stdout)["agents"]["a"]
    assert proc.returncode == 0 and doc["satisfied"] is None and doc["robustness"] is None
    assert "F[0,3]" in doc["reason"] and doc["operators"][1]["covered"] is False
    text = run("robustness", spec, cut).stdout
    assert "undetermined" in text and "not covered" in text
    full = json.loads(run("robustness", spec, csv, "--json").stdout)["agents"]["a"]
    assert full["satisfied"] is True and "reason" not in full
    plot = run("plot", cut, "--spec", spec, "-o", tmp_path / "plots")
    assert plot.returncode == 0 and "say nothing about the rest" in plot.stderr


# ----------------------------------------------------------------------------- item 12


def test_item12_bom_csv_and_messages_name_the_right_file(tmp_path):
    spec = tmp_path / "one.toml"
    spec.write_bytes(b"\xef\xbb\xbf" + one().encode())
    csv = tmp_path / "t.csv"
    assert run("simulate", spec, "-o", csv).returncode == 0
    bom = tmp_path / "bom.csv"
    bom.write_bytes(b"\xef\xbb\xbf" + csv.read_bytes())
    assert run("robustness", spec, bom).returncode == 0
    bad = tmp_path / "bad.csv"
    bad.write_text("t,a.x0\n0,1\n")
    proc = run("robustness", spec, bad)
    assert proc.returncode == 2 and proc.stderr.startswith(f"{bad}: error:"), proc.stderr


def test_item12_sup_h_limit_has_its_own_message():
    with pytest.raises(SpecError, match="above the limit 1e\\+09 of the tool"):
        build_fixed(parse_spec(one(task="F[0,3](1e9 * a.p[0] >= 1e9)")))  # sup h = 5e9


# ----------------------------------------------------------------------------- item 13


def test_item13_period_cap_is_stated_with_its_reason():
    text = one().replace("horizon = 4.0\ndt = 0.05", "horizon = 100.0\ndt = 0.000001")
    with pytest.raises(SpecError, match="the limit is 10,000,000 \\(memory and run time") as info:
        parse_spec(text)
    assert info.value.location.path == "time.dt"


def test_item13_simulations_show_progress_on_a_terminal(monkeypatch, capsys):
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)
    design = build_fixed(parse_spec(one()))
    api.simulate(design, delta={"a": 0.1}, progress="delta estimate, run 1")
    err = capsys.readouterr().err
    assert "delta estimate, run 1 [" in err and "100%" in err


@pytest.mark.parametrize("old, new, where", [
    ("x0 = [0.0, 0.0]", "x0 = [1e300, 0.0]", "agents[0].x0[0]"),
    ("u_max = 2.0", "u_max = 1e300", "agents[0].u_max[0]"),
])
def test_item10_huge_states_and_bounds_are_refused(old, new, where):
    """x0 = 1e300 passed check and then overflowed rho(H) at t = 0."""
    with pytest.raises(SpecError, match="exceeds the magnitude 1e\\+09") as info:
        parse_spec(one().replace(old, new))
    assert info.value.location.path == where


def test_item7_ctrl_c_at_any_moment_of_bounds_exits_130(tmp_path):
    """Interrupts spread over `python -m tfcbf_gen bounds` after start-up (the existing
    item-7 times are 1.5 and 4 s): each run exits 130 without a traceback.  CPython's -m
    path ended some runs by SIGINT (-2) after "interrupted" when a C extension's callback had
    seen the KeyboardInterrupt first (measured here at 0.4-0.7 s and 1.2 s; which moments
    depends on the machine); tfcbf_gen.cli.main.exit_code_after_interrupt clears that."""
    codes = []
    for i, after in enumerate((1.5, 1.8, 2.1, 2.5, 3.0)):
        (tmp_path / str(i)).mkdir()
        code, _, err = _interrupt(["bounds", PAPER], after, cwd=tmp_path / str(i))
        codes.append((after, code, "Traceback" in err))
    assert all(code == 130 and not tb for _, code, tb in codes), codes


def test_item7_the_interrupt_flag_of_the_m_path_is_cleared_for_130_only():
    """The flag CPython's -m path turns into a SIGINT exit: set, it is cleared by an
    interrupted run's exit code (130) and left alone for any other code."""
    import ctypes
    from tfcbf_gen.cli.main import exit_code_after_interrupt
    flag = ctypes.c_int.in_dll(ctypes.pythonapi, "_Py_UnhandledKeyboardInterrupt")
    try:
        flag.value = 1
        assert exit_code_after_interrupt(0) == 0 and flag.value == 1
        assert exit_code_after_interrupt(130) == 130 and flag.value == 0
    finally:
        flag.value = 0
