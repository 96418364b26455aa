"""The design step (tfcbf_gen.design.auto): default tuning that passes its own checks and gives the
guarantee, kept user values, no domain-dependent tightening, team conflicts.

The specs in tests/specs/design_*.toml give only the system and the tasks.  Each feasible
spec is built, bounded and simulated once (module fixture); the guarantee is checked against
the simulated robustness, which is computed independently of the design (robustness.py)."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import pytest

import tfcbf_gen

from tfcbf_gen import api
from tfcbf_gen.cli import main as cli
from tfcbf_gen.design import fixedtime_exact
from tfcbf_gen.errors import SpecError, TfcbfError
from tfcbf_gen.report.texts import bounds_data
from tfcbf_gen.spec.load import load_spec, parse_spec
from builds import build_fixed

ROOT = Path(__file__).resolve().parent.parent
SPECS = ROOT / "tests" / "specs"
FEASIBLE = ["design_paper_default", "design_integrators", "design_halfplane", "design_until",
            "design_formation"]
INFEASIBLE = {"design_conflict": "team conflict", "design_deadline": "deadline too close"}
EXPLICIT = [ROOT / "specs" / "paper_example.toml", ROOT / "specs" / "paper_example_04.toml",
            SPECS / "design_explicit.toml"]


def _run(path: Path) -> dict:
    spec = load_spec(path)
    design = api.build(spec)
    data = bounds_data(tfcbf_gen.build(spec))
    traj = api.simulate(design)
    rob = api.robustness(spec, traj)
    return {"spec": spec, "design": design, "bounds": data, "traj": traj,
            "robustness": {n: r.robustness for n, r in rob.items()}}


@pytest.fixture(scope="module")
def results() -> dict[str, dict]:
    return {name: _run(SPECS / f"{name}.toml") for name in FEASIBLE + list(INFEASIBLE)}


@pytest.fixture(scope="module")
def explicit() -> dict[str, dict]:
    return {p.stem: _run(p) for p in EXPLICIT}


# ------------------------------------------------------------------ done-when criteria


@pytest.mark.parametrize("name", FEASIBLE)
def test_self_checks_pass_on_every_agent_of_feasible_specs(results, name):
    for agent, e in results[name]["bounds"]["agents"].items():
        for key in ("rho_condition", "rho_condition_with_delta", "nonempty"):
            assert e[key]["passed"] and e[key]["margin"] > 0, (name, agent, key, e[key])


def test_at_least_80_percent_of_feasible_agents_are_guaranteed(results):
    verdicts = [e["guarantee"]["satisfaction_guaranteed"]
                for name in FEASIBLE for e in results[name]["bounds"]["agents"].values()]
    assert sum(verdicts) >= 0.8 * len(verdicts), verdicts


def test_every_agent_left_out_has_its_reason_in_json_and_text(results):
    for name, r in results.items():
        text = api_bounds_text(r["spec"])
        for agent, e in r["bounds"]["agents"].items():
            g = e["guarantee"]
            if not g["satisfaction_guaranteed"]:
                assert g["reasons"], (name, agent)
                assert all(f"not guaranteed because: {why}" in text for why in g["reasons"])
            else:
                assert g["reasons"] == []


def api_bounds_text(spec) -> str:
    from tfcbf_gen.report.texts import bounds_report
    return bounds_report(tfcbf_gen.build(spec))


@pytest.mark.parametrize("name", FEASIBLE + list(INFEASIBLE))
def test_no_guarantee_is_false_on_default_specs(results, name):
    """Every agent declared guaranteed has positive robustness on the simulated run."""
    r = results[name]
    for agent, e in r["bounds"]["agents"].items():
        if e["guarantee"]["satisfaction_guaranteed"]:
            assert r["robustness"][agent] > 0, (name, agent, r["robustness"][agent])


def test_no_guarantee_is_false_on_explicitly_tuned_specs(explicit):
    seen = 0
    for name, r in explicit.items():
        for agent, e in r["bounds"]["agents"].items():
            if e["guarantee"]["satisfaction_guaranteed"]:
                seen += 1
                assert r["robustness"][agent] > 0, (name, agent, r["robustness"][agent])
    assert seen >= 1  # design_explicit.toml is tuned by hand to be guaranteed


def test_built_in_conflicts_are_reported_and_none_on_feasible_specs(results):
    for name in FEASIBLE + ["design_deadline"]:
        assert results[name]["bounds"]["team"] == {"conflicts": []}, name
    conflicts = results["design_conflict"]["bounds"]["team"]["conflicts"]
    assert len(conflicts) == 1
    c = conflicts[0]
    assert c["agents"] == ["a", "b"] and c["time"] == 5.0
    assert set(c["terms"]) == {"a: norm(a.p - left) <= 0.5", "a: norm(a.p - b.p) <= 1",
                               "b: norm(b.p - right) <= 0.5"}
    # independent value: a within 0.5 of (-3, 0), b within 0.5 of (3, 0), |a - b| <= 1.
    # On the line, with equal shortfall z in all three: |a - b| >= 6 - 2 (0.5 + z') ...
    # maximising the least slack gives 6 - 1 - 2 * 0.5 = 4 missing, shared by three
    # constraints of unit gradient along the line: z* = -4/3.
    assert c["shortfall"] == pytest.approx(4 / 3, abs=0.011)  # smoothing: <= 0.01 per norm
    for agent in ("a", "b"):
        g = results["design_conflict"]["bounds"]["agents"][agent]["guarantee"]
        assert not g["satisfaction_guaranteed"]
        assert any(w.startswith("team conflict") for w in g["reasons"])


def test_deadline_too_close_says_by_how_much(results):
    r = results["design_deadline"]
    g = r["bounds"]["agents"]["a"]["guarantee"]
    assert not g["satisfaction_guaranteed"]
    (msg,) = [w for w in g["reasons"] if "deadline too close" in w]
    # independent numbers: h(x0) = 0.5 - 6, eps = M/4 with M = sup h = 0.5, t* = 2 (mid of
    # [0, 4]), delta = C~ |grad h| = 0.1, best rise |u|_max |grad h|_1 = 0.5 along x
    eps = 0.5 / 4
    least = (eps - (0.5 - 6.0)) / 2.0
    short = float(re.search(r"short by ([0-9.]+)", msg).group(1))
    assert short == pytest.approx(least + 0.1 - 0.5, rel=1e-3)
    assert r["robustness"]["a"] < 0  # and indeed the run misses the disc


# ------------------------------------------------------------------------ design rules


def _choices(design, agent):
    return {c.name: c for c in design.report.agent(agent).choices}


@pytest.mark.parametrize("name", FEASIBLE)
def test_designed_gains_meet_their_targets(results, name):
    """Independent recomputation from fixedtime_exact: V*, T for the designed gains."""
    r = results[name]
    for ab in r["design"].agents:
        ad = r["design"].report.agent(ab.agent.name)
        t = ab.agent.tuning
        v = fixedtime_exact.ultimate_bound(t.alpha, t.beta, t.mu, ad.delta_design)
        assert 1.1 * v <= 0.8 * ad.residual * (1 + 1e-9)
        T = fixedtime_exact.exact_bounds(t.alpha, t.beta, t.mu, ad.delta_design, 1.1).T
        assert T <= ad.fixed_time * (1 + 1e-9)
        # every deadline term's gamma reaches residual + r_des at t*
        for d in ab.terms:
            assert d.gamma(d.tstar) >= ad.residual - 1e-12


def test_no_domain_dependent_tightening():
    """A half-plane limit the robot never comes near costs only the residual, whatever the
    analysis domain; with the fixed rules it was tightened by half its sup over the box."""
    text = (SPECS / "design_halfplane.toml").read_text()
    small = api.build(parse_spec(text))
    big = api.build(parse_spec(text.replace("lower = [-6.0, -6.0], upper = [6.0, 6.0]",
                                            "lower = [-60.0, -60.0], upper = [60.0, 60.0]")))
    for d_small, d_big in zip(small.agents[0].terms[1:], big.agents[0].terms[1:]):
        assert d_big.r > 4 * d_small.r  # sup h grows with the box ...
        assert d_small.gamma_inf == d_big.gamma_inf  # ... the design does not follow it
        assert d_small.gamma_inf <= small.report.agent("r").residual + 1e-12
        assert d_small.gamma_0 == d_small.gamma_inf  # constant: x0 meets it with margin


def test_values_the_spec_gives_are_kept():
    text = (SPECS / "design_integrators.toml").read_text().replace(
        "c_tilde = 0.1", "c_tilde = 0.1\nalpha = 2.5\nbeta = 2.5\neta = 7.0\nmu = \"auto\"")
    d = api.build(parse_spec(text))
    for ab in d.agents:
        assert (ab.agent.tuning.alpha, ab.agent.tuning.beta, ab.agent.tuning.eta) == (2.5, 2.5,
                                                                                      7.0)
        c = _choices(d, ab.agent.name)
        assert c["alpha"].source == "given" and c["mu"].source == "designed"


def test_explicit_spec_builds_by_the_fixed_rules():
    """paper_example.toml gives every value: the design step changes nothing."""
    spec = load_spec(ROOT / "specs" / "paper_example.toml")
    fixed, designed = build_fixed(spec), api.build(spec)
    for a, b in zip(fixed.agents, designed.agents):
        assert a.agent.tuning == b.agent.tuning
        assert [(d.gamma_0, d.gamma_inf, d.decay) for d in a.terms] == \
            [(d.gamma_0, d.gamma_inf, d.decay) for d in b.terms]


def test_bounds_says_what_the_design_would_change_for_the_paper(explicit):
    e = explicit["paper_example"]["bounds"]["agents"]["r1"]
    names = {c["name"] for c in e["design_would_change"]["changes"]}
    assert {"alpha", "beta", "gamma_inf[1]"} <= names
    assert not e["guarantee"]["satisfaction_guaranteed"]


def test_targets_from_the_design_table():
    text = (SPECS / "design_integrators.toml").read_text().replace(
        "[analysis]", "[design]\nfixed_time = 3.0\nresidual = 0.05\n\n[analysis]")
    d = api.build(parse_spec(text))
    for ad in d.report.agents:
        assert ad.residual == 0.05 and ad.fixed_time == 3.0
    for ab in d.agents:
        t = ab.agent.tuning
        ad = d.report.agent(ab.agent.name)
        assert fixedtime_exact.exact_bounds(t.alpha, t.beta, t.mu, ad.delta_design).T <= 3.0


def test_per_predicate_desired_robustness():
    text = (SPECS / "design_integrators.toml").read_text().replace(
        'task = "F[5,10]', 'r_des = [0.1, 0.05]\ntask = "F[5,10]')
    d = api.build(parse_spec(text))
    ab, ad = d.agent("a"), d.report.agent("a")
    for d_, r in zip(ab.terms, (0.1, 0.05)):
        assert d_.gamma(d_.tstar) >= ad.residual + r - 1e-12
    with pytest.raises(SpecError, match="one desired robustness per predicate"):
        parse_spec(text.replace("r_des = [0.1, 0.05]", "r_des = [0.1]"))


@pytest.mark.parametrize("bad, where", [('alpha = "fast"', "defaults.alpha"),
                                        ("[design]\nresidual = -1.0", "design.residual"),
                                        ("[design]\nspeed = 1.0", "design.speed"),
                                        ('[design]\npolicy = "magic"', "design.policy")])
def test_bad_design_values_are_located_errors(bad, where):
    text = (SPECS / "design_deadline.toml").read_text()
    text = (text.replace("c_tilde = 0.1", "c_tilde = 0.1\n" + bad) if bad.startswith("alpha")
            else text.replace("[analysis]", bad + "\n\n[analysis]"))
    with pytest.raises(SpecError) as exc:
        parse_spec(text)
    assert where in str(exc.value.location) or where in str(exc.value)


def test_nonempty_certifies_a_sequence_at_the_end_of_each_mode():
    """Two eventually-terms active together (deactivated at the ends of their intervals)
    whose discs are far apart: no state meets both at gamma_inf, but H_max > 0 at the end
    of every mode (the paper's Assumption 1), so the check passes."""
    from tfcbf_gen.design import analysis
    d = api.build(load_spec(SPECS / "design_formation.toml"))
    ab = d.agent("lead")
    c = analysis.nonempty(d, ab)
    assert c.passed and "its end" in c.where


def test_check_prints_designed_values_and_conflicts(monkeypatch, capsys):
    monkeypatch.chdir(ROOT)
    assert cli.main(["check", str(SPECS / "design_conflict.toml")]) == 0
    out = capsys.readouterr().out
    assert re.search(r"alpha\s+[0-9.]+\s+designed", out)
    assert "warning: team conflict: the tasks of a, b" in out


def test_bounds_json_has_team_conflicts(monkeypatch, capsys):
    monkeypatch.chdir(ROOT)
    assert cli.main(["bounds", "--json", str(SPECS / "design_conflict.toml")]) == 0
    data = json.loads(capsys.readouterr().out)
    (c,) = data["team"]["conflicts"]
    assert set(c) >= {"agents", "terms", "time", "message"}


def test_team_check_finds_nothing_on_the_paper_example(explicit):
    assert explicit["paper_example"]["bounds"]["team"] == {"conflicts": []}


def test_guarantee_table(results, explicit):
    """The numbers of the README table "What is guaranteed" (printed with -s)."""
    rows = []
    for name, r in {**results, **explicit}.items():
        for agent, e in r["bounds"]["agents"].items():
            g = e["guarantee"]
            rows.append((name, agent, g["satisfaction_guaranteed"], g["T"],
                         e["exact"]["target"], r["robustness"][agent]))
    for row in rows:
        print("| {} | {} | {} | {:.3g} | {:.3g} | {:+.3f} |".format(*row))
    assert all(math.isfinite(row[3]) for row in rows)


# ------------------------------------------------------------------ the one build path


def test_the_policy_key_selects_the_fixed_rules():
    """``[design] policy = "fixed"`` and ``build(spec, policy="fixed")`` are one path: the
    fixed rules, no design report; the argument overrides the key."""
    text = (SPECS / "design_integrators.toml").read_text()
    keyed = parse_spec(text.replace("[analysis]", '[design]\npolicy = "fixed"\n\n[analysis]', 1))
    by_key, by_arg = api.build(keyed), api.build(parse_spec(text), policy="fixed")
    assert by_key.report is None and by_arg.report is None
    for a, b in zip(by_key.agents, by_arg.agents):
        assert a.agent.tuning == b.agent.tuning
        assert [(d.gamma_0, d.gamma_inf, d.decay) for d in a.terms] == \
            [(d.gamma_0, d.gamma_inf, d.decay) for d in b.terms]
    assert api.build(keyed, policy="auto").report is not None
    with pytest.raises(TfcbfError, match="unknown design policy"):
        api.build(keyed, policy="magic")


def _squared_integrators():
    """design_integrators with squared predicates: no analytic delta bound, so the design
    step iterates on the trajectory delta (rule 8)."""
    text = (SPECS / "design_integrators.toml").read_text()
    return parse_spec(text.replace("[analysis]", '[barrier]\npredicate_form = "squared"\n\n'
                                                 "[analysis]", 1), "squared.toml")


def test_the_design_step_measures_delta_through_the_closed_loop_it_is_given():
    """Rule 8 without an import of the controller: the pipeline calls the closed-loop
    measurement it is passed, and redesigns for a larger delta until the measurement no
    longer exceeds the delta designed for."""
    from tfcbf_gen.design.pipeline import build
    spec = _squared_integrators()
    calls = []

    def measured(design):
        calls.append({ab.agent.name: ab.agent.tuning.alpha for ab in design.agents})
        return {ab.agent.name: 1.5 for ab in design.agents}

    d = build(spec, "auto", measured)
    assert len(calls) == 2  # the design, then the redesign for 1.5 (which 1.5 no longer exceeds)
    assert {a.name: a.delta_design for a in d.report.agents} == {"a": 1.5, "b": 1.5}
    assert calls[0] != calls[1]  # the gains were redesigned for the larger delta
    assert not any(a.shortfalls for a in d.report.agents)
    without = build(spec, "auto", None)
    assert all(any("was not measured" in s for s in a.shortfalls) for a in without.report.agents)
