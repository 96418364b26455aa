"""C code generation: a self-contained controller folder per spec (docs/c_api.md).

Only what depends on the spec is generated: the CasADi functions (barrier and dynamics per
agent, the team's plant for simulators), dimension macros and constant data.  The QP and the
step logic are hand-written C in ``runtime/``, copied unchanged.  Output is byte-for-byte
reproducible: no timestamps, no absolute paths, ``repr``-exact numbers, sorted JSON.

Writing is crash-safe and never deletes a user's file: :mod:`tfcbf_gen.io.folders`.
"""

from __future__ import annotations

import os
import re
import tempfile
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from string import Template

from typing import TYPE_CHECKING, Mapping, Protocol

import casadi as ca
import numpy as np

from .. import __version__
from . import buildflags
from . import ctext, firmware
from ..synthesis.status import MESSAGES, Status, check_weights_box
from ..synthesis.barrier import AgentBarrier, Design
from ..synthesis.prepare import xbar_map
from .cfloat import MATH_MACROS, c_real, float_clean
from ..errors import SpecError
from ..io.jsonio import to_json
from ..models.dynamics import dynamics_function
from ..synthesis.plant import plant_function
from ..synthesis.safety import SafetyRows, build_rows

if TYPE_CHECKING:  # pragma: no cover
    from ..spec.types import Agent


class DeltaLike(Protocol):
    """An agent's delta as codegen reads it (the design stage's ``DeltaEstimate`` is one)."""
    method: str
    value: float

RUNTIME_FILES = ("tfcbf_types.h", "tfcbf_status.c", "tfcbf_qp.h", "tfcbf_qp.c",
                 "tfcbf_step.h", "tfcbf_step.c", "tfcbf_team.h")
# Copied only for a spec with [safety] (a spec without it generates what it always did).
SAFETY_RUNTIME_FILES = ("tfcbf_qpn.h", "tfcbf_qpn.c", "tfcbf_qpn_core.h", "tfcbf_qpn_core.c",
                        "tfcbf_safety.h", "tfcbf_safety.c")


def _reals(values) -> str:
    out = []
    for v in values:
        lit = c_real(float(v))
        out.append(lit if "INF" in lit else f"TFCBF_R({lit})")
    return ", ".join(out)


def _template(name: str) -> Template:
    return Template(resources.files(__package__).joinpath("templates", name).read_text())


def _runtime(name: str) -> bytes:
    return resources.files(__package__).joinpath("runtime", name).read_bytes()


@dataclass(frozen=True)
class AgentCode:
    barrier: AgentBarrier
    prefix: str
    dyn: ca.Function
    delta: DeltaLike
    fns: str  # base name of the CasADi file holding the agent's functions
    safety: SafetyRows | None = None  # hard rows ([safety])


def casadi_c(basename: str, functions: list[ca.Function]) -> tuple[str, str]:
    """CasADi's own C text (``basename.c``, ``basename.h``) for ``functions``."""
    cg = ca.CodeGenerator(f"{basename}.c", {"with_header": True, "casadi_int": "int",
                                            "casadi_real": "tfcbf_real",
                                            "infinity": "TFCBF_INF"})
    cg.add_include("tfcbf_types.h", True)
    for fn in functions:
        cg.add(fn)
    with tempfile.TemporaryDirectory() as tmp:
        cg.generate(tmp + os.sep)
        return Path(tmp, f"{basename}.c").read_text(), Path(tmp, f"{basename}.h").read_text()


def _casadi_files(basename: str, functions: list[ca.Function],
                  guard: bool = True) -> dict[str, bytes]:
    """CasADi C for ``functions`` in ``basename.c``, float-clean (cfloat.py), with a guarded
    ``basename.h``.  With ``guard``, both carry the real-type guard ``<basename>_float`` /
    ``_double``: a pointer to the runtime's guard (tfcbf_types.h) that the controllers'
    configurations point at, so that a controller, its functions and the runtime built for
    different real types (or runtime versions) do not link together."""
    c_text, h_text = casadi_c(basename, functions)
    c_text = float_clean(c_text)
    tag = f"TFCBF_REAL_TAG({basename})"
    decl = ""
    if guard:
        c_text += ("\n/* Link-time guard of the real type and runtime version "
                   f"(tfcbf_types.h). */\nconst char *const {tag} = &TFCBF_RUNTIME_GUARD;\n")
        decl = f"/* Link-time guard (tfcbf_types.h). */\nextern const char *const {tag};\n\n"
    include_guard = f"{basename.upper()}_H"
    header = (f"/* {basename}.h - CasADi-generated functions, behind an include guard. */\n"
              f"#ifndef {include_guard}\n#define {include_guard}\n\n"
              f"#include \"tfcbf_types.h\"\n\n{h_text}\n{decl}#endif /* {include_guard} */\n")
    return {f"{basename}.c": c_text.encode(), f"{basename}.h": header.encode()}


def _sizes(*names: str) -> dict[str, str]:
    """Work-array sizes from CasADi's own ``<fn>_SZ_*`` macros (the generated code's real
    needs; ``Function.sz_w()`` counts the virtual machine's registers, which the generated C
    keeps in locals), at least 1 since C has no empty arrays."""
    def size(kind: str) -> str:
        out = "1"
        for n in names:
            out = f"TFCBF_SZ_MAX({n}_SZ_{kind}, {out})"
        return out
    return {f"sz_{k.lower()}": size(k) for k in ("ARG", "RES", "IW", "W")}


def _blocks(b: AgentBarrier) -> list[tuple[str, int]]:
    """(neighbour, offset in xbar) for each block of the agent's stacked state."""
    return list(zip(b.neighbours, b.offsets))


def _eval_code(prefix: str, sampled: bool) -> dict[str, str]:
    """The barrier call of ``<prefix>_eval``: with the sampled row, ``<prefix>_curv``
    (H, dH/dx_k, dH/dt and the curvature L into ``dt_L[1]``, in one evaluation), else
    ``<prefix>_barrier`` (``dt_L[1]`` is neither written nor read: the continuous row has
    no cap; dH/dxbar, which the step does not need, is not written: CasADi skips a null
    output)."""
    if sampled:
        return {"eval_doc": f"The sampled row: {prefix}_curv gives H, its derivatives and the"
                            "\n * curvature L (into dt_L[1]) in one evaluation.",
                "eval_call": "    res[2] = dt_L;\n    res[3] = dt_L + 1;\n"
                             f"    if ({prefix}_curv(arg, res, iw, w, 0) != 0) {{\n"}
    return {"eval_doc": "The continuous row: the curvature L is not evaluated.",
            "eval_call": "    res[2] = 0; /* dH/dxbar: not needed by the step */\n"
                         "    res[3] = dt_L;\n"
                         f"    if ({prefix}_barrier(arg, res, iw, w, 0) != 0) {{\n"}


def _arrays(prefix: str, arrays: dict[str, tuple[int, str]],
            shared: dict[tuple[str, int, str], str]) -> dict[str, str]:
    """Definitions and references of an agent's constant arrays (kind -> (length, literal
    text)).  An array equal to the same kind of array of an earlier agent is not repeated:
    the config points at the first (a team of like robots shares its weights and bounds;
    flash)."""
    out = {}
    for kind, (length, text) in arrays.items():
        name = shared.setdefault((kind, length, text), f"{prefix}_{kind}")
        out[f"{kind}_ref"] = name
        out[f"{kind}_array"] = (
            f"static const tfcbf_real {name}[{length}] = {{{text}}};\n"
            if name == f"{prefix}_{kind}" else f"/* {kind}: equal to {name} */\n")
    return out


def check_qp_data(a: Agent) -> None:
    """The generated step's QP trusts its weights and box (``tfcbf_qp_solve_row``): they
    must pass the QP's own check in double and rounded to float.  A validated spec always
    does (its accepted ranges); a ``Spec`` built in code might not."""
    m = a.model.m
    for real, to in (("double", float), ("float", lambda v: float(np.float32(v)))):
        status = check_weights_box(m, [to(v) for v in a.input_weight],
                                      to(a.tuning.slack_weight), [to(v) for v in a.u_min],
                                      [to(v) for v in a.u_max], [0.0] * m)
        if status != Status.OK:
            raise SpecError(f"agents[{a.index}]", f"agent {a.name}: input_weight, "
                            f"slack_weight, u_min, u_max fail the QP's check in {real} "
                            f"({MESSAGES[status]})")


def _agent_code(code: AgentCode, shared: dict[tuple[str, int, str], str]) -> tuple[str, str]:
    """(declarations, definitions) of one agent; ``shared``: the constant arrays defined so
    far ((kind, length, literal) -> name), updated."""
    b, prefix = code.barrier, code.prefix
    a = b.agent
    t = a.tuning
    check_qp_data(a)
    data = _arrays(prefix, {"input_weight": (a.model.m, _reals(a.input_weight)),
                            "u_min": (a.model.m, _reals(a.u_min)),
                            "u_max": (a.model.m, _reals(a.u_max)),
                            "deactivation": (b.p, _reals(d.term.deactivation
                                                         for d in b.terms))}, shared)
    offsets = "".join(f"#define {prefix.upper()}_XBAR_{nb.upper()} {start}   /* {nb} block in "
                      "xbar */\n" for nb, start in _blocks(b))
    subs = dict(agent=a.name, prefix=prefix, offsets=offsets, states=", ".join(a.model.states),
                inputs=", ".join(a.model.inputs), PREFIX=prefix.upper(), model=a.model.kind,
                neighbours=", ".join(b.neighbours), n=a.model.n, m=a.model.m, nbar=b.nbar,
                p=b.p, own=b.own.start,
                arrays="".join(data.pop(f"{k}_array") for k in ("input_weight", "u_min", "u_max")),
                **data,
                terms_doc=ctext.comment("; ".join(d.term.text for d in b.terms)),
                alpha=c_real(t.alpha), beta=c_real(t.beta), gamma1=c_real(1.0 + 1.0 / t.mu),
                gamma2=c_real(1.0 - 1.0 / t.mu), delta=c_real(code.delta.value),
                slack_weight=c_real(t.slack_weight), fns=code.fns,
                sampled=int(t.constraint == "sampled"), dt=c_real(b.dt),
                theta=c_real(t.sampled_step),
                **_eval_code(prefix, t.constraint == "sampled"),
                **_sizes(f"{prefix}_barrier", f"{prefix}_dyn", b.curvature.name(),
                         *([code.safety.function.name()] if code.safety is not None else [])))
    parts = {"safety_data": "", "safety_eval": "", "step": "agent_step.c.in"}
    if code.safety is not None:  # the hard rows: their data, evaluation and one QP
        rows = code.safety
        nominal, field = "", ""
        if rows.nominal is not None:  # the QP's nominal input unom = N x_k (m x n)
            nominal = (f"/* nominal input unom = N x_k, N row-major (m x n): "
                       f"{ctext.comment(rows.nominal_doc)} */\n"
                       f"static const tfcbf_real {prefix}_safety_nominal[{len(rows.nominal)}] "
                       f"= {{{_reals(rows.nominal)}}};\n")
            field = f", .nominal = {prefix}_safety_nominal"
        subs.update(r=rows.count, rn=rows.count * a.model.n, safety_gain=_reals(rows.gains),
                    rows_doc="; ".join(rows.labels), safety_nominal=nominal,
                    safety_nominal_field=field)
        parts = {"safety_data": "agent_safety_data.c.in",
                 "safety_eval": "agent_safety_eval.c.in", "step": "agent_step_safety.c.in"}
    subs.update({k: _template(v).substitute(subs) if v else "" for k, v in parts.items()})
    return (_template("agent_decl.h.in").substitute(subs),
            _template("agent.c.in").substitute(subs))


def _team_code(design: Design, codes: list[AgentCode], plant: ca.Function) -> str:
    spec = design.spec
    maps, rows = [], []
    for code in codes:
        b = code.barrier
        idx = xbar_map(spec, b.neighbours)
        maps.append(f"static const int {code.prefix}_xbar_map[{len(idx)}] = "
                    f"{{{', '.join(map(str, idx))}}};")
        rows.append(f"    {{.name = \"{b.agent.name}\", .n = {b.agent.model.n}, "
                    f".m = {b.agent.model.m}, .nbar = {b.nbar}, "
                    f".xbar_map = {code.prefix}_xbar_map, .step = {code.prefix}_step}},\n")
    x0 = [v for a in spec.agents for v in a.x0]
    return _template("team.c.in").substitute(
        name=spec.name, coupling=spec.coupling.model, maps="\n".join(maps) + "\n",
        n_agents=len(codes), agent_rows="".join(rows), nx=len(x0),
        nu=sum(a.model.m for a in spec.agents), x0=_reals(x0), dt=c_real(spec.dt),
        steps=spec.steps, integrator="TFCBF_RK4" if spec.integrator == "rk4" else "TFCBF_EULER",
        **_sizes(f"{spec.name}_plant"))


def manifest(design: Design, codes: list[AgentCode], files: list[str],
             products: list[str]) -> str:
    spec = design.spec
    agents = []
    for code in codes:
        b, a = code.barrier, code.barrier.agent
        t = a.tuning
        agents.append({
            "name": a.name, "model": a.model.kind, "n": a.model.n, "m": a.model.m,
            "states": list(a.model.states), "inputs": list(a.model.inputs),
            "nbar": b.nbar, "neighbours": list(b.neighbours), "own_offset": b.own.start,
            "xbar_map": xbar_map(spec, b.neighbours),
            "step_function": f"{code.prefix}_step", "barrier_function": f"{code.prefix}_barrier",
            "delta": code.delta.value, "delta_method": code.delta.method,
            "alpha": t.alpha, "beta": t.beta, "mu": t.mu, "eta": t.eta, "c_tilde": t.c_tilde,
            "slack_weight": t.slack_weight, "input_weight": list(a.input_weight),
            "constraint": t.constraint, "sampled_step": t.sampled_step,
            "curvature_function": f"{code.prefix}_curv",
            "u_min": list(a.u_min),
            "u_max": list(a.u_max),
            "switching": list(b.switching),
            "terms": [{"predicate": d.term.text, "h": d.h_text, "role": d.term.role,
                       "interval": [d.term.a, d.term.b], "tstar": d.tstar,
                       "deactivation": d.term.deactivation, "sup_h": d.r,
                       "gamma": {"family": d.family, "gamma_0": d.gamma_0,
                                 "gamma_inf": d.gamma_inf, "decay": d.decay}}
                      for d in b.terms],
        })
        if code.safety is not None:
            agents[-1]["safety_rows"] = [{"row": label, "gain": gain} for label, gain in
                                         zip(code.safety.labels, code.safety.gains)]
    doc = {"tool": "tfcbf_gen", "tool_version": __version__, "casadi_version": ca.__version__,
           "spec": {"name": spec.name, "file": Path(spec.path).name, "sha256": spec.sha256},
           "horizon": spec.horizon, "dt": spec.dt, "integrator": spec.integrator,
           "coupling": {"model": spec.coupling.model, "gain": spec.coupling.gain,
                        "sigma": spec.coupling.sigma},
           "agents": agents, "files": sorted(files), "products": sorted(products)}
    if spec.safety is not None:
        doc["safety"] = {"min_distance": spec.safety.min_distance, "kappa": spec.safety.kappa,
                         "obstacles": [{"center": list(o.center), "radius": o.radius}
                                       for o in spec.safety.obstacles]}
    return to_json(doc) + "\n"


def generate_files(design: Design, deltas: Mapping[str, DeltaLike],
                   samples: firmware.Samples) -> dict[str, bytes]:
    """All files of the generated folder: relative name -> content.  ``deltas``: each
    agent's delta with the method that chose it (``.value``, ``.method``); ``samples``: the
    example's recorded step inputs (:func:`tfcbf_gen.control.samples.record_samples`)."""
    spec = design.spec
    name = spec.name
    codes = []
    for b in design.agents:
        prefix = f"{name}_{b.agent.name}"
        codes.append(AgentCode(b, prefix, dynamics_function(b.agent.model, f"{prefix}_dyn"),
                               deltas[b.agent.name], f"{name}_fns", build_rows(spec, b)))
    fns = []
    for c in codes:
        fns += [c.barrier.function, c.dyn, c.barrier.curvature]
        fns += [c.safety.function] if c.safety else []
    files = _casadi_files(f"{name}_fns", fns)
    plant = plant_function(spec)
    files.update(_casadi_files(f"{name}_plant", [plant], guard=False))
    shared: dict[tuple[str, int, str], str] = {}
    decls, bodies = zip(*(_agent_code(c, shared) for c in codes))
    xbar_doc = "; ".join(f"{c.barrier.agent.name}: {', '.join(c.barrier.neighbours)}"
                         for c in codes)
    files[f"{name}.h"] = _template("controller.h.in").substitute(
        name=name, NAME=name.upper(), guard=f"{name.upper()}_H", version=__version__,
        spec_file=ctext.comment(Path(spec.path).name),
        description=ctext.comment(spec.description) or "(no description)",
        xbar_doc=ctext.comment(xbar_doc), n_agents=len(codes), dt=c_real(spec.dt),
        agent_decls="".join(decls)).encode()
    safety = any(c.safety is not None for c in codes)
    files[f"{name}.c"] = _template("controller.c.in").substitute(
        name=name, agents="".join(bodies).rstrip() + "\n",
        extra_include='\n#include "tfcbf_safety.h"' if safety else "").encode()
    files[f"{name}_team.h"] = _template("team.h.in").substitute(
        name=name, guard=f"{name.upper()}_TEAM_H").encode()
    files[f"{name}_team.c"] = _team_code(design, codes, plant).encode()
    for rt in RUNTIME_FILES + (SAFETY_RUNTIME_FILES if safety else ()):
        files[rt] = _runtime(rt)
    # the hard rows' runtime sources, for every build file that lists sources
    safety_c = [f for f in SAFETY_RUNTIME_FILES if f.endswith(".c")] if safety else []
    files["Makefile"] = _template("Makefile.in").substitute(
        name=name, strict_flags=buildflags.make_words(buildflags.STRICT),
        casadi_flags=buildflags.make_words(buildflags.CASADI),
        extra_objs="".join(f" {c[:-2]}.o" for c in safety_c)).encode()
    files["CMakeLists.txt"] = _template("CMakeLists.txt.in").substitute(
        name=name, cmake_strict_flags=buildflags.cmake_words(buildflags.STRICT),
        cmake_casadi_flags=buildflags.cmake_words(buildflags.CASADI),
        extra_srcs="".join(f" {c}" for c in safety_c)).encode()
    files.update(firmware.integration_files(
        design, {c.barrier.agent.name: c.delta.value for c in codes},
        _libm(files[f"{name}_fns.c"], *(files[f] for f in files if f.startswith("tfcbf_")
                                          and f.endswith(".c"))),
        samples, safety_c))
    files["manifest.json"] = manifest(design, codes, list(files) + ["manifest.json"],
                                      build_products(name, files, safety_c)).encode()
    return files


def build_products(name: str, files: Mapping[str, bytes], extra_sources: list[str]) -> list[str]:
    """What the folder's own Makefile and example/Makefile make, by name (the manifest's
    ``products``; ``make clean`` removes the same): an object per top-level C file (the
    pattern rule makes any of them), the two libraries, and the example's programs and the
    temporaries of its ``make resources``.  A regeneration removes exactly these besides
    the listed files (:mod:`tfcbf_gen.io.folders`); anything else still makes it refuse."""
    objs = [f"{f[:-2]}.o" for f in files if f.endswith(".c") and "/" not in f]
    return sorted(objs + [f"lib{name}.a", f"lib{name}_sim.a"]
                  + firmware.example_products(name, extra_sources))


def _libm(*c_texts: bytes) -> dict[str, list[str]]:
    """The libm functions the controller files call (through the TFCBF_ maths macros), per
    real type: ``{"double": [...], "float": [...]}`` (names without the ``f`` suffix).  A
    runtime block ``#ifdef TFCBF_REAL_FLOAT ... #else ... #endif`` counts for its own build
    only (tfcbf_rho: pow in double, exp and log in float)."""
    macros = {v: k for k, v in MATH_MACROS.items()}
    out = {}
    for real in ("double", "float"):
        used = set()
        for text in c_texts:
            body = _branch(text.decode(), real == "float")
            used |= {macros[m] for m in re.findall(r"\b(TFCBF_[A-Z0-9]+)\(", body)
                     if m in macros}
        out[real] = sorted(used)
    return out


def _branch(text: str, is_float: bool) -> str:
    """``text`` without the lines of the other real type's branch of an
    ``#ifdef TFCBF_REAL_FLOAT`` / ``#ifndef TFCBF_REAL_FLOAT`` (``#else``, ``#endif``).  Other
    conditionals are kept whole and only counted for nesting.  Any other test of
    TFCBF_REAL_FLOAT (``#if defined(...)``, ``#elif`` in its conditional) is an error: the
    runtime does not use them, and a scan that misread one would list the wrong functions."""
    keep, stack = [], []  # per open conditional: None, or whether its branch is live
    for line in text.splitlines():
        stripped = line.strip()
        words = stripped[1:].split() if stripped.startswith("#") else []
        directive = words[0] if words else ""
        if directive in ("if", "ifdef", "ifndef", "elif"):
            mine = "TFCBF_REAL_FLOAT" in stripped
            if directive == "elif" and (mine or (stack and stack[-1] is not None)):
                raise ValueError(f"libm scan: #elif with TFCBF_REAL_FLOAT: {stripped!r}")
            if mine and (directive == "if" or words[1:] != ["TFCBF_REAL_FLOAT"]):
                raise ValueError(f"libm scan: write #ifdef/#ifndef TFCBF_REAL_FLOAT, not "
                                 f"{stripped!r}")
            if directive != "elif":
                stack.append((directive == "ifdef") == is_float if mine else None)
                continue
        elif directive == "else" and stack and stack[-1] is not None:
            stack[-1] = not stack[-1]
            continue
        elif directive == "endif" and stack:
            stack.pop()
            continue
        if all(live is not False for live in stack):
            keep.append(line)
    return "\n".join(keep)


