"""Loading and checking spec files: the shipped specs, overrides, every refusal, safety."""

from __future__ import annotations

import builtins
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tfcbf_gen.cli import main as cli
from tfcbf_gen.errors import SpecError
from tfcbf_gen.spec.load import MAX_FILE_BYTES, load_spec, parse_spec

ROOT = Path(__file__).resolve().parents[1]
SPECS = ROOT / "specs"

# A small two-agent spec; the markers are replaced by the edits of each test.
BASE = '''name = "mini"
#TOP
[time]
horizon = 10.0
dt = 0.1
#TIME
#TABLES
[[agents]]
name = "a"
model = "single_integrator"
params = { dim = 2 }
x0 = [0.0, 0.0]
task = "G[0,10](norm(a.p - b.p) <= 1)"
#A
[[agents]]
name = "b"
model = "omnidirectional"
params = { R = 0.02, L = 0.2 }
x0 = [1.0, 0.0, 0.0]
task = "F[2,8](norm(b.p) <= 1)"
#B
'''

# Agent "a" as a custom model: a planar single integrator.
CUSTOM_A = '''[[agents]]
name = "a"
model = "custom"
states = ["px", "py"]
inputs = ["vx", "vy"]
outputs = { p = ["px", "py"] }
f = ["0", "0"]
g = [["1", "0"], ["0", "1"]]
x0 = [0.0, 0.0]
task = "G[0,10](norm(a.p - b.p) <= 1)"
#A
'''


def mini(top: str = "", time: str = "", tables: str = "", a: str = "", b: str = "",
         replace: tuple[tuple[str, str], ...] = (), custom: bool = False) -> str:
    text = BASE
    if custom:
        start, end = text.index("[[agents]]\nname = \"a\""), text.index("#A\n") + 3
        text = text[:start] + CUSTOM_A + text[end:]
    for old, new in replace:
        assert old in text, old
        text = text.replace(old, new, 1)
    return (text.replace("#TOP", top).replace("#TIME", time).replace("#TABLES", tables)
            .replace("#A", a).replace("#B", b))


def refused(text: str, where: str, fragment: str, at: tuple[int, int] | None = None,
            path: str = "x.toml") -> SpecError:
    """``text`` is refused at TOML path ``where`` (and, in a formula, at line/column ``at``)
    with a message containing ``fragment``; the rendered first line has the contract form."""
    with pytest.raises(SpecError) as info:
        parse_spec(text, path)
    err = info.value
    assert err.location.path == where, err.render(path)
    assert fragment in err.what, err.what
    first = err.render(path).split("\n")[0]
    if at is None:
        assert err.location.text is None
        assert first == f"{path}: error: {where}: {err.what}" if where else \
            first == f"{path}: error: {err.what}"
    else:
        assert err.location.line_col() == at
        assert first == f"{path}: error: {where}: line {at[0]}, column {at[1]}: {err.what}"
    return err


def test_base_spec_is_valid():
    spec = parse_spec(mini(), "x.toml")
    assert [a.name for a in spec.agents] == ["a", "b"]
    assert spec.agent("a").neighbours == ("a", "b")
    assert spec.agent("b").neighbours == ("b",)
    assert parse_spec(mini(custom=True)).agent("a").model.kind == "custom"


# --------------------------------------------------------------------- the shipped specs


@pytest.mark.parametrize("file, alpha", [("paper_example.toml", 1.0),
                                         ("paper_example_04.toml", 0.4)])
def test_shipped_specs_load(file, alpha):
    spec = load_spec(SPECS / file)
    assert spec.name == file.removesuffix(".toml")
    assert (spec.horizon, spec.dt, spec.steps, spec.integrator) == (90.0, 0.01, 9000, "rk4")
    assert [a.name for a in spec.agents] == ["r1", "r2", "r3"]
    assert dict(spec.constants)["g1"] == (0.8, 0.0)
    assert sorted(dict(spec.constants)) == ["g1", "g2", "g3", "g4", "g5"]
    assert spec.coupling.model == "repulsion"
    for i, agent in enumerate(spec.agents):
        assert agent.index == i
        assert agent.neighbours == ("r1", "r2", "r3")  # V_k: every agent for every task
        assert agent.model.kind == "omnidirectional"
        assert (agent.model.n, agent.model.m) == (3, 3)
        assert agent.model.output_sizes() == {"p": 2, "theta": 0, "x": 3}
        assert len(agent.x0) == 3
        assert agent.u_max == (200.0,) * 3 and agent.u_min == (-200.0,) * 3
        assert len(agent.task.operators) == 3
        assert agent.tuning.alpha == agent.tuning.beta == alpha
        assert agent.tuning.mu == 4.0 and agent.tuning.delta is None
        assert agent.input_weight == (1.0, 1.0, 1.0)
    from tfcbf_gen.lang.printer import to_text
    assert to_text(spec.agent("r1").task) == (
        "G[15,90](norm(r1.p + g1 - r2.p) <= 2) & G[25,35](norm(r1.p + g2 - r3.p) <= 7.7) "
        "& F[50,90](norm(r1.p - g3) <= 2)")
    assert spec.path.endswith(file) and len(spec.sha256) == 64


def test_the_two_shipped_specs_differ_only_in_name_and_gains():
    s1, s2 = load_spec(SPECS / "paper_example.toml"), load_spec(SPECS / "paper_example_04.toml")
    for a1, a2 in zip(s1.agents, s2.agents):
        assert a1.task == a2.task and a1.x0 == a2.x0 and a1.model == a2.model
    assert s1.sha256 != s2.sha256


# -------------------------------------------------------------------------- overrides


def test_defaults_apply_and_agents_override_them():
    spec = parse_spec(mini(tables="[defaults]\nalpha = 2.0\nmu = 3.0\ndelta = 0.5\n",
                           b="alpha = 0.5\ndelta = \"auto\"\ninput_weight = [1.0, 2.0, 3.0]\n"))
    a, b = spec.agent("a"), spec.agent("b")
    assert (a.tuning.alpha, a.tuning.mu, a.tuning.delta) == (2.0, 3.0, 0.5)
    assert (b.tuning.alpha, b.tuning.mu, b.tuning.delta) == (0.5, 3.0, None)
    assert a.input_weight == (1.0, 1.0) and b.input_weight == (1.0, 2.0, 3.0)
    assert a.tuning.beta == b.tuning.beta == 1.0  # built-in default


def test_barrier_options_override_per_agent():
    spec = parse_spec(mini(tables='[barrier]\ngamma = "linear"\ngamma_inf_fraction = 0.25\n',
                           a='gamma = "exponential"\n',
                           b='eventually_time = 5.0\ninit = "lindemann"\n'))
    a, b = spec.agent("a"), spec.agent("b")
    assert (a.barrier.gamma, b.barrier.gamma) == ("exponential", "linear")
    assert a.barrier.gamma_inf_fraction == b.barrier.gamma_inf_fraction == 0.25
    assert (a.barrier.eventually_time, b.barrier.eventually_time) == ("mid", 5.0)
    assert (a.barrier.init, b.barrier.init) == ("fixed_time", "lindemann")


def test_bounds_forms():
    spec = parse_spec(mini(a="u_max = 2.0\n", b="u_min = [-1.0, -2.0, -3.0]\n"))
    assert spec.agent("a").u_min == (-2.0, -2.0) and spec.agent("a").u_max == (2.0, 2.0)
    assert spec.agent("b").u_min == (-1.0, -2.0, -3.0)
    assert spec.agent("b").u_max == (math.inf,) * 3
    spec = parse_spec(mini(a="u_min = [0.0, -1.0]\nu_max = [1.0, 1.0]\n"))
    assert spec.agent("a").u_min == (0.0, -1.0)


# ------------------------------------------------------------------ semantic refusals


def test_interval_start_after_end():
    refused(mini(replace=(("G[0,10]", "G[5,1]"),)), "agents[0].task",
            "the interval [5,1] needs 0 <= a <= b", at=(1, 2))


def test_interval_beyond_horizon():
    refused(mini(replace=(("F[2,8]", "F[2,10.5]"),)), "agents[1].task",
            "the interval ends at 10.5, after the horizon 10", at=(1, 2))


def test_interval_on_a_later_line_of_the_task():
    task = 'task = """\nG[0,10](norm(a.p - b.p) <= 1)\n& F[3,2](norm(a.p) <= 1)\n"""'
    refused(mini(replace=(('task = "G[0,10](norm(a.p - b.p) <= 1)"', task),)),
            "agents[0].task", "the interval [3,2] needs 0 <= a <= b", at=(2, 4))


@pytest.mark.parametrize("where_table, value", [("defaults", "1.0"), ("defaults", "0.5"),
                                                ("defaults", "-4"), ("defaults", "100.5"), ("defaults", "1.1"),
                                                ("defaults", "1e6")])
def test_mu_must_lie_in_one_to_hundred(where_table, value):
    """mu > 100 also overflowed c^mu in the paper's bounds (found by fuzzing)."""
    refused(mini(tables=f"[defaults]\nmu = {value}\n"), "defaults.mu", "mu must lie in [1.2, 100]")


def test_mu_per_agent():
    refused(mini(b="mu = 1\n"), "agents[1].mu", "mu must lie in [1.2, 100] (gamma_2 = 1 - 1/mu >= 1/6")


@pytest.mark.parametrize("key", ["alpha", "beta", "eta", "slack_weight"])
@pytest.mark.parametrize("value", ["0", "-1.5"])
def test_positive_gains(key, value):
    refused(mini(tables=f"[defaults]\n{key} = {value}\n"), f"defaults.{key}",
            f"must be > 0, got {float(value)!r}")
    refused(mini(a=f"{key} = {value}\n"), f"agents[0].{key}", "must be > 0")


def test_c_tilde():
    refused(mini(tables="[defaults]\nc_tilde = -0.1\n"), "defaults.c_tilde",
            "must be >= 0, got -0.1")
    assert parse_spec(mini(tables="[defaults]\nc_tilde = 0\n")).agent("a").tuning.c_tilde == 0


@pytest.mark.parametrize("dt", ["0", "-0.1", "0.0"])
def test_dt_must_be_positive(dt):
    refused(mini(replace=(("dt = 0.1", f"dt = {dt}"),)), "time.dt", "must be > 0")


def test_dt_longer_than_horizon():
    refused(mini(replace=(("dt = 0.1", "dt = 20.0"),)), "time.dt",
            "the period 20.0 is longer than the horizon 10.0")


@pytest.mark.parametrize("dt", ["0.3", "3.0", "0.07"])
def test_horizon_not_a_multiple_of_dt(dt):
    refused(mini(replace=(("dt = 0.1", f"dt = {dt}"),)), "time.dt",
            f"the horizon 10.0 is not a whole number of periods of {dt} s")


def test_horizon_and_time_table():
    refused(mini(replace=(("horizon = 10.0", "horizon = 0"),)), "time.horizon", "must be > 0")
    refused(mini(replace=(("horizon = 10.0\n", ""),)), "time.horizon", "missing")
    refused(mini(replace=(("horizon = 10.0", 'horizon = "10"'),)), "time.horizon",
            "expected a number, got a string")
    refused(mini(replace=(("horizon = 10.0", "horizon = true"),)), "time.horizon",
            "expected a number, got a boolean")
    refused(mini(time='integrator = "rk45"\n'), "time.integrator",
            "expected one of 'rk4', 'euler', got 'rk45'")


@pytest.mark.parametrize("edit, where, shown", [
    (dict(tables="[defaults]\nmu = nan\n"), "defaults.mu", "nan"),
    (dict(tables="[defaults]\nalpha = inf\n"), "defaults.alpha", "inf"),
    (dict(tables="[defaults]\nbeta = -inf\n"), "defaults.beta", "-inf"),
    (dict(tables="[defaults]\ndelta = nan\n"), "defaults.delta", "nan"),
    (dict(tables="[defaults]\ninput_weight = [1.0, nan]\n"), "defaults.input_weight[1]", "nan"),
    (dict(replace=(("horizon = 10.0", "horizon = inf"),)), "time.horizon", "inf"),
    (dict(replace=(("dt = 0.1", "dt = nan"),)), "time.dt", "nan"),
    (dict(replace=(("x0 = [0.0, 0.0]", "x0 = [nan, 0.0]"),)), "agents[0].x0[0]", "nan"),
    (dict(b="u_max = inf\n"), "agents[1].u_max", "inf"),
    (dict(a="u_min = [-1.0, -inf]\n"), "agents[0].u_min[1]", "-inf"),
    (dict(tables="[constants]\ng = [0.0, -inf]\n"), "constants.g[1]", "-inf"),
    (dict(tables="[constants]\nk = nan\n"), "constants.k", "nan"),
    (dict(replace=(("R = 0.02", "R = nan"),)), "agents[1].params.R", "nan"),
    (dict(tables="[coupling]\nsigma = inf\n"), "coupling.sigma", "inf"),
    (dict(tables="[analysis]\nk = nan\n"), "analysis.k", "nan"),
])
def test_nan_and_inf_refused(edit, where, shown):
    refused(mini(**edit), where, f"expected a finite number, got {shown}")


def test_x0():
    refused(mini(replace=(("x0 = [1.0, 0.0, 0.0]", "x0 = [1.0, 0.0]"),)), "agents[1].x0",
            "expected 3 numbers, got 2")
    refused(mini(replace=(("x0 = [0.0, 0.0]", "x0 = [0.0, 0.0, 1.0]"),)), "agents[0].x0",
            "expected 2 numbers, got 3")
    refused(mini(replace=(("x0 = [0.0, 0.0]\n", ""),)), "agents[0].x0",
            "missing: the initial state")
    refused(mini(replace=(("x0 = [0.0, 0.0]", "x0 = 0.0"),)), "agents[0].x0",
            "expected a list of numbers, got a number")
    refused(mini(replace=(("x0 = [0.0, 0.0]", 'x0 = [0.0, "1"]'),)), "agents[0].x0[1]",
            "expected a number, got a string")


def test_input_bounds():
    refused(mini(a="u_min = [-1.0, -1.0, -1.0]\n"), "agents[0].u_min", "expected 2 numbers, got 3")
    refused(mini(b="u_max = [1.0, 1.0]\n"), "agents[1].u_max", "expected 3 numbers, got 2")
    refused(mini(a="u_min = [-1.0, 2.0]\nu_max = [1.0, 1.0]\n"), "agents[0].u_max",
            "u_max[1] = 1.0 is below u_min[1] = 2.0")
    refused(mini(a="u_min = 3.0\nu_max = 1.0\n"), "agents[0].u_max",
            "u_max[0] = 1.0 is below u_min[0] = 3.0")
    refused(mini(a="u_max = 0.0\n"), "agents[0].u_max",
            "a scalar u_max bounds |u_i| and must be > 0, got 0.0")
    refused(mini(b="input_weight = [1.0, 1.0]\n"), "agents[1].input_weight",
            "expected 3 weights (one per input), got 2")


# ------------------------------------------------------------------------ custom models


def test_custom_model_accepted():
    spec = parse_spec(mini(custom=True))
    m = spec.agent("a").model
    assert (m.kind, m.states, m.inputs, m.outputs) == ("custom", ("px", "py"), ("vx", "vy"),
                                                        (("p", (0, 1)),))
    assert m.output_sizes() == {"p": 2, "x": 2}


def test_custom_model_with_parameters_and_constants():
    text = mini(custom=True, tables="[constants]\nk = 2.0\n",
                replace=(('f = ["0", "0"]', 'f = ["-c * px + k", "sin(py)"]'),
                         ('outputs =', 'params = { c = 0.5 }\noutputs =')))
    assert dict(parse_spec(text).agent("a").model.params) == {"c": 0.5}


@pytest.mark.parametrize("old, new, where, fragment", [
    ('f = ["0", "0"]', 'f = ["0"]', "agents[0].f", "expected a list of 2 expressions"),
    ('f = ["0", "0"]', 'f = "0"', "agents[0].f", "expected a list of 2 expressions"),
    ('g = [["1", "0"], ["0", "1"]]', 'g = [["1", "0"]]', "agents[0].g",
     "expected 2 rows (one per state) of 2 expressions"),
    ('g = [["1", "0"], ["0", "1"]]', 'g = [["1", "0"], ["1"]]', "agents[0].g[1]",
     "expected a row of 2 expressions (one per input)"),
    ('f = ["0", "0"]', 'f = ["[px, py]", "0"]', "agents[0].f[0]",
     "each entry of f and g must be a scalar expression"),
])
def test_custom_model_wrong_dimensions(old, new, where, fragment):
    refused(mini(custom=True, replace=((old, new),)), where, fragment)


@pytest.mark.parametrize("g, inputs", [
    ('[["1", "1"], ["1", "1"]]', '["vx", "vy"]'),
    ('[["1"], ["1"]]', '["v"]'),  # fewer inputs than states
    ('[["px", "0"], ["0", "1"]]', '["vx", "vy"]'),  # singular at x0 = 0
])
def test_custom_g_not_full_row_rank(g, inputs):
    err = refused(mini(custom=True, replace=(('g = [["1", "0"], ["0", "1"]]', f"g = {g}"),
                                             ('inputs = ["vx", "vy"]', f"inputs = {inputs}"))),
                  "agents[0].g", "g does not have full row rank at x0")
    assert "Assumption 4" in err.what


def test_custom_g_not_finite():
    refused(mini(custom=True, replace=(('["1", "0"], ["0", "1"]', '["1/px", "0"], ["0", "1"]'),)),
            "agents[0].g", "g is not finite at x = [0.0, 0.0]")


@pytest.mark.parametrize("old, new, where", [
    ('f = ["0", "0"]', 'f = ["0", "vy"]', "agents[0].f[1]"),
    ('f = ["0", "0"]', 'f = ["px * vx", "0"]', "agents[0].f[0]"),
    ('g = [["1", "0"], ["0", "1"]]', 'g = [["1", "vx"], ["0", "1"]]', "agents[0].g[0][1]"),
])
def test_custom_model_expression_using_an_input(old, new, where):
    refused(mini(custom=True, replace=((old, new),)), where,
            "is an input: the model is control-affine, inputs enter only through g")


@pytest.mark.parametrize("old, new, where, fragment, at", [
    ('f = ["0", "0"]', 'f = ["qq", "0"]', "agents[0].f[0]",
     "unknown name 'qq'; known names: px, py", (1, 1)),
    ('f = ["0", "0"]', 'f = ["0", "px +"]', "agents[0].f[1]", "the expression ends too early",
     (1, 5)),
    ('f = ["0", "0"]', 'f = ["0", "b.p[0]"]', "agents[0].f[1]", "unknown agent 'b'", (1, 1)),
    ('f = ["0", "0"]', 'f = ["", "0"]', "agents[0].f[0]", "the expression is empty", (1, 1)),
    ('f = ["0", "0"]', 'f = ["px <= 1", "0"]', "agents[0].f[0]", "unexpected '<='", (1, 4)),
])
def test_custom_model_bad_expressions(old, new, where, fragment, at):
    refused(mini(custom=True, replace=((old, new),)), where, fragment, at=at)


@pytest.mark.parametrize("old, new, where, fragment", [
    ('outputs = { p = ["px", "py"] }', 'outputs = { p = ["px", "pz"] }', "agents[0].outputs.p[1]",
     "'pz' is not a state of this model (states: px, py)"),
    ('outputs = { p = ["px", "py"] }', 'outputs = { x = ["px"] }', "agents[0].outputs.x",
     "'x' is the whole state"),
    ('states = ["px", "py"]', 'states = ["px", "px"]', "agents[0].states",
     "state names must be distinct"),
    ('inputs = ["vx", "vy"]', 'inputs = ["px", "vy"]', "agents[0].inputs",
     "a name is both a state and an input"),
    ('states = ["px", "py"]', 'states = ["px", "p y"]', "agents[0].states[1]",
     "must be a C identifier"),
    ('states = ["px", "py"]', 'states = []', "agents[0].states",
     "expected a non-empty list of state names"),
    ('g = [["1", "0"], ["0", "1"]]\n', '', "agents[0].g",
     "missing: a custom model needs states, inputs, f, g"),
    ('model = "custom"', 'model = "single_integrator"', "agents[0].states",
     "only a 'custom' model takes 'states'"),
])
def test_custom_model_declarations(old, new, where, fragment):
    refused(mini(custom=True, replace=((old, new),)), where, fragment)


# ------------------------------------------------------------------------ names in tasks


def test_unknown_agent_in_task():
    refused(mini(replace=(("norm(a.p - b.p)", "norm(a.p - zz.p)"),)), "agents[0].task",
            "unknown agent 'zz' (declared agents: a, b)", at=(1, 20))


def test_unknown_output_in_task():
    refused(mini(replace=(("norm(b.p) <= 1", "norm(b.q) <= 1"),)), "agents[1].task",
            "agent 'b' has no output 'q' (its outputs: p, theta, x)", at=(1, 13))


def test_unknown_constant_in_task():
    refused(mini(tables="[constants]\ng1 = [1.0, 0.0]\n",
                 replace=(("norm(b.p) <= 1", "norm(b.p - g7) <= 1"),)),
            "agents[1].task", "unknown name 'g7'; known names: g1", at=(1, 19))


def test_constant_used_where_known():
    spec = parse_spec(mini(tables="[constants]\ng1 = [1.0, 0.0]\nr = 2\n",
                           replace=(("norm(b.p) <= 1", "norm(b.p - g1) <= r"),)))
    assert dict(spec.constants) == {"g1": (1.0, 0.0), "r": 2.0}


def test_task_must_mention_its_own_agent():
    refused(mini(replace=(("F[2,8](norm(b.p) <= 1)", "F[2,8](norm(a.p) <= 1)"),)),
            "agents[1].task", "the task of agent 'b' does not depend on its own state")


def test_task_missing_or_not_text():
    refused(mini(replace=(('task = "F[2,8](norm(b.p) <= 1)"\n', ""),)), "agents[1].task",
            "missing: every agent needs one STL task")
    refused(mini(replace=(('task = "F[2,8](norm(b.p) <= 1)"', "task = 3"),)), "agents[1].task",
            "expected a string, got an integer")


def test_formula_errors_carry_the_task_path():
    refused(mini(replace=(("F[2,8](norm(b.p) <= 1)", "F[2,8](norm(b.p) < 1)"),)),
            "agents[1].task", "strict inequalities are not supported", at=(1, 18))


# --------------------------------------------------------------------------- unknown keys


@pytest.mark.parametrize("edit, where, allowed", [
    (dict(top='nmae = "x"\n'), "nmae", "agents, analysis, barrier"),
    (dict(tables="[defaults]\nalhpa = 1.0\n"), "defaults.alhpa", "alpha, beta, c_tilde"),
    (dict(a="xo = [1.0, 2.0]\n"), "agents[0].xo", "x0"),
    (dict(b="taks = 'x'\n"), "agents[1].taks", "task"),
    (dict(time="horizn = 3\n"), "time.horizn", None),
    (dict(tables='[barrier]\ngama = "linear"\n'), "barrier.gama", "gamma"),
    (dict(tables='[analysis]\nmethod = "fixed"\n'), "analysis.method", "delta_method"),
    (dict(tables='[coupling]\ngian = 1.0\n'), "coupling.gian", "gain"),
    (dict(replace=(("{ R = 0.02, L = 0.2 }", "{ R = 0.02, L = 0.2, Q = 1 }"),)),
     "agents[1].params.Q", "L, R"),
    (dict(tables="[analysis]\ndomain = { lower = [0, 0], upper = [1, 1], mid = 2 }\n"),
     "analysis.domain.mid", "lower, upper"),
])
def test_unknown_keys_refused(edit, where, allowed):
    key = where.rsplit(".", 1)[-1]
    err = refused(mini(**edit), where, f"unknown key '{key}'")
    if allowed:
        assert "(allowed here: " in err.what and allowed in err.what


# ------------------------------------------------------------------------- agent names


def test_duplicate_agent_names():
    refused(mini(replace=(('name = "b"', 'name = "a"'),)), "agents[1].name",
            "agent name 'a' is used twice")


@pytest.mark.parametrize("name", ["../evil", "a/b", "..", "1a", "a-b", "", "a b", "x" * 33,
                                  "é", "a.b", "a\\b", "a\x00b", "$HOME"])
def test_agent_name_must_be_a_c_identifier(name):
    toml_name = name.replace("\\", "\\\\").replace("\x00", "\\u0000")
    refused(mini(replace=(('name = "b"', f'name = "{toml_name}"'),)), "agents[1].name",
            f"agent name {name!r} must be a C identifier")


def test_agent_name_must_be_a_string():
    refused(mini(replace=(('name = "b"', "name = 7"),)), "agents[1].name",
            "expected a string, got an integer")
    refused(mini(replace=(('name = "b"\n', ""),)), "agents[1].name", "missing")


@pytest.mark.parametrize("name", ["norm", "G", "F", "U", "t", "inf", "nan", "not", "int",
                                  "main", "while", "double", "NULL", "true"])
def test_reserved_agent_names(name):
    refused(mini(replace=(('name = "b"', f'name = "{name}"'),)), "agents[1].name",
            f"agent name {name!r} is a reserved word")


def test_agent_name_clashing_with_a_constant():
    refused(mini(tables="[constants]\nb = 1.0\n"), "agents[1].name",
            "'b' is also the name of a constant")


def test_constant_names():
    refused(mini(tables='[constants]\n"1x" = 1.0\n'), "constants.1x",
            "constant name '1x' must be a C identifier")
    refused(mini(tables="[constants]\nnorm = 1.0\n"), "constants.norm", "is a reserved word")
    refused(mini(tables="[constants]\ne = []\n"), "constants.e", "an empty vector")


def test_long_but_valid_names():
    name = "a" * 32
    spec = parse_spec(mini(replace=(('name = "mini"', f'name = "{name}"'),
                                    ('name = "b"', f'name = "B_{"x" * 30}"'),
                                    ("norm(b.p)", f"norm(B_{'x' * 30}.p)"),
                                    ("a.p - b.p", f"a.p - B_{'x' * 30}.p"))))
    assert spec.name == name and spec.agents[1].name == "B_" + "x" * 30


# -------------------------------------------------------------------------- spec names


@pytest.mark.parametrize("name", ["Mini", "1abc", "a-b", "../x", "a/b", "", "a" * 33, "int",
                                  "_x", "mini.toml", "a b", "é"])
def test_spec_name_rules(name):
    refused(mini(replace=(('name = "mini"', f'name = "{name}"'),)), "name",
            f"{name!r} must match [a-z][a-z0-9_]{{0,31}}")


def test_spec_name_missing_or_not_text():
    refused(mini(replace=(('name = "mini"\n', ""),)), "name",
            "missing: every spec needs a name")
    refused(mini(replace=(('name = "mini"', "name = 1"),)), "name",
            "expected a string, got an integer")


# ----------------------------------------------------------------------- file problems


def _load_refused(path, fragment: str) -> SpecError:
    with pytest.raises(SpecError) as info:
        load_spec(path)
    err = info.value
    assert fragment in err.what, err.what
    assert err.location.path == "" and err.location.text is None
    assert err.render(str(path)) == f"{path}: error: {err.what}"
    return err


def test_empty_file(tmp_path):
    for content in ["", "\n\n", "# only a comment\n"]:
        p = tmp_path / "empty.toml"
        p.write_text(content)
        with pytest.raises(SpecError) as info:
            load_spec(p)
        assert info.value.location.path == "name"
        assert "missing: every spec needs a name" in info.value.what


def test_no_agents():
    refused('name = "x"\n[time]\nhorizon = 1.0\ndt = 0.5\n', "agents",
            "missing: declare at least one [[agents]] table")
    refused('name = "x"\nagents = 3\n[time]\nhorizon = 1.0\ndt = 0.5\n', "agents",
            "missing: declare at least one [[agents]] table")


def test_binary_garbage(tmp_path):
    rng = np.random.default_rng(1)
    p = tmp_path / "garbage.toml"
    p.write_bytes(bytes(rng.integers(0, 256, size=4096, dtype=np.uint8)))
    with pytest.raises(SpecError) as info:
        load_spec(p)
    assert info.value.what.startswith(("not UTF-8 text", "invalid TOML"))
    p.write_bytes(b'name = "x"\x00\x01\x02\n')
    _load_refused(p, "invalid TOML: ")


def test_non_utf8(tmp_path):
    p = tmp_path / "latin1.toml"
    p.write_bytes('name = "café"\n'.encode("latin-1"))
    with pytest.raises(SpecError) as info:
        load_spec(p)
    err = info.value
    assert "not UTF-8 text (byte 11)" in err.what and err.location.path == "line 1, column 12"
    assert err.render(str(p)) == f"{p}: error: line 1, column 12: {err.what}"


def test_file_larger_than_one_mebibyte(tmp_path):
    p = tmp_path / "big.toml"
    p.write_text(mini() + "#" * MAX_FILE_BYTES + "\n")
    _load_refused(p, f"the file is larger than {MAX_FILE_BYTES} bytes")
    p.write_text(mini() + "#" * (MAX_FILE_BYTES - len(mini()) - 1) + "\n")  # just fits
    assert load_spec(p).name == "mini"


def test_missing_file(tmp_path):
    _load_refused(tmp_path / "nope.toml", "cannot read the file: No such file or directory")


def test_directory_instead_of_file(tmp_path):
    _load_refused(tmp_path, "cannot read the file: it is a directory")


def test_invalid_toml():
    refused(mini() + "[[[\n", "", "invalid TOML: ")
    refused('name = "x"\nname = "y"\n', "", "invalid TOML: ")


def test_deeply_nested_toml():
    refused('name = "x"\nk = ' + "[" * 100_000 + "]" * 100_000 + "\n", "",
            "invalid TOML")


def test_wrong_table_types():
    refused('name = "x"\ntime = 3\n', "time", "expected a table, got an integer")
    refused(mini(replace=(("params = { dim = 2 }", "params = 2"),)), "agents[0].params",
            "expected a table, got an integer")
    refused('name = "x"\nagents = [1]\n[time]\nhorizon = 1.0\ndt = 0.5\n', "agents[0]",
            "expected a table, got an integer")


def test_builtin_model_parameters():
    refused(mini(replace=(("dim = 2", "dim = 2.5"),)), "agents[0].params.dim",
            "expected a whole number from 1 to 64, got 2.5")
    refused(mini(replace=(("dim = 2", "dim = 65"),)), "agents[0].params.dim",
            "expected a whole number from 1 to 64, got 65")
    refused(mini(replace=(("R = 0.02, ", ""),)), "agents[1].params.R",
            "missing: the omnidirectional model needs L, R")
    refused(mini(replace=(("L = 0.2", "L = -0.2"),)), "agents[1].params.L", "must be > 0")
    refused(mini(replace=(('model = "omnidirectional"', 'model = "bicycle"'),)),
            "agents[1].model", "expected one of 'omnidirectional', 'single_integrator', "
                               "'unicycle', 'double_integrator', 'custom', got 'bicycle'")
    refused(mini(replace=(('model = "omnidirectional"', 'model = "unicycle"'),)),
            "agents[1].params.R", "unknown key 'R' (allowed here: l)")


def test_other_choices():
    refused(mini(tables='[barrier]\ngamma = "cubic"\n'), "barrier.gamma",
            "expected one of 'exponential', 'linear', got 'cubic'")
    refused(mini(tables='[defaults]\ndelta = "guess"\n'), "defaults.delta",
            "expected one of 'auto', got 'guess'")
    refused(mini(tables="[barrier]\ngamma_inf_fraction = 1.0\n"), "barrier.gamma_inf_fraction",
            "must lie in (0, 1)")
    refused(mini(b="eventually_time = 9.0\n"), "agents[1].eventually_time",
            "t* = 9 lies outside [2,8] of F[2,8](norm(b.p) <= 1)")
    refused(mini(tables='[coupling]\nmodel = "repulsion"\n', custom=True,
                 replace=(('outputs = { p = ["px", "py"] }', 'outputs = { q = ["px", "py"] }'),
                          ("norm(a.p - b.p)", "norm(a.q - b.p)"))),
            "coupling.model", "'repulsion' acts on positions")
    refused(mini(tables="[analysis]\ndomain = { lower = [0, 0, 0], upper = [1, 1, 1] }\n"),
            "analysis.domain", "the domain box has 3 components")


# ----------------------------------------------------------------------------- safety

HOSTILE_TASKS = [
    "G[0,10](__import__('os').system('touch MARKER') <= 1)",
    "G[0,10](().__class__.__bases__[0].__subclasses__() <= 1)",
    "G[0,10](eval(\"__import__('os').system('touch MARKER')\") <= 1)",
    "G[0,10](exec(a.p) <= 1)",
    "G[0,10](a.p.__class__.__init__.__globals__ <= 1)",
    "G[0,10]((lambda: __import__('os').system('touch MARKER'))() <= 1)",
    "G[0,10](f\"{__import__('os').system('touch MARKER')}\" <= 1)",
    "G[0,10](norm(a.p) + __builtins__ <= 1)",
    "G[0,10](norm(a.p) <= 1); __import__('os').system('touch MARKER')",
    "G[0,10](norm(a.p) <= 1)\n#\nimport os; os.system('touch MARKER')",
    "G[0,10](open('MARKER', 'w') <= 1)",
    "G[0,10](os.system(1) <= 1)",
    "G[0,10](a.p[__import__('os').system('touch MARKER')] <= 1)",
    "G[0,10](norm(a.p) <= 1) & F[0,1](b.p[0] <= `touch MARKER`)",
]


def _task_spec(task: str) -> str:
    return mini(replace=(('task = "G[0,10](norm(a.p - b.p) <= 1)"', f"task = '''{task}'''"),))


def _check_refused_by_cli(tmp_path, capsys, text: str, marker: Path) -> str:
    spec = tmp_path / "hostile.toml"
    spec.write_text(text.replace("MARKER", str(marker)))
    code = cli.main(["check", str(spec)])
    err = capsys.readouterr().err
    assert code == 2, err
    assert not marker.exists()
    assert err.startswith(f"{spec}: error: ")
    assert "Traceback" not in err
    return err


@pytest.mark.parametrize("task", HOSTILE_TASKS)
def test_code_in_tasks_is_never_run(tmp_path, capsys, task):
    marker = tmp_path / "pwned"
    err = _check_refused_by_cli(tmp_path, capsys, _task_spec(task), marker)
    assert err.split(": error: ", 1)[1].startswith("agents[0].task: line ")


@pytest.mark.parametrize("old, new, where", [
    ('f = ["0", "0"]', "f = [\"__import__('os').system('touch MARKER')\", \"0\"]",
     "agents[0].f[0]"),
    ('f = ["0", "0"]', "f = ['0', 'exec(\"import os\")']", "agents[0].f[1]"),
    ('g = [["1", "0"], ["0", "1"]]', "g = [['1', '0'], ['0', 'px.__class__']]",
     "agents[0].g[1][1]"),
    ('x0 = [0.0, 0.0]', "x0 = [\"__import__('os').system('touch MARKER')\", 0.0]",
     "agents[0].x0[0]"),
    ('outputs = { p = ["px", "py"] }', "outputs = { p = ['__import__(\"os\")'] }",
     "agents[0].outputs.p[0]"),
])
def test_code_in_models_is_never_run(tmp_path, capsys, old, new, where):
    marker = tmp_path / "pwned"
    err = _check_refused_by_cli(tmp_path, capsys, mini(custom=True, replace=((old, new),)),
                                marker)
    assert err.split(": error: ", 1)[1].startswith(where + ": ")


@pytest.mark.parametrize("edit, where", [
    (dict(tables="[constants]\ng = \"__import__('os').system('touch MARKER')\"\n"),
     "constants.g"),
    (dict(replace=(("dim = 2", "dim = \"__import__('os').system('touch MARKER')\""),)),
     "agents[0].params.dim"),
    (dict(tables="[defaults]\nalpha = \"__import__('os').system('touch MARKER')\"\n"),
     "defaults.alpha"),
    (dict(replace=(('name = "b"', "name = \"__import__('os').system('touch MARKER')\""),)),
     "agents[1].name"),
    (dict(replace=(('name = "mini"', "name = \"__import__('os')\""),)), "name"),
])
def test_code_in_values_is_never_run(tmp_path, capsys, edit, where):
    marker = tmp_path / "pwned"
    err = _check_refused_by_cli(tmp_path, capsys, mini(**edit), marker)
    assert err.split(": error: ", 1)[1].startswith(where + ": ")


def test_code_in_the_description_is_only_text(tmp_path, capsys):
    marker = tmp_path / "pwned"
    spec = tmp_path / "desc.toml"
    spec.write_text(mini(top=f"description = \"__import__('os').system('touch {marker}')\"\n"))
    assert cli.main(["check", str(spec)]) == 0
    assert "__import__" in capsys.readouterr().out
    assert not marker.exists()


def test_hostile_spec_in_a_fresh_process(tmp_path):
    marker = tmp_path / "pwned"
    spec = tmp_path / "hostile.toml"
    spec.write_text(_task_spec(HOSTILE_TASKS[0]).replace("MARKER", str(marker)))
    r = subprocess.run([sys.executable, "-m", "tfcbf_gen", "check", str(spec)],
                       capture_output=True, text=True, timeout=60, cwd=tmp_path)
    assert r.returncode == 2
    assert "unexpected character \"'\"" in r.stderr
    assert "Traceback" not in r.stderr
    assert not marker.exists()


_AUDIT = {"on": False, "events": []}


def _audit(event, args):
    if _AUDIT["on"] and event in ("exec", "compile", "os.system", "subprocess.Popen",
                                  "os.exec", "os.posix_spawn"):
        _AUDIT["events"].append(event)


sys.addaudithook(_audit)


def _forbidden(name):
    def refuse(*args, **kwargs):
        raise AssertionError(f"load_spec called {name}()")
    return refuse


@pytest.mark.parametrize("text_or_file", ["paper_example.toml", "paper_example_04.toml",
                                          "custom"])
def test_load_spec_never_evaluates(monkeypatch, tmp_path, text_or_file):
    if text_or_file == "custom":
        path = tmp_path / "custom.toml"
        path.write_text(mini(custom=True, replace=(('f = ["0", "0"]',
                                                    'f = ["-px + sin(py)", "exp(-py^2)"]'),)))
    else:
        path = SPECS / text_or_file
    expected = load_spec(path)  # warm up: every import happens here
    for name in ("eval", "exec", "compile"):
        monkeypatch.setattr(builtins, name, _forbidden(name))
    _AUDIT["events"].clear()
    _AUDIT["on"] = True
    try:
        spec = load_spec(path)
    finally:
        _AUDIT["on"] = False
    assert _AUDIT["events"] == []
    assert spec == expected
