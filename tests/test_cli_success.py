"""Success paths of every command, run as a user runs them (``python3 -m tfcbf_gen``), with
their JSON schemas, and the README's quick start in a temporary directory.

The small three-agent team of ``cbuild`` (fixed delta, 8 s) keeps the commands fast; each
output is compared with the library computing the same thing in this process.  A schema
lists the keys a document must have and their types; documents may carry more keys (new
fields are added, never removed).
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import cbuild
from tfcbf_gen import api
from tfcbf_gen.design.analysis import fixed_time_bounds
from tfcbf_gen.report.robustness import robustness
from tfcbf_gen.control.sim import simulate
from tfcbf_gen.spec.load import load_spec
from tfcbf_gen.io.trajio import read_csv

ROOT = cbuild.ROOT
NAME = "cli_team"

NUMBER = (float, int)
OPT_NUMBER = (float, int, type(None))
CHECK = {"passed": bool, "margin": NUMBER, "at": str}
CHATTER = {"alternating_fraction": NUMBER, "longest_run": int, "max_jump": NUMBER,
           "periods": int}
BOUNDS_AGENT = {
    "delta": NUMBER, "delta_method": str, "delta_note": str, "delta_gradient": str,
    "delta_estimates": {"fixed": OPT_NUMBER, "analytic": OPT_NUMBER, "sampled": OPT_NUMBER,
                        "trajectory": OPT_NUMBER},
    "alpha": NUMBER, "beta": NUMBER, "mu": NUMBER,
    "rho_condition": CHECK, "rho_condition_with_delta": CHECK, "nonempty": CHECK,
    "warnings": [str],
    "paper": {"branch": str, "eps_max": OPT_NUMBER, "T": OPT_NUMBER},
    "exact": {"V_star": NUMBER, "target": NUMBER, "T": OPT_NUMBER},
    "guarantee": {"first_deadline": NUMBER, "T": OPT_NUMBER, "deadlines_before_T": [str],
                  "worst_margin": NUMBER, "satisfaction_guaranteed": bool},
    "constraint": str,
    "sampled_loop": {"dt": NUMBER, "a3": NUMBER, "a3_method": str, "V_star": NUMBER,
                     "level": NUMBER, "T": OPT_NUMBER, "guaranteed": bool, "reaching": bool,
                     "staying": bool, "dt_max": OPT_NUMBER, "note": str, "warnings": [str],
                     "chatter": CHATTER},
}
ROBUSTNESS_AGENT = {"robustness": OPT_NUMBER, "satisfied": bool,
                    "operators": [{"text": str, "robustness": OPT_NUMBER}]}
COMPARE = {"max_abs_state_error": NUMBER, "max_abs_input_error": NUMBER,
           "max_abs_H_error": NUMBER, "max_abs_slack_error": NUMBER,
           "max_abs_time_error": NUMBER, "qp": str, "samples": int, "tolerance": NUMBER,
           "failed_columns": [str], "passed": bool}


def conforms(doc, schema, where: str = "$") -> None:
    """``doc`` has every key of ``schema`` with the given type (dict: nested; [s]: a list
    whose items conform to s; a type or tuple of types: isinstance, bool never a number)."""
    if isinstance(schema, dict):
        assert isinstance(doc, dict), f"{where}: expected an object, got {doc!r}"
        for key, sub in schema.items():
            assert key in doc, f"{where}: missing key {key!r}"
            conforms(doc[key], sub, f"{where}.{key}")
    elif isinstance(schema, list):
        assert isinstance(doc, list), f"{where}: expected a list, got {doc!r}"
        for i, item in enumerate(doc):
            conforms(item, schema[0], f"{where}[{i}]")
    else:
        types = schema if isinstance(schema, tuple) else (schema,)
        assert isinstance(doc, types) and not (isinstance(doc, bool) and bool not in types), (
            f"{where}: {doc!r} is not {types}")


def cli(*args, cwd: Path) -> subprocess.CompletedProcess:
    proc = subprocess.run([sys.executable, "-m", "tfcbf_gen", *map(str, args)], cwd=cwd,
                          env=cbuild.tfcbf_env(), capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, f"{args}: exit {proc.returncode}\n{proc.stdout}{proc.stderr}"
    assert "Traceback" not in proc.stderr
    return proc


@pytest.fixture(scope="module")
def team(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    path = d / f"{NAME}.toml"
    path.write_text(cbuild.small_team_spec(NAME, "a small team"))
    spec = load_spec(path)
    design = api.build(spec)  # as the commands build it (with the design step)
    deltas = api.deltas(design)
    traj = simulate(design, {k: v.value for k, v in deltas.items()})
    return d, path, spec, design, deltas, traj


def test_check(team):
    d, path, spec, *_ = team
    out = cli("check", path, cwd=d).stdout
    assert out.startswith(f"spec {NAME}: a small team\n")
    for a in spec.agents:
        assert re.search(rf"^agent {a.name}: model {a.model.kind}, n = {a.model.n} ", out, re.M)
    assert out.count("switching instants: ") == len(spec.agents)


def test_bounds_text_and_json(team):
    d, path, spec, design, deltas, _ = team
    doc = json.loads(cli("bounds", path, "--json", cwd=d).stdout)
    conforms(doc, {"agents": {a.name: BOUNDS_AGENT for a in spec.agents}})
    text = cli("bounds", path, cwd=d).stdout
    for ab in design.agents:
        n = ab.agent.name
        e = doc["agents"][n]
        b = fixed_time_bounds(design, ab, deltas[n].value)
        assert e["delta"] == deltas[n].value == 0.5 and e["delta_method"] == "fixed"
        assert e["exact"] == b["exact"] and e["paper"]["branch"] == b["paper"]["branch"]
        # the fixed-time statement as computed here; the verdict also needs every condition
        # it rests on (guarantee.reasons, added by the design step's report)
        g = e["guarantee"]
        assert {k: g[k] for k in b["guarantee"]} | {"satisfaction_guaranteed": None} == \
            b["guarantee"] | {"satisfaction_guaranteed": None}
        assert g["satisfaction_guaranteed"] == (b["guarantee"]["satisfaction_guaranteed"]
                                                and not g["reasons"])
        assert f"agent {n}: delta = 0.5 (fixed; " in text
        assert f"exact: V* = {b['exact']['V_star']:.6g}, T to reach " \
               f"{b['exact']['target']:.6g} = {b['exact']['T']:.6g} s" in text
    assert text.count("  guarantee: ") == text.count("  rho condition: ") == len(spec.agents)


def test_generate_then_check(team):
    d, path, *_ = team
    out = d / "firmware" / NAME
    proc = cli("generate", path, "-o", out, cwd=d)
    assert f"wrote {out}" in proc.stderr
    files = {p.name for p in out.iterdir()}
    assert {f"{NAME}.h", f"{NAME}.c", f"{NAME}_fns.c", "tfcbf_step.c", "tfcbf_qp.c",
            "manifest.json", "Makefile", "CMakeLists.txt"} <= files
    manifest = json.loads((out / "manifest.json").read_text())
    assert isinstance(manifest, dict) and manifest
    assert "up to date" in cli("generate", path, "-o", out, "--check", cwd=d).stderr


def test_simulate_python_and_c_plot_and_robustness(team):
    d, path, spec, design, deltas, traj = team
    py_csv, c_csv, plots, plots2 = d / "py.csv", d / "c.csv", d / "plots", d / "plots2"
    summary = json.loads(cli("simulate", path, "-o", py_csv, "--plots", plots, "--json",
                             cwd=d).stdout)
    conforms(summary, {"agents": {a.name: CHATTER for a in spec.agents}, "trajectory": str})
    assert Path(summary["trajectory"]).resolve() == py_csv.resolve()
    cli("simulate", path, "--backend", "c", "-o", c_csv, cwd=d)
    py, c = read_csv(py_csv), read_csv(c_csv)
    assert list(py.columns) == list(c.columns) == traj.columns()
    for col in traj.columns():  # the CSV round-trips the in-process run exactly
        ref = traj.t if col == "t" else traj.matrix()[:, traj.columns().index(col)]
        assert np.array_equal(py.column(col), ref), col
        assert np.array_equal(c.column(col), ref), col
    pngs = sorted(p.name for p in plots.glob("*.png"))
    assert pngs and all((plots / p).stat().st_size > 1000 for p in pngs)
    proc = cli("plot", py_csv, "--spec", path, "-o", plots2, cwd=d)
    written = re.findall(r"^wrote (.+)$", proc.stderr, re.M)
    assert written and all(Path(w).is_file() for w in written)
    assert sorted(p.name for p in plots2.glob("*.png")) == pngs
    expected = robustness(spec, traj)
    doc = json.loads(cli("robustness", path, c_csv, "--json", cwd=d).stdout)
    conforms(doc, {"agents": {a.name: ROBUSTNESS_AGENT for a in spec.agents}})
    text = cli("robustness", path, py_csv, cwd=d).stdout
    for n, r in expected.items():
        e = doc["agents"][n]
        assert e["robustness"] == r.robustness and e["satisfied"] == r.satisfied
        assert [o["text"] for o in e["operators"]] == [o.text for o in r.operators]
        assert [o["robustness"] for o in e["operators"]] == [o.robustness for o in r.operators]
        assert (f"agent {n}: robustness {r.robustness:.6g} "
                f"({'satisfied' if r.satisfied else 'violated'})") in text


def test_compare_text_and_json(team):
    d, path, *_ = team
    doc = json.loads(cli("compare", path, "--json", cwd=d).stdout)
    conforms(doc, COMPARE)
    assert doc["passed"] is True and doc["tolerance"] == 0.0 and doc["failed_columns"] == []
    text = cli("compare", path, cwd=d).stdout
    assert "tolerance on every column: 0 (bit for bit) -> ok" in text
    osqp = json.loads(cli("compare", path, "--json", "--qp", "osqp", cwd=d).stdout)
    conforms(osqp, COMPARE)
    assert osqp["qp"] == "osqp" and osqp["tolerance"] == 1e-5 and osqp["passed"] is True


# ----------------------------------------------------------------- the quick start


def quick_start_commands() -> list[list[str]]:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    m = re.search(r"^## Quick start\n(.*?)(?=^```|^## )", text, re.M | re.S)
    assert m, "README.md has no '## Quick start' section"
    cmds = []
    for line in m.group(1).splitlines():
        line = line.strip()
        if line.startswith("tfcbf-gen "):
            cmds.append(line.split("#")[0].split()[1:])
    assert len(cmds) >= 8, cmds
    return cmds


def test_readme_quick_start_in_a_temporary_directory(tmp_path):
    """Every `tfcbf-gen ...` line of the README's quick start, in order, from a fresh
    directory holding only specs/: each exits 0 and writes what it names.  To keep it fast
    the spec files under the README's names hold the small team (8 s, fixed delta) instead
    of the 90 s paper example; the paper spec itself runs through every command in
    ``make paper`` and, for compare, in test_c_parity."""
    (tmp_path / "specs").mkdir()
    for spec in (ROOT / "specs").glob("*.toml"):
        (tmp_path / "specs" / spec.name).write_text(cbuild.small_team_spec(spec.stem))
    cmds = quick_start_commands()
    commands = [c[0] for c in cmds]
    assert set(commands) >= {"check", "bounds", "simulate", "generate", "compare",
                             "robustness", "plot"}
    for args in cmds:
        proc = cli(*args, cwd=tmp_path)
        if "--json" in args:
            json.loads(proc.stdout)
        for flag in ("-o", "--plots"):
            if flag in args:
                target = tmp_path / args[args.index(flag) + 1]
                assert target.exists(), (args, target)
    assert (tmp_path / "my_firmware" / "paper_example" / "paper_example.h").is_file()
