#!/usr/bin/env python3
"""A generated folder's controllers (the paper example's by default) on an emulated
Cortex-M4F (QEMU mps2-an386), float and double: instructions per step, stack, flash and RAM
per controller.

    python3 benchmarks/bench_m4.py [--spec NAME] [--json out.json] [--build DIR] [--accuracy]

* folder (--spec NAME, default paper_example): the checked-in generated/NAME, its points from
  the closed loop of the spec it was generated from (specs/<manifest spec.file>; a spec that
  no longer matches the manifest's sha256 is reported on stderr).  A folder with [safety]
  rows is built with its multi-row QP and tfcbf_safety.c (tests/m4run.py), as its Makefile;
  the step's API, and so the measurement program, is the same.
* instructions: tests/c/m4_points.c built with -DM4_MEASURE runs each agent's step on 61
  points of the Python closed loop (t = 0 and every steps/60-th period) under `qemu-system-arm -icount
  shift=0`, where SysTick advances once per fixed number of executed instructions; the
  program calibrates the ratio on a loop of known length.  QEMU is not cycle accurate:
  these are instructions, not cycles.
* stack: the high-water mark of the step calls (stack painted before them), and the step's
  own frame from -fstack-usage;
* flash / RAM: arm-none-eabi-size of a program that calls one agent's step (or all of them:
  "all three" for the paper example) minus the same program without the call, -O2
  -ffunction-sections -fdata-sections -Wl,--gc-sections (libm functions included).
* targets: the paper example's (r1 <= 3,000 instructions, stack <= 400 B, all three <= 16 KB
  of flash); for another folder, every agent's float mean against twice the paper example's
  r1 float mean measured in the same run (the float measurement of generated/paper_example
  again: a ratio of the same emulator and compiler), with its worst stack and total flash.

* accuracy (--accuracy): the same points through the step built for the host and the M4
  in double and float (tests/c/m4_points.c without -DM4_MEASURE): per build against the
  host double, the largest |du| over the agent's input scale (max |u| of its points, at
  least 1), the largest relative |dH| and the calls bit-identical in u, eps and H; and the
  C harness's float32 closed loop against its double one: robustness and min H per agent,
  and the largest |du|.  These are the "observed" figures of the README's firmware
  section; tests/test_firmware_m4.py asserts the tolerances.

Needs arm-none-eabi-gcc, newlib and qemu-system-arm (on PATH, or its path in $QEMU).
Prints one table (two with --accuracy).  The JSON of the default folder has the keys it
always had; another folder's adds "spec" and "reference" (the paper example's r1 float mean
and each agent's float mean over it).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
for p in (ROOT, ROOT / "tests"):
    if str(p) not in sys.path:
        sys.path.insert(0, str(p))

import cbuild  # noqa: E402
import m4run  # noqa: E402
import numpy as np  # noqa: E402
from tfcbf_gen import api  # noqa: E402
from tfcbf_gen.harness.run import harness_dir  # noqa: E402
from tfcbf_gen.report.robustness import robustness  # noqa: E402
from tfcbf_gen.io.trajio import read_csv  # noqa: E402
from tfcbf_gen.codegen.firmware import M4_FLAGS, M4_LINK  # noqa: E402

GENERATED = ROOT / "generated"
DEFAULT = "paper_example"  # the folder the README's firmware table is of
REFERENCE = "r1"  # its agent the other folders' float steps are compared with
RATIO = 2.0  # the bound of that comparison: every agent's float mean <= RATIO x r1's
N_POINTS = 60  # points per agent: every steps/60-th period, and t = 0

CALL = """#include "{n}.h"
volatile tfcbf_real sink;
volatile tfcbf_real in = TFCBF_R(0.5);
int main(void)
{{
    tfcbf_real x[{nbar}], u[{m}], e, H;
    int i;
    for (i = 0; i < {nbar}; ++i) x[i] = in * (tfcbf_real)i;
{calls}    return 0;
}}
"""


def _size(elf: Path) -> tuple[int, int]:
    """(flash, RAM) = (text + data, data + bss) of an ELF."""
    out = cbuild.run([cbuild.find_tool("arm-none-eabi-size"), elf]).stdout.splitlines()[1]
    text, data, bss = (int(v) for v in out.split()[:3])
    return text + data, data + bss


def _link(build: Path, gen: Path, name: str, design, tag: str, agents: list[str],
          real: str) -> tuple[int, int]:
    calls = "".join(f"    sink = (tfcbf_real){name}_{a}_step(x, in, u, &e, &H) + u[0];\n"
                    for a in agents)
    src = build / f"size_{tag}_{real}.c"
    src.write_text(CALL.format(n=name, calls=calls, nbar=max(b.nbar for b in design.agents),
                               m=max(b.agent.model.m for b in design.agents)))
    elf = build / f"size_{tag}_{real}.elf"
    files = [gen / f for f in (f"{name}.c", f"{name}_fns.c", "tfcbf_step.c", "tfcbf_qp.c",
                               "tfcbf_status.c")] + m4run.controller_extras(gen)
    defs = ["-DTFCBF_REAL_FLOAT"] if real == "float" else []
    cbuild.run([cbuild.find_tool("arm-none-eabi-gcc"), "-O2", "-std=c99", "-ffp-contract=off",
                *M4_FLAGS, *defs, "-ffunction-sections", "-fdata-sections", f"-I{gen}",
                src, *files, gen / "example" / "startup_mps2_an386.c",
                "-T", gen / "example" / "mps2_an386.ld", *M4_LINK, "-o", elf, "-lm"])
    return _size(elf)


def _frames(build: Path, gen: Path, name: str, real: str) -> dict[str, int]:
    """-fstack-usage frame of each step function (bytes)."""
    defs = ["-DTFCBF_REAL_FLOAT"] if real == "float" else []
    obj = build / f"ctl_{real}.o"
    cbuild.run([cbuild.find_tool("arm-none-eabi-gcc"), "-O2", "-std=c99", "-ffp-contract=off",
                *M4_FLAGS, *defs, "-fstack-usage", f"-I{gen}", "-c", gen / f"{name}.c",
                "-o", obj])
    su = obj.with_suffix(".su").read_text()
    return {m.group(1): int(m.group(2))
            for m in re.finditer(rf":{name}_(\w+)_step\s+(\d+)", su)}


def folder(spec: str) -> tuple[Path, str]:
    """generated/<spec> and its C prefix (the manifest's spec name)."""
    gen = GENERATED / spec
    if not (gen / "manifest.json").is_file():
        raise SystemExit(f"bench_m4: {gen} is not a generated folder (no manifest.json): "
                         f"tfcbf-gen generate specs/{spec}.toml -o generated/{spec}")
    return gen, json.loads((gen / "manifest.json").read_text())["spec"]["name"]


def points(build: Path, gen: Path):
    """The design and the points header of the folder's spec's Python closed loop."""
    build.mkdir(parents=True, exist_ok=True)
    man = json.loads((gen / "manifest.json").read_text())
    spec = ROOT / "specs" / man["spec"]["file"]
    if hashlib.sha256(spec.read_bytes()).hexdigest() != man["spec"]["sha256"]:
        print(f"bench_m4: warning: {spec.relative_to(ROOT)} is not the spec "
              f"{gen.relative_to(ROOT)} was generated from (sha256 differs): regenerate it",
              file=sys.stderr)
    design = api.build(spec)
    traj = api.simulate(design, delta={a["name"]: a["delta"] for a in man["agents"]})
    header = m4run.write_points_header(build / "points.h", design,
                                       m4run.record_points(design, traj,
                                                           design.spec.steps // N_POINTS))
    return design, header


def accuracy(build: Path, gen: Path, name: str, design, header: Path) -> dict:
    """Float and M4 steps against the host double step on the recorded points, and the
    float32 C closed loop against the double one (see the module docstring)."""
    calls = {}
    for target in ("host", "m4"):
        for real in ("double", "float"):
            exe = m4run.build(gen, name, header, build / f"acc_{target}_{real}",
                              target=target, real=real)
            calls[target, real] = m4run.parse_calls(m4run.run(exe, target))
    ref = calls["host", "double"]
    steps = {}
    for key in (("m4", "double"), ("host", "float"), ("m4", "float")):
        du = dh = 0.0
        same = 0
        for b in design.agents:
            mine = [c for c in ref if c.agent == b.agent.name]
            theirs = [c for c in calls[key] if c.agent == b.agent.name]
            scale = max([1.0] + [abs(v) for c in mine for v in c.u])
            for a, c in zip(mine, theirs):
                assert a.status == c.status, (key, a, c)
                du = max(du, max(abs(x - y) for x, y in zip(a.u, c.u)) / scale)
                if np.isfinite(a.H):
                    dh = max(dh, abs(a.H - c.H) / max(1.0, abs(a.H)))
                same += (a.u, a.eps, a.H) == (c.u, c.eps, c.H)
        steps["/".join(key)] = {"du_over_scale": du, "dH_relative": dh,
                                "bit_identical": same, "calls": len(ref)}
    runs = {}
    for real, cflags in (("double", "-O2"), ("float", "-O2 -DTFCBF_REAL_FLOAT")):
        out = build / f"harness_{real}"
        hdir = harness_dir()  # relative paths: make splits paths at spaces
        cbuild.run(["make", "-s", "-C", hdir, f"GEN={os.path.relpath(gen, hdir)}",
                    f"NAME={name}", f"BUILD={os.path.relpath(out, hdir)}", f"CFLAGS={cflags}"],
                   quiet=False)
        csv = build / f"loop_{real}.csv"
        cbuild.run([out / "harness", csv])
        runs[real] = read_csv(csv)
    rob = {k: robustness(design.spec, v) for k, v in runs.items()}
    data = {k: np.asarray(v.data) for k, v in runs.items()}
    cols = runs["double"].columns
    loop = {}
    for a in design.spec.agents:
        hd, hf = (data[k][:, cols.index(f"{a.name}.H")] for k in ("double", "float"))
        fin = np.isfinite(hd)
        ui = [i for i, c in enumerate(cols) if c.startswith(f"{a.name}.u")]
        loop[a.name] = {"robustness_double": rob["double"][a.name].robustness,
                        "robustness_float": rob["float"][a.name].robustness,
                        "min_H_difference": abs(np.min(hd[fin]) - np.min(hf[fin])),
                        "max_du": float(np.max(np.abs(data["double"][:, ui]
                                                      - data["float"][:, ui])))}
    return {"steps": steps, "closed_loop": loop}


def accuracy_table(acc: dict) -> str:
    out = ["| against the host double step | max \\|du\\| / input scale | max relative "
           "\\|dH\\| | calls bit-identical |", "|---|---|---|---|"]
    for key, v in acc["steps"].items():
        out.append(f"| {key} | {v['du_over_scale']:.2g} | {v['dH_relative']:.2g} | "
                   f"{v['bit_identical']} of {v['calls']} |")
    out += ["", "| float32 C closed loop vs double | robustness (double) | \\|robustness "
            "difference\\| | \\|min H difference\\| | max \\|du\\| |", "|---|---|---|---|---|"]
    for a, v in acc["closed_loop"].items():
        diff = abs(v["robustness_double"] - v["robustness_float"])
        out.append(f"| {a} | {v['robustness_double']:.6g} | {diff:.2g} | "
                   f"{v['min_H_difference']:.2g} | {v['max_du']:.2g} |")
    return "\n".join(out)


def _instructions(build: Path, gen: Path, name: str, header: Path, real: str) -> list:
    """The measure program's lines, split: measure <agent> <calls> <mean> <max> <stack>."""
    exe = m4run.build(gen, name, header, build / f"measure_{real}.elf", target="m4",
                      real=real, measure=True)
    return [ln.split() for ln in m4run.run(exe, "m4", icount=True).splitlines()
            if ln.startswith("measure ")]


def measure(build: Path, gen: Path, name: str, design, header: Path) -> dict:
    agents = [b.agent.name for b in design.agents]
    result = {}
    for real in ("float", "double"):
        lines = _instructions(build, gen, name, header, real)
        base = _link(build, gen, name, design, "none", [], real)
        frames = _frames(build, gen, name, real)
        rows = {}
        for f in lines:
            a = f[1]
            flash, ram = _link(build, gen, name, design, a, [a], real)
            rows[a] = {"calls": int(f[2]), "instructions_mean": float(f[3]),
                       "instructions_max": float(f[4]), "stack_high_water": int(f[5]),
                       "step_frame": frames[a], "flash": flash - base[0],
                       "static_ram": ram - base[1]}
        allf, allr = _link(build, gen, name, design, "all", agents, real)
        result[real] = {"agents": rows, "flash_all": allf - base[0],
                        "static_ram_all": allr - base[1]}
    return result


def reference(build: Path) -> float:
    """The paper example's r1 float mean instructions per step, measured as above."""
    gen, name = folder(DEFAULT)
    _, header = points(build, gen)
    return next(float(f[3]) for f in _instructions(build, gen, name, header, "float")
                if f[1] == REFERENCE)


def _all(n: int) -> str:
    """The label of the all-agents row: "all three" for the paper example."""
    words = {2: "two", 3: "three", 4: "four", 5: "five", 6: "six", 7: "seven", 8: "eight",
             9: "nine", 10: "ten"}
    return "all (one agent)" if n == 1 else f"all {words.get(n, n)}"


def table(r: dict) -> str:
    out = ["| build | agent | instructions/step mean (max) | stack high-water (step frame) "
           "| flash | static RAM |", "|---|---|---|---|---|---|"]
    for real in ("float", "double"):
        for a, v in r[real]["agents"].items():
            out.append(f"| {real} | {a} | {v['instructions_mean']:,.0f} "
                       f"({v['instructions_max']:,.0f}) | {v['stack_high_water']} B "
                       f"({v['step_frame']} B) | {v['flash'] / 1024:.1f} KB | "
                       f"{v['static_ram']} B |")
        out.append(f"| {real} | {_all(len(r[real]['agents']))} | | | "
                   f"{r[real]['flash_all'] / 1024:.1f} KB | "
                   f"{r[real]['static_ram_all']} B |")
    return "\n".join(out)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--spec", default=DEFAULT, metavar="NAME",
                    help=f"measure generated/NAME (default {DEFAULT})")
    ap.add_argument("--json", type=Path)
    ap.add_argument("--build", type=Path, default=ROOT / "benchmarks" / "build" / "m4")
    ap.add_argument("--accuracy", action="store_true",
                    help="also the float and M4 steps and the float32 closed loop against "
                         "the double ones")
    args = ap.parse_args()
    try:  # before the minutes of set-up: the emulator ($QEMU, else on PATH)
        m4run.qemu()
    except cbuild.CompilerNotFound as exc:
        print(f"bench_m4: {exc}", file=sys.stderr)
        return 2
    gen, name = folder(args.spec)
    # the default's products where they always were; another folder's in a folder of its own
    build = args.build if args.spec == DEFAULT else args.build / args.spec
    design, header = points(build, gen)
    r = measure(build, gen, name, design, header)
    print(table(r))
    f = r["float"]
    stack = max(v["stack_high_water"] for v in f["agents"].values())
    if args.spec == DEFAULT:
        print(f"\ntargets (float32): r1 mean {f['agents']['r1']['instructions_mean']:,.0f} <= "
              f"3,000 instructions; worst stack {stack} B <= 400 B; all three "
              f"{f['flash_all'] / 1024:.1f} KB <= 16 KB of flash")
    else:
        ref = reference(args.build / "reference")
        ratio = {a: v["instructions_mean"] / ref for a, v in f["agents"].items()}
        worst = max(ratio, key=ratio.get)
        r["spec"] = args.spec
        r["reference"] = {"agent": f"{DEFAULT}/{REFERENCE}", "float_instructions_mean": ref,
                          "float_ratio": ratio}
        mean = f["agents"][worst]["instructions_mean"]
        print(f"\ntargets (float32): every agent's mean <= {RATIO:g} x {DEFAULT} {REFERENCE}'s "
              f"({ref:,.0f}, same run): worst {worst} {mean:,.0f} = {ratio[worst]:.2f} x "
              f"({'met' if ratio[worst] <= RATIO else 'NOT met'}); "
              f"worst stack {stack} B; {_all(len(f['agents']))} {f['flash_all'] / 1024:.1f} KB "
              f"of flash")
    if args.accuracy:
        r["accuracy"] = accuracy(build, gen, name, design, header)
        print("\n" + accuracy_table(r["accuracy"]))
    if args.json:
        args.json.write_text(json.dumps(r, indent=2, sort_keys=True) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
