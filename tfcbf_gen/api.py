"""The importable API behind the command line: one function per user task.

    spec = load_spec("specs/paper_example.toml")
    print(check_report(spec))
"""

from __future__ import annotations

from pathlib import Path

from .lowering import lower, switching_instants
from .printer import format_number, to_text
from .spec import Spec, load_spec


def _spec(spec: Spec | str | Path) -> Spec:
    return spec if isinstance(spec, Spec) else load_spec(spec)


def check_report(spec: Spec | str | Path) -> str:
    """What ``tfcbf-gen check`` prints: agents, dimensions, V_k, tasks, switching instants."""
    spec = _spec(spec)
    lines = [f"spec {spec.name}: {spec.description}".rstrip(": "),
             f"time: horizon {format_number(spec.horizon)} s, dt {format_number(spec.dt)} s "
             f"({spec.steps} periods), integrator {spec.integrator}",
             f"coupling: {spec.coupling.model}", ""]
    for agent in spec.agents:
        m = agent.model
        nbar = sum(spec.agent(n).model.n for n in agent.neighbours)
        lines.append(f"agent {agent.name}: model {m.kind}, n = {m.n} "
                     f"({', '.join(m.states)}), m = {m.m} ({', '.join(m.inputs)})")
        lines.append(f"  V_{agent.name} = {{{', '.join(agent.neighbours)}}}, "
                     f"dim xbar = {nbar}")
        lines.append(f"  task: {to_text(agent.task)}")
        terms = lower(agent)
        lines.append("  switching instants: "
                     + ", ".join(format_number(s) for s in switching_instants(terms)))
        lines.append("")
    return "\n".join(lines).rstrip() + "\n"
