"""`tfcbf-gen check` as a user runs it: a subprocess, its exit code, stdout and stderr."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "specs" / "paper_example.toml"
PAPER_TEXT = PAPER.read_text()


def _env() -> dict[str, str]:
    return {k: v for k, v in os.environ.items() if k != "TFCBF_DEBUG"}


def run_many(commands: dict[str, tuple[list[str], Path]]) -> dict[str, subprocess.CompletedProcess]:
    """Run several command lines at once: each process pays the import time, so they overlap.
    ``commands``: key -> (arguments after ``python -m tfcbf_gen``, or a full argv starting
    with an absolute path; working directory)."""
    procs = {}
    for key, (args, cwd) in commands.items():
        own = bool(args) and Path(args[0]).is_absolute()
        argv = args if own else [sys.executable, "-m", "tfcbf_gen", *args]
        procs[key] = subprocess.Popen(argv, cwd=cwd, env=_env(), stdout=subprocess.PIPE,
                                      stderr=subprocess.PIPE, text=True)
    out = {}
    for key, p in procs.items():
        stdout, stderr = p.communicate(timeout=180)
        out[key] = subprocess.CompletedProcess(p.args, p.returncode, stdout, stderr)
    return out


CONSOLE_SCRIPT = Path(sys.executable).with_name("tfcbf-gen")


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Every subprocess of this module, launched together."""
    folder = tmp_path_factory.mktemp("cli")
    (folder / "planar.toml").write_text(CUSTOM)
    for key in SUBPROCESS:
        _write_broken(folder, key)
    commands = {
        "paper": (["check", str(PAPER)], ROOT),
        "custom": (["check", "planar.toml"], folder),
        "no_args": ([], ROOT),
        "help": (["--help"], ROOT),
        "unknown_command": (["frobnicate"], ROOT),
    }
    if CONSOLE_SCRIPT.exists():
        commands["console"] = ([str(CONSOLE_SCRIPT), "check", str(PAPER)], ROOT)
    commands.update({f"broken:{key}": (["check", f"{key}.toml"], folder) for key in SUBPROCESS})
    return run_many(commands)


# ------------------------------------------------------------------------ a valid spec


@pytest.fixture(scope="module")
def paper_check(runs):
    return runs["paper"]


def test_check_paper_spec_exit_code(paper_check):
    assert paper_check.returncode == 0, paper_check.stderr
    assert paper_check.stderr == ""


def test_check_paper_spec_header(paper_check):
    lines = paper_check.stdout.splitlines()
    assert lines[0] == ("spec paper_example: Section IV of the paper: three omnidirectional "
                        "robots, alpha = beta = 1")
    assert lines[1] == "time: horizon 90 s, dt 0.01 s (9000 periods), integrator rk4"
    assert lines[2] == "coupling: repulsion"


@pytest.mark.parametrize("agent, task, switching", [
    ("r1", "G[15,90](norm(r1.p + g1 - r2.p) <= 2) & G[25,35](norm(r1.p + g2 - r3.p) <= 7.7) "
           "& F[50,90](norm(r1.p - g3) <= 2)", "35, 90"),
    ("r2", "G[15,90](norm(r2.p - g1 - r1.p) <= 2) & F[30,35](norm(r2.p - g4) <= 4) "
           "& F[50,90](norm(r2.p + g1 - r3.p) <= 5)", "35, 90"),
    ("r3", "G[25,35](norm(r3.p - g2 - r1.p) <= 7.7) & F[40,60](norm(r3.p - g5) <= 5) "
           "& F[50,90](norm(r3.p - g1 - r2.p) <= 5)", "35, 60, 90"),
])
def test_check_paper_spec_agents(paper_check, agent, task, switching):
    out = paper_check.stdout
    block = out[out.index(f"agent {agent}:"):].split("\n\n")[0].splitlines()
    assert block[:3] == [
        f"agent {agent}: model omnidirectional, n = 3 (px, py, theta), m = 3 (w1, w2, w3)",
        f"  V_{agent} = {{r1, r2, r3}}, dim xbar = 9",
        f"  task: {task}",
    ]
    assert block[-1] == f"  switching instants: {switching}"


def test_check_second_paper_spec(monkeypatch, capsys):
    from tfcbf_gen.cli import main as cli
    monkeypatch.chdir(ROOT)
    assert cli.main(["check", "specs/paper_example_04.toml"]) == 0
    out = capsys.readouterr()
    assert out.err == ""
    assert out.out.startswith("spec paper_example_04: ")
    assert "alpha = beta = 0.4" in out.out.splitlines()[0]
    assert out.out.count("dim xbar = 9") == 3


CUSTOM = '''name = "planar"
description = "a planar single integrator written as a custom model"

[time]
horizon = 20.0
dt = 0.05

[constants]
goal = [1.0, 2.0]

[[agents]]
name = "bot"
model = "custom"
states = ["px", "py"]
inputs = ["vx", "vy"]
outputs = { p = ["px", "py"] }
f = ["0", "0"]
g = [["1", "0"], ["0", "1"]]
x0 = [0.0, 0.0]
u_max = 1.0
task = """
F[5,10](norm(bot.p - goal) <= 0.5)
& G[10,20](bot.p[0] >= 0.5 & bot.x[1] <= 3)
"""

[[agents]]
name = "mate"
model = "single_integrator"
params = { dim = 2 }
x0 = [2.0, 0.0]
task = "(norm(mate.p - bot.p) <= 4) U[2,6] (sumsq(mate.p - bot.p) <= 1)"
'''


def test_custom_model_spec_checks_ok(runs):
    r = runs["custom"]
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert lines[0] == "spec planar: a planar single integrator written as a custom model"
    assert lines[1] == "time: horizon 20 s, dt 0.05 s (400 periods), integrator rk4"
    assert lines[2] == "coupling: none"
    out = r.stdout
    assert "agent bot: model custom, n = 2 (px, py), m = 2 (vx, vy)\n" in out
    assert "  V_bot = {bot}, dim xbar = 2\n" in out
    assert ("  task: F[5,10](norm(bot.p - goal) <= 0.5) & G[10,20](bot.p[0] >= 0.5 "
            "& bot.x[1] <= 3)\n") in out
    assert "agent mate: model single_integrator, n = 2 (x0, x1), m = 2 (u0, u1)\n" in out
    assert "  V_mate = {bot, mate}, dim xbar = 4\n" in out
    assert "  task: (norm(mate.p - bot.p) <= 4) U[2,6] (sumsq(mate.p - bot.p) <= 1)\n" in out
    assert r.stdout.count("switching instants:") == 2


# ---------------------------------------------------------------------- broken specs

def paper_with(old: str, new: str) -> str:
    assert old in PAPER_TEXT, old
    return PAPER_TEXT.replace(old, new, 1)


LONG = "G[0,90](" + " & ".join(["norm(r1.p - g3) <= 9"] * 8) + " & norm(r1.p - g9) <= 2)"

# name -> (file content (str or bytes, None: no file), where, what, formula position or None)
BROKEN = {
    "unknown_agent": (
        paper_with("& G[25,35](norm(r1.p + g2 - r3.p) <= 7.7)",
                   "& G[25,35](norm(r1.p + g2 - r4.p) <= 7.7)"),
        "agents[0].task", "unknown agent 'r4' (declared agents: r1, r2, r3)", (2, 29, "r4.p")),
    "strict": (
        paper_with("& F[50,90](norm(r1.p - g3) <= 2)", "& F[50,90](norm(r1.p - g3) < 2)"),
        "agents[0].task", "strict inequalities are not supported; use '<=' or '>='",
        (3, 28, "<")),
    "nested": (
        paper_with("& F[30,35](norm(r2.p - g4) <= 4)", "& F[30,35](G[0,1](norm(r2.p) <= 4))"),
        "agents[1].task", "nested temporal operators are outside the supported STL fragment",
        (2, 12, "G")),
    "negation": (
        paper_with("G[25,35](norm(r3.p - g2 - r1.p) <= 7.7)",
                   "G[25,35](!(norm(r3.p - g2 - r1.p) <= 7.7))"),
        "agents[2].task", "negation is outside the supported STL fragment", (1, 10, "!")),
    "convex": (
        paper_with("& F[50,90](norm(r1.p - g3) <= 2)", "& F[50,90](norm(r1.p - g3) >= 2)"),
        "agents[0].task", "is convex, not concave", (3, 12, "norm(r1.p - g3) >= 2")),
    "interval": (
        paper_with("G[15,90](norm(r1.p + g1 - r2.p) <= 2)",
                   "G[15,95](norm(r1.p + g1 - r2.p) <= 2)"),
        "agents[0].task", "the interval ends at 95, after the horizon 90", (1, 2, "[15,95]")),
    "long_line": (
        paper_with('task = """\nG[15,90](norm(r1.p + g1 - r2.p) <= 2)',
                   f'task = """\n{LONG} & G[15,90](norm(r1.p + g1 - r2.p) <= 2)'),
        "agents[0].task", "unknown name 'g9'", (1, LONG.index("g9") + 1, "g9")),
    "mu": (paper_with("mu = 4.0", "mu = 1.0"), "defaults.mu", "mu must lie in [1.2, 100]", None),
    "typo": (paper_with("slack_weight = 1e6", "slack_wieght = 1e6"), "defaults.slack_wieght",
             "unknown key 'slack_wieght'", None),
    "x0": (paper_with("x0 = [-3.0, 0.0, 0.0]", "x0 = [-3.0, 0.0]"), "agents[1].x0",
           "expected 3 numbers, got 2", None),
    "dup": (paper_with('name = "r3"', 'name = "r2"'), "agents[2].name",
            "agent name 'r2' is used twice", None),
    "traversal": (paper_with('name = "paper_example"', 'name = "../../etc/evil"'), "name",
                  "'../../etc/evil' must match", None),
    "nan": (paper_with("alpha = 1.0", "alpha = nan"), "defaults.alpha",
            "expected a finite number, got nan", None),
    "toml": (PAPER_TEXT + "\n[[[broken\n", "", "invalid TOML: ", None),
    "empty": ("", "name", "missing: every spec needs a name", None),
    "latin1": ('name = "café"\n'.encode("latin-1"), "", "not UTF-8 text (byte 11)", None),
    "garbage": (bytes(range(256)) * 4, "", "not UTF-8 text", None),
    "missing": (None, "", "cannot read the file: No such file or directory", None),
}


# Broken specs run through a real process (each pays the import time, so a subset, run in
# parallel); every broken spec also runs through cli.main in this process.
SUBPROCESS = ("unknown_agent", "strict", "long_line", "mu", "missing")


def _write_broken(folder: Path, key: str) -> Path:
    content = BROKEN[key][0]
    path = folder / f"{key}.toml"
    if isinstance(content, bytes):
        path.write_bytes(content)
    elif content is not None:
        path.write_text(content)
    return path


@pytest.fixture(scope="module")
def broken_runs(runs):
    return {key: runs[f"broken:{key}"] for key in SUBPROCESS}


def check_error_output(key: str, code: int, stdout: str, stderr: str) -> list[str]:
    content, where, what, formula = BROKEN[key]
    assert code == 2, stderr
    assert stdout == ""
    assert "Traceback" not in stderr and "internal error" not in stderr
    lines = stderr.rstrip("\n").split("\n")
    prefix = f"{key}.toml: error: " + (f"{where}: " if where else "")
    assert lines[0].startswith(prefix), lines[0]
    assert what in lines[0]
    if formula is None:
        assert len(lines) == 1, stderr
        return lines
    line, col, offending = formula
    assert len(lines) == 3, stderr
    assert lines[0].startswith(f"{prefix}line {line}, column {col}: ")
    source, carets = lines[1], lines[2]
    assert source.startswith("    ") and carets.startswith("    ")
    at = carets.index("^")
    n = len(carets) - at
    assert carets[at:] == "^" * n
    # the carets sit exactly under the offending text of the shown source line
    assert source[at:at + n] == offending[:n]
    if key == "long_line":
        assert source.startswith("    ...") and len(source) < 120
    return lines


@pytest.mark.parametrize("key", SUBPROCESS)
def test_broken_spec_subprocess(broken_runs, key):
    r = broken_runs[key]
    check_error_output(key, r.returncode, r.stdout, r.stderr)


@pytest.mark.parametrize("key", sorted(BROKEN))
def test_broken_spec_in_process(tmp_path, monkeypatch, capsys, key):
    from tfcbf_gen.cli import main as cli
    _write_broken(tmp_path, key)
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("TFCBF_DEBUG", raising=False)
    code = cli.main(["check", f"{key}.toml"])
    out = capsys.readouterr()
    check_error_output(key, code, out.out, out.err)


def test_caret_points_into_the_right_line_of_the_task(broken_runs):
    """The source line shown is the task's line with the error, not the first one."""
    r = broken_runs["strict"]
    assert r.stderr.split("\n")[1] == "    & F[50,90](norm(r1.p - g3) < 2)"


# ----------------------------------------------------------------------- entry points


def test_python_dash_m_without_arguments(runs):
    r = runs["no_args"]
    assert r.returncode == 2
    assert "usage: tfcbf-gen" in r.stderr
    assert "Traceback" not in r.stderr


def test_help(runs):
    r = runs["help"]
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("usage: tfcbf-gen")
    for command in ("check", "bounds", "simulate", "generate", "compare", "robustness", "plot"):
        assert f"    {command}" in r.stdout


def test_console_script(runs):
    assert CONSOLE_SCRIPT.exists(), "no console script tfcbf-gen next to python (pip install -e .)"
    r = runs["console"]
    assert r.returncode == 0, r.stderr
    assert r.stdout == runs["paper"].stdout


def test_check_without_a_spec(capsys):
    from tfcbf_gen.cli import main as cli
    with pytest.raises(SystemExit) as exc:
        cli.main(["check"])
    assert exc.value.code == 2
    assert "the following arguments are required: spec" in capsys.readouterr().err


def test_bad_arguments_exit_2(runs):
    r = runs["unknown_command"]
    assert r.returncode == 2 and "invalid choice: 'frobnicate'" in r.stderr
