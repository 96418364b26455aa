"""The importable API: one function per user task.

    from tfcbf_gen import load_spec, build, simulate, generate, robustness
    spec = load_spec("specs/paper_example.toml")
    design = build(spec)                      # Steps A-C: H^k and its derivatives
    traj = simulate(design)                   # Python closed loop (exact QP)
    folder = generate(design, "out/x")        # the C controller folder
    print(robustness(spec, traj)["r1"].robustness)

The command line (:mod:`tfcbf_gen.cli.main`) is built on these functions; the reports it prints
are in :mod:`tfcbf_gen.report.texts`, the C closed loop in :mod:`tfcbf_gen.harness.run`.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Mapping

from .design import analysis
from .errors import TfcbfError
from .spec.load import load_spec
from .spec.types import Spec
from .synthesis import barrier

__all__ = ["load_spec", "build", "deltas", "simulate", "generate", "robustness", "DeltaLike"]


DeltaLike = Mapping[str, "float | analysis.DeltaEstimate"]


def _spec(spec: Spec | str | Path) -> Spec:
    return spec if isinstance(spec, Spec) else load_spec(spec)


def build(spec: Spec | str | Path, policy: str | None = None) -> barrier.Design:
    """The designed controller: Steps A-C for every agent with the values the spec leaves
    out chosen by the design policy (:func:`tfcbf_gen.design.pipeline.build`; ``policy``
    overrides ``[design] policy``: ``"auto"``, the default, or ``"fixed"``)."""
    from .control.closed_loop import build as run
    return run(_spec(spec), policy)


def _design(x) -> barrier.Design:
    return x if isinstance(x, barrier.Design) else build(x)


def deltas(design: barrier.Design, qp: str = "tiny") -> dict[str, analysis.DeltaEstimate]:
    """The delta_k each controller uses (the spec's number or [analysis].delta_method)."""
    from .control.closed_loop import resolve_deltas
    return resolve_deltas(_design(design), qp)


def _estimates(design: barrier.Design, delta: DeltaLike | None,
               qp: str) -> dict[str, analysis.DeltaEstimate]:
    """``delta`` as DeltaEstimates for every agent (numbers become method "given")."""
    if delta is None:
        return deltas(design, qp)
    out = {}
    for a in design.spec.agents:
        if a.name not in delta:
            raise TfcbfError(f"delta has no value for agent {a.name!r}")
        v = delta[a.name]
        if not isinstance(v, analysis.DeltaEstimate):
            v = analysis.DeltaEstimate("given", float(v), "passed to the library")
        if v.value is None or not math.isfinite(v.value) or v.value < 0:
            raise TfcbfError(f"delta of agent {a.name!r} must be a finite number >= 0, "
                             f"got {v.value!r}")
        out[a.name] = v
    return out


def simulate(design, qp: str = "tiny", delta: DeltaLike | None = None, progress: bool = False):
    """Python closed loop (:class:`tfcbf_gen.control.sim.Trajectory`); ``delta`` maps each agent to
    a number or a DeltaEstimate, by default :func:`deltas`."""
    from .control.sim import simulate as run
    design = _design(design)
    d = _estimates(design, delta, qp)
    return run(design, {k: v.value for k, v in d.items()}, qp, progress=progress)


def generate(design, out: str | Path | None = None, delta: DeltaLike | None = None) -> Path:
    """Write the C controller folder (default ``generated/<name>``); returns its path.
    ``delta`` as for :func:`simulate`."""
    design = _design(design)
    out = Path(out) if out is not None else Path("generated") / design.spec.name
    from .harness.folder import controller_files
    from .io.folders import write_folder
    write_folder(controller_files(design, _estimates(design, delta, "tiny")), out)
    return out


def robustness(spec, trajectory):
    """STL robustness of each agent's task on ``trajectory`` (a Trajectory or a CSV Table):
    ``{agent: AgentRobustness}`` (:mod:`tfcbf_gen.report.robustness`)."""
    from .report.robustness import robustness as rob
    return rob(_spec(spec), trajectory)
