"""What ``check`` and ``bounds`` say about the design step (:mod:`tfcbf_gen.design.auto`): each
designed value and the condition that bound it, the team conflicts, why an agent is not
guaranteed, and, for a spec that fixes its tuning, what the design would change."""

from __future__ import annotations

import math
from dataclasses import replace

from ..synthesis.barrier import Design
from ..design.auto import DesignReport


def check_lines(design: Design) -> list[str]:
    """The design section of ``tfcbf-gen check``."""
    rep: DesignReport | None = design.report
    if rep is None:
        return []
    lines = ["design (given: kept from the spec; designed: chosen by the design step):"]
    for ad in rep.agents:
        lines.append(f"  agent {ad.name}:")
        for c in ad.choices:
            value = f"{c.value:<12.6g}" if isinstance(c.value, float) else f"{c.value:<12}"
            lines.append(f"    {c.name:<16} {value} {c.source:<8} {c.reason}")
        lines += [f"    impossible: {w}" for w in ad.impossible]
        lines += [f"    shortfall: {w}" for w in ad.shortfalls]
    for c in rep.conflicts:
        lines.append(f"warning: team conflict: {c.message}")
    return lines + [""]


def agent_json(design: Design, name: str) -> dict:
    ad = design.report.agent(name)
    return {"choices": [{"name": c.name, "value": c.value, "source": c.source,
                         "reason": c.reason} for c in ad.choices],
            "room": ad.room, "residual": ad.residual, "fixed_time": ad.fixed_time,
            "delta_design": ad.delta_design, "impossible": list(ad.impossible),
            "shortfalls": list(ad.shortfalls)}


def verdict(design: Design, name: str, entry: dict) -> None:
    """Complete ``entry["guarantee"]``: satisfaction is guaranteed only when the fixed-time
    statement gives it *and* every condition it rests on holds; the reasons otherwise."""
    g = entry["guarantee"]
    reasons = []
    if g["deadlines_before_T"]:
        reasons.append(f"deadlines before T (from x0: {g['T_from_x0']:.4g} s): "
                       + ", ".join(g["deadlines_before_T"]))
    if not g["worst_margin"] >= 0:
        reasons.append(f"gamma_j(t*_j) - level = {g['worst_margin']:.4g} < 0: the residual "
                       "is not absorbed by the margin")
    for key, what in (("rho_condition", "rho condition"),
                      ("rho_condition_with_delta", "rho condition with delta"),
                      ("nonempty", "non-empty interior")):
        if not entry[key]["passed"]:
            reasons.append(f"{what} fails (margin {entry[key]['margin']:.4g}, "
                           f"{entry[key]['at']})")
    reasons += _sampled_reasons(design, name, entry)
    rep = design.report
    if rep is not None:
        ad = rep.agent(name)
        reasons += [f"impossible: {w}" for w in ad.impossible]
        reasons += list(ad.shortfalls)
        reasons += [f"team conflict: {c.message}" for c in rep.conflicts_of(name)]
    g["reasons"] = reasons
    g["satisfaction_guaranteed"] = not reasons


def _sampled_reasons(design: Design, name: str, entry: dict) -> list[str]:
    """The same statement for the sampled loop at the spec's dt (``entry["sampled_loop"]``,
    :mod:`tfcbf_gen.design.sampled`): its level replaces the continuous one in the margin
    ``gamma_j(t*_j) - level``, and its time in the deadline test when x0 starts outside."""
    s = entry.get("sampled_loop")
    if not s:
        return []
    dt = design.spec.dt
    if not s.get("guaranteed"):
        return [f"the sampled loop at dt = {dt:g} s is not guaranteed (largest dt for which "
                f"it is: {s.get('dt_max')})"]
    terms = design.agent(name).terms
    margin = min(d.gamma(d.tstar) for d in terms) - s["level"]
    entry["guarantee"]["worst_margin_sampled"] = margin
    out = []
    if margin < 0:
        out.append(f"at dt = {dt:g} s the sampled loop keeps H >= -{s['level']:.4g}, more "
                   f"than gamma_j(t*_j) absorbs (margin {margin:.4g})")
    if entry["guarantee"]["T_from_x0"] > 0 and any(d.tstar < s["T"] for d in terms):
        out.append(f"at dt = {dt:g} s deadlines come before the sampled loop's T = "
                   f"{s['T']:.4g} s")
    return out


def team_json(design: Design) -> dict:
    rep = design.report
    return {"conflicts": [c.as_json() for c in rep.conflicts] if rep is not None else []}


def suggestions(design: Design) -> dict[str, list[dict]]:
    """For agents whose spec fixes values: what the design step would choose instead
    (the spec with every tuning value "auto"), value by value."""
    from ..control.closed_loop import build
    spec = design.spec
    if not any(a.tuning.given - {"c_tilde", "slack_weight", "input_weight", "constraint",
                                 "sampled_step"}
               or a.barrier.given - {"gamma", "eventually_time", "deactivate_eventually",
                                     "predicate_form"} for a in spec.agents):
        return {}
    keep_t, keep_b = {"c_tilde", "slack_weight", "input_weight", "delta", "constraint",
                      "sampled_step"}, {
        "gamma", "eventually_time", "deactivate_eventually", "predicate_form", "smoothing"}
    free = replace(spec, agents=tuple(
        replace(a, tuning=replace(a.tuning, given=a.tuning.given & keep_t),
                barrier=replace(a.barrier, given=a.barrier.given & keep_b))
        for a in spec.agents))
    other = build(free, "auto")
    out = {}
    for ab, ob in zip(design.agents, other.agents):
        changes = []
        reasons = {c.name: c.reason for c in other.report.agent(ob.agent.name).choices}
        for key in ("alpha", "beta", "mu", "eta"):
            a, b = getattr(ab.agent.tuning, key), getattr(ob.agent.tuning, key)
            if not math.isclose(a, b, rel_tol=1e-9):
                changes.append({"name": key, "from": a, "to": b, "reason": reasons.get(key, "")})
        if ab.agent.barrier.gamma != ob.agent.barrier.gamma:
            changes.append({"name": "gamma family", "from": ab.agent.barrier.gamma,
                            "to": ob.agent.barrier.gamma, "reason": reasons.get("gamma family")})
        for j, (d, e) in enumerate(zip(ab.terms, ob.terms)):
            for key in ("gamma_0", "gamma_inf", "decay"):
                a, b = getattr(d, key), getattr(e, key)
                if not math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12):
                    name = f"{key}[{j + 1}]"
                    changes.append({"name": name, "from": a, "to": b,
                                    "reason": reasons.get(name, "")})
        ad = other.report.agent(ob.agent.name)
        obstacles = list(ad.impossible) + list(ad.shortfalls) + [
            c.message for c in other.report.conflicts_of(ob.agent.name)]
        out[ab.agent.name] = {"changes": changes, "obstacles": obstacles}
    return out


def bounds_lines(entry: dict) -> list[str]:
    """The design part of one agent in ``tfcbf-gen bounds``."""
    g = entry["guarantee"]
    lines = [f"  not guaranteed because: {r}" for r in g.get("reasons", [])]
    sug = entry.get("design_would_change")
    if sug and sug["changes"]:
        lines.append("  with every tuning value \"auto\" the design step would choose:")
        for s in sug["changes"]:
            frm, to = (f"{v:.6g}" if isinstance(v, float) else str(v)
                       for v in (s["from"], s["to"]))
            lines.append(f"    {s['name']}: {frm} -> {to}" + (f" ({s['reason']})"
                                                               if s["reason"] else ""))
        lines.append("    and it finds no obstacle to the guarantee" if not sug["obstacles"]
                     else "    obstacles that remain: " + "; ".join(sug["obstacles"]))
    return lines


def team_lines(data: dict) -> list[str]:
    conflicts = data.get("team", {}).get("conflicts", [])
    if not conflicts:
        return ["team: no conflict between the agents' tasks"]
    return [f"team conflict: {c['message']}" for c in conflicts]
