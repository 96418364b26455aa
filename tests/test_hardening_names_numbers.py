"""Issue 24, items 4, 5, 7 and 9 (the spec part): every name that reaches C, a file or
CasADi and every number of a spec is checked once, when the spec is read (``check``), against
every rule downstream, so that ``check`` and ``generate`` never disagree (the property test
at the end, over the spec corpus and mutations of it).

* item 4, names: a spec named like a runtime file (``tfcbf_qp``), agents that differ only in
  case, names with a leading, trailing or double underscore (CasADi's rule for function
  names), agents whose C namespaces overlap;
* item 5, numbers without a range (``[safety] kappa``, obstacle ``center`` and ``radius``,
  and every other number of docs/spec.md);
* item 7, edge values: a subnormal ``dt``, constants below float's range (refused when the
  spec writes them, written exactly when CasADi derives them), constants beyond it;
* item 9: the line of a byte that is not UTF-8; ``1_0`` and non-ASCII digits in a formula.

Each test fails on the code before the fix (checked by running this file against it).
"""

from __future__ import annotations

import functools
import json
import math
import os
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings, strategies as st

import cbuild
from builds import build_fixed
from tfcbf_gen import api
from tfcbf_gen.codegen import cfloat
from tfcbf_gen.errors import SpecError, TfcbfError
from tfcbf_gen.harness.folder import controller_files
from tfcbf_gen.io.folders import write_folder
from tfcbf_gen.spec.load import load_spec, parse_spec

CLI = [sys.executable, "-m", "tfcbf_gen"]
ROOT = Path(__file__).resolve().parents[1]
RUNTIME_DIR = ROOT / "tfcbf_gen" / "codegen" / "runtime"
FLOAT_MIN = 2.0 ** -126
DOUBLE_GATE = ["-std=c99", "-ffp-contract=off", "-Wall", "-Wextra", "-Wpedantic", "-Werror"]
FLOAT_GATE = DOUBLE_GATE + ["-DTFCBF_REAL_FLOAT", "-Wdouble-promotion", "-Wfloat-conversion"]

ONE = """name = "{name}"
[time]
horizon = 4.0
dt = 0.05
[defaults]
delta = 0.1
[analysis]
delta_method = "fixed"
{tables}
[[agents]]
name = "{agent}"
model = "single_integrator"
params = {{ dim = 2 }}
x0 = [0.0, 0.0]
u_max = 2.0
task = "{task}"
{extra}
"""
TASK = "G[0,1]({a}.p[0] >= -1) & F[0,3]({a}.p[0] >= 1)"

SECOND = """
[[agents]]
name = "{b}"
model = "single_integrator"
params = {{ dim = 2 }}
x0 = [2.0, 2.0]
u_max = 2.0
task = "F[0,3](norm({b}.p - {a}.p) <= 1)"
"""


def one(name="one", agent="a", task=None, tables="", extra="") -> str:
    return ONE.format(name=name, agent=agent, task=task or TASK.format(a=agent),
                      tables=tables, extra=extra)


def two(a="a", b="b", name="two", tables="") -> str:
    return one(name=name, agent=a, tables=tables) + SECOND.format(a=a, b=b)


def refused(text: str, where: str, fragment: str = "") -> SpecError:
    """``text`` is refused at the TOML path ``where`` with ``fragment`` in the message."""
    with pytest.raises(SpecError) as info:
        parse_spec(text, "x.toml")
    err = info.value
    assert err.location.path == where, err.render("x.toml")
    assert fragment in err.what, err.what
    return err


def run(*args, cwd=None):
    return subprocess.run(CLI + [str(a) for a in args], capture_output=True, text=True,
                          cwd=cwd, env=cbuild.tfcbf_env())


def cli_refuses(tmp_path: Path, text: str | bytes, where: str) -> str:
    """``check`` of the spec exits 2 with one located line ``FILE: error: WHERE: WHAT``."""
    path = tmp_path / "s.toml"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    proc = run("check", path)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr and "internal error" not in proc.stderr
    assert proc.stderr.startswith(f"{path}: error: {where}: "), proc.stderr
    return proc.stderr


def runtime_files() -> list[str]:
    from tfcbf_gen.codegen.generate import RUNTIME_FILES, SAFETY_RUNTIME_FILES
    return sorted(set(RUNTIME_FILES + SAFETY_RUNTIME_FILES)
                  | {p.name for p in RUNTIME_DIR.iterdir() if p.suffix in (".c", ".h")})


# ------------------------------------------------------------------------------ item 4


@pytest.mark.parametrize("name", sorted({f.rsplit(".", 1)[0] for f in runtime_files()})
                         + ["tfcbf", "casadi", "casadi_fns"])
def test_item4_a_spec_named_like_the_runtime_is_refused(name):
    """``name = "tfcbf_qp"`` wrote its controller as tfcbf_qp.c/.h over the runtime's QP
    (and ``tfcbf`` its team header over tfcbf_team.h)."""
    refused(one(name=name), "name", "is reserved")


def test_item4_the_reserved_words_cover_every_runtime_file_and_folder_file():
    """The rule of spec/names.py, derived: every runtime file (the generator's lists and
    the runtime folder) starts with a reserved prefix and ``_``, and every file the
    generator writes for a spec is ``<name>.*``, ``<name>_<word>.*`` with a reserved folder
    word, a runtime file, a fixed build or documentation file, or under example/."""
    from tfcbf_gen.spec.names import FOLDER_WORDS, RESERVED_PREFIXES
    for f in runtime_files():
        assert any(f.startswith(p + "_") for p in RESERVED_PREFIXES), f
    text = two(tables="[safety]\nmin_distance = 0.5\n"
                      "obstacles = [ { center = [9.0, 9.0], radius = 0.5 } ]")
    design = build_fixed(parse_spec(text))
    files = controller_files(design, api.deltas(design))
    assert "tfcbf_qpn.c" in files  # the safety runtime too
    for f in files:
        if "/" in f or f in ("Makefile", "CMakeLists.txt", "README.md", "manifest.json"):
            assert "/" not in f or f.startswith("example/"), f
            continue
        stem = f.rsplit(".", 1)[0]
        if f.startswith("tfcbf_"):
            assert f in runtime_files(), f
        else:
            assert stem == "two" or (stem.startswith("two_") and stem[4:] in FOLDER_WORDS), f


def test_item4_agents_that_differ_only_in_case_are_refused(tmp_path):
    """``a`` and ``A``: the header redefined TWO_A_M (macros upper-case the names) and the
    example wrote out of bounds under AddressSanitizer."""
    refused(two(a="a", b="A"), "agents[1].name", "differ only in case")
    refused(two(a="Lead", b="lead"), "agents[1].name", "differ only in case")
    cli_refuses(tmp_path, two(a="a", b="A"), "agents[1].name")


@pytest.mark.parametrize("a, b", [("a", "a_xbar"), ("r1_safety", "r1"), ("Wing", "wing_b")])
def test_item4_an_agent_named_another_followed_by_underscore_is_refused(a, b):
    """``a`` with a neighbour ``m`` defines TWO_A_XBAR_M, the input count of ``a_xbar``;
    ``r1``'s static r1_safety_eval is ``r1_safety``'s r1_safety_eval."""
    refused(two(a=a, b=b), "agents[1].name", "followed by '_'")


@pytest.mark.parametrize("agent", ["plant", "Plant_1", "fns", "team_b", "tfcbf_qp", "TFCBF",
                                   "casadi_x", "size", "time", "int8"])
def test_item4_reserved_agent_names_are_refused(agent):
    """``<spec>_plant`` is CasADi's plant function (its C helpers ``<spec>_plant_*``),
    ``<spec>_fns_*`` the functions file's statics; the example's array ``size_t``."""
    refused(one(agent=agent), "agents[0].name", "")


@pytest.mark.parametrize("name, agent, where", [
    ("ok_", "a", "name"), ("ok__x", "a", "name"),
    ("ok", "_a", "agents[0].name"), ("ok", "a_", "agents[0].name"),
    ("ok", "a__b", "agents[0].name"), ("ok", "A__", "agents[0].name"),
])
def test_item4_names_casadi_refuses_are_refused_at_check(name, agent, where, tmp_path):
    """They passed the spec reader and then failed in CasADi ("Function name is not
    valid"), exit 3."""
    refused(one(name=name, agent=agent), where, "'_'")


def test_item4_casadi_function_names_cli(tmp_path):
    err = cli_refuses(tmp_path, one(agent="a__b"), "agents[0].name")
    assert "'__'" in err


@settings(max_examples=300, deadline=None)
@given(st.from_regex(r"[a-z][a-z0-9_]{0,12}", fullmatch=True),
       st.from_regex(r"[A-Za-z_][A-Za-z0-9_]{0,12}", fullmatch=True))
def test_item4_every_name_check_accepts_casadi_accepts(spec_name, agent):
    """CasADi's own rule, by experiment: for any spec and agent name the reader accepts,
    every CasADi function the generator makes from them can be created."""
    import casadi as ca
    from tfcbf_gen.spec.names import check_agent_name, check_spec_name
    try:
        check_spec_name(spec_name)
        check_agent_name(agent, "agents[0].name")
    except SpecError:
        return
    x = ca.SX.sym("x")
    for fn in (f"{spec_name}_{agent}_barrier", f"{spec_name}_{agent}_dyn",
               f"{spec_name}_{agent}_curv", f"{spec_name}_{agent}_safety_rows",
               f"{spec_name}_plant"):
        ca.Function(fn, [x], [x])


def test_item4_accepted_names_still_generate():
    """What the rules leave: ``r1``/``r10``, ``lead``/``lead2``, mixed case, digits."""
    design = build_fixed(parse_spec(two(a="Lead", b="lead2", name="m3_x")))
    files = controller_files(design, api.deltas(design))
    assert "m3_x_Lead_step" in files["m3_x.h"].decode()


# ------------------------------------------------------------------------------ item 5

SAFETY = "[safety]\nmin_distance = {d}\nkappa = {k}\nobstacles = [ {{ center = [{c}, 9.0], " \
         "radius = {r} }} ]"
CUSTOM = """
[[agents]]
name = "c"
model = "custom"
states = ["px", "py"]
inputs = ["vx", "vy"]
outputs = { p = ["px", "py"] }
params = { k = PARAM }
f = ["0", "0"]
g = [["k", "0"], ["0", "FNUM"]]
x0 = [5.0, 5.0]
task = "F[0,3](c.p[0] >= 6)"
"""
OMNI = """
[[agents]]
name = "r"
model = "omnidirectional"
params = { R = RR, L = 0.2 }
x0 = [-5.0, -5.0, 0.0]
task = "F[0,3](r.p[0] >= -4)"
"""


def everything(**kw) -> str:
    """One spec with every table and model: each keyword replaces one number."""
    v = dict(horizon="4.0", dt="0.05", const="1.5", alpha="1.0", beta="1.0", mu="4.0",
             eta="5.0", c_tilde="1.0", delta="0.1", slack="1e6", qw="1.0", theta="0.5",
             ginf="0.5", g0="-1.0", margin="0.1", decay="1.05", rdes="0.0", smooth="1e-9",
             tstar="1.0", k="1.1", tf="1.1", samples="20", seed="0", grid="61", lo="-10.0",
             ft="1.0", res="0.1", gain="0.3", sigma="0.5", d="0.1", kappa="1.0", c="9.0",
             r="0.5", x0="0.0", umax="2.0", umin="-2.0", sk="1.0", dim="2", RR="0.02",
             PARAM="1.0", FNUM="1", tnum="-1", tend="3")
    v.update(kw)
    return f"""name = "every"
[time]
horizon = {v['horizon']}
dt = {v['dt']}
[constants]
g = {v['const']}
[defaults]
alpha = {v['alpha']}
beta = {v['beta']}
mu = {v['mu']}
eta = {v['eta']}
c_tilde = {v['c_tilde']}
delta = {v['delta']}
slack_weight = {v['slack']}
input_weight = {v['qw']}
sampled_step = {v['theta']}
[barrier]
gamma_inf_fraction = {v['ginf']}
gamma0_fraction = {v['g0']}
lindemann_margin = {v['margin']}
decay_factor = {v['decay']}
r_des = {v['rdes']}
smoothing = {v['smooth']}
eventually_time = {v['tstar']}
[analysis]
delta_method = "fixed"
k = {v['k']}
target_factor = {v['tf']}
samples = {v['samples']}
seed = {v['seed']}
rho_grid = {v['grid']}
domain = {{ lower = [{v['lo']}, -10.0], upper = [10.0, 10.0] }}
[design]
fixed_time = {v['ft']}
residual = {v['res']}
[coupling]
gain = {v['gain']}
sigma = {v['sigma']}
{SAFETY.format(d=v['d'], k=v['kappa'], c=v['c'], r=v['r'])}
[[agents]]
name = "a"
model = "single_integrator"
params = {{ dim = {v['dim']} }}
x0 = [{v['x0']}, 0.0]
u_max = {v['umax']}
u_min = {v['umin']}
safety_kappa = {v['sk']}
task = "G[0,1](a.p[0] >= {v['tnum']} * g) & F[0,{v['tend']}](a.p[0] >= 1)"
""" + CUSTOM.replace("PARAM", v["PARAM"]).replace("FNUM", v["FNUM"]) \
        + OMNI.replace("RR", v["RR"])


def test_item5_the_spec_with_every_number_is_valid():
    spec = parse_spec(everything())
    assert spec.safety is not None and len(spec.agents) == 3


HUGE = "1e300"
# (keyword of everything(), value, TOML path): every number of docs/spec.md
EVERY_NUMBER = [
    ("horizon", HUGE, "time.horizon"), ("const", HUGE, "constants.g"),
    ("alpha", HUGE, "defaults.alpha"), ("beta", HUGE, "defaults.beta"),
    ("mu", HUGE, "defaults.mu"), ("eta", HUGE, "defaults.eta"),
    ("c_tilde", HUGE, "defaults.c_tilde"), ("delta", HUGE, "defaults.delta"),
    ("slack", HUGE, "defaults.slack_weight"), ("qw", HUGE, "defaults.input_weight"),
    ("theta", HUGE, "defaults.sampled_step"), ("ginf", HUGE, "barrier.gamma_inf_fraction"),
    ("g0", "-" + HUGE, "barrier.gamma0_fraction"), ("margin", HUGE, "barrier.lindemann_margin"),
    ("decay", HUGE, "barrier.decay_factor"), ("rdes", HUGE, "barrier.r_des"),
    ("smooth", HUGE, "barrier.smoothing"), ("tstar", HUGE, "barrier.eventually_time"),
    ("k", HUGE, "analysis.k"), ("tf", HUGE, "analysis.target_factor"),
    ("samples", "10000000", "analysis.samples"), ("seed", "-1", "analysis.seed"),
    ("grid", "1000000", "analysis.rho_grid"), ("lo", "-" + HUGE, "analysis.domain.lower[0]"),
    ("ft", HUGE, "design.fixed_time"), ("res", HUGE, "design.residual"),
    ("gain", HUGE, "coupling.gain"), ("sigma", HUGE, "coupling.sigma"),
    ("d", HUGE, "safety.min_distance"), ("kappa", HUGE, "safety.kappa"),
    ("c", HUGE, "safety.obstacles[0].center[0]"), ("r", HUGE, "safety.obstacles[0].radius"),
    ("x0", HUGE, "agents[0].x0[0]"), ("umax", HUGE, "agents[0].u_max[0]"),
    ("umin", "-" + HUGE, "agents[0].u_min[0]"), ("sk", HUGE, "agents[0].safety_kappa"),
    ("dim", "1000", "agents[0].params.dim"), ("PARAM", HUGE, "agents[1].params.k"),
    ("RR", HUGE, "agents[2].params.R"), ("tnum", HUGE, "agents[0].task"),
    ("FNUM", HUGE, "agents[1].g[1][1]"), ("tend", HUGE, "agents[0].task"),
]


@pytest.mark.parametrize("key, value, where", EVERY_NUMBER, ids=[w for _, _, w in EVERY_NUMBER])
def test_item5_every_number_of_a_spec_has_a_range(key, value, where):
    """A huge value of any number is refused where it is written; [safety] kappa, the
    obstacle's center and radius, min_distance, safety_kappa, analysis k and target_factor,
    design fixed_time and residual, the model parameters R, L and custom params, constants
    and numbers in formulas had no upper limit (kappa = 1e300 made the float build's
    literal overflow, radius = 1e300 an OverflowError, exit 3)."""
    refused(everything(**{key: value}), where, "")


def test_item5_kappa_center_radius_cli(tmp_path):
    err = cli_refuses(tmp_path, everything(kappa=HUGE), "safety.kappa")
    assert "Parameter limits" in err
    cli_refuses(tmp_path, everything(r=HUGE, c="1e8"), "safety.obstacles[0].radius")


def test_item5_an_integer_beyond_double_is_a_located_error(tmp_path):
    """TOML integers have no size limit in Python's reader: float() raised OverflowError."""
    refused(everything(horizon="1" + "0" * 400), "time.horizon", "expected a finite number")
    refused(everything(PARAM="-1" + "0" * 400), "agents[1].params.k", "expected a finite number")


# ------------------------------------------------------------------------------ item 7


@pytest.mark.parametrize("horizon, dt, where", [
    ("4e-308", "1e-308", "time.horizon"),  # a subnormal period, 4 of them
    ("1e-300", "5e-324", "time.horizon"),
    ("1.0", "1e-7", "time.dt"),  # 10^7 periods: within the count, below the shortest period
])
def test_item7_subnormal_and_tiny_periods_are_refused(horizon, dt, where):
    """dt = 1e-308 with a horizon of 4e-308 passed check's period count and then failed in
    the design step (the decay of gamma overflowed), exit 3."""
    refused(everything(horizon=horizon, dt=dt, tend=horizon, tstar="0"), where,
            "outside the accepted range")


def test_item7_subnormal_period_cli(tmp_path):
    cli_refuses(tmp_path, everything(horizon="4e-308", dt="1e-308", tend="4e-308", tstar="0"),
                "time.horizon")


@pytest.mark.parametrize("kw, where", [
    (dict(const="1e-50"), "constants.g"),
    (dict(x0="1e-50"), "agents[0].x0[0]"),
    (dict(umax="1e-40", umin="-1e-40"), "agents[0].u_max[0]"),
    (dict(alpha="1e-300"), "defaults.alpha"),
    (dict(theta="1e-300"), "defaults.sampled_step"),
    (dict(delta="1e-50"), "defaults.delta"),
    (dict(PARAM="1e-50"), "agents[1].params.k"),
    (dict(c="1e-45"), "safety.obstacles[0].center[0]"),
])
def test_item7_spec_numbers_below_float_are_refused(kw, where):
    """Each was written into the generated C as a literal that the float build truncates to
    zero, an error under -Werror (in the controller data: x0, bounds, alpha, theta, delta),
    though check and generate said nothing."""
    refused(everything(**kw), where, "2^-126")


def test_item7_a_tiny_number_in_a_formula_is_located_at_the_number():
    err = refused(everything(tnum="1e-50"), "agents[0].task", "write 0")
    text = err.location.text
    assert text[err.location.start:err.location.end] == "1e-50"
    err = refused(everything(tend="1e-9"), "agents[0].task", "at least 1e-6 s")
    assert err.location.text[err.location.start:err.location.end] == "[0,1e-9]"


def test_item7_tiny_constant_cli(tmp_path):
    err = cli_refuses(tmp_path, everything(const="1e-50"), "constants.g")
    assert "write 0" in err


def _cc(real: str, src: Path, *extra: str, out: Path | None = None) -> None:
    gate = FLOAT_GATE if real == "float" else DOUBLE_GATE
    cmd = [cbuild.find_cc(), *gate, *extra, "-c", str(src), "-o", str(out or "/dev/null")]
    cbuild.run(cmd)


@pytest.mark.parametrize("v", [1e-50, -1e-50, 2.0 ** -150, 2.0 ** -151, 7e-46, 5e-324,
                               -2.2250738585072014e-308, 1e-300])
def test_item7_derived_constants_below_float_are_exact_in_both_builds(v, tmp_path):
    """A literal CasADi writes below float's range (a folded 1e-30 * 1e-30, an obstacle's
    radius^2) is written as a product of literals float holds: bit for bit the same double,
    and 0 (the float nearest it) in the float build, both under -Werror."""
    code = cfloat.float_clean(f"double f(void) {{ return {v!r}; }}\n")
    assert cfloat.remaining_double(code) == []
    expr = code[code.index("return ") + 7:code.index(";")]
    src = tmp_path / "t.c"
    src.write_text('#include <stdio.h>\n#include <string.h>\n#include "tfcbf_types.h"\n'
                   f"static const tfcbf_real v = {expr};\n"
                   "int main(void) { unsigned char b[sizeof v]; size_t i;\n"
                   "  memcpy(b, &v, sizeof v);\n"
                   "  for (i = 0; i < sizeof v; ++i) printf(\"%02x\", b[i]);\n"
                   "  printf(\"\\n\"); return 0; }\n")
    for real, dtype in (("double", np.float64), ("float", np.float32)):
        exe = tmp_path / f"t_{real}"
        gate = FLOAT_GATE if real == "float" else DOUBLE_GATE
        cbuild.run([cbuild.find_cc(), *gate, f"-I{RUNTIME_DIR}", str(src), "-o", str(exe)])
        got = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout
        assert got.strip() == np.array(v, dtype=dtype).tobytes().hex(), (real, expr)


def test_item7_a_literal_beyond_float_is_an_error_not_inf():
    with pytest.raises(TfcbfError, match="beyond float's range"):
        cfloat.float_clean("double f(void) { return 1e39; }\n")
    for v in (1e-50, 1e39):
        with pytest.raises(TfcbfError, match="beyond float's range"):
            cfloat.c_real(v)
    assert cfloat.c_real(FLOAT_MIN) == repr(FLOAT_MIN)


@pytest.mark.parametrize("kw", [dict(r=repr(FLOAT_MIN)),
                                dict(tnum="1e-30 * 1e-30 * a.p[1] + -1")])
def test_item7_the_float_build_of_derived_tiny_constants_is_warning_free(kw, tmp_path):
    """An obstacle of radius 2^-126 (radius^2 underflows float) and a product 1e-30 * 1e-30
    that CasADi folds: check and generate passed, and the float build of <name>_fns.c failed
    -Werror ("floating constant truncated to zero")."""
    spec = parse_spec(everything(**kw))
    design = build_fixed(spec)
    folder = tmp_path / "gen"
    write_folder(controller_files(design, api.deltas(design)), folder)
    for real in ("double", "float"):
        for f in ("every_fns.c", "every.c", "every_team.c"):
            _cc(real, folder / f, f"-I{folder}")


@pytest.mark.parametrize("task", [
    "G[0,1](a.p[0] * exp(90) * exp(-90) >= -1) & F[0,3](a.p[0] >= 1)",
    "G[0,1](a.p[0] * 1e9^4 * 1e-36 <= 1) & F[0,3](a.p[0] >= 1)",
])
def test_item7_constant_subexpressions_beyond_float_are_refused(task):
    """exp(90) = 1.2e39 became one literal of the generated C (x * exp(90) is not folded
    with exp(-90)), beyond float's range: an error of the float build under -Werror."""
    err = refused(one(task=task), "agents[0].task", "above the limit 1e+30")
    assert err.location.text[err.location.start:err.location.end] in ("exp(90)", "1e9^4")


# ------------------------------------------------------------------------------ item 9


def test_item9_a_byte_that_is_not_utf8_is_located_at_its_line(tmp_path):
    """The message gave no line (and, after a byte-order mark, an offset 3 short)."""
    p = tmp_path / "bad.toml"
    p.write_bytes(b'name = "x"\n# comment\n[time]\nhorizon = 1.0 # \xff\n')
    with pytest.raises(SpecError) as info:
        load_spec(p)
    assert info.value.location.path == "line 4, column 17"
    assert "not UTF-8 text (byte 44)" in info.value.what
    p.write_bytes(b'\xef\xbb\xbfname = "x\xc3"\n')
    with pytest.raises(SpecError) as info:
        load_spec(p)
    assert info.value.location.path == "line 1, column 10"
    assert "(byte 12)" in info.value.what  # the byte-order mark counts
    err = cli_refuses(tmp_path, b'name = "x"\n\n\xe9\n', "line 3, column 1")
    assert "not UTF-8" in err


@pytest.mark.parametrize("task, bad", [
    ("G[0,1](a.p[0] >= 1_0) & F[0,3](a.p[0] >= 1)", "1_0"),
    ("G[0,1_0](a.p[0] >= 1) & F[0,3](a.p[0] >= 1)", "1_0"),
    ("G[0,1](a.p[0] >= 1e1_0) & F[0,3](a.p[0] >= 1)", "1e1_0"),
    ("G[0,1](a.p[0] >= 0x10) & F[0,3](a.p[0] >= 1)", "0x10"),
])
def test_item9_digit_separators_are_not_numbers_in_a_formula(task, bad):
    err = refused(one(task=task), "agents[0].task", "malformed number")
    assert err.location.text[err.location.start:err.location.end] == bad


def test_item9_non_ascii_digits_are_not_numbers():
    """``\\d`` matched any Unicode digit and float() read it: G[0,\u0663] was G[0,3]."""
    refused(one(task="G[0,1](a.p[0] >= -1) & F[0,\u0663](a.p[0] >= 1)"), "agents[0].task",
            "unexpected character")
    refused(one(task="G[0,1](a.x[\u0661] >= -1)"), "agents[0].task", "unexpected character")


# ----------------------------------------------------------------- check == generate

CORPUS = sorted((ROOT / "specs").glob("*.toml")) + sorted((ROOT / "tests" / "specs").glob("*.toml"))


def _toml(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v) if not isinstance(v, float) or math.isfinite(v) else \
            ("inf" if v > 0 else "-inf") if v == v else "nan"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    assert isinstance(v, dict), v
    return "{ " + ", ".join(f"{k} = {_toml(x)}" for k, x in v.items()) + " }"


def to_toml(doc: dict) -> str:
    """A spec (tomllib's dict) as TOML text: top-level values, tables, [[agents]]."""
    lines = [f"{k} = {_toml(v)}" for k, v in doc.items() if not isinstance(v, (dict, list))
             or (isinstance(v, list) and not (v and isinstance(v[0], dict)))]
    for k, v in doc.items():
        if isinstance(v, dict):
            lines.append(f"[{k}]")
            lines += [f"{kk} = {_toml(vv)}" for kk, vv in v.items()]
    for k, v in doc.items():
        if isinstance(v, list) and v and isinstance(v[0], dict):
            for item in v:
                lines.append(f"[[{k}]]")
                lines += [f"{kk} = {_toml(vv)}" for kk, vv in item.items()]
    return "\n".join(lines) + "\n"


def test_to_toml_reads_back_every_spec_of_the_corpus():
    for path in CORPUS:
        doc = tomllib.loads(path.read_text())
        assert tomllib.loads(to_toml(doc)) == doc, path.name


@functools.lru_cache(maxsize=None)
def _edges() -> tuple:
    """Values at and just beyond the edges of every range, and float's edges."""
    from tfcbf_gen.spec.validate import RANGES
    out = {FLOAT_MIN, -FLOAT_MIN, FLOAT_MIN / 2, 1e-50, 5e-324, 1e9, -1e9, 1e30, 0.0, 1e-6}
    for r in RANGES.values():
        for x in tuple(r)[:2]:  # lo, hi
            if math.isfinite(x):
                out |= {x, np.nextafter(x, -np.inf), np.nextafter(x, np.inf)}
    return tuple(sorted(float(x) for x in out))


# names at the rules' edges, and names a generator would plausibly meet
NAMES = ["a", "A", "a_", "_a", "a__b", "a_b", "tfcbf_qp", "tfcbf", "casadi", "plant",
         "plant_a", "fns", "team", "size", "x" * 32, "r1", "R1", "lead", "lead_b", "x_xbar"]
SPEC_NAMES = ["tfcbf_qp", "tfcbf_step", "tfcbf", "tfcbfx", "casadi", "ok_", "ok__x", "ok",
              "x" * 32, "main", "int", "example", "manifest", "p_fns", "a1"]


def _walk_numbers(doc, path=()):
    """(path, value) of every number of the spec (list entries and table values)."""
    if isinstance(doc, dict):
        items = doc.items()
    elif isinstance(doc, list):
        items = enumerate(doc)
    else:
        return
    for k, v in items:
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            yield path + (k,), v
        else:
            yield from _walk_numbers(v, path + (k,))


def _set(doc, path, value):
    for k in path[:-1]:
        doc = doc[k]
    doc[path[-1]] = value


def _key_edges(key: str) -> list:
    """The edges of RANGES[key] and the values just inside and outside them (and float's
    smallest normal number and half of it where 0 is inside)."""
    from tfcbf_gen.spec.validate import RANGES
    if key not in RANGES:  # (a key without a range: the code before issue 24)
        return list(_edges())
    lo, hi = tuple(RANGES[key])[:2]
    out = set()
    for x in (lo, hi):
        out |= {x, float(np.nextafter(x, -np.inf)), float(np.nextafter(x, np.inf))}
    if lo <= 0 <= hi:
        out |= {0.0, FLOAT_MIN, FLOAT_MIN / 2, 1e-50}
    if getattr(RANGES[key], "integer", False):
        return sorted({int(x) for x in (lo - 1, lo, hi, hi + 1)})
    return sorted(out)


_TABLE_OF = {"k": "analysis", "target_factor": "analysis", "samples": "analysis",
             "seed": "analysis", "rho_grid": "analysis", "fixed_time": "design",
             "residual": "design", "gain": "coupling", "sigma": "coupling",
             "min_distance": "safety", "kappa": "safety", "horizon": "time", "dt": "time"}


def _set_key(doc: dict, key: str, value) -> None:
    """Set the number ``key`` of RANGES where the spec has it (or may have it)."""
    from tfcbf_gen.spec.types import BarrierOptions
    if key in _TABLE_OF:
        doc.setdefault(_TABLE_OF[key], {})[key] = value
    elif key in ("R", "L"):
        for a in doc["agents"]:
            if a.get("model") == "omnidirectional":
                a["params"][key] = value
    elif key == "radius":
        for o in doc.get("safety", {}).get("obstacles", [])[:1]:
            o["radius"] = value
    elif key == "safety_kappa":
        doc["agents"][0][key] = value
    else:  # a [defaults] or [barrier] key, for every agent
        t = "barrier" if key in BarrierOptions.__dataclass_fields__ else "defaults"
        doc.setdefault(t, {})[key] = value


_NUM = re.compile(r"(?<![\w.])\d+(?:\.\d*)?(?:[eE][+-]?\d+)?(?![\w.])")


@st.composite
def mutated_specs(draw):
    """A corpus spec with one to three mutations: the spec or an agent name (the agent's
    references in every task follow), a number of the spec or of a formula set to a range
    edge, a key of RANGES set in [defaults], [barrier], [analysis], [design], [safety];
    made cheaper to build: the analytic delta (valid for every spec) and, three times in
    four, the fixed design policy (the spec's own, mostly the design step, otherwise)."""
    from tfcbf_gen.spec.validate import RANGES
    path = draw(st.sampled_from(CORPUS))
    doc = tomllib.loads(path.read_text())
    if draw(st.integers(0, 3)):
        doc.setdefault("design", {})["policy"] = "fixed"
    doc.setdefault("analysis", {})["delta_method"] = "analytic"
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["spec_name", "agent_name", "number", "number", "formula",
                                     "key", "key"]))
        if kind == "spec_name":
            doc["name"] = draw(st.sampled_from(SPEC_NAMES)
                               | st.from_regex(r"[a-z][a-z0-9_]{0,8}", fullmatch=True))
        elif kind == "agent_name":
            i = draw(st.integers(0, len(doc["agents"]) - 1))
            old = doc["agents"][i]["name"]
            new = draw(st.sampled_from(NAMES + [a["name"] + "_x" for a in doc["agents"]])
                       | st.from_regex(r"[A-Za-z_][A-Za-z0-9_]{0,6}", fullmatch=True))
            doc["agents"][i]["name"] = new
            for a in doc["agents"]:
                a["task"] = re.sub(rf"(?<![\w.]){re.escape(old)}\.", new + ".", a["task"])
        elif kind == "number":
            numbers = list(_walk_numbers(doc))
            where, _ = draw(st.sampled_from(numbers))
            _set(doc, where, draw(st.sampled_from(_edges())))
        elif kind == "formula":
            a = draw(st.sampled_from(doc["agents"]))
            spots = list(_NUM.finditer(a["task"]))
            if spots:
                m = draw(st.sampled_from(spots))
                value = draw(st.sampled_from([x for x in _edges() if x >= 0]))
                a["task"] = a["task"][:m.start()] + repr(value) + a["task"][m.end():]
        else:
            key = draw(st.sampled_from(sorted(set(RANGES) - {"number", "time", "dim"}
                                              | {"horizon", "dt", "kappa", "radius", "k"})))
            value = draw(st.sampled_from(_key_edges(key)))
            _set_key(doc, key, value)
    return path.name, to_toml(doc)


def test_a_predicate_that_can_never_hold_is_a_located_error():
    """Found by the property test below: ``a.p[0] >= 1e7`` on the default domain (sup h =
    -1e7 + 6) crashed the design step's conflict search (synthesis/team.epigraph boxed z in
    [-1e6, min sup h], an empty box) with exit 3; it is now a located error."""
    spec = parse_spec(one(task="G[0,1](a.p[0] >= 1e7) & F[0,3](a.p[0] >= 1)"))
    with pytest.raises(SpecError, match="agents"):
        api.build(spec)


_GENERATED = re.compile(r"TFCBF_R\(([0-9.][^()]*)\)")


@settings(max_examples=int(os.environ.get("TFCBF_CHECK_GENERATE_EXAMPLES", "80")),
          deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(mutated_specs())
def test_check_and_generate_never_disagree(case):
    """Whenever check (read the spec, build it, print its report) exits 0, generate (the
    deltas and every file of the folder, the C text included) exits 0, and every real
    literal of the C text is one the float build holds without a warning; check itself
    fails only with a located SpecError (exit 2), never an internal error (exit 3)."""
    from tfcbf_gen.report.texts import check_report
    name, text = case
    try:  # check
        spec = parse_spec(text, name)
        design = api.build(spec)
        check_report(design)
    except SpecError as exc:
        assert exc.render(name).startswith(f"{name}: error: "), exc.render(name)
        event(f"check exits 2: {exc.location.path.split('[')[0].split('.')[0] or 'toml'}")
        return
    except TfcbfError as exc:
        event(f"check exits {exc.exit_code} ({type(exc).__name__})")
        return  # a clean, one-line error of another kind
    event("check exits 0")
    files = controller_files(design, api.deltas(design))  # generate: must not raise
    for f, data in files.items():
        if f.endswith((".c", ".h")):
            for lit in _GENERATED.findall(data.decode()):
                v = float(lit)
                with np.errstate(over="ignore", under="ignore"):
                    f32 = float(np.float32(v))
                assert (f32 != 0 or v == 0) and math.isfinite(f32), (f, lit)
