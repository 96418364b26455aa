"""The importable API: one function per user task.

    from tfcbf_gen import load_spec, build, simulate, generate, robustness
    spec = load_spec("specs/paper_example.toml")
    design = build(spec)                      # Steps A-C: H^k and its derivatives
    traj = simulate(design)                   # Python closed loop (exact QP)
    folder = generate(design, "generated/x")  # the C controller
    print(robustness(spec, traj)["r1"].robustness)

The command line (:mod:`tfcbf_gen.cli`) is built on these functions; the reports it prints
are in :mod:`tfcbf_gen.reports`, the C closed loop in :mod:`tfcbf_gen.c_harness`.
"""

from __future__ import annotations

from pathlib import Path

from . import analysis, barrier, codegen
from .spec import Spec, load_spec

__all__ = ["load_spec", "build", "deltas", "simulate", "generate", "robustness"]


def _spec(spec: Spec | str | Path) -> Spec:
    return spec if isinstance(spec, Spec) else load_spec(spec)


def build(spec: Spec | str | Path) -> barrier.Design:
    """Steps A-C for every agent (see :mod:`tfcbf_gen.barrier`)."""
    return barrier.build(_spec(spec))


def _design(x) -> barrier.Design:
    return x if isinstance(x, barrier.Design) else build(x)


def deltas(design: barrier.Design, qp: str = "tiny") -> dict[str, analysis.DeltaEstimate]:
    """The delta_k each controller uses (the spec's number or [analysis].delta_method)."""
    return analysis.resolve_deltas(design, qp)


def simulate(design, qp: str = "tiny", delta: dict[str, float] | None = None, progress=False):
    """Python closed loop; ``delta`` defaults to :func:`deltas`."""
    from .sim import simulate as run
    design = _design(design)
    if delta is None:
        delta = {k: v.value for k, v in deltas(design, qp).items()}
    return run(design, delta, qp, progress=progress)


def generate(design, out: str | Path | None = None,
             delta: dict[str, analysis.DeltaEstimate] | None = None) -> Path:
    """Write the C controller folder (default ``generated/<name>``); returns its path."""
    design = _design(design)
    out = Path(out) if out is not None else Path("generated") / design.spec.name
    files = codegen.generate_files(design, delta or deltas(design))
    codegen.write_folder(files, out)
    return out


def robustness(spec, trajectory):
    from .robustness import robustness as rob
    return rob(_spec(spec), trajectory)
