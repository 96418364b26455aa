"""Tests of tfcbf_gen.report.plots: the four PNG figures, with and without a spec."""

from __future__ import annotations

import matplotlib.image as mpimg
import numpy as np
import pytest

from builds import build_fixed
from tfcbf_gen.report.plots import plot_all
from tfcbf_gen.control.sim import Trajectory
from tfcbf_gen.spec.load import parse_spec
from tfcbf_gen.io.trajio import Table, read_csv, write_csv

NAMES = ["barriers.png", "paths.png", "inputs.png", "slack.png"]

SPEC = '''
name = "plots"
[time]
horizon = 10.0
dt = 0.1
[constants]
goal = [1.0, 1.0]
[[agents]]
name = "r1"
model = "omnidirectional"
params = { R = 0.02, L = 0.2 }
x0 = [0.0, 0.0, 0.0]
task = """
G[2,10](norm(r1.p - r2.p) <= 3) & F[4,8](norm(r1.p - goal) <= 0.5)
"""
[[agents]]
name = "r2"
model = "single_integrator"
params = { dim = 2 }
x0 = [1.0, 0.0]
task = "F[0,6](norm(r2.p - goal) <= 1)"
'''


@pytest.fixture(scope="module")
def spec():
    return parse_spec(SPEC)


def synthetic(spec) -> Trajectory:
    t = np.arange(101) * 0.1
    n = t.size
    r1 = np.column_stack([np.cos(0.3 * t), np.sin(0.3 * t), 0.3 * t + np.pi / 2])
    r2 = np.column_stack([1.0 - 0.05 * t, 0.1 * t])
    H1 = 0.5 - np.exp(-t)
    H1[-5:] = 1e20  # no term active: must not wreck the y-range
    H1[3] = np.inf
    H2 = 0.3 * np.sin(t)
    H2[7] = np.nan
    return Trajectory(
        spec=spec, t=t, x={"r1": r1, "r2": r2},
        u={"r1": np.column_stack([np.sin(t), np.cos(t), 0.1 * t]),
           "r2": np.column_stack([-0.05 * np.ones(n), 0.1 * np.ones(n)])},
        H={"r1": H1, "r2": H2},
        eps={"r1": np.exp(-t), "r2": np.zeros(n)},
        grad_norm={"r1": np.ones(n), "r2": np.ones(n)},
        grad_norm_neighbours={"r1": np.ones(n), "r2": np.ones(n)})


def check_pngs(paths, out_dir):
    assert [p.name for p in paths] == NAMES
    for p in paths:
        assert p.parent == out_dir and p.stat().st_size > 2000
        img = mpimg.imread(p)
        assert img.ndim == 3 and img.shape[0] >= 300 and img.shape[1] >= 500
        assert img.std() > 0.01  # not a blank canvas
    assert sorted(f.name for f in out_dir.iterdir()) == sorted(NAMES)  # no temp files left


def test_with_spec_design_and_eps_max(spec, tmp_path):
    out = tmp_path / "a" / "b"  # created
    paths = plot_all(synthetic(spec), spec, build_fixed(spec), {"r1": 0.4, "r2": 0.2}, out_dir=out)
    check_pngs(paths, out)


def test_trajectory_alone_uses_its_spec(spec, tmp_path):
    check_pngs(plot_all(synthetic(spec), out_dir=tmp_path), tmp_path)


def csv_ready(traj: Trajectory) -> Trajectory:
    """A CSV holds finite values and inf barriers only (the reader refuses a NaN, issue 24
    item 2): the NaN of H2 becomes 0 in the file."""
    traj.H["r2"][np.isnan(traj.H["r2"])] = 0.0
    return traj


def test_from_csv_without_spec(spec, tmp_path):
    traj = csv_ready(synthetic(spec))
    csv = tmp_path / "traj.csv"
    write_csv(csv, traj.columns(), traj.matrix())
    out = tmp_path / "figs"
    check_pngs(plot_all(read_csv(csv), out_dir=out), out)


def test_from_csv_with_spec_and_overwrite(spec, tmp_path):
    traj = csv_ready(synthetic(spec))
    csv = tmp_path / "traj.csv"
    write_csv(csv, traj.columns(), traj.matrix())
    out = tmp_path / "figs"
    plot_all(read_csv(csv), spec, out_dir=out)
    check_pngs(plot_all(read_csv(csv), spec, out_dir=out), out)  # replaces the files


def test_sparse_columns_still_give_four_figures(tmp_path):
    # only t and one state column: no H, no inputs, no slack, no planar position
    t = np.arange(20) * 0.5
    table = Table(("t", "a.x0"), np.column_stack([t, np.sin(t)]), "few.csv")
    paths = plot_all(table, out_dir=tmp_path)
    assert [p.name for p in paths] == NAMES
    for p in paths:
        assert mpimg.imread(p).shape[0] >= 200


SPEC_3D = """
name = "plots3"
[time]
horizon = 10.0
dt = 1.0
[analysis]
domain = { lower = [-6, -6, -6], upper = [6, 6, 6] }
[[agents]]
name = "a"
model = "single_integrator"
params = { dim = 3 }
x0 = [0.0, 0.0, 0.0]
task = "F[0,6](norm(a.p - [1, 1, 1]) <= 1)"
"""


def test_three_dimensional_positions_are_not_drawn_as_paths(tmp_path):
    spec = parse_spec(SPEC_3D)
    t = np.arange(11.0)
    n = t.size
    traj = Trajectory(spec=spec, t=t, x={"a": np.outer(t, [0.1, 0.1, 0.1])},
                      u={"a": np.full((n, 3), 0.1)}, H={"a": 0.1 * t - 0.5},
                      eps={"a": np.zeros(n)}, grad_norm={}, grad_norm_neighbours={})
    check_pngs(plot_all(traj, spec, out_dir=tmp_path), tmp_path)


def test_out_dir_is_required_and_inputs_are_checked(spec, tmp_path):
    with pytest.raises(TypeError):
        plot_all(synthetic(spec), spec)  # type: ignore[call-arg]
    with pytest.raises(TypeError):
        plot_all(np.zeros((3, 3)), out_dir=tmp_path)
