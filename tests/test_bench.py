"""Smoke test of benchmarks/bench.py: the quick profile runs end to end and its JSON holds
every number.  Times are not checked against any threshold (the machine is shared)."""

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BENCH = ROOT / "benchmarks" / "bench.py"
AGENTS = ("r1", "r2", "r3")

# Positive, finite numbers the JSON's "metrics" must hold.
METRICS = [
    "python_run_tiny_s", "python_run_osqp_s",
    "python_agent_step_tiny_us", "python_agent_step_osqp_us",
    "python_step_us", "python_solve_tiny_us",
    "c_step_ns", "c_step_worst_ns", "c_qp_ns",
    "ir_step", "ir_qp",
    "c_run_s", "c_agent_step_ns", "ir_c_run",
    "osqp_python_solve_us", "osqp_python_mean_iter",
    "osqp_c_tight_ns", "osqp_c_loose_ns", "ir_osqp_tight", "ir_osqp_loose",
    "ratio_osqp_c_tight_vs_tiny_c", "ratio_osqp_c_loose_vs_tiny_c",
    "ratio_osqp_python_vs_tiny_c", "ratio_python_step_c_step", "ratio_python_c_run",
] + [f"{k}_{a}{u}" for a in AGENTS
     for k, u in (("python_step", "_us"), ("c_step", "_ns"), ("c_qp", "_ns"), ("ir_step", ""),
                  ("ir_qp", ""))]

# Finite, >= 0 (0 where the C and Python results agree to the bit).
ACCURACY = ["c_step_vs_python_max_du", "c_qp_vs_python_max_du", "c_run_vs_python_max_dx",
            "osqp_python_max_du", "osqp_c_tight_max_du", "osqp_c_loose_max_du"]
BITWISE = ["c_step_vs_python_max_du", "c_step_vs_python_max_dH", "c_qp_vs_python_max_du",
           "c_run_vs_python_max_dx"]


@pytest.mark.slow
def test_bench_quick_json(tmp_path):
    out = tmp_path / "tmp.json"
    proc = subprocess.run([sys.executable, str(BENCH), "--quick", "--json", str(out),
                           "--build", str(tmp_path / "build")],
                          cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    doc = json.loads(out.read_text())
    assert doc["errors"] == {}, doc["errors"]
    metrics = doc["metrics"]
    missing = [k for k in METRICS if k not in metrics]
    assert not missing, f"missing metrics: {missing}"
    for key, value in metrics.items():
        assert isinstance(value, (int, float)) and math.isfinite(value) and value > 0, (key, value)
    for key in ACCURACY:
        value = doc["accuracy"][key]
        assert math.isfinite(value) and value >= 0, (key, value)
    # the README's "the C and Python results are bit-identical (max |du| = max |dH| =
    # max |dx| = 0)": the exact QP, the step and the closed loop, C against Python
    for key in BITWISE:
        assert doc["accuracy"][key] == 0.0, (key, doc["accuracy"][key])
    assert doc["machine"]["cpu"] and doc["machine"]["logical_cores"] >= 1
    assert set(doc["targets"]) == {"c_agent_step_below_1us", "python_run_below_10s"}
    assert "one agent step of the paper example < 1 us" in proc.stdout
    assert "whole Python run < 10 s" in proc.stdout


@pytest.mark.slow
def test_bench_quick_spec_json(tmp_path):
    """--spec NAME: the per-agent rows for another folder (here mixed_follow: three models,
    hard rows, steps that run the multi-row QP), with the paper example measured in the same
    run, and a one-line note for each part that does not apply."""
    out = tmp_path / "spec.json"
    proc = subprocess.run([sys.executable, str(BENCH), "--quick", "--spec", "mixed_follow",
                           "--json", str(out), "--build", str(tmp_path / "build")],
                          cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    doc = json.loads(out.read_text())
    assert doc["errors"] == {}, doc["errors"]
    metrics, agents = doc["metrics"], ("lead", "uni", "dbl")
    keys = ["c_step_ns", "ir_step", "python_step_us", "python_run_tiny_s", "c_run_s",
            "ir_c_run", "paper_c_step_ns", "paper_ir_step", "paper_python_step_us",
            "ratio_c_step_vs_paper", "ratio_ir_step_vs_paper"]
    keys += [f"{k}_{a}{u}" for a in agents
             for k, u in (("c_step", "_ns"), ("ir_step", ""), ("python_step", "_us"),
                          ("ratio_c_step", "_vs_paper"), ("ratio_ir_step", "_vs_paper"))]
    keys += [f"paper_{k}_{a}{u}" for a in AGENTS
             for k, u in (("c_step", "_ns"), ("ir_step", ""), ("python_step", "_us"))]
    slow = [a for a in agents if doc["info"]["multirow_periods"][a]]
    assert slow, doc["info"]["multirow_periods"]  # the followers' pair/velocity rows bind
    keys += [f"multirow_c_step_{a}_ns" for a in slow] + [f"multirow_ir_step_{a}" for a in slow]
    missing = [k for k in keys if k not in metrics]
    assert not missing, f"missing metrics: {missing}"
    for key, value in metrics.items():
        assert isinstance(value, (int, float)) and math.isfinite(value) and value > 0, (key, value)
    for key in ("c_step_vs_python_max_du", "c_step_vs_python_max_dH", "c_run_vs_python_max_dx",
                "paper_c_step_vs_python_max_du"):
        value = doc["accuracy"][key]
        assert math.isfinite(value) and value >= 0, (key, value)
    # the C measured is the checked-in folder, the Python the current code: bit-identical
    # when the folder is what the current code generates (whether it is, is
    # tests/test_codegen.py::test_checked_in_folders_are_up_to_date's concern)
    assert doc["info"]["generated_matches_checked_in"] in (True, False)
    if doc["info"]["generated_matches_checked_in"]:
        for key in ("c_step_vs_python_max_du", "c_step_vs_python_max_dH",
                    "c_run_vs_python_max_dx"):
            assert doc["accuracy"][key] == 0.0, (key, doc["accuracy"][key])
    # hard rows everywhere: no OSQP, no one-row QP alone; the paper-only parts are noted
    assert set(doc["skipped"]) == {"osqp", "qp_alone", "design"}
    assert not any(k.startswith(("osqp", "c_qp", "ir_qp", "build_")) for k in metrics)
    for note in doc["skipped"].values():
        assert f"  skipped: {note}" in proc.stdout, note
    assert "one agent step of the paper example < 1 us" not in proc.stdout


def test_bench_spec_refuses_an_unknown_name(tmp_path):
    proc = subprocess.run([sys.executable, str(BENCH), "--quick", "--spec", "no_such_spec",
                           "--build", str(tmp_path / "build")],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode != 0
    assert "no spec specs/no_such_spec.toml" in proc.stderr


@pytest.mark.slow
def test_bench_m4_runs_and_reports_every_figure(tmp_path):
    """benchmarks/bench_m4.py (the README's firmware table and its "observed" accuracy
    figures) runs end to end on QEMU; its JSON holds every number, positive and finite.
    The targets are reported by the benchmark, not asserted here; the accuracy tolerances
    are tests/test_firmware_m4.py's."""
    out = tmp_path / "m4.json"
    proc = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "bench_m4.py"),
                           "--accuracy", "--json", str(out), "--build", str(tmp_path / "b")],
                          cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert "targets (float32): r1 mean" in proc.stdout
    doc = json.loads(out.read_text())
    for real in ("float", "double"):
        assert set(doc[real]["agents"]) == set(AGENTS)
        for a, v in doc[real]["agents"].items():
            assert v["calls"] == 61, (real, a)
            for key in ("instructions_mean", "instructions_max", "stack_high_water",
                        "step_frame", "flash"):
                assert math.isfinite(v[key]) and v[key] > 0, (real, a, key, v[key])
            assert v["instructions_max"] >= v["instructions_mean"]
            assert v["stack_high_water"] > v["step_frame"]
        assert doc[real]["flash_all"] > max(v["flash"] for v in doc[real]["agents"].values())
    # float32 is the cheaper build on a single-precision FPU
    assert (doc["float"]["agents"]["r1"]["instructions_mean"]
            < doc["double"]["agents"]["r1"]["instructions_mean"] / 5)
    acc = doc["accuracy"]
    assert set(acc["steps"]) == {"m4/double", "host/float", "m4/float"}
    for v in acc["steps"].values():
        assert v["calls"] == 183 and 0 <= v["bit_identical"] <= v["calls"]
        assert math.isfinite(v["du_over_scale"]) and math.isfinite(v["dH_relative"])
    assert set(acc["closed_loop"]) == set(AGENTS)
