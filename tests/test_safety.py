"""[safety]: spec errors, the safety rows against finite differences, and the closed loop
of tests/specs/safety_swap.toml (Python controller)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tfcbf_gen import api
from tfcbf_gen.errors import SpecError, TfcbfError
from tfcbf_gen.robustness import robustness
from tfcbf_gen.safety import build_rows, min_separation, stalled
from tfcbf_gen.spec import parse_spec

SWAP = Path(__file__).parent / "specs" / "safety_swap.toml"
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


def test_swap_keeps_separation_and_clearance():
    spec = api.load_spec(SWAP)
    traj = api.simulate(spec)
    pos = {n: traj.x[n] for n in traj.x}
    sep, clear = min_separation(spec, pos)
    assert sep >= 0.6 - 1e-3 and clear >= -1e-3, (sep, clear)
    assert all(np.all(np.isfinite(traj.u[n])) for n in traj.u)
    rob = {k: v.robustness for k, v in robustness(spec, traj).items()}
    # known result (README): the swap deadlocks around the obstacle, and the detector
    # says so; when this changes, update the README
    assert stalled(spec, pos, rob) == [n for n, r in rob.items() if r < 0]


def test_without_safety_the_swap_collides():
    head, rest = TEXT.split("\n[safety]\n")
    text = head + "\n[constants]" + rest.split("[constants]")[1]
    spec = parse_spec(text)
    traj = api.simulate(spec)
    sep, _ = min_separation(parse_spec(TEXT), {n: traj.x[n] for n in traj.x})
    assert sep < 0.6


def test_c_generation_refused_clearly(tmp_path):
    with pytest.raises(TfcbfError, match="not available yet"):
        api.generate(api.build(SWAP), tmp_path / "out")
