"""The README's results section, recomputed: README and code cannot drift apart silently.

The tables of "Results: the paper example" are parsed from README.md (markdown) and every
cell is recomputed from the specs with the package (the same quantities as
``experiments/paper_table.py``).  A number passes when it agrees with the computation to its
printed digits: ``|printed - computed| <= 1/2`` unit of the last printed digit (``12.5``:
0.05; ``0.6725``: 5e-5; ``4.35e-23``: 5e-26).  A printed ``0`` means exactly 0 (the tables
print with ``%g``, which writes a non-zero value, however small, in e-notation).  A column
this file does not know fails the test: a new column needs a check.

The claims of the prose under "What this shows" are asserted below with the sentence they
back.  The sampling table and its paragraph ("Sampling and oscillation") and the "Speed"
section are measurements; the README names the command that reproduces them.

The robustness column is also checked against an independent monitor: the paper's three
formulas (Section IV, phi_1 .. phi_3) written out here as loops over the samples.
"""

from __future__ import annotations

import dataclasses
import math
import re
from decimal import Decimal
from pathlib import Path

import numpy as np
import pytest

from test_closed_loop import PAPER, PAPER_04, paper_run
from test_references import paper_omni_g
from tfcbf_gen.design import fixedtime_exact, fixedtime_paper
from tfcbf_gen.design.analysis import fixed_time_bounds
from builds import build_fixed
from tfcbf_gen.report.robustness import robustness
from tfcbf_gen.control.sim import simulate

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
SPECS = {"paper_example": PAPER, "paper_example_04": PAPER_04}


# ----------------------------------------------------------------------- the README


def results_section() -> str:
    text = README.read_text(encoding="utf-8")
    m = re.search(r"^## Results: the paper example\n(.*?)(?=^## )", text, re.M | re.S)
    assert m, "README.md has no section '## Results: the paper example'"
    return m.group(1)


def tables_after(section: str, marker: str) -> list[dict[str, str]]:
    """The markdown table that follows the line starting with ``marker``: rows as dicts."""
    lines = section.splitlines()
    start = next((i for i, ln in enumerate(lines) if ln.startswith(marker)), None)
    assert start is not None, f"README results: no line starting with {marker!r}"
    i = start + 1
    while i < len(lines) and not lines[i].startswith("|"):
        i += 1
    rows = []
    while i < len(lines) and lines[i].startswith("|"):
        rows.append([c.strip() for c in lines[i].strip().strip("|").split("|")])
        i += 1
    assert len(rows) >= 3 and set(rows[1][0]) <= set("-:"), f"no table after {marker!r}"
    header = rows[0]
    return [dict(zip(header, r, strict=True)) for r in rows[2:]]


def check_number(printed: str, value: float, what: str) -> None:
    """``printed`` equals ``value`` to its printed digits (module docstring)."""
    d = Decimal(printed)
    if d == 0:
        assert value == 0.0, f"{what}: README {printed}, computed {value!r}"
        return
    tol = 0.5 * 10.0 ** d.as_tuple().exponent
    assert abs(float(d) - value) <= tol * (1 + 1e-12), (
        f"{what}: README says {printed}, the computation gives {value:.6g} "
        f"(tolerance {tol:g}); update the README with python3 experiments/paper_table.py")


NUM = r"(-?[0-9.]+(?:e[-+]?[0-9]+)?)"


def split_cell(cell: str, pattern: str, what: str) -> tuple[str, ...]:
    m = re.fullmatch(pattern, cell)
    assert m, f"{what}: cannot read README cell {cell!r}"
    return m.groups()


# ------------------------------------------------------------ an independent monitor

G = {"g1": (0.8, 0.0), "g2": (0.0, -0.8), "g3": (-1.2, 1.2), "g4": (1.2, 1.2),
     "g5": (1.2, -1.2)}


def _pair(i, sign, c, j, r):
    """r - |p_i + sign c - p_j| (j None: no second robot)."""
    def rho(P, k):
        e = [P[i][k][0] + sign * G[c][0], P[i][k][1] + sign * G[c][1]]
        if j is not None:
            e = [e[0] - P[j][k][0], e[1] - P[j][k][1]]
        return r - math.hypot(*e)
    return rho


# phi_1 .. phi_3 of the paper's Section IV: (operator, a, b, predicate robustness)
PAPER_TASKS = {
    "r1": [("G", 15, 90, _pair("r1", 1, "g1", "r2", 2.0)),
           ("G", 25, 35, _pair("r1", 1, "g2", "r3", 7.7)),
           ("F", 50, 90, _pair("r1", -1, "g3", None, 2.0))],
    "r2": [("G", 15, 90, _pair("r2", -1, "g1", "r1", 2.0)),
           ("F", 30, 35, _pair("r2", -1, "g4", None, 4.0)),
           ("F", 50, 90, _pair("r2", 1, "g1", "r3", 5.0))],
    "r3": [("G", 25, 35, _pair("r3", -1, "g2", "r1", 7.7)),
           ("F", 40, 60, _pair("r3", -1, "g5", None, 5.0)),
           ("F", 50, 90, _pair("r3", -1, "g1", "r2", 5.0))],
}


def naive_robustness(t, positions: dict[str, list], agent: str) -> float:
    """Min over the operators; G/F: min/max over the samples with a <= t_i <= b, the
    sample times compared with the interval ends to 1e-9 of the period."""
    tol = 1e-9 * (t[1] - t[0])
    out = math.inf
    for kind, a, b, rho in PAPER_TASKS[agent]:
        vals = [rho(positions, k) for k in range(len(t)) if a - tol <= t[k] <= b + tol]
        out = min(out, min(vals) if kind == "G" else max(vals))
    return out


# ------------------------------------------------------------ the tables, recomputed


def _computed_row(run, ab) -> dict[str, object]:
    name = ab.agent.name
    delta = run.deltas[name]
    b = fixed_time_bounds(run.design, ab, delta)
    traj = run.traj
    after = traj.t >= b["exact"]["T"]
    return {"bounds": b, "min_H": float(traj.H[name][after].min()),
            "max_slack": float(traj.eps[name].max()), "delta": delta}


@pytest.mark.slow
@pytest.mark.parametrize("name", list(SPECS))
def test_paper_example_table(name):
    rows = tables_after(results_section(), f"**{name}**")
    run = paper_run(SPECS[name])
    from tfcbf_gen.control.closed_loop import resolve_deltas
    methods = {k: v.method for k, v in resolve_deltas(run.design).items()}
    rob = robustness(run.design.spec, run.traj)
    assert [r["agent"] for r in rows] == [a.agent.name for a in run.design.agents]
    for row, ab in zip(rows, run.design.agents):
        n = ab.agent.name
        c = _computed_row(run, ab)
        p, x = c["bounds"]["paper"], c["bounds"]["exact"]
        for col, cell in row.items():
            what = f"README {name} table, {n}, column {col!r}"
            if col == "agent":
                continue
            if col == "delta (method)":
                v, method = split_cell(cell, NUM + r" \((\w+)\)", what)
                check_number(v, c["delta"], what)
                assert method == methods[n], what
            elif col == "paper: branch, eps_max, T":
                branch, eps, T = split_cell(cell, r"(\S+), " + NUM + ", " + NUM + " s", what)
                assert branch == p["branch"], what
                check_number(eps, p["eps_max"], what + " eps_max")
                check_number(T, p["T"], what + " T")
            elif col == "exact: V*, level, T":
                v, level, T = split_cell(cell, NUM + ", " + NUM + ", " + NUM + " s", what)
                check_number(v, x["V_star"], what + " V*")
                check_number(level, x["target"], what + " level")
                check_number(T, x["T"], what + " T")
            elif col == "min H for t >= T":
                check_number(cell, c["min_H"], what)
            elif col == "max slack":
                check_number(cell, c["max_slack"], what)
            elif col == "robustness":
                check_number(cell, rob[n].robustness, what)
            else:
                pytest.fail(f"{what}: a README column without a check in {__file__}")


@pytest.mark.slow
@pytest.mark.parametrize("name", list(SPECS))
def test_robustness_of_the_simulated_loop_against_an_independent_monitor(name):
    run = paper_run(SPECS[name])
    t = run.traj.t
    pos = {n: run.traj.x[n][:, :2].tolist() for n in PAPER_TASKS}
    rob = robustness(run.design.spec, run.traj)
    for n in PAPER_TASKS:
        assert rob[n].robustness == pytest.approx(naive_robustness(t, pos, n), abs=1e-12), n


def _slack_weight_one_run():
    run = paper_run(PAPER)
    spec = run.design.spec
    agents = tuple(dataclasses.replace(a, tuning=dataclasses.replace(a.tuning, slack_weight=1.0))
                   for a in spec.agents)
    literal = dataclasses.replace(spec, agents=agents)
    design = build_fixed(literal)
    return run, literal, design, simulate(design, run.deltas)


@pytest.mark.slow
def test_slack_weight_table_and_claims():
    """The table "The paper's slack weight p = 1", and the prose: "the slack takes over
    99 % of each constraint: the robots move a few centimetres, min H stays near -3.6 and
    the tasks are violated"."""
    rows = tables_after(results_section(), "**The paper's slack weight p = 1**")
    run, literal, design, one = _slack_weight_one_run()
    runs = {"1e6": (run.design.spec, run.traj), "1": (literal, one)}
    robs = {k: robustness(s, tr) for k, (s, tr) in runs.items()}
    assert {(r["agent"], r["p"]) for r in rows} == {(a.name, p) for a in literal.agents
                                                   for p in runs}
    for row in rows:
        n, p = row["agent"], row["p"]
        tr = runs[p][1]
        for col, cell in row.items():
            what = f"README slack-weight table, {n}, p = {p}, column {col!r}"
            if col in ("agent", "p"):
                continue
            if col == "min H (t > 20 s)":
                check_number(cell, float(tr.H[n][tr.t > 20].min()), what)
            elif col == "max slack":
                check_number(cell, float(tr.eps[n].max()), what)
            elif col == "distance travelled":
                (v,) = split_cell(cell, NUM + " m", what)
                path = float(np.sum(np.linalg.norm(np.diff(tr.x[n][:, :2], axis=0), axis=1)))
                check_number(v, path, what)
            elif col == "robustness":
                check_number(cell, robs[p][n].robustness, what)
            else:
                pytest.fail(f"{what}: a README column without a check in {__file__}")
    # "the slack takes over 99 % of each constraint": eps / (eps + dH/dx_k g u) with the
    # paper's g, wherever the constraint is active (eps > 0)
    for ab in design.agents:
        n = ab.agent.name
        shares = []
        for i in range(0, len(one.t), 25):
            eps = float(one.eps[n][i])
            if eps <= 1e-9 or not math.isfinite(one.H[n][i]):
                continue
            x = {a: one.x[a][i] for a in ab.neighbours}
            dk = ab.evaluate(ab.xbar(x), float(one.t[i]))[1]
            au = float(dk @ paper_omni_g(one.x[n][i][2], 0.02, 0.2) @ one.u[n][i])
            shares.append(eps / (eps + au))
        assert shares and min(shares) > 0.99, (n, min(shares, default=None))
        assert not robs["1"][n].satisfied


# ------------------------------------------------------------------ the prose claims


@pytest.mark.slow
def test_claim_tasks_satisfied_and_only_least_violation_guaranteed():
    """"After T_k every H^k stayed above -eps_max (in fact above 0): all three tasks are
    satisfied, robustness > 0. ... so bounds reports "only least violation guaranteed"."
    (paper_example), and for the 0.4 spec the table's robustness column is positive."""
    for path in (PAPER, PAPER_04):
        run = paper_run(path)
        rob = robustness(run.design.spec, run.traj)
        for ab in run.design.agents:
            n = ab.agent.name
            c = _computed_row(run, ab)
            assert rob[n].satisfied and rob[n].robustness > 0, (path.name, n)
            if path == PAPER:
                assert c["min_H"] > 0 > -c["bounds"]["exact"]["target"], n
                g = c["bounds"]["guarantee"]
                assert g["satisfaction_guaranteed"] is False and g["worst_margin"] < 0, n


def test_claim_raising_r_des_turns_it_into_a_guarantee():
    """"Raising r_des above the level (and gamma_inf_fraction accordingly) turns that into
    a guarantee" -- with the README's delta of r2/r3 (1.415) for every agent."""
    from tfcbf_gen.spec.load import load_spec
    spec = load_spec(PAPER)
    agents = tuple(dataclasses.replace(a, barrier=dataclasses.replace(
        a.barrier, r_des=1.0, gamma_inf_fraction=0.6)) for a in spec.agents)
    design = build_fixed(dataclasses.replace(spec, agents=agents))
    base = build_fixed(spec)
    for ab, ab0 in zip(design.agents, base.agents):
        b = fixed_time_bounds(design, ab, 1.415)
        assert b["exact"]["target"] < 1.0
        assert b["guarantee"]["satisfaction_guaranteed"] is True, b["guarantee"]
        assert fixed_time_bounds(base, ab0, 1.415)["guarantee"][
            "satisfaction_guaranteed"] is False


def test_claim_paper_closed_forms_and_contract_note():
    """"for delta = 0.9741, alpha = beta = 1: eps_max = 0.48705; for 0.9713 and 0.4: 13.106,
    printed as 13.09 without its minus sign" and "5.59 s is the time to 0.487, the time to
    0.5268 = 1.1 V* is 4.674 s"."""
    check_number("0.48705", fixedtime_paper.paper_bounds(1.0, 1.0, 4.0, 0.9741).eps_max,
                 "eps_max 1")
    check_number("13.106", fixedtime_paper.paper_bounds(0.4, 0.4, 4.0, 0.9713).eps_max,
                 "eps_max 0.4")
    e = fixedtime_exact.exact_bounds(1.0, 1.0, 4.0, 0.9741, 1.1)
    check_number("0.5268", e.target, "1.1 V*")
    check_number("4.674", e.T, "T to 1.1 V*")
    check_number("5.59", fixedtime_exact.time_to_reach(1.0, 1.0, 4.0, 0.9741, math.inf, 0.487),
                 "T to 0.487")


@pytest.mark.slow
def test_claim_delta_is_the_full_gradient_norm():
    """"the trajectory estimate is 1.345 (r1) and 1.415 (r2, r3, where a single pairwise
    term dominates and the gradient norm is sqrt(2))": C~ max |dH/dxbar| rounded up to 4
    significant digits, which for r2 and r3 is sqrt(2) rounded up."""
    run = paper_run(PAPER)
    for n in ("r2", "r3"):
        assert math.sqrt(2) <= run.deltas[n] <= 1.415, run.deltas
    for n, d in run.deltas.items():
        assert run.traj.grad_norm[n].max() <= d, n


def test_claim_figure_dashed_line_is_the_exact_level(tmp_path, monkeypatch):
    """"the dashed line labelled -eps_max is -1.1 V*, the `exact.target` of `bounds`": the
    barrier figure of `simulate --plots` draws, per agent, a dashed line at -exact.target."""
    import cbuild
    from tfcbf_gen.cli import commands
    from tfcbf_gen.report import plots
    path = tmp_path / "fig_team.toml"
    path.write_text(cbuild.small_team_spec("fig_team"))
    figures = []
    real = plots._barriers

    def capture(*args, **kwargs):
        figures.append(real(*args, **kwargs))
        return figures[-1]

    monkeypatch.setattr(plots, "_barriers", capture)
    commands.simulate(str(path), backend="python", qp="tiny", output=str(tmp_path / "t.csv"),
                      plots=str(tmp_path / "plots"))
    import tfcbf_gen
    design = tfcbf_gen.build(path)  # the design the command simulated (the design step's)
    (fig,) = figures
    for ax, ab in zip(fig.axes, design.agents):
        n = ab.agent.name
        level = fixed_time_bounds(design, ab, ab.agent.tuning.delta)["exact"]["target"]
        v_star = fixed_time_bounds(design, ab, ab.agent.tuning.delta)["exact"]["V_star"]
        assert level == pytest.approx(1.1 * v_star, rel=1e-12)
        dashed = [ln for ln in ax.get_lines() if ln.get_linestyle() == "--"]
        assert len(dashed) == 1 and "epsilon_{max}" in dashed[0].get_label(), n
        assert list(dashed[0].get_ydata()) == [-level, -level], n


def test_the_number_check_holds_the_printed_digits():
    """check_number accepts exactly the values that print as the README's string."""
    for printed, ok, bad in (("0.5593", 0.55934999, 0.559351), ("12.5", 12.549, 12.551),
                             ("4.35e-23", 4.3549e-23, 4.3551e-23), ("-3.57", -3.5749, -3.576),
                             ("0", 0.0, 1e-300)):
        check_number(printed, ok, "ok")
        with pytest.raises(AssertionError):
            check_number(printed, bad, "bad")
    rows = tables_after("x\n**t**\n\n| a | b |\n|---|---|\n| 1 | 2 |\n", "**t**")
    assert rows == [{"a": "1", "b": "2"}]
