"""The command line's contract: --version, help text for every option, the exit-code scheme
(README "Exit codes"; tfcbf_gen.cli.main.EXIT_CODES) and `plot --spec` drawing exactly the figures
of `simulate --plots`."""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

import cbuild

import tfcbf_gen
from tfcbf_gen.cli import main as cli

ROOT = Path(__file__).resolve().parents[1]
CLI = [sys.executable, "-m", "tfcbf_gen"]

SPEC = cbuild.one_agent_spec("contract")


def run(*args, env=None, cwd=None):
    return subprocess.run(CLI + [str(a) for a in args], capture_output=True, text=True,
                          env=env, cwd=cwd, timeout=300)


@pytest.fixture()
def spec(tmp_path):
    path = tmp_path / "contract.toml"
    path.write_text(SPEC)
    return path


def test_version_is_the_package_version():
    r = run("--version")
    assert r.returncode == 0
    assert r.stdout.strip() == f"tfcbf-gen {tfcbf_gen.__version__}"
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert "version" in meta.get("dynamic", []), "one version number: tfcbf_gen.__version__"


def _subparsers(parser):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return action.choices
    raise AssertionError("no subcommands")


def test_every_option_has_help_and_states_its_default():
    for name, sub in _subparsers(cli.build_parser()).items():
        for action in sub._actions:
            if isinstance(action, argparse._HelpAction):
                continue
            label = f"{name} {'/'.join(action.option_strings) or action.dest}"
            assert action.help, f"{label} has no help text"
            if action.option_strings and not action.required:
                assert "default" in action.help, f"{label} does not state its default"


def test_help_lists_exit_codes_and_environment():
    for args in (["--help"], ["simulate", "--help"]):
        out = " ".join(run(*args).stdout.split())
        for code, meaning in cli.EXIT_CODES.items():
            assert f" {code} {' '.join(meaning.split())} " in out, code
        for var in cli.ENVIRONMENT:
            assert var in out


def test_no_make_is_an_environment_problem(spec, tmp_path):
    env = dict(os.environ, PATH=str(tmp_path / "empty"), TFCBF_CACHE=str(tmp_path / "cache"))
    r = run("simulate", spec, "--backend", "c", "-o", tmp_path / "c.csv", env=env)
    assert r.returncode == 4, r.stderr
    assert "make" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "c.csv").exists()


def test_an_output_path_through_a_file_is_bad_input_named_after_it(spec, tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder\n")
    out = blocker / "t.csv"
    r = run("simulate", spec, "-o", out)
    assert r.returncode == 2, r.stderr
    assert r.stderr.startswith(f"{out}: error: cannot write the trajectory CSV"), r.stderr
    assert blocker.read_text() == "not a folder\n"


def test_a_full_disk_is_an_environment_problem_named_after_the_output(spec, tmp_path,
                                                                       monkeypatch, capsys):
    import errno

    from tfcbf_gen.io import fsio

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(fsio.os, "replace", full)  # every write goes through fsio
    out = tmp_path / "t.csv"
    assert cli.main(["simulate", str(spec), "-o", str(out)]) == 4
    err = capsys.readouterr().err
    assert err.startswith(f"{out}: error: cannot write the trajectory CSV: No space left"), err
    assert not out.exists() and list(tmp_path.iterdir()) == [spec]


def test_plot_draws_the_figures_of_simulate_plots(spec, tmp_path):
    """Same data, same design: the PNG files are byte-identical (so -eps_max, T_k and the
    switching instants are in both)."""
    csv = tmp_path / "t.csv"
    r = run("simulate", spec, "-o", csv, "--plots", tmp_path / "sim")
    assert r.returncode == 0, r.stderr
    written = sorted(Path(line.removeprefix("wrote ")).name
                     for line in r.stderr.splitlines() if line.endswith(".png"))
    assert written == ["barriers.png", "inputs.png", "paths.png", "slack.png"]
    r = run("plot", csv, "--spec", spec, "-o", tmp_path / "plot")
    assert r.returncode == 0, r.stderr
    for name in written:
        assert (tmp_path / "sim" / name).read_bytes() == (tmp_path / "plot" / name).read_bytes(), name
