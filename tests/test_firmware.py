"""The generated C as firmware: float-clean, warning-clean, link-safe, and run on an emulated
Cortex-M4F (QEMU mps2-an386) against the host.

* float-clean rewrite (tfcbf_gen/cfloat.py): unit cases, and the double build of CasADi's
  own text and of the rewritten text compile to the same code (objdump) for every spec;
* gates: every controller file compiles with -Wall -Wextra -Wpedantic -Werror in double and
  with -DTFCBF_REAL_FLOAT -Wdouble-promotion -Wfloat-conversion -Werror, under gcc, clang
  and arm-none-eabi-gcc; the float objects need no double arithmetic (__aeabi_d*,
  __aeabi_f2d) and no double libm function;
* link safety: float/double and runtime-version mixes fail to link; two controllers share
  one runtime;
* QEMU: each agent's step in float and in double on points of the Python closed loop,
  compared with the host; the folder's example on host and QEMU;
* the float32 closed loop of the C harness against the double one.

Missing tools fail (cbuild.CompilerNotFound), they never skip.
"""

from __future__ import annotations

import json
import math
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

import cbuild
import m4run
from tfcbf_gen import api
from tfcbf_gen.codegen import generate as codegen
from tfcbf_gen.harness.run import harness_dir
from tfcbf_gen.codegen.cfloat import FloatCleanError, float_clean, remaining_double
from tfcbf_gen.codegen.firmware import M4_FLAGS, M4_LINK
from tfcbf_gen.models.dynamics import dynamics_function
from tfcbf_gen.report.robustness import robustness
from tfcbf_gen.control.sim import plant_function
from tfcbf_gen.spec.load import load_spec
from tfcbf_gen.io.trajio import read_csv
from tfcbf_gen.harness.folder import controller_files
from tfcbf_gen.io.folders import write_folder

ROOT = cbuild.ROOT
SPECS = sorted((ROOT / "specs").glob("*.toml"))
PAPER = ROOT / "generated" / "paper_example"
COMPILERS = ("gcc", "clang", "arm-none-eabi-gcc")
DOUBLE_GATE = ["-std=c99", "-ffp-contract=off", "-Wall", "-Wextra", "-Wpedantic", "-Werror"]
FLOAT_GATE = DOUBLE_GATE + ["-DTFCBF_REAL_FLOAT", "-Wdouble-promotion", "-Wfloat-conversion"]
FIRMWARE_FILES = ("{n}.c", "{n}_fns.c", "tfcbf_step.c", "tfcbf_qp.c", "tfcbf_status.c",
                  "{n}_team.c", "{n}_plant.c")
DOUBLE_LIBM = set(("acos acosh asin asinh atan atan2 atanh cbrt ceil copysign "
                                  "cos cosh erf erfc exp exp2 expm1 fabs fdim floor fma fmax "
                                  "fmin fmod frexp hypot ldexp lgamma log log10 log1p log2 "
                                  "logb lrint lround nearbyint pow remainder rint round scalbn "
                                  "sin sincos sinh sqrt tan tanh tgamma trunc").split())

# Tolerances, QEMU vs host.  Double: newlib's and glibc's exp/log/pow/sin/cos differ in the
# last bit for a few % of arguments; the QP amplifies that where the agent's own gradient
# is tiny and the slack weight large (1e6): observed <= 4e-16 of the input scale here (6e-15
# at dt = 0.005), ~1e-11 relative in earlier measurements, so 1e-9 of the input scale leaves
# margin without hiding a real bug (a wrong term changes u by O(1) of its scale).  Float vs
# double: float's 6e-8 rounding, amplified the same way: observed 3.4e-7 of the input scale
# (1.3e-5 at dt = 0.005), up to ~1e-3 at the worst point of other runs; 2e-3 of the input
# scale.  H is not amplified: 1e-12 / 1e-5 relative (observed 4e-16 / 1.1e-6).  Input
# scale: max |u| over the agent's recorded points (at least 1).
TOL_U_DOUBLE, TOL_U_FLOAT = 1e-9, 2e-3
TOL_H_DOUBLE, TOL_H_FLOAT = 1e-12, 1e-5
N_POINTS = 60  # points per agent (every steps/60-th period of the run, and t = 0)


def _tool(name: str) -> str:
    return cbuild.require_compiler(name) if name in ("gcc", "clang") else cbuild.find_tool(name)


def _cc_flags(cc: str) -> list[str]:
    return list(M4_FLAGS) if "arm-none-eabi" in cc else []


def _nm(cc: str) -> str:
    return cbuild.find_tool("arm-none-eabi-nm") if "arm-none-eabi" in cc else cbuild.find_tool("nm")


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    """Every spec's folder, freshly generated with its own deltas (cached estimates), and the
    tests' small team (a custom model with sin/cos and a drift, fixed deltas)."""
    out = {}
    root = tmp_path_factory.mktemp("fw")
    small = root / "small_team.toml"
    small.write_text(cbuild.small_team_spec("small_team"))
    for spec in [*SPECS, small]:
        design = api.build(spec)
        deltas = api.deltas(design)
        files = controller_files(design, deltas)
        folder = root / design.spec.name
        write_folder(files, folder)
        out[design.spec.name] = (design, deltas, folder)
    return out


# ------------------------------------------------------------------ the float-clean rewrite

RAW = """/* 2.5 stays in comments */
#define X 1.5
static int f(const double** arg, double** res, int* iw, double* w, int mem) {
  double a0, a1;
  a0=2.;
  a1=arg[0]? arg[0][0] : 0;
  a1=sqrt((a0*8.0000000000000004e-01));
  a1=fmin(a1, -1e-09);
  a1=pow(a1,3.);
  if (res[0]!=0) res[0][0]=casadi_sq(a1);
  return 0;
}
void g_release(int mem) {
}
const char* n(int i) { return "1.5"; }
"""


def test_float_clean_rewrites_literals_calls_and_unused_parameters():
    out = float_clean(RAW)
    assert "a0=TFCBF_R(2.);" in out
    assert "TFCBF_SQRT((a0*TFCBF_R(8.0000000000000004e-01)))" in out
    assert "TFCBF_FMIN(a1, -TFCBF_R(1e-09))" in out and "TFCBF_POW(a1,TFCBF_R(3.))" in out
    assert "casadi_sq(a1)" in out  # not libm
    assert "/* 2.5 stays in comments */" in out and "#define X 1.5" in out and '"1.5"' in out
    assert "int mem) {\n  (void)iw; (void)w; (void)mem;\n" in out  # arg, res are used
    assert "g_release(int mem) {\n  (void)mem;\n}" in out
    assert remaining_double(out) == [] and len(remaining_double(RAW)) == 7
    assert float_clean(out) == out


def test_a_libm_call_without_macro_is_an_error():
    with pytest.raises(FloatCleanError, match="hypot"):
        float_clean("double f(double x) { return hypot(x, 1.); }\n")


def _disassembly(cc: str, text: str, folder: Path, tmp: Path, tag: str) -> str:
    src = tmp / f"{tag}.c"
    src.write_text(text)
    obj = tmp / f"{tag}.o"
    cbuild.run([cc, "-std=c99", "-O2", "-ffp-contract=off", *_cc_flags(cc), f"-I{folder}",
                "-c", src, "-o", obj])
    objdump = "arm-none-eabi-objdump" if "arm-none-eabi" in cc else "objdump"
    dump = cbuild.run([cbuild.find_tool(objdump), "-d", "-s", obj]).stdout
    return dump.split("\n", 3)[3].replace(tag, "X")  # drop the file name line


@pytest.mark.parametrize("cc_name", COMPILERS)
def test_double_build_compiles_to_the_same_code_as_casadis_text(folders, cc_name, tmp_path):
    """The rewrite changes nothing in double: CasADi's own text and the rewritten one give
    the same instructions and constants.  A literal rewritten to a different value or a
    maths call to another function changes the disassembly."""
    cc = _tool(cc_name)
    for name, (design, _, folder) in folders.items():
        fns = []
        for b in design.agents:
            fns += [b.function, dynamics_function(b.agent.model, f"{name}_{b.agent.name}_dyn")]
        for base, functions in ((f"{name}_fns", fns), (f"{name}_plant",
                                                       [plant_function(design.spec)])):
            raw, _ = codegen.casadi_c(base, functions)
            assert remaining_double(raw), "CasADi's text has double literals to rewrite"
            clean = float_clean(raw)
            assert remaining_double(clean) == []
            assert (_disassembly(cc, raw, folder, tmp_path, "raw")
                    == _disassembly(cc, clean, folder, tmp_path, "cln")), (name, base)
            wrong = re.sub(r"TFCBF_R\(([^)]*)\)", r"(TFCBF_R(\1) * TFCBF_R(1.5))", clean,
                           count=1)  # one literal with another value
            assert wrong != clean
            assert (_disassembly(cc, raw, folder, tmp_path, "raw")
                    != _disassembly(cc, wrong, folder, tmp_path, "cln")), "the check can fail"


# ------------------------------------------------------------------------------ the gates


@pytest.mark.parametrize("cc_name", COMPILERS)
def test_every_firmware_file_passes_the_double_and_float_gates(folders, cc_name, tmp_path):
    cc = _tool(cc_name)
    nm = _nm(cc)
    for name, (_, _, folder) in folders.items():
        sources = [folder / f.format(n=name) for f in FIRMWARE_FILES]
        if cc_name != "arm-none-eabi-gcc":
            sources.append(folder / "example" / "main.c")
        for src in sources:
            for real, flags in (("d", DOUBLE_GATE), ("f", FLOAT_GATE)):
                obj = tmp_path / f"{name}-{src.stem}-{real}.o"
                cbuild.run([cc, *flags, "-O2", *_cc_flags(cc), f"-I{folder}", "-c", src,
                            "-o", obj])
                if real == "f" and src.name != "main.c":  # the example prints doubles
                    undefined = cbuild.run([nm, "-u", obj]).stdout.split()
                    bad = [s for s in undefined if s.startswith("__aeabi_d")
                           or s == "__aeabi_f2d" or s in DOUBLE_LIBM]
                    assert not bad, f"{cc_name} {name}/{src.name} (float) needs {bad}"
                    assert "__aeabi_dadd" not in undefined


def test_the_readme_lists_the_libm_functions_each_build_calls(folders, tmp_path):
    """The folder README's libm lists are those the controller objects call on the M4:
    every libm name `nm -u` shows is listed for its build, and every listed one is called
    or one the compiler inlines (fabs; sqrt, fmin, fmax in float); also with the hard-row
    runtime (tests/specs/safety_swap.toml).  The float build lists no powf: tfcbf_rho
    evaluates exp(gamma log r) there."""
    arm = cbuild.find_tool("arm-none-eabi-gcc")
    nm = _nm(arm)
    libm_double = DOUBLE_LIBM
    libm_float = {f + "f" for f in DOUBLE_LIBM}
    every = {name: folder for name, (_, _, folder) in folders.items()}
    hard = api.build(ROOT / "tests" / "specs" / "safety_swap.toml")  # the hard-row runtime
    every[hard.spec.name] = tmp_path / hard.spec.name
    write_folder(controller_files(hard, api.deltas(hard)), every[hard.spec.name])
    for name, folder in every.items():
        readme = (folder / "README.md").read_text()
        m = re.search(r"libm functions needed: (.*?); in the float build (.*?)\n\(", readme,
                      re.S)
        assert m, name
        listed = {"double": set(re.findall(r"`(\w+)`", m.group(1))),
                  "float": set(re.findall(r"`(\w+)`", m.group(2)))}
        assert "powf" not in listed["float"] and "pow" in listed["double"], (name, listed)
        for real, flags, names, inline in (
                ("double", DOUBLE_GATE, libm_double, {"fabs"}),
                ("float", FLOAT_GATE, libm_float, {"fabsf", "sqrtf", "fminf", "fmaxf"})):
            called = set()
            for src in [folder / f"{name}.c", folder / f"{name}_fns.c",
                        *sorted(folder.glob("tfcbf_*.c"))]:
                obj = tmp_path / f"{name}-{src.stem}-{real}.o"
                cbuild.run([arm, *flags, "-O2", *M4_FLAGS, f"-I{folder}", "-c", src, "-o", obj])
                called |= set(cbuild.run([nm, "-u", obj]).stdout.split()) & names
            assert called <= listed[real], (name, real, called - listed[real])
            assert listed[real] - called <= inline, (name, real, listed[real] - called)


FENV_C = r"""
#include <fenv.h>
#include <math.h>
#include <stdio.h>

#include "paper_example.h"

#pragma STDC FENV_ACCESS ON

/* Every entry of xbar and t in turn set to +inf, -inf and NaN: status TFCBF_ERR_NONFINITE
 * and no floating-point exception raised (an FPU trap would fire on one). */
int main(void)
{
    const tfcbf_real bad[3] = {(tfcbf_real)INFINITY, -(tfcbf_real)INFINITY, (tfcbf_real)NAN};
    tfcbf_real x[9] = {0, 0, 0, 1, 1, 0, -1, 2, 0};
    tfcbf_real u[3], eps, H, keep;
    int i, k, status, fails = 0;
    for (i = -1; i < 9; ++i) {
        for (k = 0; k < 3; ++k) {
            tfcbf_real t = TFCBF_R(1.0);
            if (i < 0) {
                t = bad[k];
            } else {
                keep = x[i];
                x[i] = bad[k];
            }
            feclearexcept(FE_ALL_EXCEPT);
            status = paper_example_r1_step(x, t, u, &eps, &H);
            if (status != TFCBF_ERR_NONFINITE || fetestexcept(FE_ALL_EXCEPT & ~FE_INEXACT)) {
                printf("entry %d value %d: status %d, exceptions 0x%x\n", i, k, status,
                       (unsigned)fetestexcept(FE_ALL_EXCEPT));
                ++fails;
            }
            if (i >= 0) {
                x[i] = keep;
            }
        }
    }
    return fails != 0;
}
"""


@pytest.mark.parametrize("cc_name", ["gcc", "clang"])
@pytest.mark.parametrize("real", ["double", "float"])
def test_a_non_finite_state_raises_no_floating_point_exception(cc_name, real, tmp_path):
    """The step's entry check tests the encodings of t and xbar, so a NaN or infinite input
    returns TFCBF_ERR_NONFINITE without a floating-point operation on it: no exception
    flag is raised (firmware that enables the invalid-operation trap would otherwise take
    it).  A check written as x - x or x * 0 fails this test."""
    cc = cbuild.require_compiler(cc_name)
    src = tmp_path / "fenv.c"
    src.write_text(FENV_C)
    exe = tmp_path / "fenv"
    defs = ["-DTFCBF_REAL_FLOAT"] if real == "float" else []
    files = cbuild.generated_sources(PAPER, "paper_example")["controller"]
    cbuild.run([cc, "-O2", "-std=c99", "-ffp-contract=off", *defs, f"-I{PAPER}", src, *files,
                "-o", exe, "-lm"], quiet=False)
    proc = subprocess.run([str(exe)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout


def test_the_folder_readme_lists_every_status_and_what_the_outputs_hold(tmp_path):
    """Every status of tfcbf_types.h (and the hard rows' TFCBF_QPN_INFEASIBLE) has a row in
    the folder README's table, and the rows that say "nothing written" are true of the step:
    a NULL pointer, a NaN or infinite input and t < 0 leave u, eps and H as they were."""
    readme = (PAPER / "README.md").read_text()
    table = readme[readme.index("| status | meaning | outputs |"):]
    table = table[:table.index("\n\n")]
    rows = re.findall(r"^\| (-?\d+)(?:, (-?\d+))? ", table, re.M)
    listed = {int(v) for row in rows for v in row if v}
    header = (PAPER / "tfcbf_types.h").read_text()
    codes = {int(v) for v in re.findall(r"\bTFCBF_[A-Z_]+ = (-?\d+)", header)}
    assert codes | {2} == listed, (codes, listed)
    src = tmp_path / "untouched.c"
    src.write_text(r"""
#include <math.h>
#include <stdio.h>
#include "paper_example.h"
int main(void)
{
    tfcbf_real x[9] = {0, 0, 0, 1, 1, 0, -1, 2, 0};
    tfcbf_real u[3] = {7, 7, 7}, eps = 7, H = 7;
    int s[4];
    s[0] = paper_example_r1_step(x, -1.0, u, &eps, &H);
    s[1] = paper_example_r1_step(x, (tfcbf_real)NAN, u, &eps, &H);
    x[5] = (tfcbf_real)INFINITY;
    s[2] = paper_example_r1_step(x, 1.0, u, &eps, &H);
    s[3] = paper_example_r1_step(0, 1.0, u, &eps, &H);
    printf("%d %d %d %d %g %g %g %g %g\n", s[0], s[1], s[2], s[3], (double)u[0], (double)u[1],
           (double)u[2], (double)eps, (double)H);
    return 0;
}
""")
    cc = cbuild.require_compiler("gcc")
    exe = tmp_path / "untouched"
    files = cbuild.generated_sources(PAPER, "paper_example")["controller"]
    cbuild.run([cc, "-O2", "-std=c99", f"-I{PAPER}", src, *files, "-o", exe, "-lm"], quiet=False)
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["-8", "-2", "-2", "-1", "7", "7", "7", "7", "7"], out
    for code, text in ((-8, "nothing written"), (-2, "nothing written"), (-1, "nothing written")):
        row = next(line for line in table.splitlines() if line.startswith(f"| {code} "))
        assert row.rstrip(" |").endswith(text), row


def test_step_solve_still_checks_the_weights_and_the_box(tmp_path):
    """tfcbf_step_solve (public) rejects bad weights and bounds as before; only the
    generated step's own path (tfcbf_step_finish) trusts its constant data."""
    src = tmp_path / "solve.c"
    src.write_text(r"""
#include <stdio.h>
#include "tfcbf_step.h"
int main(void)
{
    tfcbf_real q_bad[2] = {1.0, 0.0}, q[2] = {1.0, 1.0};
    tfcbf_real lo[2] = {-1.0, 2.0}, hi[2] = {1.0, 1.0}, lo_ok[2] = {-1.0, -1.0};
    tfcbf_real a[2] = {1.0, 1.0}, work[4], u[2], eps;
    tfcbf_agent_config cfg = {0};
    int s1, s2, s3;
    cfg.n = 2; cfg.m = 2; cfg.p = 1; cfg.slack_weight = 1.0;
    cfg.input_weight = q_bad; cfg.u_min = lo_ok; cfg.u_max = hi;
    s1 = tfcbf_step_solve(&cfg, a, 1.0, work, u, &eps);
    cfg.input_weight = q; cfg.u_min = lo;
    s2 = tfcbf_step_solve(&cfg, a, 1.0, work, u, &eps);
    cfg.u_min = lo_ok;
    s3 = tfcbf_step_solve(&cfg, a, 1.0, work, u, &eps);
    printf("%d %d %d\n", s1, s2, s3);
    return 0;
}
""")
    cc = cbuild.require_compiler("gcc")
    exe = tmp_path / "solve"
    cbuild.run([cc, "-O2", "-std=c99", f"-I{PAPER}", src, PAPER / "tfcbf_step.c",
                PAPER / "tfcbf_qp.c", "-o", exe, "-lm"], quiet=False)
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["-3", "-4", "0"], out  # TFCBF_ERR_WEIGHT, TFCBF_ERR_BOUNDS, TFCBF_OK


def test_the_nm_gate_can_fail(folders, tmp_path):
    """The same file compiled without the float macros does call double libm."""
    arm = cbuild.find_tool("arm-none-eabi-gcc")
    design, _, folder = folders["paper_example"]
    raw, _ = codegen.casadi_c("paper_example_fns", [design.agents[0].function])
    src = tmp_path / "raw.c"
    src.write_text(raw)
    obj = tmp_path / "raw.o"
    cbuild.run([arm, "-std=c99", "-O2", *M4_FLAGS, "-DTFCBF_REAL_FLOAT", f"-I{folder}", "-c",
                src, "-o", obj])
    undefined = cbuild.run([cbuild.find_tool("arm-none-eabi-nm"), "-u", obj]).stdout.split()
    assert {"sqrt", "exp"} & set(undefined) and any(s.startswith("__aeabi_d") for s in undefined)


MINMAX_C = """#include <stdio.h>
#include <string.h>
#include "tfcbf_types.h"
static unsigned long bits(float v)
{
    unsigned int u;
    memcpy(&u, &v, sizeof u);
    return (unsigned long)u;
}
int main(void)
{
    volatile float v[] = {0.0f, -0.0f, 1.0f, -1.0f, 2.5f, 1e-40f, -1e-40f, HUGE_VALF,
                          -HUGE_VALF, NAN, -NAN};
    int n = (int)(sizeof v / sizeof v[0]), i, j, bad = 0;
    for (i = 0; i < n; ++i) {
        for (j = 0; j < n; ++j) {
            bad += bits(TFCBF_FMIN(v[i], v[j])) != bits(fminf(v[i], v[j]));
            bad += bits(TFCBF_FMAX(v[i], v[j])) != bits(fmaxf(v[i], v[j]));
        }
    }
    printf("pairs %d differ %d\\n", n * n, bad);
    return 0;
}
"""


def test_float_fmin_fmax_are_newlibs_to_the_bit(folders, tmp_path):
    """The float build's inline TFCBF_FMIN/FMAX (tfcbf_types.h) return, on the emulated M4,
    the very bits of newlib's fminf/fmaxf for every pair of special values (NaN either
    side, +0/-0, subnormals, infinities): the mmin of the barrier keeps newlib's results."""
    arm = cbuild.find_tool("arm-none-eabi-gcc")
    _, _, folder = folders["paper_example"]
    src = tmp_path / "minmax.c"
    src.write_text(MINMAX_C)
    exe = tmp_path / "minmax.elf"
    cbuild.run([arm, "-std=c99", "-O2", *M4_FLAGS, "-DTFCBF_REAL_FLOAT",
                "-DTFCBF_EXAMPLE_SEMIHOSTING", "-fno-builtin", f"-I{folder}", src,
                folder / "example" / "startup_mps2_an386.c", "-T",
                folder / "example" / "mps2_an386.ld", *M4_LINK, "-o", exe, "-lm"])
    assert m4run.run(exe, "m4").split() == ["pairs", "121", "differ", "0"]


# ----------------------------------------------------------------------------- link safety


def _objects(cc, folder, name, out: Path, files, defines=()) -> list[Path]:
    objs = []
    out.mkdir(parents=True, exist_ok=True)
    for f in files:
        src = folder / f.format(n=name)
        obj = out / (src.stem + ".o")
        cbuild.run([cc, *DOUBLE_GATE, "-O2", *defines, f"-I{folder}", "-c", src, "-o", obj])
        objs.append(obj)
    return objs


MAIN = """#include "{n}.h"
int main(void) {{ tfcbf_real x[{N}_NBAR] = {{0}}, u[{N}_M], e, H;
  return {n}_{a}_step(x, TFCBF_R(0.0), u, &e, &H) < 0; }}
"""


def _main(tmp: Path, folder: Path, design, cc, tag="main", defines=()) -> Path:
    name, a = design.spec.name, design.agents[0].agent.name
    src = tmp / f"{tag}.c"
    src.write_text(MAIN.format(n=name, N=f"{name}_{a}".upper(), a=a))
    obj = tmp / f"{tag}.o"
    cbuild.run([cc, *DOUBLE_GATE, "-O2", *defines, f"-I{folder}", "-c", src, "-o", obj])
    return obj


def _link(cc, objs, exe) -> subprocess.CompletedProcess:
    return subprocess.run([cc, *map(str, objs), "-o", str(exe), "-lm"], capture_output=True,
                          text=True)


CONTROLLER = ("{n}.c", "{n}_fns.c")
RUNTIME = ("tfcbf_step.c", "tfcbf_qp.c", "tfcbf_status.c")


def test_float_and_double_objects_do_not_link_together(folders, tmp_path):
    cc = cbuild.require_compiler("gcc")
    design, _, folder = folders["paper_example"]
    n = design.spec.name
    F = ["-DTFCBF_REAL_FLOAT"]
    ctl_f = _objects(cc, folder, n, tmp_path / "cf", CONTROLLER, F)
    rt_d = _objects(cc, folder, n, tmp_path / "rd", RUNTIME)
    rt_f = _objects(cc, folder, n, tmp_path / "rf", RUNTIME, F)
    main_f = _main(tmp_path, folder, design, cc, "mainf", F)
    assert _link(cc, [main_f, *ctl_f, *rt_f], tmp_path / "ok").returncode == 0
    bad = _link(cc, [main_f, *ctl_f, *rt_d], tmp_path / "bad")
    assert bad.returncode != 0 and "tfcbf_runtime_v1_float" in bad.stderr
    # the controller's own functions built for the other type
    ctl_d = _objects(cc, folder, n, tmp_path / "cd", CONTROLLER)
    mixed = _link(cc, [main_f, ctl_f[0], ctl_d[1], *rt_f], tmp_path / "mixed")
    assert mixed.returncode != 0 and f"{n}_fns_float" in mixed.stderr


def test_a_runtime_of_another_version_does_not_link(folders, tmp_path):
    cc = cbuild.require_compiler("gcc")
    design, _, folder = folders["paper_example"]
    n = design.spec.name
    other = tmp_path / "v2"
    other.mkdir()
    for f in RUNTIME + ("tfcbf_types.h", "tfcbf_qp.h", "tfcbf_step.h"):
        (other / f).write_bytes((folder / f).read_bytes())
    types = (other / "tfcbf_types.h").read_text()
    assert "tfcbf_runtime_v1_double" in types
    (other / "tfcbf_types.h").write_text(types.replace("_v1_", "_v2_"))
    rt2 = _objects(cc, other, n, tmp_path / "r2", RUNTIME)
    ctl = _objects(cc, folder, n, tmp_path / "c", CONTROLLER)
    res = _link(cc, [_main(tmp_path, folder, design, cc), *ctl, *rt2], tmp_path / "bad")
    assert res.returncode != 0 and "tfcbf_runtime_v1_double" in res.stderr


def test_two_controllers_share_one_runtime(folders, tmp_path):
    """README "link the runtime once": both folders' controllers, one runtime copy."""
    cc = cbuild.require_compiler("gcc")
    (d1, _, f1), (d2, _, f2) = folders["paper_example"], folders["paper_example_04"]
    c1 = _objects(cc, f1, d1.spec.name, tmp_path / "c1", CONTROLLER)
    c2 = _objects(cc, f2, d2.spec.name, tmp_path / "c2", CONTROLLER)
    rt = _objects(cc, f1, d1.spec.name, tmp_path / "rt", RUNTIME)
    src = tmp_path / "two.c"
    src.write_text('#include "paper_example.h"\n#include "paper_example_04.h"\n'
                   "int main(void) { tfcbf_real x[9] = {0}, u[3], e, H;\n"
                   "  int a = paper_example_r1_step(x, TFCBF_R(1.0), u, &e, &H);\n"
                   "  int b = paper_example_04_r1_step(x, TFCBF_R(1.0), u, &e, &H);\n"
                   "  return a != 0 || b != 0; }\n")
    obj = tmp_path / "two.o"
    cbuild.run([cc, *DOUBLE_GATE, "-O2", f"-I{f1}", f"-I{f2}", "-c", src, "-o", obj])
    assert _link(cc, [obj, *c1, *c2, *rt], tmp_path / "two").returncode == 0
    assert subprocess.run([str(tmp_path / "two")]).returncode == 0
    rt2 = _objects(cc, f2, d2.spec.name, tmp_path / "rt2", RUNTIME)
    twice = _link(cc, [obj, *c1, *c2, *rt, *rt2], tmp_path / "twice")
    assert twice.returncode != 0 and "multiple definition" in twice.stderr


def test_work_arrays_come_from_casadis_sz_macros():
    """Every work array of a step is sized by CasADi's own <fn>_SZ_* macros (whose values
    are what the generated C needs), not by a number from Function.sz_w()."""
    text = (PAPER / "paper_example.c").read_text()
    decls = re.findall(r"^\s+(?:const )?(?:tfcbf_real|int) \*?(w|iw|arg|res)\[([^\]]*)\];", text,
                       re.M)
    assert len(decls) >= 4 * 3, decls
    for var, size in decls:
        kind = {"w": "W", "iw": "IW", "arg": "ARG", "res": "RES"}[var]
        assert re.fullmatch(r"[\w(), ]+", size) and not re.fullmatch(r"\d+", size), size
        for fn in ("barrier", "dyn", "curv"):
            assert f"_{fn}_SZ_{kind}" in size, (var, size)
    header = (PAPER / "paper_example_fns.h").read_text()
    assert "#define paper_example_r1_barrier_SZ_W 0" in header


# -------------------------------------------------------------------- the emulated Cortex-M4


def _scale(calls) -> float:
    return max([1.0] + [abs(v) for c in calls for v in c.u])


def _close(a, b, tol_u, tol_h, scale, what):
    assert a.status == b.status, f"{what} {a.agent} t={a.t}: status {a.status} vs {b.status}"
    du = max(abs(x - y) for x, y in zip(a.u, b.u))
    assert du <= tol_u * scale, f"{what} {a.agent} t={a.t}: |du| = {du:.3e}, scale {scale:g}"
    for x, y in ((a.H, b.H), (a.eps, b.eps)):
        if math.isinf(x):
            assert x == y, what
        else:
            assert abs(x - y) <= tol_h * max(1.0, abs(x)), f"{what} {a.agent} t={a.t}: {x} {y}"


@pytest.fixture(scope="module")
def m4_points(tmp_path_factory):
    """Points of the paper example's Python closed loop, the program built for host and M4
    in double and float, and their outputs."""
    design = api.build(ROOT / "specs" / "paper_example.toml")
    man = json.loads((PAPER / "manifest.json").read_text())
    traj = api.simulate(design, delta={a["name"]: a["delta"] for a in man["agents"]})
    out = tmp_path_factory.mktemp("m4")
    header = m4run.write_points_header(out / "points.h", design,
                                       m4run.record_points(design, traj,
                                                           design.spec.steps // N_POINTS))
    res = {}
    for target in ("host", "m4"):
        for real in ("double", "float"):
            exe = m4run.build(PAPER, "paper_example", header, out / f"{target}-{real}",
                              target=target, real=real)
            res[target, real] = m4run.parse_calls(m4run.run(exe, target))
    return design, res


def test_m4_steps_match_the_host(m4_points):
    design, res = m4_points
    host = res["host", "double"]
    assert len(host) == len(design.agents) * (N_POINTS + 1)
    assert {c.status for c in host} == {0}
    for key, tol_u, tol_h in ((("m4", "double"), TOL_U_DOUBLE, TOL_H_DOUBLE),
                              (("m4", "float"), TOL_U_FLOAT, TOL_H_FLOAT),
                              (("host", "float"), TOL_U_FLOAT, TOL_H_FLOAT)):
        other = res[key]
        assert len(other) == len(host)
        for b in design.agents:
            mine = [c for c in host if c.agent == b.agent.name]
            theirs = [c for c in other if c.agent == b.agent.name]
            scale = _scale(mine)
            for a, c in zip(mine, theirs):
                _close(a, c, tol_u, tol_h, scale, "/".join(key))
    # the float run really is single precision (not the double code under another name)
    assert any(a.u != c.u for a, c in zip(host, res["m4", "float"]))


def test_the_example_runs_on_host_and_m4_from_its_makefile(tmp_path):
    """The README's commands, unchanged: host double and float, M4 float and double."""
    folder = tmp_path / "paper_example"
    write_folder({p.relative_to(PAPER).as_posix(): p.read_bytes()
                          for p in PAPER.rglob("*") if p.is_file()}, folder)
    ex = folder / "example"
    cbuild.find_tool("arm-none-eabi-gcc")
    cbuild.find_tool("qemu-system-arm")
    outs = {}
    for real in ("double", "float"):
        args = [] if real == "double" else ["REAL=float"]
        cbuild.run(["make", "-s", "host", *args], cwd=ex)
        exe = ex / ("example_host" + ("_float" if real == "float" else ""))
        outs["host", real] = subprocess.run([str(exe)], capture_output=True, text=True,
                                            check=True).stdout
        outs["m4", real] = subprocess.run(["make", "-s", "run-m4", *args], cwd=ex,
                                          capture_output=True, text=True, check=True,
                                          timeout=120).stdout
    resources = cbuild.run(["make", "-s", "resources", "REAL=float"], cwd=ex).stdout
    assert re.search(r"paper_example_r1_step\s+\d+\s+static", resources)
    assert re.search(r"text\s+data\s+bss", resources)
    for key, text in outs.items():
        lines = text.splitlines()
        assert len(lines) == 15, key  # 3 agents x (4 recorded states + 1 inactive)
        for line in lines:
            f = line.split()
            assert f[0] in ("r1", "r2", "r3") and len(f) == 3 + 3 + 2, line
        assert [ln.split()[2] for ln in lines].count("1") == 3, key  # the inactive calls
    host = m4run.parse_calls(outs["host", "double"])
    for key in (("m4", "double"), ("m4", "float")):
        tol_u, tol_h = (TOL_U_DOUBLE, TOL_H_DOUBLE) if key[1] == "double" else (TOL_U_FLOAT,
                                                                                TOL_H_FLOAT)
        for a, c in zip(host, m4run.parse_calls(outs[key])):
            _close(a, c, tol_u, tol_h, _scale([x for x in host if x.agent == a.agent]), key)


# ------------------------------------------------------------------ the float32 closed loop

# Task robustness (a distance, m) and min H of the float32 C loop vs the double one: the
# loops separate by float rounding (~6e-8 relative per operation; the inputs differ by up to
# 6.6e-3 rad/s along the run), observed 2.3e-9..2.6e-8 for the robustness and 1.1e-7..8.1e-7
# for min H (`python3 benchmarks/bench_m4.py --accuracy`); 1e-4 leaves two orders of margin
# and stays far below the task margins (the robustness is 0.77..2.3 m).
TOL_ROBUSTNESS_F32, TOL_MIN_H_F32 = 1e-4, 1e-4


def test_float32_closed_loop_follows_the_double_one(tmp_path):
    spec = load_spec(ROOT / "specs" / "paper_example.toml")
    hdir = harness_dir()
    runs = {}
    for real, cflags in (("double", "-O2"), ("float", "-O2 -DTFCBF_REAL_FLOAT")):
        build = tmp_path / real
        cbuild.run(["make", "-s", "-C", hdir, f"GEN={PAPER}", "NAME=paper_example",
                    f"BUILD={build}", f"CFLAGS={cflags}"], quiet=False)
        csv = tmp_path / f"{real}.csv"
        cbuild.run([build / "harness", csv])
        runs[real] = read_csv(csv)
    rob = {k: robustness(spec, v) for k, v in runs.items()}
    for a in spec.agents:
        rd, rf = rob["double"][a.name].robustness, rob["float"][a.name].robustness
        assert abs(rd - rf) <= TOL_ROBUSTNESS_F32, (a.name, rd, rf)
        cols = runs["double"].columns
        j = cols.index(f"{a.name}.H")
        hd = np.asarray(runs["double"].data)[:, j]
        hf = np.asarray(runs["float"].data)[:, j]
        fin = np.isfinite(hd)
        assert abs(np.min(hd[fin]) - np.min(hf[fin])) <= TOL_MIN_H_F32, a.name
    xd, xf = np.asarray(runs["double"].data), np.asarray(runs["float"].data)
    assert not np.array_equal(xd, xf), "the float loop is a different computation"


def test_every_source_the_build_files_list_is_in_the_folder(tmp_path):
    """The folder's Makefile, CMakeLists.txt and example/Makefile name only files the folder
    holds, also for a [safety] table that yields no hard row (no min_distance, no obstacle:
    no hard-row runtime is copied, and none may be listed)."""
    text = (ROOT / "tests" / "specs" / "safety_swap.toml").read_text()
    text = text.replace("min_distance = 0.6\n", "").replace(
        "obstacles = [ { center = [0.0, 0.0], radius = 0.5 } ]\n", "")
    spec = tmp_path / "norows.toml"
    spec.write_text(text.replace('name = "safety_swap"', 'name = "norows"'))
    for path in (spec, ROOT / "tests" / "specs" / "safety_swap.toml"):
        design = api.build(path)
        files = controller_files(design, api.deltas(design))
        for build in ("Makefile", "CMakeLists.txt", "example/Makefile"):
            named = set(re.findall(r"\b(tfcbf_\w+)\.[co]\b", files[build].decode()))
            missing = {n for n in named if f"{n}.c" not in files}
            assert not missing, (design.spec.name, build, missing)
        assert ("tfcbf_qpn.c" in files) == (path.name == "safety_swap.toml")


def test_the_example_states_are_those_of_the_python_closed_loop():
    """example/main.c's states are the Python closed loop's at t = 0, 0.5, 1, 1.5 s (plus one
    inactive call after the last deactivation, on the last state)."""
    from tfcbf_gen.synthesis.barrier import xbar_map
    from tfcbf_gen.control.samples import record_samples
    design = api.build(ROOT / "specs" / "paper_example.toml")
    man = json.loads((PAPER / "manifest.json").read_text())
    delta = {a["name"]: a["delta"] for a in man["agents"]}
    samples = record_samples(design, delta)  # no hard rows in this spec
    traj = api.simulate(design, delta=delta)
    x = np.concatenate([traj.x[a.name] for a in design.spec.agents], axis=1)
    for b in design.agents:
        rows = samples[b.agent.name]
        assert [s.t for s in rows] == [0.0, 0.5, 1.0, 1.5, 91.0]
        for s in rows[:-1]:
            i = round(s.t / design.spec.dt)
            assert s.t == traj.t[i]
            assert list(s.xbar) == x[i, xbar_map(design.spec, b.neighbours)].tolist()
    main = (PAPER / "example" / "main.c").read_text()
    s = samples["r1"][1]
    assert "{" + ", ".join(f"TFCBF_R({codegen.c_real(v if abs(v) >= 1e-30 else 0.0)})"
                           for v in s.xbar) + "}" in main
