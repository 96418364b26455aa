"""Closed-loop parity: the Python reference and the C harness run the same closed loop.

* a small team (single integrators, a custom model, input boxes, a controller that
  deactivates before the horizon) that always runs in a few seconds;
* the full 90 s paper example through ``tfcbf_gen.report.texts.compare_data``: exact QP on both
  sides bit for bit (== on every double of t, x, u, H and eps, as the README claims), OSQP
  on the Python side to 1e-5 on every column;
* ``tfcbf-gen compare SPEC --json`` as a user runs it, with its output contract.

The C side is built by ``tfcbf_gen.harness.run.build_harness`` (make, the harness Makefile) into the
run's private TFCBF_CACHE.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import tfcbf_gen

import cbuild
from tfcbf_gen import api
from tfcbf_gen.harness import run as c_harness
from tfcbf_gen.io import columns
from tfcbf_gen.report import texts as reports
from tfcbf_gen.control.sim import simulate
from tfcbf_gen.spec.load import load_spec, parse_spec
from tfcbf_gen.io.trajio import read_csv
from builds import build_fixed

ROOT = cbuild.ROOT
PAPER = ROOT / "specs" / "paper_example.toml"
PAPER_SAMPLES = load_spec(PAPER).steps + 1
CONSOLE_SCRIPT = Path(sys.executable).with_name("tfcbf-gen")
CONTRACT_KEYS = {"max_abs_state_error", "max_abs_input_error", "max_abs_H_error", "qp",
                 "samples", "tolerance", "passed", "max_abs_slack_error", "max_abs_time_error",
                 "failed_columns"}
ERRORS = ("max_abs_state_error", "max_abs_input_error", "max_abs_H_error",
          "max_abs_slack_error", "max_abs_time_error")

SMALL_SPEC = cbuild.small_team_spec("parity_team")


def test_small_team_python_and_c_closed_loops_agree(tmp_path):
    """Always runs: same CSV columns, same samples, and every time, state, input, slack and
    H equal bit for bit (== on doubles; infinities of the inactive steps included)."""
    cbuild.find_cc()  # a missing compiler is a failure here, not a skip
    spec = parse_spec(SMALL_SPEC, str(tmp_path / "parity_team.toml"))
    design = build_fixed(spec)
    deltas = api.deltas(design)
    assert {d.method for d in deltas.values()} == {"fixed"}
    py = simulate(design, {k: v.value for k, v in deltas.items()}, "tiny")
    c = c_harness.run_c(design, deltas, tmp_path / "c.csv")
    again = read_csv(tmp_path / "c.csv")
    assert list(again.columns) == py.columns() == columns.spec_columns(spec)  # one schema
    assert len(py.t) == spec.steps + 1 == len(c.column("t"))
    assert np.array_equal(c.column("t"), py.t)
    for a in spec.agents:
        n = a.name
        assert np.array_equal(py.x[n], c.block(n, "x")), n
        assert np.array_equal(py.u[n], c.block(n, "u")), n
        assert np.array_equal(py.eps[n], c.column(f"{n}.eps")), n
        assert np.array_equal(py.H[n], c.column(f"{n}.H")), n
        assert np.isinf(py.H[n]).any(), n
    # every controller here reaches its inactive state before the horizon
    for a in spec.agents:
        assert np.isinf(py.H[a.name][-1]) and np.all(py.u[a.name][-1] == 0.0)


def _check_contract(data: dict, qp: str, samples: int) -> None:
    assert CONTRACT_KEYS <= set(data)
    assert data["qp"] == qp and data["samples"] == samples
    assert data["tolerance"] == reports.TOLERANCE[qp]
    assert isinstance(data["failed_columns"], list)
    for key in ERRORS:
        assert isinstance(data[key], float) and math.isfinite(data[key]) and data[key] >= 0.0
    assert data["passed"] is (not data["failed_columns"])


@pytest.mark.slow
def test_paper_example_exact_qp_parity():
    """Python (exact QP) vs C harness over the full 90 s: bit for bit on every column."""
    data = reports.compare_data(tfcbf_gen.build(PAPER), "tiny")
    _check_contract(data, "tiny", PAPER_SAMPLES)
    assert all(data[k] == 0.0 for k in ERRORS), data
    assert data["tolerance"] == 0.0 and data["failed_columns"] == [] and data["passed"] is True


@pytest.mark.slow
def test_paper_example_osqp_parity():
    """Python (OSQP) vs C harness over the full 90 s: max |x_py - x_c| <= 1e-5.

    With the paper's constraint at dt = 0.01 this failed (1.66e-2): from t ~ 71.7 s agent
    r1's sampled loop oscillated with period 2 and amplified last-bit differences; with the
    sampled row (the default) it does not oscillate and the spec samples at 0.01 s again."""
    data = reports.compare_data(tfcbf_gen.build(PAPER), "osqp")
    _check_contract(data, "osqp", PAPER_SAMPLES)
    assert all(data[k] <= 1e-5 for k in ERRORS), data
    assert data["passed"] is True


@pytest.mark.slow
def test_compare_command_json_contract():
    """``tfcbf-gen compare specs/paper_example.toml --json``: exit 0, the documented keys."""
    if not CONSOLE_SCRIPT.is_file():
        pytest.fail(f"the console script {CONSOLE_SCRIPT} is missing: pip install -e .")
    proc = subprocess.run([str(CONSOLE_SCRIPT), "compare", "specs/paper_example.toml", "--json"],
                          cwd=ROOT, env=cbuild.tfcbf_env(), capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    data = json.loads(proc.stdout)
    _check_contract(data, "tiny", PAPER_SAMPLES)
    assert all(data[k] == 0.0 for k in ERRORS) and data["passed"] is True
    assert proc.stdout == json.dumps(data, sort_keys=True, indent=2) + "\n"


def test_compare_counts_a_nan_as_a_deviation(monkeypatch, tmp_path):
    """A NaN on the C side is an infinite deviation (not silently dropped by max())."""
    spec = parse_spec(SMALL_SPEC, str(tmp_path / "parity_team.toml"))
    real = c_harness.run_c

    def poisoned(design, delta, out):
        table = real(design, delta, out)
        table.column("b.x0")[100] = math.nan
        return table

    monkeypatch.setattr(c_harness, "run_c", poisoned)
    data = reports.compare_data(tfcbf_gen.build(spec), "tiny")
    assert data["max_abs_state_error"] == math.inf
    assert data["passed"] is False


@pytest.mark.parametrize("column, key", [("b.u1", "u"), ("c.eps", "eps"), ("a.H", "H"),
                                         ("a.x1", "x"), ("t", "t")])
def test_compare_decides_on_every_column(monkeypatch, tmp_path, column, key):
    """The last bit of one value of one column (input, slack, H, state or time) differing
    makes the exact-QP comparison fail, naming that column."""
    spec = parse_spec(SMALL_SPEC, str(tmp_path / "parity_team.toml"))
    real = c_harness.run_c

    def nudged(design, delta, out):
        table = real(design, delta, out)
        col = table.column(column)
        col[50] = np.nextafter(col[50], np.inf)
        return table

    assert reports.compare_data(tfcbf_gen.build(spec), "tiny")["passed"] is True
    monkeypatch.setattr(c_harness, "run_c", nudged)
    data = reports.compare_data(tfcbf_gen.build(spec), "tiny")
    assert data["passed"] is False and data["failed_columns"] == [key], data
    names = {"u": "max_abs_input_error", "eps": "max_abs_slack_error", "H": "max_abs_H_error",
             "x": "max_abs_state_error", "t": "max_abs_time_error"}
    assert data[names[key]] > 0.0
    assert all(data[v] == 0.0 for k, v in names.items() if k != key), data
