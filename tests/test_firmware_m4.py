"""The generated C run: on an emulated Cortex-M4F (QEMU mps2-an386) against the host, and
in float32 against double.

* each agent's step in float and in double on points of the Python closed loop, on the
  host and on QEMU, compared with the host's double step;
* the float step of the other models' folders (unicycle, double integrator, the mixed team;
  [safety] rows) on QEMU against the host's double step, and its instructions per step
  against the paper example's r1 in the same run;
* the folder's example, built and run by its own Makefile on host and QEMU (and its
  `make resources` figures);
* the float32 closed loop of the C harness against the double one.

The float fmin/fmax bit check on QEMU is with the other float-build gates in
tests/test_firmware_build.py.  Missing tools fail (cbuild.CompilerNotFound), they never
skip.
"""

from __future__ import annotations

import json
import math
import os
import re
import subprocess

import numpy as np
import pytest

import cbuild
import m4run
from tfcbf_gen import api
from tfcbf_gen.harness.run import harness_dir
from tfcbf_gen.report.robustness import robustness
from tfcbf_gen.spec.load import load_spec
from tfcbf_gen.io.trajio import read_csv
from tfcbf_gen.io.folders import write_folder

ROOT = cbuild.ROOT
PAPER = ROOT / "generated" / "paper_example"

# Tolerances, QEMU vs host.  Double: newlib's and glibc's exp/log/pow/sin/cos differ in the
# last bit for a few % of arguments; the QP amplifies that where the agent's own gradient
# is tiny and the slack weight large (1e6): observed <= 4e-16 of the input scale here (6e-15
# at dt = 0.005), ~1e-11 relative in earlier measurements, so 1e-9 of the input scale leaves
# margin without hiding a real bug (a wrong term changes u by O(1) of its scale).  Float vs
# double: float's 6e-8 rounding, amplified the same way: observed 3.4e-7 of the input scale
# (1.3e-5 at dt = 0.005), up to ~1e-3 at the worst point of other runs; 2e-3 of the input
# scale.  H is not amplified: 1e-12 / 1e-5 relative (observed 4e-16 / 1.1e-6).  Input
# scale: max |u| over the agent's recorded points (at least 1).
TOL_U_DOUBLE, TOL_U_FLOAT = 1e-9, 2e-3
TOL_H_DOUBLE, TOL_H_FLOAT = 1e-12, 1e-5
N_POINTS = 60  # points per agent (every steps/60-th period of the run, and t = 0)


# -------------------------------------------------------------------- the emulated Cortex-M4


def _scale(calls) -> float:
    return max([1.0] + [abs(v) for c in calls for v in c.u])


def _close(a, b, tol_u, tol_h, scale, what):
    assert a.status == b.status, f"{what} {a.agent} t={a.t}: status {a.status} vs {b.status}"
    du = max(abs(x - y) for x, y in zip(a.u, b.u))
    assert du <= tol_u * scale, f"{what} {a.agent} t={a.t}: |du| = {du:.3e}, scale {scale:g}"
    for x, y in ((a.H, b.H), (a.eps, b.eps)):
        if math.isinf(x):
            assert x == y, what
        else:
            assert abs(x - y) <= tol_h * max(1.0, abs(x)), f"{what} {a.agent} t={a.t}: {x} {y}"


def _record(name: str, out):
    """The design of specs/<name>.toml and the points header (in ``out``) of its Python
    closed loop, with the deltas generated/<name> was written with."""
    design = api.build(ROOT / "specs" / f"{name}.toml")
    man = json.loads((ROOT / "generated" / name / "manifest.json").read_text())
    traj = api.simulate(design, delta={a["name"]: a["delta"] for a in man["agents"]})
    header = m4run.write_points_header(out / "points.h", design,
                                       m4run.record_points(design, traj,
                                                           design.spec.steps // N_POINTS))
    return design, header


@pytest.fixture(scope="module")
def paper_points(tmp_path_factory):
    """The paper example's design and the points header of its Python closed loop."""
    return _record("paper_example", tmp_path_factory.mktemp("m4"))


@pytest.fixture(scope="module")
def m4_points(paper_points):
    """Points of the paper example's Python closed loop, the program built for host and M4
    in double and float, and their outputs."""
    design, header = paper_points
    out = header.parent
    res = {}
    for target in ("host", "m4"):
        for real in ("double", "float"):
            exe = m4run.build(PAPER, "paper_example", header, out / f"{target}-{real}",
                              target=target, real=real)
            res[target, real] = m4run.parse_calls(m4run.run(exe, target))
    return design, res


def test_m4_steps_match_the_host(m4_points):
    design, res = m4_points
    host = res["host", "double"]
    assert len(host) == len(design.agents) * (N_POINTS + 1)
    assert {c.status for c in host} == {0}
    for key, tol_u, tol_h in ((("m4", "double"), TOL_U_DOUBLE, TOL_H_DOUBLE),
                              (("m4", "float"), TOL_U_FLOAT, TOL_H_FLOAT),
                              (("host", "float"), TOL_U_FLOAT, TOL_H_FLOAT)):
        other = res[key]
        assert len(other) == len(host)
        for b in design.agents:
            mine = [c for c in host if c.agent == b.agent.name]
            theirs = [c for c in other if c.agent == b.agent.name]
            scale = _scale(mine)
            for a, c in zip(mine, theirs):
                _close(a, c, tol_u, tol_h, scale, "/".join(key))
    # the float run really is single precision (not the double code under another name)
    assert any(a.u != c.u for a, c in zip(host, res["m4", "float"]))


def test_the_example_runs_on_host_and_m4_from_its_makefile(tmp_path):
    """The README's commands, unchanged: host double and float, M4 float and double."""
    folder = tmp_path / "paper_example"
    write_folder({p.relative_to(PAPER).as_posix(): p.read_bytes()
                          for p in PAPER.rglob("*") if p.is_file()}, folder)
    ex = folder / "example"
    cbuild.find_tool("arm-none-eabi-gcc")
    env = dict(os.environ, QEMU=m4run.qemu())  # the emulator m4run runs, also for make
    outs = {}
    for real in ("double", "float"):
        args = [] if real == "double" else ["REAL=float"]
        cbuild.run(["make", "-s", "host", *args], cwd=ex)
        exe = ex / ("example_host" + ("_float" if real == "float" else ""))
        outs["host", real] = subprocess.run([str(exe)], capture_output=True, text=True,
                                            check=True).stdout
        outs["m4", real] = subprocess.run(["make", "-s", "run-m4", *args], cwd=ex, env=env,
                                          capture_output=True, text=True, check=True,
                                          timeout=120).stdout
    resources = cbuild.run(["make", "-s", "resources", "REAL=float"], cwd=ex).stdout
    assert re.search(r"paper_example_r1_step\s+\d+\s+static", resources)
    assert re.search(r"text\s+data\s+bss", resources)
    for key, text in outs.items():
        lines = text.splitlines()
        assert len(lines) == 15, key  # 3 agents x (4 recorded states + 1 inactive)
        for line in lines:
            f = line.split()
            assert f[0] in ("r1", "r2", "r3") and len(f) == 3 + 3 + 2, line
        assert [ln.split()[2] for ln in lines].count("1") == 3, key  # the inactive calls
    host = m4run.parse_calls(outs["host", "double"])
    for key in (("m4", "double"), ("m4", "float")):
        tol_u, tol_h = (TOL_U_DOUBLE, TOL_H_DOUBLE) if key[1] == "double" else (TOL_U_FLOAT,
                                                                                TOL_H_FLOAT)
        for a, c in zip(host, m4run.parse_calls(outs[key])):
            _close(a, c, tol_u, tol_h, _scale([x for x in host if x.agent == a.agent]), key)


# ------------------------------------------------------------------ the float32 closed loop

# Task robustness (a distance, m) and min H of the float32 C loop vs the double one: the
# loops separate by float rounding (~6e-8 relative per operation; the inputs differ by up to
# 6.6e-3 rad/s along the run), observed 2.3e-9..2.6e-8 for the robustness and 1.1e-7..8.1e-7
# for min H (`python3 benchmarks/bench_m4.py --accuracy`); 1e-4 leaves two orders of margin
# and stays far below the task margins (the robustness is 0.77..2.3 m).
TOL_ROBUSTNESS_F32, TOL_MIN_H_F32 = 1e-4, 1e-4


def test_float32_closed_loop_follows_the_double_one(tmp_path):
    spec = load_spec(ROOT / "specs" / "paper_example.toml")
    hdir = harness_dir()
    runs = {}
    for real, cflags in (("double", "-O2"), ("float", "-O2 -DTFCBF_REAL_FLOAT")):
        build = tmp_path / real
        # relative paths: make splits paths at spaces (the harness Makefile refuses them)
        cbuild.run(["make", "-s", "-C", hdir, f"GEN={os.path.relpath(PAPER, hdir)}",
                    "NAME=paper_example", f"BUILD={os.path.relpath(build, hdir)}",
                    f"CFLAGS={cflags}"], quiet=False)
        csv = tmp_path / f"{real}.csv"
        cbuild.run([build / "harness", csv])
        runs[real] = read_csv(csv)
    rob = {k: robustness(spec, v) for k, v in runs.items()}
    for a in spec.agents:
        rd, rf = rob["double"][a.name].robustness, rob["float"][a.name].robustness
        assert abs(rd - rf) <= TOL_ROBUSTNESS_F32, (a.name, rd, rf)
        cols = runs["double"].columns
        j = cols.index(f"{a.name}.H")
        hd = np.asarray(runs["double"].data)[:, j]
        hf = np.asarray(runs["float"].data)[:, j]
        fin = np.isfinite(hd)
        assert abs(np.min(hd[fin]) - np.min(hf[fin])) <= TOL_MIN_H_F32, a.name
    xd, xf = np.asarray(runs["double"].data), np.asarray(runs["float"].data)
    assert not np.array_equal(xd, xf), "the float loop is a different computation"


# ------------------------------------------- the other models: unicycle, double integrator, mixed

# The folders of the other models (specs/<name>.toml, checked in as generated/<name>): a
# unicycle with an obstacle row, a double integrator with its velocity row, and a mixed team
# with pair rows.  Their steps build with the multi-row QP (tfcbf_safety.c; m4run.build).
OTHER_MODELS = ("unicycle_reach_stay", "double_integrator_until", "mixed_follow")
# Statuses a step may return on the closed loop's points (the folders' README, "Status
# codes"): TFCBF_OK, TFCBF_INACTIVE (no task term active; H = +inf) and
# TFCBF_QPN_INFEASIBLE (the hard rows cannot all hold in the box: the least-violation input).
DEFINED_STATUSES = {0, 1, 2}
# The bound: every agent's M4 float step costs at most twice the paper example's r1
# (2,836 instructions mean when measured; `python3 benchmarks/bench_m4.py`), as a ratio of
# the two measured in the same run (same emulator, compiler and points per agent).
M4_COST_RATIO = 2.0


def _measure(folder, name, header, out) -> dict[str, tuple[int, float, float]]:
    """Per agent (calls, mean, max) instructions of the float step on QEMU (-icount)."""
    exe = m4run.build(folder, name, header, out, target="m4", real="float", measure=True)
    return {f[1]: (int(f[2]), float(f[3]), float(f[4]))
            for f in (ln.split() for ln in m4run.run(exe, "m4", icount=True).splitlines())
            if f and f[0] == "measure"}


@pytest.fixture(scope="module")
def paper_r1_instructions(paper_points):
    """The paper example's r1 float step on QEMU: mean instructions over its points."""
    design, header = paper_points
    return _measure(PAPER, "paper_example", header, header.parent / "measure-float.elf")["r1"][1]


@pytest.fixture(scope="module")
def other_model(tmp_path_factory):
    """runs(name): the design, the host double and the M4 float calls on the points of the
    folder's Python closed loop, and the float step's instructions on QEMU (cached: each
    folder is built and run once for the tests below)."""
    cache = {}

    def runs(name):
        if name not in cache:
            folder = ROOT / "generated" / name
            out = tmp_path_factory.mktemp(name)
            design, header = _record(name, out)
            res = {}
            for target, real in (("host", "double"), ("m4", "float")):
                exe = m4run.build(folder, name, header, out / f"{target}-{real}",
                                  target=target, real=real)
                res[target, real] = m4run.parse_calls(m4run.run(exe, target))
            cache[name] = (design, res["host", "double"], res["m4", "float"],
                           _measure(folder, name, header, out / "measure-float.elf"))
        return cache[name]
    return runs


def _per_agent(design, calls):
    return {b.agent.name: [c for c in calls if c.agent == b.agent.name] for b in design.agents}


@pytest.mark.parametrize("name", OTHER_MODELS)
def test_other_models_float_step_runs_on_the_m4(name, other_model, paper_r1_instructions):
    """The float step of each agent on QEMU, on points of the Python closed loop: a defined
    status, equal to the host double step's, finite outputs, H (and eps) within the float
    tolerance of the host double step, and at most twice the paper example's r1
    instructions per step (mean)."""
    design, host, m4, cost = other_model(name)
    n_points = N_POINTS + 1  # t = 0 and every steps // N_POINTS-th period
    assert len(host) == len(m4) == len(design.agents) * n_points, name
    for (a, mine), theirs in zip(_per_agent(design, host).items(),
                                 _per_agent(design, m4).values()):
        assert len(mine) == len(theirs) == n_points, (name, a)
        for h, c in zip(mine, theirs):
            what = f"{name} m4/float {a} t={c.t}"
            assert h.status in DEFINED_STATUSES and c.status in DEFINED_STATUSES, (what, h, c)
            assert h.status == c.status, (what, h.status, c.status)
            assert all(math.isfinite(v) for v in (*c.u, c.eps)), (what, c)
            assert math.isfinite(c.H) or (c.status == 1 and c.H == math.inf), (what, c)
            for x, y in ((h.H, c.H), (h.eps, c.eps)):
                if math.isinf(x):
                    assert x == y, what
                else:
                    assert abs(x - y) <= TOL_H_FLOAT * max(1.0, abs(x)), (what, x, y)
        calls, mean, _ = cost[a]
        assert calls == n_points, (name, a, calls)
        assert 0 < mean <= M4_COST_RATIO * paper_r1_instructions, (
            f"{name} {a}: {mean:,.0f} instructions per float step on the M4, "
            f"{mean / paper_r1_instructions:.2f} x the paper example's r1 "
            f"({paper_r1_instructions:,.0f}; bound {M4_COST_RATIO:g} x)")
    # the float run really is single precision (not the double code under another name)
    assert any(h.u != c.u for h, c in zip(host, m4)), name


# mixed_follow's dbl (two pair rows and its velocity row) exceeds the float tolerance of the
# input at the three points where the multi-row QP runs with a large task slack (t = 0,
# 0.66, 1.32 s: eps 0.35..1.1, slack weight 1e6; uni's multi-row points, eps ~2e-6, agree to
# 5e-6): it recomputes u from the multipliers, D^-1 G_W^T lam with lam_0 ~ p eps = 3e5..1e6,
# whose terms (~1e5) cancel to |u| < 1.5, so float's 6e-8 rounding of them leaves ~1e-2 in
# u (observed |du| 3.6e-3 / 5.6e-2 / 3.3e-2, up to 3.7e-2 of the input scale 1.5; the
# paper example's one-row QP: 3.4e-7 of its scale).  A defect of the float multi-row QP
# (tfcbf_qpn.c), not of the test: strict, so a fix turns this into a failure that says to
# drop the mark.
@pytest.mark.parametrize("name", [
    "unicycle_reach_stay", "double_integrator_until",
    pytest.param("mixed_follow", marks=pytest.mark.xfail(
        strict=True, reason="float multi-row QP: u from multipliers ~p eps loses ~1e-2 "
                            "(dbl at t = 0, 0.66, 1.32 s; up to 3.7e-2 of the input scale)"))])
def test_other_models_float_input_agrees_with_the_double_one(name, other_model):
    """The M4 float step's input against the host double step's within TOL_U_FLOAT of the
    agent's input scale (max |u| over its points, at least 1), as for the paper example."""
    design, host, m4, _ = other_model(name)
    for (a, mine), theirs in zip(_per_agent(design, host).items(),
                                 _per_agent(design, m4).values()):
        scale = _scale(mine)
        for h, c in zip(mine, theirs):
            _close(h, c, TOL_U_FLOAT, TOL_H_FLOAT, scale, f"{name} m4/float")
