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

from typing import Mapping, Sequence
from importlib import resources
from pathlib import Path
from string import Template


from . import buildflags
from ..synthesis.barrier import Design
from .cfloat import c_real

#: per agent, the step inputs ``(t, xbar)`` the example calls the step with, recorded by the
#: caller (:func:`tfcbf_gen.control.samples.record_samples`)
Samples = Mapping[str, Sequence[tuple[float, Sequence[float]]]]

# Flags of the emulated Cortex-M4F build (example/Makefile, tests, benchmarks).
M4_FLAGS = ("-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16")
M4_LINK = ("-nostartfiles", "--specs=rdimon.specs", "-Wl,--gc-sections")
QEMU_M4 = ("qemu-system-arm", "-M", "mps2-an386", "-nographic", "-semihosting-config",
           "enable=on,target=native")

# Maths functions the float build evaluates inline (tfcbf_types.h), not through libm.
INLINE_FLOAT = ("fmin", "fmax")

# Units of the built-in models' states and inputs (the paper's Section IV for the robot).
_UNITS = {"omnidirectional": {"px": "m", "py": "m", "theta": "rad", "w1": "rad/s",
                              "w2": "rad/s", "w3": "rad/s"},
          "unicycle": {"px": "m", "py": "m", "theta": "rad", "v": "m/s", "omega": "rad/s"},
          "double_integrator": {**{f"p{a}": "m" for a in "xyz"},
                                **{f"v{a}": "m/s" for a in "xyz"},
                                **{f"a{a}": "m/s^2" for a in "xyz"}}}


def _template(name: str) -> str:
    return resources.files(__package__).joinpath("templates", name).read_text()


# Recorded values below this magnitude are written as 0 in the example: float cannot hold
# them (its smallest normal is 1.2e-38) and a literal that underflows is a compiler warning.
EXAMPLE_TINY = 1e-30


def _c_real(v: float) -> str:
    lit = c_real(0.0 if abs(v) < EXAMPLE_TINY else v)
    return lit if "INF" in lit else f"TFCBF_R({lit})"


def example_main(design: Design, samples: Samples) -> str:
    """Text of ``example/main.c`` (recorded values below EXAMPLE_TINY in magnitude as 0)."""
    name = design.spec.name
    data, calls = [], []
    for b in design.agents:
        a, prefix = b.agent.name, f"{name}_{b.agent.name}"
        rows = samples[a]
        data.append(f"/* {a}: xbar = ({', '.join(b.neighbours)}), {b.nbar} states */\n"
                    f"static const tfcbf_real {a}_t[{len(rows)}] = "
                    f"{{{', '.join(_c_real(t) for t, _ in rows)}}};\n"
                    f"static const tfcbf_real {a}_xbar[{len(rows)}][{b.nbar}] = {{\n"
                    + "".join(f"    {{{', '.join(_c_real(v) for v in xbar)}}},\n"
                              for _, xbar in rows) + "};\n")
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
        qemu=QEMU_M4[0], qemu_args=" ".join(QEMU_M4[1:]),
        std=buildflags.make_words(buildflags.CASADI),
        extra_srcs="".join(f" ../{f}" for f in extra_sources))


def example_products(name: str, extra_sources: list[str]) -> list[str]:
    """What ``example/Makefile`` makes, relative to the folder: its four programs and the
    per-file temporaries of ``make resources`` (which removes them unless interrupted)."""
    stems = [name, f"{name}_fns", "tfcbf_step", "tfcbf_qp", "tfcbf_status",
             *(f[:-2] for f in extra_sources)]
    return ([f"example/{p}" for p in ("example_host", "example_host_float", "example_m4.elf",
                                      "example_m4_float.elf")]
            + [f"example/su_{s}{ext}" for s in stems for ext in (".o", ".su")])


def _units(kind: str, names) -> list[str]:
    table = _UNITS.get(kind, {})
    return [f"{n} [{table[n]}]" if n in table else n for n in names]


def readme(design: Design, deltas: dict[str, float], libm: dict[str, list[str]],
           extra_sources: list[str] = ()) -> str:
    """Text of the folder's ``README.md``; ``libm``: the maths functions each real type's
    build calls (``{"double": [...], "float": [...]}``, without the ``f`` suffix);
    ``extra_sources``: the runtime sources of the hard rows, linked too."""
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
    runtime = [f"`{f}`" for f in ("tfcbf_step.c", "tfcbf_qp.c", "tfcbf_status.c",
                                    *extra_sources)]
    return Template(_template("README.md.in")).substitute(
        runtime_list=", ".join(runtime),
        runtime_and=", ".join(runtime[:-1]) + " and " + runtime[-1],
        name=name, NAME=name.upper(), spec_file=Path(spec.path).name, dt=repr(spec.dt), horizon=repr(spec.horizon),
        agents="\n".join(agents), m4_flags=" ".join(M4_FLAGS),
        libm=", ".join(f"`{f}`" for f in libm["double"]) or "none",
        libm_float=", ".join(f"`{f}f`" for f in libm["float"] if f not in INLINE_FLOAT)
        or "none",
        n_agents=len(design.agents), first=design.agents[0].agent.name,
        FIRST=f"{name}_{design.agents[0].agent.name}".upper())


def integration_files(design: Design, deltas: dict[str, float], libm: dict[str, list[str]],
                      samples: Samples, extra_sources: list[str]) -> dict[str, bytes]:
    """``README.md`` and ``example/*`` of the generated folder; ``libm``: the maths
    functions the controller calls; ``samples``: the example's step inputs per agent;
    ``extra_sources``: the runtime sources beyond the task-only ones (the hard rows')."""
    name = design.spec.name
    return {
        "README.md": readme(design, deltas, libm, extra_sources).encode(),
        "example/main.c": example_main(design, samples).encode(),
        "example/Makefile": example_makefile(name, extra_sources).encode(),
        "example/startup_mps2_an386.c": _template("example_startup.c").encode(),
        "example/mps2_an386.ld": _template("example_mps2_an386.ld").encode(),
    }
