"""The controller C as firmware, built: the float-clean rewrite, the warning and nm gates,
and link safety.

* float-clean rewrite (tfcbf_gen/codegen/cfloat.py): unit cases, and the double build of
  CasADi's own text and of the rewritten text compile to the same code (objdump) for every
  spec;
* gates: every controller file compiles with -Wall -Wextra -Wpedantic -Werror in double and
  with -DTFCBF_REAL_FLOAT -Wdouble-promotion -Wfloat-conversion -Werror, under gcc, clang
  and arm-none-eabi-gcc; the float objects need no double arithmetic (__aeabi_d*,
  __aeabi_f2d) and no double libm function, and the nm check can fail; the folder README's
  libm lists are what the objects call; the float build's inline TFCBF_FMIN/FMAX give
  newlib's bits (run on the emulated Cortex-M4);
* link safety: float/double and runtime-version mixes fail to link; two controllers share
  one runtime.

The module fixture ``folders`` generates every spec's folder once for this file.  The
folder's documented behaviour is in tests/test_firmware_folder.py, the QEMU-vs-host and
float-vs-double numerics in tests/test_firmware_m4.py.

Missing tools fail (cbuild.CompilerNotFound), they never skip.
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

import cbuild
import m4run
from tfcbf_gen import api
from tfcbf_gen.codegen import generate as codegen
from tfcbf_gen.codegen.cfloat import FloatCleanError, float_clean, remaining_double
from tfcbf_gen.codegen.firmware import M4_FLAGS, M4_LINK
from tfcbf_gen.models.dynamics import dynamics_function
from tfcbf_gen.control.sim import plant_function
from tfcbf_gen.harness.folder import controller_files
from tfcbf_gen.io.folders import write_folder

ROOT = cbuild.ROOT
SPECS = sorted((ROOT / "specs").glob("*.toml"))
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
    checked = set()
    for name, (design, _, folder) in folders.items():
        fns = []
        for b in design.agents:
            fns += [b.function, dynamics_function(b.agent.model, f"{name}_{b.agent.name}_dyn")]
        for base, functions in ((f"{name}_fns", fns), (f"{name}_plant",
                                                       [plant_function(design.spec)])):
            raw, _ = codegen.casadi_c(base, functions)
            if not remaining_double(raw):  # a plant without constants (a double integrator's)
                assert remaining_double(float_clean(raw)) == [], (name, base)
                continue
            clean = float_clean(raw)
            assert remaining_double(clean) == []
            assert (_disassembly(cc, raw, folder, tmp_path, "raw")
                    == _disassembly(cc, clean, folder, tmp_path, "cln")), (name, base)
            if "TFCBF_R(" not in clean:  # maths calls only (a unicycle's plant: cos, sin)
                continue
            checked.add(base)
            wrong = re.sub(r"TFCBF_R\(([^)]*)\)", r"(TFCBF_R(\1) * TFCBF_R(1.5))", clean,
                           count=1)  # one literal with another value
            assert wrong != clean
            assert (_disassembly(cc, raw, folder, tmp_path, "raw")
                    != _disassembly(cc, wrong, folder, tmp_path, "cln")), "the check can fail"
    assert {f"{n}_fns" for n in folders} <= checked  # every controller has literals to check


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
