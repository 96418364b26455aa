"""The generated C folder (docs/c_api.md) as a firmware engineer receives it.

* contents: the documented files, the runtime copied unchanged, a manifest with sorted keys
  and relative paths; byte-for-byte reproducible (twice in one process, across processes
  with different hash seeds, output folders and working directories; no host paths, no
  dates);
* builds: every file with warnings as errors under gcc and clang, the folder's own Makefile
  and CMakeLists.txt;
* symbols (nm): no allocation, stdio or exit in what firmware links, every global symbol
  prefixed, no mutable global state; two generated controllers in one binary;
* numbers: every CasADi function compiled and loaded back equals the symbolic one, and the
  C step function equals ``Controller.step`` from Python (active and inactive);
* the ``generate`` command: the regeneration check CI runs on ``generated/``, its diff, the
  atomic write, clean errors.

Most tests use fixed deltas, so no closed-loop delta estimation runs; the CLI tests use the
specs' own deltas (estimated once per run, cached in a temporary TFCBF_CACHE).
"""

from __future__ import annotations

import ctypes
import json
import math
import os
import re
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import cbuild
from tfcbf_gen.design import analysis
from tfcbf_gen import api
from tfcbf_gen.cli import main as cli
from tfcbf_gen.codegen import generate as codegen
from tfcbf_gen.harness.folder import controller_files
from tfcbf_gen.io import folders
from tfcbf_gen.io.folders import write_folder
from tfcbf_gen.synthesis.barrier import Design
from tfcbf_gen.control.controller import Controller
from tfcbf_gen.models.dynamics import dynamics_function
from tfcbf_gen.control.sim import plant_function
from tfcbf_gen.spec.load import load_spec

ROOT = cbuild.ROOT
SPECS = ROOT / "specs"
COMPILERS = ("gcc", "clang")
PYTHON_CLI = [sys.executable, "-m", "tfcbf_gen"]
CONSOLE_SCRIPT = Path(sys.executable).with_name("tfcbf-gen")

SMALL_SPEC = cbuild.small_team_spec(
    "small_team", "two single integrators and a custom model with drift")

# Fixed deltas (the paper example's estimates, rounded differently for the _04 variant).
PAPER_DELTAS = {"r1": 1.345, "r2": 1.415, "r3": 1.415}
PAPER04_DELTAS = {"r1": 1.2, "r2": 1.25, "r3": 1.3}
SMALL_DELTAS = {"a": 0.5, "b": 0.5, "c": 0.5}

# What firmware must never link (docs/c_api.md §1 and §5: "no malloc, no stdio, no
# exit()"), with glibc's fortified and internal spellings.
FORBIDDEN = {"malloc", "calloc", "realloc", "free", "printf", "fprintf", "puts", "exit",
             "abort", "fopen", "aligned_alloc", "posix_memalign", "alloca", "strdup",
             "sprintf", "snprintf", "vprintf", "vfprintf", "fputs", "fputc", "putchar",
             "fwrite", "fflush", "fclose", "perror", "_exit", "atexit", "__assert_fail",
             "__printf_chk", "__fprintf_chk", "__sprintf_chk", "__snprintf_chk",
             "stdout", "stderr"}

# What a controller object may need from outside the folder: C99 <math.h> (double and float
# spellings; sincos is gcc's fusion of sin and cos) and the block-memory builtins a compiler
# may emit on its own.
_LIBM = ("acos acosh asin asinh atan atan2 atanh cbrt ceil copysign cos cosh erf erfc exp "
         "exp2 expm1 fabs fdim floor fma fmax fmin fmod frexp hypot ldexp lgamma log log10 "
         "log1p log2 logb lrint lround nearbyint pow remainder rint round scalbn sin sincos "
         "sinh sqrt tan tanh tgamma trunc").split()
ALLOWED_EXTERNAL = ({f for f in _LIBM} | {f + "f" for f in _LIBM}
                    | {"memcpy", "memset", "memmove", "__stack_chk_fail", "__stack_chk_guard"})


# ------------------------------------------------------------------------------ fixtures


@dataclass(frozen=True)
class Gen:
    """One generated controller: the design, the deltas used, the files and their folder."""

    name: str
    design: Design
    deltas: dict[str, analysis.DeltaEstimate]
    files: dict[str, bytes]
    folder: Path

    @property
    def spec(self):
        return self.design.spec


def _fixed(values: dict[str, float]) -> dict[str, analysis.DeltaEstimate]:
    return {k: analysis.DeltaEstimate("fixed", v) for k, v in values.items()}


def _generate(spec_path: Path, deltas: dict[str, float], out_root: Path) -> Gen:
    design = api.build(load_spec(spec_path))  # what `generate` builds (with the design step)
    d = _fixed(deltas)
    files = controller_files(design, d)
    folder = out_root / design.spec.name
    write_folder(files, folder)
    return Gen(design.spec.name, design, d, files, folder)


@pytest.fixture(scope="session")
def small_spec_path(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("spec") / "small_team.toml"
    path.write_text(SMALL_SPEC)
    return path


@pytest.fixture(scope="session")
def paper(tmp_path_factory) -> Gen:
    return _generate(SPECS / "paper_example.toml", PAPER_DELTAS, tmp_path_factory.mktemp("gen"))


@pytest.fixture(scope="session")
def paper04(tmp_path_factory) -> Gen:
    return _generate(SPECS / "paper_example_04.toml", PAPER04_DELTAS,
                     tmp_path_factory.mktemp("gen"))


@pytest.fixture(scope="session")
def small(tmp_path_factory, small_spec_path) -> Gen:
    return _generate(small_spec_path, SMALL_DELTAS, tmp_path_factory.mktemp("gen"))


@pytest.fixture(params=["paper", "small"])
def gen(request) -> Gen:
    return request.getfixturevalue(request.param)


@pytest.fixture(scope="session")
def objects(tmp_path_factory):
    """``objects(gen, cc)``: every C file of the folder compiled with its documented flags
    (once per session); a compiler error fails the test that asked for it."""
    cache: dict[tuple[str, str], dict[str, Path]] = {}
    root = tmp_path_factory.mktemp("obj")

    def build(g: Gen, cc_name: str) -> dict[str, Path]:
        key = (g.name, cc_name)
        if key not in cache:
            cc = cbuild.require_compiler(cc_name)
            cache[key] = cbuild.compile_generated(g.folder, g.name, root / f"{g.name}-{cc_name}",
                                                  cc=cc)
        return cache[key]

    return build


def _expected_files(name: str) -> set[str]:
    return {f"{name}.h", f"{name}.c", f"{name}_fns.c", f"{name}_fns.h", f"{name}_plant.c",
            f"{name}_plant.h", f"{name}_team.c", f"{name}_team.h", *codegen.RUNTIME_FILES,
            "CMakeLists.txt", "Makefile", "manifest.json", "README.md", "example/main.c",
            "example/Makefile", "example/startup_mps2_an386.c", "example/mps2_an386.ld"}


def _files_on_disk(folder: Path) -> list[str]:
    return sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file())


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {rel: (folder / rel).read_bytes() for rel in _files_on_disk(folder)}


# --------------------------------------------------------------------- contents, bytes


def test_folder_has_the_documented_files(gen):
    name = gen.name
    # docs/c_api.md, and nothing beyond the team/plant files the harness uses.
    documented = {f"{name}.h", f"{name}.c", f"{name}_fns.c", f"{name}_fns.h", "tfcbf_qp.c",
                  "tfcbf_qp.h", "tfcbf_types.h", "CMakeLists.txt", "Makefile", "manifest.json"}
    assert documented <= set(gen.files)
    assert set(gen.files) == _expected_files(name)
    on_disk = _files_on_disk(gen.folder)
    assert on_disk == sorted(gen.files), "the folder holds exactly the generated files"
    assert all((gen.folder / f).is_file() for f in on_disk)
    for rel, data in gen.files.items():
        assert (gen.folder / rel).read_bytes() == data
    # the atomic write leaves nothing beside the folder
    assert sorted(p.name for p in gen.folder.parent.iterdir()) == [name]


def test_runtime_is_copied_unchanged(gen):
    for rel in codegen.RUNTIME_FILES:
        assert gen.files[rel] == (cbuild.RUNTIME_DIR / rel).read_bytes(), rel


def test_generation_is_deterministic_in_process(gen):
    # a fresh Design (new CasADi objects) gives the same bytes
    again = controller_files(api.build(load_spec(gen.spec.path)), gen.deltas)
    assert list(again) == list(gen.files)
    for rel in gen.files:
        assert again[rel] == gen.files[rel], f"{rel} differs between two generations"


_GENERATE_SCRIPT = """
import json, sys
from tfcbf_gen import api
from tfcbf_gen.design import analysis
from tfcbf_gen.harness.folder import controller_files
from tfcbf_gen.io.folders import write_folder
from tfcbf_gen.spec.load import load_spec
spec_path, out, deltas = sys.argv[1], sys.argv[2], json.loads(sys.argv[3])
design = api.build(load_spec(spec_path))
d = {k: analysis.DeltaEstimate("fixed", v) for k, v in deltas.items()}
write_folder(controller_files(design, d), out)
"""


def test_generation_is_reproducible_across_processes(paper, small, tmp_path):
    """Other hash seeds, output folders and working directories: the same bytes."""
    runs = []
    for g, deltas in ((paper, PAPER_DELTAS), (small, SMALL_DELTAS)):
        for seed in ("0", "4242"):
            cwd = tmp_path / f"cwd-{g.name}-{seed}"
            cwd.mkdir()
            out = tmp_path / f"out-{seed}" / "deeper" / g.name
            env = dict(os.environ, PYTHONHASHSEED=seed)
            proc = subprocess.Popen(
                [sys.executable, "-c", _GENERATE_SCRIPT, str(g.spec.path), str(out),
                 json.dumps(deltas)], cwd=cwd, env=env, stdout=subprocess.PIPE,
                stderr=subprocess.PIPE, text=True)
            runs.append((g, out, proc))
    for g, out, proc in runs:
        _, err = proc.communicate(timeout=120)
        assert proc.returncode == 0, err
        assert _snapshot(out) == g.files, f"{g.name}: generation depends on the process"


_DATE = re.compile(r"\d{4}-\d{2}-\d{2}|\d{1,2}:\d{2}:\d{2}|__DATE__|__TIME__|__TIMESTAMP__"
                   r"|\b(Jan|Feb|Mar|Apr|May|Jun|Jul|Aug|Sep|Oct|Nov|Dec)[a-z]* +\d{1,2},? "
                   r"+\d{4}")


def test_no_host_paths_or_dates(gen, small_spec_path):
    """No absolute paths (spec folder, output folder, home, checkout, cwd), no dates."""
    needles = {str(small_spec_path.parent), str(gen.folder), str(gen.folder.parent),
               str(ROOT), os.getcwd(), "/tmp/", "/home/", "/Users/", "C:\\"}
    home = str(Path.home())
    if len(home) > 1:
        needles.add(home)
    year = time.gmtime().tm_year
    years = re.compile(rf"(?<![\d.]){year - 1}(?![\d])|(?<![\d.]){year}(?![\d])")
    for rel, data in gen.files.items():
        text = data.decode("utf-8")  # all text, all UTF-8
        for n in needles:
            assert n not in text, f"{rel} contains the host path {n!r}"
        m = _DATE.search(text)
        assert m is None, f"{rel} contains a date or time: {m.group(0)!r}"
        m = years.search(text)
        assert m is None, f"{rel} contains a year: {text[max(0, m.start() - 30):m.end() + 30]!r}"


def _reject_constant(token):
    raise ValueError(f"manifest.json holds {token}, which is not JSON")


def test_manifest_is_sorted_json_with_relative_paths(gen):
    text = gen.files["manifest.json"].decode()
    doc = json.loads(text, parse_constant=_reject_constant)
    assert text == json.dumps(doc, sort_keys=True, indent=2) + "\n", "not sorted/canonical"

    def walk(node, where="$"):
        if isinstance(node, dict):
            assert list(node) == sorted(node), f"keys of {where} not sorted"
            for k, v in node.items():
                yield from walk(v, f"{where}.{k}")
        elif isinstance(node, list):
            for i, v in enumerate(node):
                yield from walk(v, f"{where}[{i}]")
        else:
            yield where, node

    for where, v in walk(doc):
        if isinstance(v, str):
            assert not os.path.isabs(v) and "\\" not in v and not re.match(r"^[A-Za-z]:", v), \
                f"{where} = {v!r} is an absolute path"
            assert ".." not in Path(v).parts, f"{where} = {v!r} leaves the folder"
    assert doc["files"] == sorted(gen.files)
    # flat, except the example/ subfolder (relative POSIX paths)
    assert all("/" not in f or (f.startswith("example/") and f.count("/") == 1)
               for f in doc["files"])
    assert doc["spec"] == {"name": gen.name, "file": Path(gen.spec.path).name,
                           "sha256": gen.spec.sha256}
    assert doc["casadi_version"] == ca.__version__
    header = gen.files[f"{gen.name}.h"].decode()
    for entry, ab in zip(doc["agents"], gen.design.agents):
        assert entry["name"] == ab.agent.name
        assert entry["delta"] == gen.deltas[ab.agent.name].value
        assert entry["step_function"] == f"{gen.name}_{ab.agent.name}_step"
        macro = f"{gen.name}_{ab.agent.name}".upper()
        for key, value in (("N", entry["n"]), ("M", entry["m"]), ("NBAR", entry["nbar"]),
                           ("P", len(entry["terms"])), ("OWN_OFFSET", entry["own_offset"])):
            assert re.search(rf"#define {macro}_{key} {value}\b", header), (macro, key)
        assert len(entry["xbar_map"]) == entry["nbar"]


# ---------------------------------------------------------------------------- building


@pytest.mark.parametrize("cc_name", COMPILERS)
def test_compiles_with_warnings_as_errors(gen, cc_name, objects, tmp_path):
    """Hand-written and templated files with the strict flags, CasADi's with the Makefile's
    CASADI_FLAGS (both + -Werror); any diagnostic at all fails (cbuild.run)."""
    objs = objects(gen, cc_name)
    assert set(objs) == {p.name for r in ("controller", "sim")
                         for p in cbuild.generated_sources(gen.folder, gen.name)[r]}
    # the strict set really was compiled with the strict flags: -O0 and -O3 too
    cc = cbuild.require_compiler(cc_name)
    strict = [gen.folder / f for f in (f"{gen.name}.c", f"{gen.name}_team.c", "tfcbf_step.c",
                                       "tfcbf_qp.c", "tfcbf_status.c")]
    for opt in ("-O0", "-O3"):
        cbuild.compile_generated(gen.folder, gen.name, tmp_path / opt, cc=cc,
                                 sources=strict, opt=opt)


@pytest.mark.parametrize("cc_name", COMPILERS)
def test_headers_are_self_contained_and_guarded(paper, paper04, small, cc_name, tmp_path):
    """Each header compiles on its own and included twice; every header of three
    controllers compiles in one translation unit (no macro or declaration clashes)."""
    cc = cbuild.require_compiler(cc_name)
    gens = [paper, paper04, small]
    units = []
    for g in gens:
        for h in sorted(f for f in g.files if f.endswith(".h")):
            units.append((g, f"{g.name}-{h}", f'#include "{h}"\n#include "{h}"\n'))
    every = "".join(f'#include "{h}"\n' for g in gens for h in sorted(g.files)
                    if h.endswith(".h"))
    units.append((paper, "all", every))
    for g, tag, text in units:
        src = tmp_path / f"{tag}.c"
        src.write_text(text + "int tfcbf_test_unit(void);\n"
                              "int tfcbf_test_unit(void) { return 0; }\n")
        includes = [f"-I{x.folder}" for x in ([g] if tag != "all" else gens)]
        cbuild.run([cc, *cbuild.STRICT_FLAGS, *includes, "-c", src, "-o", src.with_suffix(".o")])


@pytest.mark.parametrize("cc_name", COMPILERS)
def test_make_builds_the_folder(gen, cc_name, tmp_path):
    cc = cbuild.require_compiler(cc_name)
    make = cbuild.find_tool("make")
    work = tmp_path / gen.name
    shutil.copytree(gen.folder, work)
    proc = cbuild.run([make, "-C", work, f"CC={cc}", "CFLAGS=-O2 -Werror", "all", "sim"])
    assert "warning" not in proc.stdout.lower()
    for lib in (f"lib{gen.name}.a", f"lib{gen.name}_sim.a"):
        assert (work / lib).is_file(), lib
    # the firmware library holds exactly the controller objects
    ar = subprocess.run([cbuild.find_tool("ar"), "t", work / f"lib{gen.name}.a"],
                        capture_output=True, text=True, check=True).stdout.split()
    assert sorted(ar) == sorted(p.with_suffix(".o").name for p in
                                cbuild.generated_sources(work, gen.name)["controller"])


@pytest.mark.parametrize("cc_name", COMPILERS)
def test_cmake_builds_the_folder(paper, cc_name, tmp_path):
    cc = cbuild.require_compiler(cc_name)
    cmake = cbuild.find_tool("cmake")
    build = tmp_path / "build"
    cbuild.run([cmake, "-S", paper.folder, "-B", build, f"-DCMAKE_C_COMPILER={cc}",
                "-DCMAKE_C_FLAGS=-Werror", "-DCMAKE_EXPORT_COMPILE_COMMANDS=ON",
                "-DCMAKE_BUILD_TYPE=Release"], quiet=False)
    proc = cbuild.run([cmake, "--build", build], quiet=False)
    assert "warning" not in (proc.stdout + proc.stderr).lower(), proc.stdout + proc.stderr
    for lib in (f"lib{paper.name}_controller.a", f"lib{paper.name}_sim.a"):
        assert (build / lib).is_file(), lib
    commands = json.loads((build / "compile_commands.json").read_text())
    assert len(commands) == 7
    for c in commands:
        # ISO C99, not gnu99: gnu modes allow FMA contraction (tfcbf_qp.h)
        assert "-std=c99" in c["command"] and "gnu" not in c["command"], c["command"]
        strict = not c["file"].endswith(("_fns.c", "_plant.c"))
        assert ("-Wconversion" in c["command"]) == strict, c["command"]
    assert not list(paper.folder.glob("CMakeCache.txt")), "an out-of-tree build stays out"


# ----------------------------------------------------------------------------- symbols


def _controller_objects(g: Gen, objs: dict[str, Path]) -> list[Path]:
    return [objs[p.name] for p in cbuild.generated_sources(g.folder, g.name)["controller"]]


@pytest.mark.parametrize("cc_name", COMPILERS)
def test_controller_needs_no_allocation_stdio_or_exit(gen, cc_name, objects):
    objs = _controller_objects(gen, objects(gen, cc_name))
    defined = {s for o in objs for _, s in cbuild.defined_symbols(o)}
    for obj in objs:
        undefined = set(cbuild.undefined_symbols(obj))
        assert not undefined & FORBIDDEN, f"{obj.name} links {sorted(undefined & FORBIDDEN)}"
        outside = undefined - defined - ALLOWED_EXTERNAL
        assert not outside, f"{obj.name} needs {sorted(outside)} from outside libm"


@pytest.mark.parametrize("cc_name", COMPILERS)
def test_every_global_symbol_carries_a_prefix(gen, cc_name, objects):
    """Controller and simulator objects: ``<name>_`` or ``tfcbf_``, nothing else.  CasADi
    needs no exception: it prefixes its helpers (casadi_fmin, casadi_sq, ...) with the file's
    base name, ``<name>_fns_`` / ``<name>_plant_``."""
    objs = objects(gen, cc_name)
    runtime = {f"{Path(f).stem}.c" for f in codegen.RUNTIME_FILES if f.endswith(".c")}
    for src, obj in objs.items():
        symbols = cbuild.defined_symbols(obj)
        assert symbols, f"{obj.name} defines nothing?"
        allowed = ("tfcbf_",) if src in runtime else (f"{gen.name}_",)
        bad = [s for _, s in symbols if not s.startswith(allowed)]
        assert not bad, f"{src}: unprefixed global symbols {bad}"
    agent_symbols = {s for _, s in cbuild.defined_symbols(objs[f"{gen.name}.c"])}
    expected = {f"{gen.name}_{ab.agent.name}_{what}" for ab in gen.design.agents
                for what in ("step", "config")}
    assert agent_symbols == expected


def test_no_mutable_global_state(gen, tmp_path):
    """Built as firmware builds it (no PIC), the controller objects have no writable data:
    every table is const and every work array lives on the stack."""
    cc = cbuild.require_compiler("gcc")
    srcs = cbuild.generated_sources(gen.folder, gen.name)["controller"]
    objs = cbuild.compile_generated(gen.folder, gen.name, tmp_path, cc=cc, sources=srcs,
                                    extra=["-fno-pic", "-fno-pie"])
    for obj in objs.values():
        writable = [(t, s) for t, s in cbuild.defined_symbols(obj, external_only=False)
                    if t in "bBcCdDgGsS"]
        assert not writable, f"{obj.name} has writable data: {writable}"


# ---------------------------------------------------------------- two controllers, one binary


def _c_array(values) -> str:
    return "{" + ", ".join(repr(float(v)) for v in values) + "}"


def _step_cases(g: Gen, rng: np.random.Generator, k: int = 6):
    """Per agent: ``k`` (xbar, t) pairs, some at and after deactivation times."""
    out = {}
    for ab in g.design.agents:
        xs = rng.uniform(-4.0, 4.0, size=(k, ab.nbar))
        s_last = max(d.term.deactivation for d in ab.terms)
        ts = list(rng.uniform(0.0, s_last, size=k - 2)) + [s_last, g.spec.horizon]
        out[ab.agent.name] = (xs, ts)
    return out


def _two_controller_main(gens: list[Gen], cases) -> str:
    lines = ["#include <stdio.h>", ""]
    for g in gens:
        lines += [f"#ifdef WITH_{g.name.upper()}", f'#include "{g.name}.h"',
                  f'#include "{g.name}_team.h"', "#endif"]
    lines += ["", "static void show(const char *who, int k, int st, int m, const double *u,",
              "                 double eps, double H)", "{", "    int i;",
              '    printf("%s %d %d", who, k, st);',
              '    for (i = 0; i < m; ++i) printf(" %a", u[i]);',
              '    printf(" %a %a\\n", eps, H);', "}", "",
              "int main(void)", "{", "    int k, i;", "    double u[64], eps, H, xdot[256];",
              "    double u0[256] = {0.0};", "    (void)k; (void)i; (void)u; (void)eps;",
              "    (void)H; (void)xdot; (void)u0;"]
    for g in gens:
        lines.append(f"#ifdef WITH_{g.name.upper()}")
        for ab in g.design.agents:
            prefix = f"{g.name}_{ab.agent.name}"
            xs, ts = cases[g.name][ab.agent.name]
            lines += ["    {",
                      f"        static const double xs[{len(ts)}][{ab.nbar}] = {{"
                      + ", ".join(_c_array(x) for x in xs) + "};",
                      f"        static const double ts[{len(ts)}] = {_c_array(ts)};",
                      f"        for (k = 0; k < {len(ts)}; ++k) {{",
                      f"            int st = {prefix}_step(xs[k], ts[k], u, &eps, &H);",
                      f'            show("{prefix}", k, st, {prefix.upper()}_M, u, eps, H);',
                      "        }", "    }"]
        lines += [f"    if ({g.name}_team.plant({g.name}_team.x0, u0, xdot) != 0) return 1;",
                  f'    printf("{g.name}_team %s", {g.name}_team.name);',
                  f'    for (i = 0; i < {g.name}_team.nx; ++i) printf(" %a", xdot[i]);',
                  '    printf("\\n");', "#endif"]
    lines += ["    return 0;", "}", ""]
    return "\n".join(lines)


@pytest.mark.parametrize("cc_name", COMPILERS)
def test_two_controllers_link_into_one_binary(paper, paper04, small, cc_name, objects, tmp_path):
    """paper_example and paper_example_04 (same agent names r1..r3) and small_team, with one
    copy of the runtime, in one executable: no duplicate symbols, and each controller gives
    the numbers it gives alone (compared as hex floats, i.e. bit for bit)."""
    gens = [paper, paper04, small]
    for rel in codegen.RUNTIME_FILES:  # the runtime is the same in every folder
        assert paper.files[rel] == paper04.files[rel] == small.files[rel]
    cc = cbuild.require_compiler(cc_name)
    objs = {g.name: objects(g, cc_name) for g in gens}
    runtime = [objs[paper.name][f] for f in ("tfcbf_step.c", "tfcbf_qp.c", "tfcbf_status.c")]
    main_c = tmp_path / "two.c"
    main_c.write_text(_two_controller_main(gens, {g.name: _step_cases(g, np.random.default_rng(7))
                                                  for g in gens}))
    includes = [f"-I{g.folder}" for g in gens]

    def program(members: list[Gen]) -> list[str]:
        tag = "-".join(g.name for g in members)
        obj = tmp_path / f"main-{tag}.o"
        cbuild.run([cc, *cbuild.STRICT_FLAGS, "-O2", *includes,
                    *[f"-DWITH_{g.name.upper()}" for g in members], "-c", main_c, "-o", obj])
        own = [objs[g.name][f"{g.name}{suffix}.c"] for g in members
               for suffix in ("", "_fns", "_team", "_plant")]
        exe = tmp_path / f"prog-{tag}"
        cbuild.run([cc, "-o", exe, obj, *own, *runtime, "-lm"])
        return subprocess.run([exe], capture_output=True, text=True, check=True).stdout.splitlines()

    together = program(gens)
    alone = [line for g in gens for line in program([g])]
    assert together == alone
    assert len(together) == sum(6 * len(g.design.agents) + 1 for g in gens)
    statuses = {int(line.split()[2]) for line in together if "_team " not in line}
    assert statuses == {0, 1}, "cases cover active and inactive controllers"


# ------------------------------------------------------------- CasADi functions round trip


def _functions(g: Gen) -> list[tuple[ca.Function, str]]:
    fns = []
    for ab in g.design.agents:
        prefix = f"{g.name}_{ab.agent.name}"
        fns.append((ab.function, "barrier"))
        fns.append((dynamics_function(ab.agent.model, f"{prefix}_dyn"), "dyn"))
    fns.append((plant_function(g.spec), "plant"))
    return fns


def _random_inputs(fn: ca.Function, kind: str, horizon: float, rng) -> list[np.ndarray]:
    args = []
    for i in range(fn.n_in()):
        name, n = fn.name_in(i), fn.size1_in(i) * fn.size2_in(i)
        if kind == "barrier" and name == "t":
            v = rng.uniform(0.0, horizon, n)
        elif kind == "barrier" and name == "mask":
            v = rng.integers(0, 2, n).astype(float)
            v[rng.integers(0, n)] = 1.0  # the step calls it with at least one active term
        elif name == "u":
            v = rng.uniform(-50.0, 50.0, n)
        else:
            v = rng.uniform(-5.0, 5.0, n)
        args.append(v)
    return args


def test_casadi_functions_round_trip(gen, tmp_path):
    """Each generated function, compiled into a shared library and loaded back with
    casadi.external, equals the symbolic one (bit for bit in practice; asserted to 1e-14).
    casadi.external reads casadi_int as CasADi's own (long long); the folder's int build is
    what the ctypes step tests below load."""
    cc = cbuild.require_compiler("gcc")
    lib = tmp_path / f"lib{gen.name}_fns.so"
    cbuild.run([cc, *cbuild.CASADI_FLAGS, "-O2", "-fPIC", "-shared", "-Dcasadi_int=long long",
                f"-I{gen.folder}", gen.folder / f"{gen.name}_fns.c",
                gen.folder / f"{gen.name}_plant.c", gen.folder / "tfcbf_status.c", "-o", lib,
                "-lm"])  # tfcbf_status.c: the runtime guard the functions point at
    rng = np.random.default_rng(20240)
    names = []
    for fn, kind in _functions(gen):
        ext = ca.external(fn.name(), str(lib))
        names.append(fn.name())
        assert (ext.n_in(), ext.n_out()) == (fn.n_in(), fn.n_out())
        for i in range(fn.n_out()):
            assert ext.sparsity_out(i) == fn.sparsity_out(i), (fn.name(), i)
        for _ in range(40):
            args = _random_inputs(fn, kind, gen.spec.horizon, rng)
            for i, (a, b) in enumerate(zip(fn(*args) if fn.n_out() > 1 else [fn(*args)],
                                           ext(*args) if fn.n_out() > 1 else [ext(*args)])):
                a = np.asarray(a, dtype=float)
                b = np.asarray(b, dtype=float)
                assert np.all(np.isfinite(a)), (fn.name(), i)
                err = np.max(np.abs(a - b) / np.maximum(1.0, np.abs(a)))
                assert err <= 1e-14, f"{fn.name()} output {fn.name_out(i)}: {err:.3e}"
    assert len(names) == 2 * len(gen.design.agents) + 1


# ----------------------------------------------------------------- C step == Python step


class _StepLib:
    """A generated folder's controller as a shared library, called through ctypes."""

    def __init__(self, g: Gen, cc: str, out: Path):
        objs = cbuild.compile_generated(g.folder, g.name, out,
                                        cc=cc, sources=cbuild.generated_sources(
                                            g.folder, g.name)["controller"], extra=["-fPIC"])
        path = out / f"lib{g.name}.so"
        cbuild.run([cc, "-shared", "-o", path, *objs.values(), "-lm"])
        self.lib = ctypes.CDLL(str(path))
        self.g = g
        dp = ctypes.POINTER(ctypes.c_double)
        self.fns = {}
        for ab in g.design.agents:
            f = getattr(self.lib, f"{g.name}_{ab.agent.name}_step")
            f.argtypes = [dp, ctypes.c_double, dp, dp, dp]
            f.restype = ctypes.c_int
            self.fns[ab.agent.name] = f
        self.lib.tfcbf_status_message.restype = ctypes.c_char_p
        self.lib.tfcbf_status_message.argtypes = [ctypes.c_int]

    def step(self, agent: str, xbar, t: float, m: int):
        x = (ctypes.c_double * len(xbar))(*xbar)
        u = (ctypes.c_double * m)(*([-7.0] * m))
        eps, H = ctypes.c_double(-7.0), ctypes.c_double(-7.0)
        st = self.fns[agent](x, t, u, ctypes.byref(eps), ctypes.byref(H))
        return st, np.array(u[:]), eps.value, H.value


@pytest.fixture(scope="session")
def step_libs(tmp_path_factory):
    cache = {}

    def get(g: Gen, cc_name: str) -> _StepLib:
        key = (g.name, cc_name)
        if key not in cache:
            cc = cbuild.require_compiler(cc_name)
            cache[key] = _StepLib(g, cc, tmp_path_factory.mktemp(f"so-{g.name}-{cc_name}"))
        return cache[key]

    return get


def _times(ab, horizon: float, rng, n: int) -> list[float]:
    """Random times, plus every deactivation instant and the double just after it."""
    ts = list(rng.uniform(0.0, horizon, n)) + [0.0]
    for d in ab.terms:
        s = d.term.deactivation
        ts += [s, math.nextafter(s, math.inf), math.nextafter(s, -math.inf)]
    return ts


def _same(a, b) -> bool:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.shape != b.shape:
        return False
    close = np.abs(a - b) <= 1e-14 * np.maximum(1.0, np.abs(a))
    return bool(np.all((a == b) | close))


@pytest.mark.parametrize("cc_name", COMPILERS)
def test_c_step_equals_python_step(gen, cc_name, step_libs):
    """Every agent, random states and times (and the deactivation instants): status, u,
    eps and H from C equal Controller.step (tiny QP) bit for bit, or to 1e-14."""
    lib = step_libs(gen, cc_name)
    rng = np.random.default_rng(11)
    low, high = np.array(gen.spec.analysis.domain_lower), np.array(gen.spec.analysis.domain_upper)
    counts = {0: 0, 1: 0}
    bitwise = total = 0
    for ab in gen.design.agents:
        name, m = ab.agent.name, ab.agent.model.m
        ctrl = Controller(ab, gen.deltas[name].value, "tiny")
        for t in _times(ab, gen.spec.horizon, rng, 60):
            xbar = rng.uniform(-1.0, 1.0, ab.nbar) * 1.2 * max(np.max(np.abs(low)),
                                                                np.max(np.abs(high)))
            py = ctrl.step(xbar, t)
            st, u, eps, H = lib.step(name, xbar.tolist(), t, m)
            where = f"{gen.name}.{name} at t = {t!r}"
            assert st == py.status, where
            counts[st] += 1
            assert _same(py.u, u), f"{where}: u {py.u} vs {u}"
            assert _same(py.eps, eps), f"{where}: eps {py.eps!r} vs {eps!r}"
            assert (math.isinf(H) and H == py.H) or _same(py.H, H), f"{where}: H {py.H!r} vs {H!r}"
            total += 1
            bitwise += bool(np.array_equal(py.u, u) and py.eps == eps and py.H == H)
    assert counts[0] > 100
    if gen.name == "small_team":  # horizon beyond the last deactivation
        assert counts[1] > 0
    # the double build is documented to agree bit for bit (tfcbf_qp.h); allow no drift
    assert bitwise == total, f"{total - bitwise} of {total} steps agree only to 1e-14"


def test_c_step_inactive_after_every_deactivation(small, step_libs):
    """t beyond every term's deactivation time: status 1 (TFCBF_INACTIVE), H = +inf,
    u = 0, eps = 0, on both sides."""
    lib = step_libs(small, "gcc")
    rng = np.random.default_rng(3)
    assert small.spec.horizon > max(d.term.deactivation for ab in small.design.agents
                                    for d in ab.terms)
    for ab in small.design.agents:
        name, m = ab.agent.name, ab.agent.model.m
        ctrl = Controller(ab, small.deltas[name].value, "tiny")
        s_last = max(d.term.deactivation for d in ab.terms)
        for t in [math.nextafter(s_last, math.inf), *rng.uniform(s_last, small.spec.horizon, 5),
                  small.spec.horizon, 1e9]:
            xbar = rng.uniform(-3.0, 3.0, ab.nbar)
            py = ctrl.step(xbar, t)
            st, u, eps, H = lib.step(name, xbar.tolist(), t, m)
            assert py.status == st == 1
            assert H == py.H == math.inf
            assert eps == py.eps == 0.0
            assert np.array_equal(u, np.zeros(m)) and np.array_equal(py.u, np.zeros(m))
    assert lib.lib.tfcbf_status_message(1) == b"ok, no barrier term active"


def test_c_step_reports_errors_as_status_codes(paper, step_libs):
    """NULL pointers and non-finite states give negative statuses, never a crash."""
    lib = step_libs(paper, "gcc")
    f = lib.fns["r1"]
    x = (ctypes.c_double * 9)(*([0.5] * 9))
    u = (ctypes.c_double * 3)()
    eps, H = ctypes.c_double(), ctypes.c_double()
    assert f(None, 1.0, u, ctypes.byref(eps), ctypes.byref(H)) == -1
    assert f(x, 1.0, None, ctypes.byref(eps), ctypes.byref(H)) == -1
    assert f(x, 1.0, u, None, ctypes.byref(H)) == -1
    assert f(x, 1.0, u, ctypes.byref(eps), None) == -1
    x[0] = math.nan
    st = f(x, 1.0, u, ctypes.byref(eps), ctypes.byref(H))
    assert st < 0, st
    assert lib.lib.tfcbf_status_message(st).decode() == "non-finite input"


# ------------------------------------------------------------ generate: --check and errors


def _cli(*args: str, cwd: Path | None = None, script: bool = False) -> subprocess.Popen:
    if script and not CONSOLE_SCRIPT.is_file():
        pytest.fail(f"the console script {CONSOLE_SCRIPT} is missing: pip install -e .")
    argv = [str(CONSOLE_SCRIPT)] if script else list(PYTHON_CLI)
    return subprocess.Popen(argv + list(args), cwd=cwd or ROOT, env=cbuild.tfcbf_env(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _finish(proc: subprocess.Popen) -> subprocess.CompletedProcess:
    out, err = proc.communicate(timeout=300)
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


def test_checked_in_folders_are_up_to_date():
    """The CI regeneration check: ``tfcbf-gen generate specs/X.toml -o generated/X --check``
    exits 0 for every checked-in folder."""
    names = sorted(p.stem for p in SPECS.glob("*.toml"))
    assert {"paper_example", "paper_example_04"} <= set(names)
    procs = {n: _cli("generate", f"specs/{n}.toml", "-o", f"generated/{n}", "--check",
                     script=True) for n in names}
    for n, p in procs.items():
        r = _finish(p)
        assert r.returncode == 0, (f"generated/{n} is stale (exit {r.returncode}); run "
                                   f"`tfcbf-gen generate specs/{n}.toml`:\n{r.stdout}{r.stderr}")
        assert "up to date" in r.stderr
    assert sorted(p.name for p in (ROOT / "generated").iterdir() if p.is_dir()) == names


@pytest.fixture(scope="session")
def fresh_paper_folder(tmp_path_factory) -> Path:
    """``tfcbf-gen generate specs/paper_example.toml -o DIR``, with the spec's own deltas."""
    out = tmp_path_factory.mktemp("fresh") / "paper_example"
    r = _finish(_cli("generate", "specs/paper_example.toml", "-o", str(out)))
    assert r.returncode == 0, r.stderr
    return out


def _main(capsys, *args: str) -> tuple[int, str, str]:
    rc = cli.main(list(args))
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


@pytest.mark.parametrize("change", ["modified", "extra", "missing"])
def test_check_fails_with_a_diff_on_a_changed_copy(change, fresh_paper_folder, tmp_path,
                                                   capsys, monkeypatch):
    copy = tmp_path / "paper_example"
    shutil.copytree(fresh_paper_folder, copy)
    monkeypatch.chdir(ROOT)
    spec = "specs/paper_example.toml"
    rc, out, err = _main(capsys, "generate", spec, "-o", str(copy), "--check")
    assert (rc, out) == (0, ""), err
    if change == "modified":
        path = copy / "paper_example.c"
        lines = path.read_text().splitlines(keepends=True)
        i = next(i for i, line in enumerate(lines) if line.startswith("    .delta = "))
        fresh, lines[i] = lines[i], "    .delta = TFCBF_R(9.5),\n"
        path.write_text("".join(lines))
        expect = ["--- paper_example/paper_example.c (on disk)",
                  "+++ paper_example/paper_example.c (fresh)",
                  "-    .delta = TFCBF_R(9.5),", "+" + fresh.rstrip("\n")]
    elif change == "extra":
        (copy / "notes.txt").write_text("local notes\n")
        expect = ["not generated (extra file): notes.txt"]
    else:
        (copy / "tfcbf_qp.c").unlink()
        expect = ["missing: tfcbf_qp.c"]
    before = _snapshot(copy)
    rc, out, err = _main(capsys, "generate", spec, "-o", str(copy), "--check")
    assert rc == 1
    for line in expect:
        assert line in out.splitlines(), f"{line!r} not in the diff:\n{out}"
    assert f"tfcbf-gen generate {spec} -o {copy}" in err, err
    assert "Traceback" not in out + err
    assert _snapshot(copy) == before, "--check must not write"


def _boom_template(monkeypatch, at: str):
    real = codegen._template

    def template(name):
        if name == at:
            raise RuntimeError(f"simulated failure while rendering {name}")
        return real(name)

    monkeypatch.setattr(codegen, "_template", template)


def test_failed_generation_leaves_the_folder_untouched(small, small_spec_path, tmp_path,
                                                       capsys, monkeypatch):
    """A template that fails mid-way (after the CasADi and controller files are rendered):
    the existing folder keeps its bytes, nothing is left beside it, no traceback."""
    out = tmp_path / "small_team"
    shutil.copytree(small.folder, out)
    (out / "small_team.c").write_text("/* the user's previous version */\n")
    before = _snapshot(out)
    _boom_template(monkeypatch, "CMakeLists.txt.in")
    rc, stdout, err = _main(capsys, "generate", str(small_spec_path), "-o", str(out))
    assert rc == 3, err
    assert "simulated failure" in err and "Traceback" not in err
    assert _snapshot(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["small_team"]


def test_failed_write_leaves_the_folder_untouched(small, small_spec_path, tmp_path, capsys,
                                                  monkeypatch):
    """The disk fills up after a few files: exit 4 (environment) with the reason, old folder intact, the
    half-written new one removed."""
    out = tmp_path / "small_team"
    shutil.copytree(small.folder, out)
    (out / "small_team.c").write_text("/* stale */\n")  # ours, but stale
    before = _snapshot(out)
    real = folders.create_exclusive
    calls = []

    def create_exclusive(path):
        calls.append(path.name)
        if len(calls) == 5:
            raise OSError(28, "No space left on device")
        return real(path)

    monkeypatch.setattr(folders, "create_exclusive", create_exclusive)
    rc, stdout, err = _main(capsys, "generate", str(small_spec_path), "-o", str(out))
    assert rc == 4, err
    assert "No space left on device" in err and "Traceback" not in err
    assert len(calls) == 5
    assert _snapshot(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["small_team"]


def test_generate_overwrites_a_previous_folder_exactly(small, small_spec_path, tmp_path, capsys):
    """A successful generation replaces the folder: files an earlier generation wrote and
    this one does not disappear (a file of the user's makes it refuse: test_hardening_folders)."""
    out = tmp_path / "small_team"
    shutil.copytree(small.folder, out)
    (out / "stale.o").write_bytes(b"\0")
    doc = json.loads((out / "manifest.json").read_text())
    doc["files"].append("stale.o")  # as if an earlier version of the tool had written it
    (out / "manifest.json").write_text(json.dumps(doc))
    (out / "small_team.c").write_text("old\n")
    rc, _, err = _main(capsys, "generate", str(small_spec_path), "-o", str(out))
    assert rc == 0, err
    assert _snapshot(out) == small.files
    assert sorted(p.name for p in tmp_path.iterdir()) == ["small_team"]


def test_output_that_is_a_file_is_a_clean_error(small_spec_path, tmp_path):
    """``-o FILE`` (with and without --check) and ``-o FILE/sub``: exit 2, one line on
    stderr naming the problem, no traceback, the file untouched."""
    target = tmp_path / "not_a_folder"
    target.write_text("precious\n")
    procs = {"write": _cli("generate", str(small_spec_path), "-o", str(target)),
             "check": _cli("generate", str(small_spec_path), "-o", str(target), "--check"),
             "below": _cli("generate", str(small_spec_path), "-o", str(target / "sub"))}
    for key, p in procs.items():
        r = _finish(p)
        assert r.returncode == 2, f"{key}: exit {r.returncode}\n{r.stdout}{r.stderr}"
        assert "Traceback" not in r.stderr and "internal error" not in r.stderr, r.stderr
        # named after the output (README "Exit codes"), the spec only when it says which
        named = f"{target / 'sub'}: error: " if key == "below" else f"{small_spec_path}: error: "
        assert r.stderr.startswith(named), r.stderr
        assert str(target) in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
        assert r.stdout == ""
    assert target.read_text() == "precious\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["not_a_folder"]


def test_equal_constant_arrays_are_defined_once_and_each_config_gets_its_own_values(gen):
    """An agent's weights, bounds and deactivation times equal to an earlier agent's are not
    repeated (flash on a team of like robots): no two arrays of one kind with the same
    initialiser, and each config points at an array holding its own agent's values."""
    text = gen.files[f"{gen.name}.c"].decode()
    defs = dict(re.findall(r"^static const tfcbf_real (\w+)\[\d+\] = \{(.*)\};$", text, re.M))
    for kind in ("input_weight", "u_min", "u_max", "deactivation"):
        mine = [v for k, v in defs.items() if k.endswith(f"_{kind}")]
        assert len(set(mine)) == len(mine), f"two {kind} arrays with the same values"
    shared = 0
    for b in gen.design.agents:
        a, prefix = b.agent, f"{gen.name}_{b.agent.name}"
        config = re.search(rf"^const tfcbf_agent_config {prefix}_config = \{{(.*?)^\}};",
                           text, re.M | re.S).group(1)
        want = {"input_weight": a.input_weight, "u_min": a.u_min, "u_max": a.u_max,
                "deactivation": [d.term.deactivation for d in b.terms]}
        for kind, values in want.items():
            ref = re.search(rf"\.{kind} = (\w+),", config).group(1)
            assert defs[ref] == codegen._reals(values), (prefix, kind, ref)
            shared += ref != f"{prefix}_{kind}"
        deact = re.search(r"\.deactivation = (\w+),", config).group(1)
        assert f"tfcbf_mask({b.p}, {deact}, t, mask)" in text  # Step C reads the same array
    assert shared > 0  # both specs have agents with equal bounds


def test_the_generator_refuses_weights_or_a_box_the_qp_would_reject():
    """The generated step trusts its weights and box (tfcbf_qp_solve_row), so the generator
    checks them, in double and rounded to float: a Spec built in code (no parser) with a
    zero weight, a weight that is 0 in float, or an empty box is refused."""
    import dataclasses

    from tfcbf_gen.errors import SpecError

    a = load_spec(SPECS / "paper_example.toml").agents[0]
    codegen.check_qp_data(a)  # as the parser leaves it: accepted
    bad = [dataclasses.replace(a, tuning=dataclasses.replace(a.tuning, input_weight=0.0)),
           dataclasses.replace(a, tuning=dataclasses.replace(a.tuning, slack_weight=1e-50)),
           dataclasses.replace(a, u_min=(-1.0, 2.0, -1.0), u_max=(1.0, 1.0, 1.0))]
    for agent, real in zip(bad, ("double", "float", "double")):
        with pytest.raises(SpecError, match=f"fail the QP's check in {real}"):
            codegen.check_qp_data(agent)


def test_generate_checks_the_qp_data_before_running_the_closed_loop(tmp_path):
    """tfcbf_gen.generate on a design built in code with a zero input weight: the located
    SpecError of the QP data check, not a ZeroDivisionError of the Python closed loop that
    records the example's inputs (it ran first)."""
    import dataclasses

    from tfcbf_gen.errors import SpecError

    spec = load_spec(SPECS / "paper_example.toml")
    a = spec.agents[0]
    bad = dataclasses.replace(spec, agents=(dataclasses.replace(
        a, tuning=dataclasses.replace(a.tuning, input_weight=0.0)),) + spec.agents[1:])
    design = api.build(bad, policy="fixed")
    with pytest.raises(SpecError, match="fail the QP's check in double"):
        api.generate(design, tmp_path / "g", delta={n.name: 0.5 for n in spec.agents})
    assert not (tmp_path / "g").exists()
