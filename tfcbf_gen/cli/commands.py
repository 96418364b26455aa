"""The bodies of the ``tfcbf-gen`` commands: each one does its job, prints what the user
asked for and returns the exit code, or raises a :class:`~tfcbf_gen.errors.TfcbfError`
that :mod:`tfcbf_gen.cli.main` maps to an exit code.

Results go to stdout (reports, JSON, diffs); progress and "wrote FILE" lines to stderr.
"""

from __future__ import annotations

import sys
from pathlib import Path

from ..design import analysis
from .. import api
from ..harness import run as c_harness
from ..harness.folder import controller_files
from ..io.folders import diff_folder, write_folder
from ..report import texts as reports
from ..io import columns as schema
from ..errors import CheckFailed, SpecError, TfcbfError
from ..spec.types import Spec


def _print(text: str = "") -> None:
    sys.stdout.write(text + "\n")


def check(spec_path) -> int:
    _print(reports.check_report(api.build(spec_path)))
    return 0


def bounds(spec_path, as_json: bool) -> int:
    _print(reports.bounds_report(api.build(spec_path), as_json=as_json))
    return 0


def _write_trajectory(traj, path: Path) -> None:
    from ..io.trajio import write_csv
    write_csv(path, traj.columns(), traj.matrix())


def simulate(spec_path, backend: str, qp: str, output, plots, as_json: bool = False) -> int:
    design = api.build(spec_path)
    spec = design.spec
    d = api.deltas(design, qp)
    out = Path(output) if output else Path("out") / spec.name / "trajectory.csv"
    if out.is_dir():
        raise TfcbfError(f"{out} is a directory; give a file name for the trajectory CSV")
    if plots and Path(plots).exists() and not Path(plots).is_dir():
        raise TfcbfError(f"{plots} exists and is not a directory; give a folder for the figures")
    if backend == "python":
        from ..control.sim import simulate as run
        traj = run(design, {k: v.value for k, v in d.items()}, qp, progress=True)
        _write_trajectory(traj, out)
        source = traj
    else:
        if qp != "tiny":
            raise TfcbfError("the C backend always uses the exact QP; drop --qp osqp")
        source = c_harness.run_c(design, d, out)
    if spec.safety is not None:
        from ..report.safety import report_safety
        report_safety(spec, source)
    sys.stderr.write(f"wrote {out}\n")
    if plots:
        _plot(source, design, d, Path(plots))
    from ..control.chatter import summary_json, summary_text, table_chatter
    result = table_chatter(spec, source)
    _print(reports.to_json(summary_json(result, out)) if as_json else summary_text(result))
    return 0


def _plot(data, design, d, out: Path) -> None:
    """The figures of ``simulate --plots`` and ``plot --spec`` (one function, so they are the
    same): -eps_max^k and T_k from the exact fixed-time bound with the delta_k in use."""
    from ..report.plots import plot_all
    bound = {k: analysis.fixed_time_bounds(design, design.agent(k), v.value)["exact"]
             for k, v in d.items()} if design is not None else {}
    paths = plot_all(data, spec=design.spec if design else None, design=design,
                     eps_max={k: b["target"] for k, b in bound.items()},
                     fixed_time={k: b["T"] for k, b in bound.items()}, out_dir=out,
                     warn=lambda note: sys.stderr.write(f"warning: {note}\n"))
    for p in paths:
        sys.stderr.write(f"wrote {p}\n")


def generate(spec_path, out, check: bool) -> int:
    design = api.build(spec_path)
    spec = design.spec
    target = Path(out) if out else Path("generated") / spec.name
    if target.exists() and not target.is_dir():
        raise TfcbfError(f"{target} exists and is not a directory; give a folder for the C files")
    files = controller_files(design, api.deltas(design))
    if check:
        diff = diff_folder(files, target)
        if diff:
            sys.stdout.write("\n".join(diff) + "\n")
            raise CheckFailed(f"{target} differs from a fresh generation; run "
                              f"`tfcbf-gen generate {spec_path} -o {target}` and commit it")
        sys.stderr.write(f"{target} is up to date\n")
        return 0
    write_folder(files, target)
    sys.stderr.write(f"wrote {target} ({len(files)} files)\n")
    return 0


def compare(spec_path, as_json: bool, qp: str) -> int:
    data = reports.compare_data(api.build(spec_path), qp)
    _print(reports.to_json(data) if as_json else reports.compare_text(data))
    if not data["passed"]:
        raise CheckFailed(f"Python and C differ beyond {data['tolerance']:g} in "
                          f"{', '.join(data['failed_columns'])}")
    return 0


def _read_trajectory(trajectory, spec: Spec | None = None):
    """The trajectory CSV as a Table; a format error names the CSV, not the spec.  With a
    spec, the CSV's sample spacing must be the spec's dt (a file judged against a spec)."""
    from ..io.trajio import read_csv
    try:
        return read_csv(trajectory, dt=spec.dt if spec is not None else None)
    except SpecError as exc:
        exc.filename = str(trajectory)
        raise


def _check_columns(table, spec: Spec, filename: str) -> None:
    """The trajectory has every column the spec's agents need."""
    for a in spec.agents:
        needed = schema.agent_columns(a.name, a.model.n, a.model.m)
        missing = [c for c in needed if c not in table.columns]
        if missing:
            exc = SpecError("line 1", f"the trajectory has no column {missing[0]!r} (agent "
                                      f"'{a.name}' of the spec needs {', '.join(needed)})")
            exc.filename = filename
            raise exc


def robustness(spec_path, trajectory, as_json: bool) -> int:
    from ..report.robustness import robustness_json
    spec = api.load_spec(spec_path)
    table = _read_trajectory(trajectory, spec)
    result = api.robustness(spec, table)
    _print(reports.to_json(robustness_json(result)) if as_json
           else reports.robustness_text(result))
    return 0


def plot(trajectory, spec_path, out) -> int:
    spec = api.load_spec(spec_path) if spec_path else None
    table = _read_trajectory(trajectory, spec)
    if spec is not None:
        _check_columns(table, spec, str(trajectory))
    design = api.build(spec) if spec else None
    t = table.column("t")
    if spec is not None and (t[0] > 0.0 or t[-1] < spec.horizon * (1.0 - 1e-12)):
        sys.stderr.write(f"warning: {trajectory} covers t = {t[0]:g} .. {t[-1]:g} s, not the "
                         f"spec's 0 .. {spec.horizon:g} s; the figures show only that span and "
                         "say nothing about the rest\n")
    _plot(table, design, api.deltas(design) if design else {}, Path(out))
    return 0
