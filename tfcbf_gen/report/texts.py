"""Report formatting: the text and data each command prints (JSON through :mod:`tfcbf_gen.io.jsonio`).

Everything here returns strings or JSON-ready dicts and never prints; the command bodies in
:mod:`tfcbf_gen.cli.commands` decide where the output goes.
"""

from __future__ import annotations

import math
from pathlib import Path

from ..design import analysis
from ..control import closed_loop
from ..harness import run as c_harness
from . import design as design_report, lookahead
from ..io import columns as schema
from ..io.jsonio import to_json
from ..errors import TfcbfError
from ..synthesis.barrier import Design
from ..lang.printer import format_number, to_text


# Python vs C closed-loop tolerances, on every column of the trajectory (t, x, u, H, eps):
# with the exact QP on both sides the two loops are the same floating-point computation, so
# they must agree bit for bit; with OSQP on the Python side, to 1e-5.
TOLERANCE = {"tiny": 0.0, "osqp": 1e-5}
COMPARED = ("t", "x", "u", "H", "eps")


# ------------------------------------------------------------------------------ check


def check_report(design: Design) -> str:
    """What ``tfcbf-gen check`` prints for a built spec: agents, dimensions, V_k, tasks,
    switching instants, and every parameter the barrier construction chose."""
    spec = design.spec
    lines = [f"spec {spec.name}: {spec.description}".rstrip(": "),
             f"time: horizon {format_number(spec.horizon)} s, dt {format_number(spec.dt)} s "
             f"({spec.steps} periods), integrator {spec.integrator}",
             f"coupling: {spec.coupling.model}", ""]
    if spec.safety is not None:
        from .safety import check_lines
        lines[-1:-1] = check_lines(design)
    for ab in design.agents:
        agent = ab.agent
        m = agent.model
        t = agent.tuning
        lines.append(f"agent {agent.name}: model {m.kind}, n = {m.n} "
                     f"({', '.join(m.states)}), m = {m.m} ({', '.join(m.inputs)})")
        lines.append(f"  V_{agent.name} = {{{', '.join(agent.neighbours)}}}, "
                     f"dim xbar = {ab.nbar}")
        lines.append(f"  task: {to_text(agent.task)}")
        lines += lookahead.check_lines(spec, ab)
        lines.append(f"  tuning: alpha {t.alpha:g}, beta {t.beta:g}, mu {t.mu:g}, eta {t.eta:g}, "
                     f"C~ {t.c_tilde:g}, delta {'auto' if t.delta is None else t.delta}, "
                     f"slack weight {t.slack_weight:g}")
        lines.append(f"  QP row: constraint {t.constraint}"
                     + (f" (sampled_step {t.sampled_step:g} at dt {format_number(spec.dt)} s)"
                        if t.constraint == "sampled" else
                        " (the paper's (CLF) at the samples; warning: its sampled loop may "
                        "alternate near the top of the barrier, see bounds)"))
        rep = design.report
        init = ("designed (from x0)" if rep is not None and any(
            c.name.startswith("gamma_0[") and c.source == "designed"
            for c in rep.agent(agent.name).choices) else agent.barrier.init)
        lines.append(f"  barrier terms ({agent.barrier.gamma} gamma, init "
                     f"{init}, predicate form {agent.barrier.predicate_form}):")
        for j, d in enumerate(ab.terms):
            lines.append(f"    b{j + 1} = {d.h_text} - gamma{j + 1}(t)   [{d.term.role} of "
                         f"operator {d.term.operator + 1}]")
            lines.append(f"         sup h = {d.r:.6g}, gamma_0 = {d.gamma_0:.6g}, gamma_inf = "
                         f"{d.gamma_inf:.6g}, l = {d.decay:.6g}, t* = {d.tstar:g}, "
                         f"active for t <= {d.term.deactivation:g}")
        lines.append("  switching instants: "
                     + ", ".join(format_number(s) for s in ab.switching))
        lines.append("")
    lines += design_report.check_lines(design)
    for w in design.warnings:
        lines.append(f"warning: {w}")
    return "\n".join(lines).rstrip() + "\n"


# ----------------------------------------------------------------------------- bounds


def bounds_data(design: Design, qp: str = "tiny") -> dict:
    """Everything ``tfcbf-gen bounds`` reports for a built spec, as a JSON-ready dict."""
    chosen = closed_loop.resolve_deltas(design, qp)
    traj_est = None
    out = {}
    samp = closed_loop.team_sampled(design, {k: v.value for k, v in chosen.items()}, qp)
    for ab in design.agents:
        a = ab.agent
        est = {"fixed": a.tuning.delta,
               "analytic": analysis.delta_analytic(design, ab).value,
               "sampled": analysis.delta_sampled(design, ab).value}
        if chosen[a.name].method == "trajectory":
            est["trajectory"] = chosen[a.name].value
        else:
            if traj_est is None:
                traj_est, _, _ = closed_loop.delta_trajectory(design, qp)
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
        entry["constraint"] = a.tuning.constraint
        entry["sampled_loop"] = samp[a.name]
        entry["warnings"] += samp[a.name]["warnings"]
        if a.tuning.constraint == "continuous" and not top.passed:
            entry["warnings"].append(f"{a.name}: constraint = \"continuous\" and the rho "
                                     "condition with delta fails: the sampled loop is likely "
                                     "to alternate near the top of the barrier")
        design_report.verdict(design, a.name, entry)
        if design.report is not None:
            entry["design"] = design_report.agent_json(design, a.name)
        if design.spec.safety is not None:
            from .safety import bounds_entry
            bounds_entry(design.spec, ab, entry)
        lookahead.bounds_entry(design.spec, ab, entry)
        out[a.name] = entry
    for name, changes in design_report.suggestions(design).items():
        out[name]["design_would_change"] = changes
    return {"agents": out, "team": design_report.team_json(design)}


def bounds_report(design: Design, as_json: bool = False) -> str:
    """What ``tfcbf-gen bounds`` prints (``as_json``: the JSON of :func:`bounds_data`)."""
    data = bounds_data(design)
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
        if "safety" in e:
            verdict = "task satisfaction not claimed: hard safety rows may override the task"
        elif "velocity_row" in e.get("lookahead", {}):
            verdict = "task satisfaction not claimed: the velocity row may override the task"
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
                                        "; expect slack there" + (
                                            " and an oscillating sampled loop"
                                            if e["constraint"] == "continuous" else
                                            " (the sampled row caps the demand)")))
        lines.append(f"  non-empty interior: {'passed' if n['passed'] else 'FAILED'}, margin "
                     f"{n['margin']:.4g} ({n['at']})")
        s, c = e["sampled_loop"], e["sampled_loop"]["chatter"]
        lines.append(f"  sampled loop (dt = {s['dt']:g} s, constraint {e['constraint']}): "
                     f"one-step rate a3 = {s['a3']:.4g}, V* = {s['V_star']:.4g}; {s['note']}")
        lines.append(f"  sampled loop input: alternating periods "
                     f"{100 * c['alternating_fraction']:.2f} %, longest run {c['longest_run']}")
        if "safety" in e:
            from .safety import bounds_lines
            lines += bounds_lines(e)
        if "lookahead" in e:
            lines += lookahead.bounds_lines(e)
        lines += [f"  warning: {w}" for w in e["warnings"]]
        lines += design_report.bounds_lines(e)
    lines += design_report.team_lines(data)
    return "\n".join(lines)


# ---------------------------------------------------------------------------- compare


def compare_data(design: Design, qp: str = "tiny") -> dict:
    """Python (``qp``) vs C (exact QP) closed loops of a built spec with the same delta:
    the largest deviation of every column."""
    import tempfile

    import numpy as np

    from ..control.sim import simulate as run
    spec = design.spec
    d = closed_loop.resolve_deltas(design, "tiny")
    py = run(design, {k: v.value for k, v in d.items()}, qp, progress="Python closed loop")
    with tempfile.TemporaryDirectory() as tmp:
        c = c_harness.run_c(design, d, Path(tmp) / "c.csv")
    ct = c.column("t")
    if len(ct) != len(py.t):  # equal lengths: differing times are a deviation of column t
        raise TfcbfError(f"the C trajectory has {len(ct)} samples to t = {ct[-1]:g} s, the "
                         f"Python one {len(py.t)} to t = {py.t[-1]:g} s; refusing to compare "
                         "runs that do not cover the same times")

    def worst(diff) -> float:  # a NaN on either side is an infinite deviation, not none
        diff = np.abs(diff)
        return math.inf if np.isnan(diff).any() else float(np.max(diff, initial=0.0))

    err = dict.fromkeys(COMPARED, 0.0)
    err["t"] = worst(py.t - ct)
    for a in spec.agents:
        n = a.name
        err["x"] = max(err["x"], worst(py.x[n] - c.block(n, "x")))
        err["u"] = max(err["u"], worst(py.u[n] - c.block(n, "u")))
        err["eps"] = max(err["eps"], worst(py.eps[n] - c.column(schema.slack(n))))
        hp, hc = py.H[n], c.column(schema.barrier(n))
        both_inf = np.isinf(hp) & np.isinf(hc) & (np.sign(hp) == np.sign(hc))
        with np.errstate(invalid="ignore"):  # inf - inf where both_inf masks it
            err["H"] = max(err["H"], worst(np.where(both_inf, 0.0, hp - hc)))
    tol = TOLERANCE[qp]
    failed = [k for k in COMPARED if not err[k] <= tol]
    return {"max_abs_state_error": err["x"], "max_abs_input_error": err["u"],
            "max_abs_H_error": err["H"], "max_abs_slack_error": err["eps"],
            "max_abs_time_error": err["t"], "qp": qp, "samples": int(len(py.t)),
            "tolerance": tol, "failed_columns": failed, "passed": not failed}


def compare_text(data: dict) -> str:
    """The text of ``tfcbf-gen compare`` for the dict of :func:`compare_data`."""
    qp = data["qp"]
    return (f"Python ({qp} QP) vs C (exact QP), {data['samples']} samples:\n"
            f"  max |x_py - x_c| = {data['max_abs_state_error']:.3e}\n"
            f"  max |u_py - u_c| = {data['max_abs_input_error']:.3e}\n"
            f"  max |H_py - H_c| = {data['max_abs_H_error']:.3e}\n"
            f"  max |eps_py - eps_c| = {data['max_abs_slack_error']:.3e}\n"
            f"  max |t_py - t_c| = {data['max_abs_time_error']:.3e}\n"
            f"  tolerance on every column: {data['tolerance']:g}"
            f"{' (bit for bit)' if data['tolerance'] == 0 else ''} -> "
            f"{'ok' if data['passed'] else 'EXCEEDED'}")


# ------------------------------------------------------------------------- robustness


def robustness_text(result) -> str:
    """The text of ``tfcbf-gen robustness`` for the result of :func:`api.robustness`."""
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


