"""Bad output paths and diverging runs end in a clean error (exit 2, 4 or 5), and nothing of the
user's is lost or left half-written.  Regressions found in review."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from builds import build_fixed
from tfcbf_gen.control.controller import STATUS_INACTIVE, Controller
from tfcbf_gen.errors import SpecError
from tfcbf_gen.spec.load import parse_spec
from tfcbf_gen.io.trajio import read_csv

CLI = [sys.executable, "-m", "tfcbf_gen"]

SMALL = """
name = "safety"
[time]
horizon = 4.0
dt = 0.1
[defaults]
delta = 0.1
[analysis]
delta_method = "fixed"
[[agents]]
name = "a"
model = "{model}"
{model_lines}
x0 = {x0}
u_min = [0.5, -1.0]
u_max = [2.0, 1.0]
task = "F[0,2](norm(a.p - [1, 0]) <= 0.5)"
"""
SINGLE = SMALL.format(model="single_integrator", model_lines="params = { dim = 2 }",
                      x0="[0.0, 0.0]")
# px' = px^3 drives the state to infinity within the horizon.
BLOWUP = SMALL.format(model="custom", x0="[3.0, 0.0]", model_lines="""
states = ["px", "py"]
inputs = ["vx", "vy"]
outputs = { p = ["px", "py"] }
f = ["px * px * px", "0"]
g = [["1", "0"], ["0", "1"]]""")


def run(*args, cwd=None):
    return subprocess.run(CLI + [str(a) for a in args], capture_output=True, text=True, cwd=cwd)


@pytest.fixture()
def single(tmp_path):
    path = tmp_path / "safety.toml"
    path.write_text(SINGLE)
    return path


def test_generate_refuses_a_folder_it_did_not_write(single, tmp_path):
    target = tmp_path / "firmware"
    target.mkdir()
    (target / "main.c").write_text("int main(void) { return 0; }\n")
    proc = run("generate", single, "-o", target)
    assert proc.returncode == 2 and "not written by tfcbf-gen" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert sorted(p.name for p in target.iterdir()) == ["main.c"]
    # an empty folder, and a folder of an earlier generation, are fine
    empty = tmp_path / "empty"
    empty.mkdir()
    assert run("generate", single, "-o", empty).returncode == 0
    assert run("generate", single, "-o", empty).returncode == 0
    assert (empty / "manifest.json").is_file()
    assert oct(empty.stat().st_mode & 0o777) != oct(0o700)


@pytest.mark.parametrize("backend", ["python", "c"])
def test_simulate_into_a_directory_is_a_clean_error(single, tmp_path, backend):
    proc = run("simulate", single, "--backend", backend, "-o", tmp_path)
    assert proc.returncode == 2 and "is a directory" in proc.stderr
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")], "left a temp file"


def test_plots_into_a_file_is_refused_before_anything_is_written(single, tmp_path):
    blocker = tmp_path / "figs"
    blocker.write_text("")
    csv = tmp_path / "traj.csv"
    proc = run("simulate", single, "-o", csv, "--plots", blocker)
    assert proc.returncode == 2 and "not a directory" in proc.stderr
    assert not csv.exists()


def test_a_diverging_closed_loop_is_a_clean_error(tmp_path):
    path = tmp_path / "blowup.toml"
    path.write_text(BLOWUP)
    proc = run("simulate", path, "-o", tmp_path / "t.csv")
    assert proc.returncode == 5, proc.stderr  # the closed loop diverged (README "Exit codes")
    assert "Traceback" not in proc.stderr and "internal error" not in proc.stderr
    assert not (tmp_path / "t.csv").exists()


def test_plot_with_missing_columns_names_the_column_and_the_csv(single, tmp_path):
    csv = tmp_path / "part.csv"
    csv.write_text("t,a.x0\n0,0\n0.1,0.1\n")
    proc = run("plot", csv, "--spec", single, "-o", tmp_path / "figs")
    assert proc.returncode == 2
    assert proc.stderr.startswith(f"{csv}: error:") and "'a.x1'" in proc.stderr


def test_csv_errors_count_blank_lines(tmp_path):
    csv = tmp_path / "gaps.csv"
    csv.write_text("t,a.x0\n\n0,1\n\n0.1,oops\n")
    with pytest.raises(SpecError) as err:
        read_csv(csv)
    assert err.value.location.path == "line 5"


def test_inactive_step_returns_the_box_point_closest_to_zero():
    spec = parse_spec(SINGLE)
    ctrl = Controller(build_fixed(spec).agents[0], 0.1)
    r = ctrl.step(np.zeros(2), 3.0)  # after the only interval [0, 2]
    assert r.status == STATUS_INACTIVE and r.H == np.inf
    assert r.u.tolist() == [0.5, 0.0]  # u_min[0] = 0.5 > 0: 0 is outside the box


@pytest.mark.parametrize("dt", ["5e-324", "1e-300"])
def test_absurdly_small_periods_are_refused_briefly(tmp_path, dt):
    """horizon / dt overflows to inf for 5e-324; the message stays one short line."""
    path = tmp_path / "dt.toml"
    path.write_text(f'name = "x"\n[time]\nhorizon = 90.0\ndt = {dt}\n')
    proc = run("check", path)
    assert proc.returncode == 2 and "time.dt" in proc.stderr and "limit is 10,000,000" in proc.stderr
    assert len(proc.stderr) < 200


def test_constant_subexpressions_without_a_finite_value_are_refused():
    """Found by fuzzing: 1 / (0)^-1 and sqrt(-1) * x evaluated to inf/nan with a numpy
    warning instead of a located error."""
    for task, caret in (("G[0,1](a.p[0] <= 1 / (0)^-1)", "(0)^-1"),
                        ("G[0,1](sqrt(-1) * a.p[0] <= 2)", "sqrt(-1)")):
        text = SINGLE.replace('task = "F[0,2](norm(a.p - [1, 0]) <= 0.5)"', f'task = "{task}"')
        with pytest.raises(SpecError) as err:
            parse_spec(text)
        assert "no finite value" in err.value.what
        loc = err.value.location
        assert loc.text[loc.start:loc.end] == caret


def test_bounds_that_overflow_double_precision_are_a_clean_error(tmp_path):
    """Found by fuzzing: the paper's eps_max = c^mu overflowed (exit 3)."""
    path = tmp_path / "ovf.toml"
    path.write_text(SINGLE.replace("delta = 0.1", "delta = 1e5\nmu = 100.0"))
    proc = run("bounds", path)
    assert proc.returncode == 2 and "cannot be computed in double precision" in proc.stderr
    assert "internal error" not in proc.stderr
