"""Build and run generated controllers on the host and on QEMU's Cortex-M4 (mps2-an386).

Shared by tests/test_firmware_m4.py and benchmarks/bench_m4.py.  The program is
``tests/c/m4_points.c``: every agent's step on points recorded from the Python closed loop,
one output line per call (or, with ``measure``, instruction counts and stack per agent).
The M4 build uses the generated folder's own ``example/startup_mps2_an386.c`` and
``example/mps2_an386.ld``.  A missing tool is an error (cbuild.CompilerNotFound).  The
emulator is ``$QEMU`` when set (a path, or a name looked up on PATH; as the folder's
``make run-m4 QEMU=...``), else ``qemu-system-arm`` on PATH.
"""

from __future__ import annotations

import math
import os
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import cbuild
from tfcbf_gen.codegen import generate as codegen
from tfcbf_gen.synthesis.barrier import Design
from tfcbf_gen.synthesis.prepare import xbar_map
from tfcbf_gen.codegen.firmware import M4_FLAGS, M4_LINK, QEMU_M4

HERE = Path(__file__).resolve().parent
POINTS_C = HERE / "c" / "m4_points.c"
STD = ["-std=c99", "-ffp-contract=off", "-Wall", "-Wextra", "-Wpedantic", "-Werror"]
QEMU_TIMEOUT = 120


@dataclass(frozen=True)
class Call:
    agent: str
    t: float
    status: int
    u: tuple[float, ...]
    eps: float
    H: float


def record_points(design: Design, traj, every: int) -> dict[str, list[tuple[float, list]]]:
    """Per agent ``(t, xbar)`` at every ``every``-th sample of a Python trajectory."""
    spec = design.spec
    x = np.concatenate([traj.x[a.name] for a in spec.agents], axis=1)
    out = {}
    for b in design.agents:
        idx = xbar_map(spec, b.neighbours)
        out[b.agent.name] = [(float(traj.t[i]), x[i, idx].tolist())
                             for i in range(0, len(traj.t), every)]
    return out


def write_points_header(path: Path, design: Design, points) -> Path:
    """The C header POINTS_HEADER of m4_points.c."""
    nbar = max(b.nbar for b in design.agents)
    m = max(b.agent.model.m for b in design.agents)
    ts, xs, starts = [], [], [0]
    for b in design.agents:
        for t, xbar in points[b.agent.name]:
            ts.append(t)
            xs.append(list(xbar) + [0.0] * (nbar - len(xbar)))
        starts.append(len(ts))

    def lit(v):  # below 1e-30 as 0: float cannot hold it, and the literal would warn
        return f"TFCBF_R({codegen.c_real(0.0 if abs(v) < 1e-30 else v)})"
    text = (f"#define POINTS_MAX_NBAR {nbar}\n#define POINTS_MAX_M {m}\n"
            f"static const int points_start[{len(starts)}] = {{{', '.join(map(str, starts))}}};\n"
            f"static const tfcbf_real points_t[{len(ts)}] = {{{', '.join(map(lit, ts))}}};\n"
            f"static const tfcbf_real points_xbar[{len(ts) * nbar}] = {{\n"
            + "".join("    " + ", ".join(map(lit, row)) + ",\n" for row in xs) + "};\n")
    path.write_text(text)
    return path


def controller_extras(folder: Path) -> list[Path]:
    """The runtime files a folder with hard safety rows also compiles (the multi-row QP and
    tfcbf_safety.c; codegen.SAFETY_RUNTIME_FILES), as its Makefile's CONTROLLER: none for
    a folder without [safety] rows (the paper example)."""
    return [Path(folder) / f for f in codegen.SAFETY_RUNTIME_FILES
            if f.endswith(".c") and (Path(folder) / f).exists()]


def build(folder: Path, name: str, header: Path, out: Path, *, target: str, real: str,
          measure: bool = False) -> Path:
    """The points program for ``target`` ('host' or 'm4') and ``real`` ('double'/'float')."""
    folder = Path(folder)
    srcs = [folder / f"{name}.c", folder / f"{name}_fns.c", folder / "tfcbf_step.c",
            folder / "tfcbf_qp.c", folder / "tfcbf_status.c", folder / f"{name}_team.c",
            folder / f"{name}_plant.c", POINTS_C]
    srcs += controller_extras(folder)
    defs = [f"-DTFCBF_TEAM_HEADER=\"{name}_team.h\"", f"-DTFCBF_TEAM={name}_team",
            f"-DPOINTS_HEADER=\"{header.name}\""]
    defs += ["-DTFCBF_REAL_FLOAT"] if real == "float" else []
    inc = [f"-I{folder}", f"-I{header.parent}"]
    if target == "host":
        cc = cbuild.require_compiler("gcc")
        cmd = [cc, "-O2", *STD, *defs, *inc, *srcs, "-o", out, "-lm"]
    else:
        cc = cbuild.find_tool("arm-none-eabi-gcc")
        defs += ["-DTFCBF_EXAMPLE_SEMIHOSTING"] + (["-DM4_MEASURE"] if measure else [])
        cmd = [cc, "-O2", *STD, *M4_FLAGS, *defs, "-ffunction-sections", "-fdata-sections",
               *inc, *srcs, folder / "example" / "startup_mps2_an386.c",
               "-T", folder / "example" / "mps2_an386.ld", *M4_LINK, "-o", out, "-lm"]
    cbuild.run(cmd)
    return Path(out)


def qemu() -> str:
    """The path of the Cortex-M4 emulator: ``$QEMU`` if set, else qemu-system-arm on PATH;
    raises cbuild.CompilerNotFound saying how to get one."""
    given = os.environ.get("QEMU")
    path = shutil.which(given or QEMU_M4[0])
    if path:
        return path
    if given:
        raise cbuild.CompilerNotFound(
            f"QEMU={given!r} is not an executable (nor a program on PATH): set QEMU to the "
            f"path of {QEMU_M4[0]}, or unset it to use {QEMU_M4[0]} from PATH")
    raise cbuild.CompilerNotFound(
        f"the M4 runs need QEMU's Arm emulator: {QEMU_M4[0]} is not on PATH; install it "
        f"(apt-get install -y {QEMU_M4[0]}) or set QEMU=/path/to/{QEMU_M4[0]}")


def run(exe: Path, target: str, *, icount: bool = False) -> str:
    """stdout of the program (QEMU for 'm4'); raises on failure or timeout."""
    if target == "host":
        cmd = [str(exe)]
    else:
        cmd = [qemu(), *QEMU_M4[1:], *(["-icount", "shift=0"] if icount else []),
               "-kernel", str(exe)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=QEMU_TIMEOUT)
    if proc.returncode != 0:
        raise cbuild.BuildError(f"{' '.join(cmd)} exited {proc.returncode}\n{proc.stderr}")
    return proc.stdout


def parse_calls(text: str) -> list[Call]:
    calls = []
    for line in text.splitlines():
        f = line.split()
        vals = [float(v) for v in f[3:]]
        calls.append(Call(f[0], float(f[1]), int(f[2]), tuple(vals[:-2]), vals[-2], vals[-1]))
    return calls


def finite(v: float) -> bool:
    return math.isfinite(v)
