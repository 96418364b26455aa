"""Integration material of a generated folder: ``README.md`` and ``example/``.

``example/main.c`` calls every agent's step function on a few states recorded from the
Python closed loop (the first periods of the spec's run, plus one time after the agent's
last deactivation) and prints one line per call,

    <agent> <t> <status> <u_0> ... <u_m-1> <eps> <H>

It builds unchanged on a host and, with ``-DTFCBF_EXAMPLE_SEMIHOSTING`` and the folder's own
start-up file and linker script (``example/startup_mps2_an386.c``, ``example/mps2_an386.ld``),
for QEMU's Cortex-M4 board ``mps2-an386``; ``example/Makefile`` has both builds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from string import Template

import numpy as np

from . import buildflags
from ..synthesis.barrier import Design, xbar_map
from .cfloat import c_real
from ..control.controller import Controller
from ..synthesis.fastfn import Evaluator
from ..synthesis.safety import SafetyRows
from ..control.sim import euler, plant_function, rk4

# Periods recorded for the example: t = 0 and every EXAMPLE_SPACING seconds after it.
EXAMPLE_SAMPLES = 4
EXAMPLE_SPACING = 0.5

# Flags of the emulated Cortex-M4F build (example/Makefile, tests, benchmarks).
M4_FLAGS = ("-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16")
M4_LINK = ("-nostartfiles", "--specs=rdimon.specs", "-Wl,--gc-sections")
QEMU_M4 = ("qemu-system-arm", "-M", "mps2-an386", "-nographic", "-semihosting-config",
           "enable=on,target=native")

# Maths functions the float build evaluates inline (tfcbf_types.h), not through libm.
INLINE_FLOAT = ("fmin", "fmax")

# Units of the built-in models' states and inputs (the paper's Section IV for the robot).
_UNITS = {"omnidirectional": {"px": "m", "py": "m", "theta": "rad", "w1": "rad/s",
                              "w2": "rad/s", "w3": "rad/s"}}


@dataclass(frozen=True)
class Sample:
    """One recorded call: the agent's stacked neighbourhood state and the time."""
    t: float
    xbar: tuple[float, ...]


def _template(name: str) -> str:
    return resources.files(__package__).joinpath("templates", name).read_text()


def record_samples(design: Design, deltas: dict[str, float],
                   rows: dict[str, SafetyRows | None]) -> dict[str, list[Sample]]:
    """Per agent, the step inputs ``(t, xbar)`` of the Python closed loop (the same scheme as
    :func:`tfcbf_gen.sim.simulate`: ZOH over each period, the team plant integrated with the
    spec's integrator) at ``t = 0, 0.5, 1.0, 1.5`` s (clipped to the horizon), plus one call
    one second after the agent's last deactivation (the inactive step), if that is finite."""
    spec = design.spec
    every = max(1, round(EXAMPLE_SPACING / spec.dt))
    picks = sorted({min(k * every, spec.steps) for k in range(EXAMPLE_SAMPLES)})
    ctrls = [Controller(b, deltas[b.agent.name], safety=rows[b.agent.name])
             for b in design.agents]
    maps = [np.array(xbar_map(spec, b.neighbours)) for b in design.agents]
    F = Evaluator(plant_function(spec))
    step = rk4 if spec.integrator == "rk4" else euler
    x = np.concatenate([np.asarray(a.x0, dtype=float) for a in spec.agents])
    out: dict[str, list[Sample]] = {b.agent.name: [] for b in design.agents}
    for i in range(picks[-1] + 1):
        t = i * spec.dt
        us = []
        for ctrl, idx, b in zip(ctrls, maps, design.agents):
            if i in picks:
                out[b.agent.name].append(Sample(t, tuple(float(v) for v in x[idx])))
            us.append(ctrl.step(x[idx], t).u)
        if i < picks[-1]:
            x = step(F, x, np.concatenate(us), spec.dt)
    for b in design.agents:
        last = max(d.term.deactivation for d in b.terms)
        if math.isfinite(last):
            out[b.agent.name].append(Sample(last + 1.0, out[b.agent.name][-1].xbar))
    return out


# Recorded values below this magnitude are written as 0 in the example: float cannot hold
# them (its smallest normal is 1.2e-38) and a literal that underflows is a compiler warning.
EXAMPLE_TINY = 1e-30


def _c_real(v: float) -> str:
    lit = c_real(0.0 if abs(v) < EXAMPLE_TINY else v)
    return lit if "INF" in lit else f"TFCBF_R({lit})"


def example_main(design: Design, samples: dict[str, list[Sample]]) -> str:
    """Text of ``example/main.c`` (recorded values below EXAMPLE_TINY in magnitude as 0)."""
    name = design.spec.name
    data, calls = [], []
    for b in design.agents:
        a, prefix = b.agent.name, f"{name}_{b.agent.name}"
        rows = samples[a]
        data.append(f"/* {a}: xbar = ({', '.join(b.neighbours)}), {b.nbar} states */\n"
                    f"static const tfcbf_real {a}_t[{len(rows)}] = "
                    f"{{{', '.join(_c_real(s.t) for s in rows)}}};\n"
                    f"static const tfcbf_real {a}_xbar[{len(rows)}][{b.nbar}] = {{\n"
                    + "".join(f"    {{{', '.join(_c_real(v) for v in s.xbar)}}},\n"
                              for s in rows) + "};\n")
        calls.append(f"    for (k = 0; k < {len(rows)}; ++k) {{\n"
                     f"        tfcbf_real u[{prefix.upper()}_M], eps, H;\n"
                     f"        int status = {prefix}_step({a}_xbar[k], {a}_t[k], u, &eps, &H);\n"
                     f"        print_call(\"{a}\", {a}_t[k], status, u, {prefix.upper()}_M, eps, H);\n"
                     f"    }}\n")
    return Template(_template("example_main.c.in")).substitute(
        name=name, NAME=name.upper(), data="\n".join(data), calls="".join(calls))


def example_makefile(name: str, extra_sources: list[str]) -> str:
    return Template(_template("example_Makefile.in")).substitute(
        name=name, m4_flags=" ".join(M4_FLAGS), m4_link=" ".join(M4_LINK),
        qemu=" ".join(QEMU_M4), std=buildflags.make_words(buildflags.CASADI),
        extra_srcs="".join(f" ../{f}" for f in extra_sources))


def _units(kind: str, names) -> list[str]:
    table = _UNITS.get(kind, {})
    return [f"{n} [{table[n]}]" if n in table else n for n in names]


def readme(design: Design, deltas: dict[str, float], libm: dict[str, list[str]]) -> str:
    """Text of the folder's ``README.md``; ``libm``: the maths functions each real type's
    build calls (``{"double": [...], "float": [...]}``, without the ``f`` suffix)."""
    spec = design.spec
    name = spec.name
    agents = []
    for b in design.agents:
        a = b.agent
        prefix = f"{name}_{a.name}".upper()
        blocks = []
        for nb in b.neighbours:
            model = next(x for x in spec.agents if x.name == nb).model
            blocks.append(f"`{nb}` at `{prefix}_XBAR_{nb.upper()}`: "
                          + ", ".join(_units(model.kind, model.states)))
        deact = [d.term.deactivation for d in b.terms]
        agents.append(
            f"### `{name}_{a.name}_step` (agent {a.name}, {a.model.kind})\n\n"
            f"- `xbar[{b.nbar}]`, the stacked states of V = ({', '.join(b.neighbours)}), in "
            f"this order: " + "; ".join(blocks) + ".\n"
            f"- `u[{a.model.m}]`: " + ", ".join(_units(a.model.kind, a.model.inputs))
            + f"; box [{', '.join(map(repr, a.u_min))}] .. [{', '.join(map(repr, a.u_max))}].\n"
            f"- own block at `{prefix}_OWN_OFFSET` = {b.own.start}; delta = "
            f"{deltas[a.name]!r}; terms deactivate at t = {', '.join(map(repr, deact))} s.\n")
    return Template(_template("README.md.in")).substitute(
        name=name, NAME=name.upper(), spec_file=Path(spec.path).name, dt=repr(spec.dt), horizon=repr(spec.horizon),
        agents="\n".join(agents), m4_flags=" ".join(M4_FLAGS),
        libm=", ".join(f"`{f}`" for f in libm["double"]) or "none",
        libm_float=", ".join(f"`{f}f`" for f in libm["float"] if f not in INLINE_FLOAT)
        or "none",
        n_agents=len(design.agents), first=design.agents[0].agent.name,
        FIRST=f"{name}_{design.agents[0].agent.name}".upper())


def integration_files(design: Design, deltas: dict[str, float], libm: dict[str, list[str]],
                      rows: dict[str, SafetyRows | None],
                      extra_sources: list[str]) -> dict[str, bytes]:
    """``README.md`` and ``example/*`` of the generated folder; ``libm``: the maths
    functions the controller calls; ``rows``: each agent's hard rows (None: none);
    ``extra_sources``: the runtime sources beyond the task-only ones (the hard rows')."""
    name = design.spec.name
    samples = record_samples(design, deltas, rows)
    return {
        "README.md": readme(design, deltas, libm).encode(),
        "example/main.c": example_main(design, samples).encode(),
        "example/Makefile": example_makefile(name, extra_sources).encode(),
        "example/startup_mps2_an386.c": _template("example_startup.c").encode(),
        "example/mps2_an386.ld": _template("example_mps2_an386.ld").encode(),
    }
