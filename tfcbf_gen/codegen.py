"""C code generation: a self-contained controller folder per spec (architecture.md §7).

Only what depends on the spec is generated: the CasADi functions (barrier and dynamics per
agent, the team's plant for simulators), dimension macros and constant data.  The QP and the
step logic are hand-written C in ``runtime/``, copied unchanged.  Output is byte-for-byte
reproducible: no timestamps, no absolute paths, ``repr``-exact numbers, sorted JSON.

Writing is crash-safe and never deletes a user's file: :mod:`tfcbf_gen.folders`.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from string import Template

import casadi as ca

from . import __version__
from .analysis import DeltaEstimate
from .barrier import AgentBarrier, Design, xbar_map
from .folders import diff_folder, write_folder  # noqa: F401 (the API of this module)
from .models import dynamics_function
from .sim import plant_function

RUNTIME_FILES = ("tfcbf_types.h", "tfcbf_status.c", "tfcbf_qp.h", "tfcbf_qp.c",
                 "tfcbf_step.h", "tfcbf_step.c", "tfcbf_team.h")


def c_real(v: float) -> str:
    """A C floating literal that reads back as exactly ``v`` (for use inside TFCBF_R)."""
    if math.isinf(v):
        return "TFCBF_INF" if v > 0 else "-TFCBF_INF"
    text = repr(float(v))
    return text if ("." in text or "e" in text or "n" in text) else text + ".0"


def _reals(values) -> str:
    out = []
    for v in values:
        lit = c_real(float(v))
        out.append(lit if "INF" in lit else f"TFCBF_R({lit})")
    return ", ".join(out)


def _template(name: str) -> Template:
    return Template(resources.files("tfcbf_gen").joinpath("templates", name).read_text())


def _runtime(name: str) -> bytes:
    return resources.files("tfcbf_gen").joinpath("runtime", name).read_bytes()


@dataclass(frozen=True)
class AgentCode:
    barrier: AgentBarrier
    prefix: str
    dyn: ca.Function
    delta: DeltaEstimate


def _casadi_files(basename: str, functions: list[ca.Function]) -> dict[str, bytes]:
    """CasADi C for ``functions`` in ``basename.c``, with a guarded ``basename.h``."""
    cg = ca.CodeGenerator(f"{basename}.c", {"with_header": True, "casadi_int": "int",
                                            "casadi_real": "tfcbf_real"})
    cg.add_include("tfcbf_types.h", True)
    for fn in functions:
        cg.add(fn)
    with tempfile.TemporaryDirectory() as tmp:
        cg.generate(tmp + os.sep)
        c_text = Path(tmp, f"{basename}.c").read_bytes()
        h_text = Path(tmp, f"{basename}.h").read_text()
    guard = f"{basename.upper()}_H"
    header = (f"/* {basename}.h - CasADi-generated functions, behind an include guard. */\n"
              f"#ifndef {guard}\n#define {guard}\n\n#include \"tfcbf_types.h\"\n\n"
              f"{h_text}\n#endif /* {guard} */\n")
    return {f"{basename}.c": c_text, f"{basename}.h": header.encode()}


def _sizes(*functions: ca.Function) -> dict[str, int]:
    return {"sz_arg": max(max(f.sz_arg() for f in functions), 1),
            "sz_res": max(max(f.sz_res() for f in functions), 1),
            "sz_iw": max(max(f.sz_iw() for f in functions), 1),
            "sz_w": max(max(f.sz_w() for f in functions), 1)}


def _agent_code(code: AgentCode) -> tuple[str, str]:
    b, prefix = code.barrier, code.prefix
    a = b.agent
    t = a.tuning
    subs = dict(agent=a.name, prefix=prefix, PREFIX=prefix.upper(), model=a.model.kind,
                neighbours=", ".join(b.neighbours), n=a.model.n, m=a.model.m, nbar=b.nbar,
                p=b.p, own=b.own.start, nm=a.model.n * a.model.m,
                input_weight=_reals(a.input_weight), u_min=_reals(a.u_min),
                u_max=_reals(a.u_max), deactivation=_reals(d.term.deactivation for d in b.terms),
                terms_doc="; ".join(d.term.text for d in b.terms).replace("*/", "* /"),
                alpha=c_real(t.alpha), beta=c_real(t.beta), gamma1=c_real(1.0 + 1.0 / t.mu),
                gamma2=c_real(1.0 - 1.0 / t.mu), delta=c_real(code.delta.value),
                slack_weight=c_real(t.slack_weight), sampled=int(t.constraint == "sampled"),
                dt=c_real(b.dt), theta=c_real(t.sampled_step),
                **_sizes(b.function, code.dyn, b.curvature))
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
        **_sizes(plant))


def _json_number(v: float):
    return None if not math.isfinite(v) else v


def manifest(design: Design, codes: list[AgentCode], files: list[str]) -> str:
    spec = design.spec
    agents = []
    for code in codes:
        b, a = code.barrier, code.barrier.agent
        t = a.tuning
        agents.append({
            "name": a.name, "model": a.model.kind, "n": a.model.n, "m": a.model.m,
            "nbar": b.nbar, "neighbours": list(b.neighbours), "own_offset": b.own.start,
            "xbar_map": xbar_map(spec, b.neighbours),
            "step_function": f"{code.prefix}_step", "barrier_function": f"{code.prefix}_barrier",
            "delta": code.delta.value, "delta_method": code.delta.method,
            "alpha": t.alpha, "beta": t.beta, "mu": t.mu, "eta": t.eta, "c_tilde": t.c_tilde,
            "slack_weight": t.slack_weight, "input_weight": list(a.input_weight),
            "constraint": t.constraint, "sampled_step": t.sampled_step,
            "curvature_function": f"{code.prefix}_curv",
            "u_min": [_json_number(v) for v in a.u_min],
            "u_max": [_json_number(v) for v in a.u_max],
            "switching": list(b.switching),
            "terms": [{"predicate": d.term.text, "h": d.h_text, "role": d.term.role,
                       "interval": [d.term.a, d.term.b], "tstar": d.tstar,
                       "deactivation": d.term.deactivation, "sup_h": d.r,
                       "gamma": {"family": d.family, "gamma_0": d.gamma_0,
                                 "gamma_inf": d.gamma_inf, "decay": d.decay}}
                      for d in b.terms],
        })
    doc = {"tool": "tfcbf_gen", "tool_version": __version__, "casadi_version": ca.__version__,
           "spec": {"name": spec.name, "file": Path(spec.path).name, "sha256": spec.sha256},
           "horizon": spec.horizon, "dt": spec.dt, "integrator": spec.integrator,
           "coupling": {"model": spec.coupling.model, "gain": spec.coupling.gain,
                        "sigma": spec.coupling.sigma},
           "agents": agents, "files": sorted(files)}
    return json.dumps(doc, sort_keys=True, indent=2) + "\n"


def generate_files(design: Design, deltas: dict[str, DeltaEstimate]) -> dict[str, bytes]:
    """All files of the generated folder: relative name -> content."""
    spec = design.spec
    name = spec.name
    codes = []
    for b in design.agents:
        prefix = f"{name}_{b.agent.name}"
        codes.append(AgentCode(b, prefix, dynamics_function(b.agent.model, f"{prefix}_dyn"), deltas[b.agent.name]))
    fns = []
    for c in codes:
        fns += [c.barrier.function, c.dyn, c.barrier.curvature]
    files = _casadi_files(f"{name}_fns", fns)
    plant = plant_function(spec)
    files.update(_casadi_files(f"{name}_plant", [plant]))
    decls, bodies = zip(*(_agent_code(c) for c in codes))
    xbar_doc = "; ".join(f"{c.barrier.agent.name}: {', '.join(c.barrier.neighbours)}"
                         for c in codes)
    files[f"{name}.h"] = _template("controller.h.in").substitute(
        name=name, NAME=name.upper(), guard=f"{name.upper()}_H", version=__version__,
        spec_file=Path(spec.path).name, description=spec.description or "(no description)",
        xbar_doc=xbar_doc, n_agents=len(codes), dt=c_real(spec.dt),
        agent_decls="".join(decls)).encode()
    files[f"{name}.c"] = _template("controller.c.in").substitute(
        name=name, agents="".join(bodies).rstrip() + "\n").encode()
    files[f"{name}_team.h"] = _template("team.h.in").substitute(
        name=name, guard=f"{name.upper()}_TEAM_H").encode()
    files[f"{name}_team.c"] = _team_code(design, codes, plant).encode()
    for rt in RUNTIME_FILES:
        files[rt] = _runtime(rt)
    files["Makefile"] = _template("Makefile.in").substitute(name=name).encode()
    files["CMakeLists.txt"] = _template("CMakeLists.txt.in").substitute(name=name).encode()
    files["manifest.json"] = manifest(design, codes, list(files) + ["manifest.json"]).encode()
    return files
