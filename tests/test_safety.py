"""[safety]: spec errors, the safety rows against finite differences, and the closed loop
of tests/specs/safety_swap.toml (Python controller)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import tfcbf_gen

from tfcbf_gen import api
from tfcbf_gen.errors import SpecError
from tfcbf_gen.report.robustness import robustness
from tfcbf_gen.synthesis.safety import build_rows, min_separation
from tfcbf_gen.report.safety import stalled
from tfcbf_gen.spec.load import parse_spec
from tfcbf_gen.harness.folder import controller_files

SWAP = Path(__file__).parent / "specs" / "safety_swap.toml"
OMNI = Path(__file__).parent / "specs" / "safety_swap_omni.toml"
TEXT = SWAP.read_text()


def _with(old: str, new: str) -> str:
    assert old in TEXT
    return TEXT.replace(old, new, 1)


@pytest.mark.parametrize("old,new,where", [
    ("min_distance = 0.6", "min_distance = -0.6", "safety.min_distance"),
    ("kappa = 2.0", "kappa = 0.0", "safety.kappa"),
    ("center = [0.0, 0.0]", "center = [0.0, 0.0, 1.0]", "safety.obstacles[0].center"),
    ("radius = 0.5", "radius = -0.5", "safety.obstacles[0].radius"),
    ("x0 = [2.0, -2.1]", "x0 = [-1.8, -1.9]", "agents[1].x0"),
    ("x0 = [2.0, -2.1]", "x0 = [0.1, 0.1]", "agents[1].x0"),
    ("kappa = 2.0", "kappa = 2.0\nradius = 1", "safety.radius"),
])
def test_located_errors(old, new, where):
    with pytest.raises(SpecError) as e:
        parse_spec(_with(old, new))
    assert e.value.location.path == where


def test_agent_without_position():
    text = _with('model = "single_integrator"\nparams = { dim = 2 }\nx0 = [-2.0, -1.9]',
                 'model = "custom"\nstates = ["s"]\ninputs = ["v"]\nf = ["0"]\ng = [["1"]]\n'
                 'x0 = [0.0]')
    text = text.replace('task = "F[0,16](norm(a.p - ga) <= 0.3)"', 'task = "F[0,8](a.x >= 1)"')
    with pytest.raises(SpecError) as e:
        parse_spec(text)
    assert e.value.location.path == "agents[0]"


def test_rows_match_finite_differences():
    spec = api.load_spec(SWAP)
    design = api.build(spec)
    ab = design.agents[0]
    rows = build_rows(spec, ab)
    assert rows.count == 4 and rows.gains == (1.0, 1.0, 1.0, 2.0)
    rng = np.random.default_rng(0)
    x = rng.uniform(-2, 2, size=ab.nbar)
    h, dh, dt = (np.asarray(v, dtype=float) for v in rows.function(x, 0.0))
    # independent reference: the distances written out
    p = x.reshape(4, 2)
    ref = [np.sum((p[0] - p[j]) ** 2) - 0.36 for j in (1, 2, 3)] + [np.sum(p[0] ** 2) - 0.25]
    assert np.allclose(h.ravel(), ref, rtol=1e-14, atol=1e-14)
    for i in range(2):
        e = np.zeros(ab.nbar)
        e[i] = 1e-6
        fd = (np.asarray(rows.function(x + e, 0.0)[0]) -
              np.asarray(rows.function(x - e, 0.0)[0])).ravel() / 2e-6
        assert np.allclose(dh[:, i], fd, rtol=1e-7, atol=1e-7)
    assert np.all(dt == 0.0)


def _fine_minimum(spec, traj, sub: int = 10):
    """(min pair distance, min clearance) over the whole run, between samples too: each
    period is re-integrated from the sample with the held input by ``sub`` RK4 steps."""
    from tfcbf_gen.synthesis.fastfn import Evaluator
    from tfcbf_gen.control.sim import plant_function, rk4
    F = Evaluator(plant_function(spec))
    X = np.hstack([traj.x[a.name] for a in spec.agents])
    U = np.hstack([traj.u[a.name] for a in spec.agents])
    starts = np.cumsum([0] + [a.model.n for a in spec.agents])
    idx = [starts[k] + np.array(a.model.output_indices("p")) for k, a in enumerate(spec.agents)]
    pts = []
    for i in range(len(X) - 1):
        x = X[i].copy()
        for _ in range(sub):
            x = rk4(F, x, U[i], spec.dt / sub)
            pts.append(x.copy())
    P = np.array(pts)
    pos = {a.name: P[:, idx[k]] for k, a in enumerate(spec.agents)}
    return min_separation(spec, pos)


@pytest.mark.parametrize("path", [SWAP, OMNI])
def test_swap_keeps_separation_and_clearance(path):
    spec = api.load_spec(path)
    traj = api.simulate(spec)
    pos = {a.name: traj.x[a.name][:, list(a.model.output_indices("p"))] for a in spec.agents}
    sep, clear = min_separation(spec, pos)
    assert sep >= 0.6 and clear >= 0.0, (sep, clear)  # at the samples: exactly
    fsep, fclear = _fine_minimum(spec, traj)
    assert fsep >= 0.6 - 1e-3 and fclear >= -1e-3, (fsep, fclear)  # between samples
    rob = {k: v.robustness for k, v in robustness(spec, traj).items()}
    assert all(r > 0 for r in rob.values()), rob
    assert stalled(spec, pos, rob) == []


@pytest.mark.parametrize("path", [SWAP, OMNI])
def test_swap_c_bit_identical(path):
    from tfcbf_gen.report.texts import compare_data
    data = compare_data(tfcbf_gen.build(path))
    assert data["max_abs_state_error"] == 0.0
    assert data["max_abs_input_error"] == 0.0
    assert data["max_abs_H_error"] == 0.0


def test_symmetric_swap_deadlock_is_detected():
    text = TEXT
    for old, new in (("[-2.0, -1.9]", "[-2.0, -2.0]"), ("[2.0, -2.1]", "[2.0, -2.0]"),
                     ("[2.1, 2.0]", "[2.0, 2.0]"), ("[-2.0, 2.05]", "[-2.0, 2.0]")):
        text = text.replace(f"x0 = {old}", f"x0 = {new}")
    spec = parse_spec(text)
    traj = api.simulate(spec)
    pos = {n: traj.x[n] for n in traj.x}
    rob = {k: v.robustness for k, v in robustness(spec, traj).items()}
    assert all(r < 0 for r in rob.values())
    assert stalled(spec, pos, rob) == ["a", "b", "c", "d"]
    sep, clear = min_separation(spec, pos)
    assert sep >= 0.6 and clear >= 0.0  # stuck, but safe


def test_without_safety_the_swap_collides():
    head, rest = TEXT.split("\n[safety]\n")
    text = head + "\n[constants]" + rest.split("[constants]")[1]
    spec = parse_spec(text)
    traj = api.simulate(spec)
    sep, clear = min_separation(parse_spec(TEXT), {n: traj.x[n] for n in traj.x})
    assert sep < 0.6 and clear < 0.0


def test_infeasible_hard_row_gives_defined_least_violation_input():
    """An agent whose box forces it towards the obstacle (u >= 0.5 per axis): the hard row
    cannot hold, the step says so (status 2) and brakes as hard as the box allows."""
    from tfcbf_gen.control.controller import Controller
    from tfcbf_gen.control.qpn import STATUS_INFEASIBLE
    text = _with("x0 = [-2.0, -1.9]\nu_max = 2.0", "x0 = [-0.45, -0.45]\nu_min = [0.5, 0.5]\n"
                 "u_max = [1.0, 1.0]")
    spec = parse_spec(text)
    design = api.build(spec)
    ab = design.agents[0]
    ctrl = Controller(ab, 0.0, "tiny", safety=build_rows(spec, ab))
    x = np.concatenate([np.asarray(a.x0) for a in spec.agents])
    r = ctrl.step(x, 0.0)
    assert r.status == STATUS_INFEASIBLE
    assert r.u.tolist() == [0.5, 0.5] and np.isfinite(r.eps)


def test_spec_without_safety_copies_no_safety_runtime():
    from tfcbf_gen.codegen import generate as codegen
    spec = api.load_spec(Path(__file__).parents[1] / "specs" / "paper_example_04.toml")
    files = controller_files(api.build(spec), api.deltas(api.build(spec)))
    assert not set(codegen.SAFETY_RUNTIME_FILES) & set(files)
    swap = controller_files(api.build(SWAP), api.deltas(api.build(SWAP)))
    assert set(codegen.SAFETY_RUNTIME_FILES) <= set(swap)


def test_bounds_claims_no_task_guarantee_under_safety():
    from tfcbf_gen.report.texts import bounds_data, check_report
    data = bounds_data(tfcbf_gen.build(SWAP))
    for name, e in data["agents"].items():
        assert e["guarantee"]["satisfaction_guaranteed"] is False
        assert "satisfaction_guaranteed_without_safety" in e["guarantee"]
        assert e["safety"]["guaranteed"] is True  # single integrators, kappa dt = 0.02
        assert len(e["safety"]["rows"]) == 4
    omni = bounds_data(tfcbf_gen.build(OMNI))
    assert all(e["safety"]["guaranteed"] is False for e in omni["agents"].values())
    assert "4 hard rows" in check_report(tfcbf_gen.build(SWAP))


def test_paths_figure_draws_obstacles_and_violations(tmp_path):
    from tfcbf_gen.report.plots import plot_all
    head, rest = TEXT.split("\n[safety]\n")
    spec_nosafety = parse_spec(head + "\n[constants]" + rest.split("[constants]")[1])
    traj = api.simulate(spec_nosafety)  # collides: violations must be drawn
    spec = parse_spec(TEXT)
    import matplotlib
    matplotlib.use("Agg")
    from tfcbf_gen.report import plot_paths, plots
    fig = plot_paths.paths_figure(traj.t, plots._read(traj, spec)[1], 2.0, (), spec.safety)
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert "obstacle" in labels
    assert any(l.startswith("safety violated") for l in labels)
    assert len(fig.axes[0].patches) == 1
    paths = plot_all(traj, spec=spec, out_dir=tmp_path)
    assert all(p.is_file() for p in paths)
