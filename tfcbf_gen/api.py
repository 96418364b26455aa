"""The importable API behind the command line: one function per user task.

    from tfcbf_gen import load_spec, build, simulate, generate, robustness
    spec = load_spec("specs/paper_example.toml")
    design = build(spec)                      # Steps A-C: H^k and its derivatives
    traj = simulate(design)                   # Python closed loop (exact QP)
    folder = generate(design, "generated/x")  # the C controller
    print(robustness(spec, traj)["r1"].robustness)
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

from . import analysis, barrier, codegen
from .errors import SpecError, TfcbfError
from .printer import format_number, to_text
from .spec import Spec, load_spec

# Python vs C closed-loop tolerances on the states (issue targets): exact QP on both sides,
# or OSQP on the Python side.
TOLERANCE = {"tiny": 1e-9, "osqp": 1e-5}


def to_json(data) -> str:
    """Standard JSON (sorted keys): NaN and infinities, which JSON cannot carry, become null."""
    def clean(v):
        if isinstance(v, float) and not math.isfinite(v):
            return None
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [clean(x) for x in v]
        return v
    return json.dumps(clean(data), sort_keys=True, indent=2, allow_nan=False)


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


# ------------------------------------------------------------------------------ reports


def check_report(spec: Spec | str | Path) -> str:
    """What ``tfcbf-gen check`` prints: agents, dimensions, V_k, tasks, switching instants,
    and every parameter the barrier construction chose."""
    spec = _spec(spec)
    design = barrier.build(spec)
    lines = [f"spec {spec.name}: {spec.description}".rstrip(": "),
             f"time: horizon {format_number(spec.horizon)} s, dt {format_number(spec.dt)} s "
             f"({spec.steps} periods), integrator {spec.integrator}",
             f"coupling: {spec.coupling.model}", ""]
    for ab in design.agents:
        agent = ab.agent
        m = agent.model
        t = agent.tuning
        lines.append(f"agent {agent.name}: model {m.kind}, n = {m.n} "
                     f"({', '.join(m.states)}), m = {m.m} ({', '.join(m.inputs)})")
        lines.append(f"  V_{agent.name} = {{{', '.join(agent.neighbours)}}}, "
                     f"dim xbar = {ab.nbar}")
        lines.append(f"  task: {to_text(agent.task)}")
        lines.append(f"  tuning: alpha {t.alpha:g}, beta {t.beta:g}, mu {t.mu:g}, eta {t.eta:g}, "
                     f"C~ {t.c_tilde:g}, delta {'auto' if t.delta is None else t.delta}, "
                     f"slack weight {t.slack_weight:g}")
        lines.append(f"  barrier terms ({agent.barrier.gamma} gamma, init "
                     f"{agent.barrier.init}, predicate form {agent.barrier.predicate_form}):")
        for j, d in enumerate(ab.terms):
            lines.append(f"    b{j + 1} = {d.h_text} - gamma{j + 1}(t)   [{d.term.role} of "
                         f"operator {d.term.operator + 1}]")
            lines.append(f"         sup h = {d.r:.6g}, gamma_0 = {d.gamma_0:.6g}, gamma_inf = "
                         f"{d.gamma_inf:.6g}, l = {d.decay:.6g}, t* = {d.tstar:g}, "
                         f"active for t <= {d.term.deactivation:g}")
        lines.append("  switching instants: "
                     + ", ".join(format_number(s) for s in ab.switching))
        lines.append("")
    for w in design.warnings:
        lines.append(f"warning: {w}")
    return "\n".join(lines).rstrip() + "\n"


def bounds_data(spec: Spec | str | Path, qp: str = "tiny") -> dict:
    """Everything ``tfcbf-gen bounds`` reports, as a JSON-ready dict."""
    design = build(spec)
    chosen = deltas(design, qp)
    traj_est = None
    out = {}
    for ab in design.agents:
        a = ab.agent
        est = {"fixed": a.tuning.delta,
               "analytic": analysis.delta_analytic(design, ab).value,
               "sampled": analysis.delta_sampled(design, ab).value}
        if chosen[a.name].method == "trajectory":
            est["trajectory"] = chosen[a.name].value
        else:
            if traj_est is None:
                traj_est, _, _ = analysis.delta_trajectory(design, qp)
            est["trajectory"] = traj_est[a.name].value
        d = chosen[a.name]
        tops = analysis.barrier_tops(design, ab)
        rho = analysis.rho_condition(design, ab, tops=tops)
        top = analysis.rho_condition(design, ab, d.value, tops=tops)
        ne = analysis.nonempty(design, ab)
        entry = {"delta": d.value, "delta_method": d.method, "delta_note": d.note,
                 "delta_estimates": est, "delta_gradient": design.spec.analysis.delta_gradient,
                 "alpha": a.tuning.alpha, "beta": a.tuning.beta, "mu": a.tuning.mu,
                 "rho_condition": {"passed": rho.passed, "margin": rho.margin, "at": rho.where},
                 "rho_condition_with_delta": {"passed": top.passed, "margin": top.margin,
                                              "at": top.where},
                 "nonempty": {"passed": ne.passed, "margin": ne.margin, "at": ne.where},
                 "warnings": [w for w in ab.warnings]}
        entry.update(analysis.fixed_time_bounds(design, ab, d.value))
        out[a.name] = entry
    return {"agents": out}


def bounds_report(spec, as_json: bool = False) -> str:
    data = bounds_data(spec)
    if as_json:
        return to_json(data)
    lines = []
    for name, e in data["agents"].items():
        p, x = e["paper"], e["exact"]
        est = ", ".join(f"{k} {v:.4g}" if v is not None else f"{k} n/a"
                        for k, v in e["delta_estimates"].items())
        lines += [f"agent {name}: delta = {e['delta']:.6g} ({e['delta_method']}; {est})",
                  f"  paper (Prop. 1, eq. (T)): branch {p['branch']}, eps_max = "
                  f"{p['eps_max']:.6g}, T = {p['T']:.6g} s",
                  f"  exact: V* = {x['V_star']:.6g}, T to reach {x['target']:.6g} = "
                  f"{x['T']:.6g} s"]
        if "paper_corrected" in e:
            c = e["paper_corrected"]
            lines.append(f"  paper, first branch corrected (k = {c['k']:g}): T = {c['T']:.6g} s "
                         f"to reach {c['eps_max']:.6g}")
        g = e["guarantee"]
        verdict = ("satisfaction guaranteed" if g["satisfaction_guaranteed"] else
                   "only least violation guaranteed")
        lines.append(f"  guarantee: {verdict} (worst h_j(t*) - level = {g['worst_margin']:.4g}"
                     + (f"; deadlines before T: {len(g['deadlines_before_T'])}"
                        if g["deadlines_before_T"] else "") + ")")
        r, n = e["rho_condition"], e["nonempty"]
        lines.append(f"  rho condition: {'passed' if r['passed'] else 'FAILED'}, margin "
                     f"chi = {r['margin']:.4g} ({r['at']})")
        r2 = e["rho_condition_with_delta"]
        lines.append(f"  rho condition with delta (QP feasible at the top without slack): "
                     f"{'passed' if r2['passed'] else 'FAILED'}, margin {r2['margin']:.4g} "
                     f"({r2['at']})" + ("" if r2["passed"] else
                                        "; expect slack or an oscillating sampled loop there"))
        lines.append(f"  non-empty interior: {'passed' if n['passed'] else 'FAILED'}, margin "
                     f"{n['margin']:.4g} ({n['at']})")
        lines += [f"  warning: {w}" for w in e["warnings"]]
    return "\n".join(lines)


# -------------------------------------------------------------------------- simulations


def _write_trajectory(traj, path: Path) -> None:
    from .trajio import write_csv
    write_csv(path, traj.columns(), traj.matrix())


def simulate_command(spec_path, backend: str, qp: str, output, plots) -> Path:
    spec = _spec(spec_path)
    design = barrier.build(spec)
    d = deltas(design, qp)
    out = Path(output) if output else Path("out") / spec.name / "trajectory.csv"
    if out.is_dir():
        raise TfcbfError(f"{out} is a directory; give a file name for the trajectory CSV")
    if plots and Path(plots).exists() and not Path(plots).is_dir():
        raise TfcbfError(f"{plots} exists and is not a directory; give a folder for the figures")
    if backend == "python":
        from .sim import simulate as run
        traj = run(design, {k: v.value for k, v in d.items()}, qp, progress=True)
        _write_trajectory(traj, out)
        source = traj
    else:
        if qp != "tiny":
            raise TfcbfError("the C backend always uses the exact QP; drop --qp osqp")
        source = run_c(design, d, out)
    if plots:
        from .plots import plot_all
        eps = {k: analysis.fixed_time_bounds(design, design.agent(k), v.value)["exact"]["target"]
               for k, v in d.items()}
        plot_all(source, spec=spec, design=design, eps_max=eps, out_dir=Path(plots))
    sys.stderr.write(f"wrote {out}\n")
    return out


def harness_dir() -> Path:
    here = Path(__file__).resolve().parent.parent / "harness"
    if not (here / "tfcbf_harness.c").is_file():
        raise TfcbfError(f"the C harness sources are not at {here}; run from a checkout "
                         "of the repository (pip install -e .)")
    return here


def build_harness(design: barrier.Design, delta) -> Path:
    """Generate the controller into a cache folder keyed by its content and build the C
    harness against it with make; returns the executable (reused when nothing changed)."""
    from .harnessbuild import build
    return build(design.spec.name, codegen.generate_files(design, delta), harness_dir())


def run_c(design: barrier.Design, delta, out: Path):
    """Run the C closed loop; writes the CSV to ``out`` and returns it as a Table."""
    from .trajio import read_csv
    from .fsio import atomic_file
    exe = build_harness(design, delta)
    with atomic_file(out, "trajectory CSV") as fh:  # the harness writes to stdout
        try:
            proc = subprocess.run([str(exe), "-"], stdout=fh, stderr=subprocess.PIPE, text=True)
        except OSError as exc:
            raise TfcbfError(f"cannot run the C harness {exe}: {exc.strerror or exc}") from None
        if proc.returncode != 0:
            if proc.returncode == -2:
                raise KeyboardInterrupt
            raise TfcbfError("the C harness failed: " + (proc.stderr.strip() or (
                f"killed by signal {-proc.returncode}" if proc.returncode < 0 else
                f"exit status {proc.returncode}, no message")))
    return read_csv(out)


def compare_data(spec, qp: str = "tiny") -> dict:
    """Python (``qp``) vs C (exact QP) closed loops with the same delta: max deviations."""
    import math
    import tempfile

    import numpy as np
    spec = _spec(spec)
    design = barrier.build(spec)
    d = deltas(design, "tiny")
    from .sim import simulate as run
    py = run(design, {k: v.value for k, v in d.items()}, qp, progress="Python closed loop")
    with tempfile.TemporaryDirectory() as tmp:
        c = run_c(design, d, Path(tmp) / "c.csv")

    def worst(diff) -> float:  # a NaN on either side is an infinite deviation, not none
        diff = np.abs(diff)
        return math.inf if np.isnan(diff).any() else float(np.max(diff, initial=0.0))

    ct = c.column("t")
    if len(ct) != len(py.t) or not np.array_equal(ct, py.t):
        raise TfcbfError(f"the C trajectory has {len(ct)} samples to t = {ct[-1]:g} s, the "
                         f"Python one {len(py.t)} to t = {py.t[-1]:g} s; refusing to compare "
                         "runs that do not cover the same times")
    err = {"x": 0.0, "u": 0.0, "H": 0.0}
    for a in spec.agents:
        n = a.name
        err["x"] = max(err["x"], worst(py.x[n] - c.block(n, "x")))
        err["u"] = max(err["u"], worst(py.u[n] - c.block(n, "u")))
        hp, hc = py.H[n], c.column(f"{n}.H")
        both_inf = np.isinf(hp) & np.isinf(hc) & (np.sign(hp) == np.sign(hc))
        with np.errstate(invalid="ignore"):  # inf - inf where both_inf masks it
            err["H"] = max(err["H"], worst(np.where(both_inf, 0.0, hp - hc)))
    return {"max_abs_state_error": err["x"], "max_abs_input_error": err["u"],
            "max_abs_H_error": err["H"], "qp": qp, "samples": int(len(py.t)),
            "tolerance": TOLERANCE[qp], "passed": err["x"] <= TOLERANCE[qp]}


def compare_command(spec_path, as_json: bool, qp: str) -> int:
    from .cli import CheckFailed
    data = compare_data(spec_path, qp)
    if as_json:
        print(to_json(data))
    else:
        print(f"Python ({qp} QP) vs C (exact QP), {data['samples']} samples:\n"
              f"  max |x_py - x_c| = {data['max_abs_state_error']:.3e}\n"
              f"  max |u_py - u_c| = {data['max_abs_input_error']:.3e}\n"
              f"  max |H_py - H_c| = {data['max_abs_H_error']:.3e}\n"
              f"  tolerance on states: {data['tolerance']:g} -> "
              f"{'ok' if data['passed'] else 'EXCEEDED'}")
    if not data["passed"]:
        raise CheckFailed(f"error: state deviation {data['max_abs_state_error']:.3e} exceeds "
                          f"{data['tolerance']:g}")
    return 0


def generate_command(spec_path, out, check: bool) -> int:
    from .cli import CheckFailed
    spec = _spec(spec_path)
    design = barrier.build(spec)
    target = Path(out) if out else Path("generated") / spec.name
    if target.exists() and not target.is_dir():
        raise TfcbfError(f"{target} exists and is not a directory; give a folder for the C files")
    files = codegen.generate_files(design, deltas(design))
    if check:
        diff = codegen.diff_folder(files, target)
        if diff:
            sys.stdout.write("\n".join(diff) + "\n")
            raise CheckFailed(f"error: {target} differs from a fresh generation; run "
                              f"`tfcbf-gen generate {spec_path} -o {target}` and commit it")
        sys.stderr.write(f"{target} is up to date\n")
        return 0
    codegen.write_folder(files, target)
    sys.stderr.write(f"wrote {target} ({len(files)} files)\n")
    return 0


def _check_columns(table, spec: Spec, filename: str) -> None:
    """The trajectory has every column the spec's agents need."""
    for a in spec.agents:
        needed = ([f"{a.name}.x{i}" for i in range(a.model.n)]
                  + [f"{a.name}.u{i}" for i in range(a.model.m)] + [f"{a.name}.H", f"{a.name}.eps"])
        missing = [c for c in needed if c not in table.columns]
        if missing:
            exc = SpecError("line 1", f"the trajectory has no column {missing[0]!r} (agent "
                                      f"'{a.name}' of the spec needs {', '.join(needed)})")
            exc.filename = filename
            raise exc


def robustness_report(spec_path, trajectory, as_json: bool) -> str:
    from .robustness import robustness as rob, robustness_json
    from .trajio import read_csv
    spec = _spec(spec_path)
    try:
        table = read_csv(trajectory)
    except SpecError as exc:
        exc.filename = str(trajectory)
        raise
    result = rob(spec, table)
    if as_json:
        return to_json(robustness_json(result))
    lines = []
    for name, r in result.items():
        if r.satisfied is None:
            lines.append(f"agent {name}: robustness undetermined ({r.reason})")
        else:
            lines.append(f"agent {name}: robustness {r.robustness:.6g} "
                         f"({'satisfied' if r.satisfied else 'violated'})")
        lines += [f"  {o.robustness:12.6g}  {o.text}" if o.covered else
                  f"  {'not covered':>12}  {o.text}" for o in r.operators]
    return "\n".join(lines)


def plot_command(trajectory, spec, out) -> list[Path]:
    from .plots import plot_all
    from .trajio import read_csv
    try:
        table = read_csv(trajectory)
    except SpecError as exc:
        exc.filename = str(trajectory)
        raise
    s = _spec(spec) if spec else None
    if s is not None:
        _check_columns(table, s, str(trajectory))
    design = barrier.build(s) if s else None
    t = table.column("t")
    if s is not None and (t[0] > 0.0 or t[-1] < s.horizon * (1.0 - 1e-12)):
        sys.stderr.write(f"warning: {trajectory} covers t = {t[0]:g} .. {t[-1]:g} s, not the "
                         f"spec's 0 .. {s.horizon:g} s; the figures show only that span and "
                         "say nothing about the rest\n")
    paths = plot_all(table, spec=s, design=design, eps_max=None, out_dir=Path(out))
    for p in paths:
        sys.stderr.write(f"wrote {p}\n")
    return paths
