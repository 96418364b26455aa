"""The sampled-data task row, the chatter metric and the sampled-loop guarantee.

* the chatter metric against hand-made input sequences (closed forms);
* the cap of the sampled row against the closed form on a cone (single integrator parked
  on a ``norm`` disc: ``L = 1/|e|``, so ``c_s = theta |e| / dt``);
* on the specs in specs/ and tests/specs/ at dt = 0.01 and 0.005: no agent alternates in
  more than 1 % of the periods or longer than 10, the tasks satisfied by the paper's
  constraint stay satisfied, and H is above the level `bounds` states for the sampled loop
  after its time T, at every sample;
* plausible bugs (the cap dropped, the cap's curvature with the wrong sign) make the
  chatter check fail.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

import tfcbf_gen

from tfcbf_gen import api
from tfcbf_gen.control import controller
from tfcbf_gen.control import sim
from builds import build_fixed
from tfcbf_gen.control.chatter import LIMIT_FRACTION, LIMIT_RUN, chatter, team_chatter
from tfcbf_gen.report.robustness import robustness
from tfcbf_gen.design.sampled import sampled_guarantee
from tfcbf_gen.spec.load import load_spec

ROOT = Path(__file__).resolve().parent.parent
SPECS = sorted((ROOT / "specs").glob("*.toml")) + sorted((ROOT / "tests" / "specs").glob("*.toml"))


def test_chatter_counts_reversals_above_the_threshold():
    t = np.arange(101) * 0.1
    u = np.zeros((101, 1))
    u[50:61, 0] = [(-1) ** k for k in range(11)]  # 11 samples flipping: 10 reversals inside
    c = chatter(u, t)
    assert c.periods == 100 - 10 - 1 + 1 - 1  # samples with t > 1.0, the last excluded
    # reversals at samples 50..60: the change into and out of each is large and opposite
    assert c.longest_run == 11
    assert c.fraction == pytest.approx(11 / c.periods)
    assert c.max_jump == 2.0


def test_chatter_ignores_small_and_monotone_changes_and_the_first_tenth():
    t = np.arange(201) * 0.05
    ramp = np.linspace(0, 5, 201)[:, None]
    assert chatter(ramp, t).fraction == 0.0
    tiny = (1e-4 * (-1.0) ** np.arange(201))[:, None]  # below 1e-3 max(1, |u|)
    assert chatter(tiny, t).fraction == 0.0
    early = np.zeros((201, 1))
    early[2:15, 0] = (-1.0) ** np.arange(13)  # only in the first 10 % of the horizon
    assert chatter(early, t).fraction == 0.0
    flip = ((-1.0) ** np.arange(201))[:, None] * 3.0
    c = chatter(flip, t)
    assert c.fraction == 1.0 and c.longest_run == c.periods


def test_sampled_cap_on_a_cone_is_theta_distance_over_dt():
    spec = load_spec(ROOT / "tests" / "specs" / "parked.toml")
    ab = build_fixed(spec).agents[0]
    ctrl = controller.Controller(ab, 1.0)
    goal = np.array([2.0, 1.0])
    for eps in (0.3, 0.05, 0.004):
        x = goal + eps * np.array([0.6, -0.8])
        row = ctrl.task_row(x, 20.0, ab.mask(20.0))
        assert row.c_continuous > 0  # the paper's row asks for ascent at the top
        # h = 0.5 - sqrt(|e|^2 + sg): |grad| = eps/s, Hessian eigenvalues 1/s and sg/s^3,
        # s = sqrt(eps^2 + sg); w = |v|^2 = eps^2/s^2, so c_s = theta (eps^2/s^2) / (dt L)
        sg = spec.agents[0].barrier.smoothing
        s = math.sqrt(eps * eps + sg)
        L = math.sqrt(1 / s ** 2 + sg ** 2 / s ** 6)
        expected = ctrl.theta * (eps * eps / (s * s)) / (spec.dt * L)  # ~ theta eps / dt
        assert expected == pytest.approx(ctrl.theta * eps / spec.dt, rel=1e-4)
        assert row.c == pytest.approx(min(row.c_continuous, expected), rel=1e-9)
    far = goal + 2.0 * np.array([1.0, 0.0])
    row = ctrl.task_row(far, 20.0, ab.mask(20.0))
    assert row.c == row.c_continuous  # far from the top the row is the paper's


# Known defect, kept visible rather than tuned away: with the design step's default tuning,
# the omnidirectional corner swap of tests/specs/safety_swap_omni.toml falls behind its
# fixed-time schedule on the detour around the obstacle; the task row then saturates the input
# box and the sampled row alternates (about 2 % of periods, runs of ~30).  The hard safety rows
# are inactive there.  strict: the test fails as soon as the defect is fixed, so that this
# mark is removed with it.
# The same defect in the unicycle example at dt = 0.005 (not at its own dt = 0.01, 0.07 %):
# for 1 s before the deadline t* = 15 the task row is saturated (eps ~ 0.11..0.13), omega
# sits at 2 rad/s and v flips between the ends of its box, 1 and -0.5 m/s, in 1.07 % of the
# periods (runs of 3); README "Robots of relative degree two".  A key "stem@dt" marks one
# period only.
KNOWN_CHATTER = {"safety_swap_omni": "saturated task row on the safety detour alternates "
                                     "under the designed tuning (open defect)",
                 "unicycle_reach_stay@0.005": "saturated task row before the deadline: v "
                                              "flips between its bounds (open defect)",
                 # tests/test_lookahead.py's two chatter cases (DI_CHATTER, UNI_CHATTER there)
                 "lookahead_di_fast": "double integrator at v_max with a saturated task row: "
                                      "the input alternates between box vertices (open defect)",
                 "lookahead_uni_far": "unicycle far from its goal with a saturated task row: "
                                      "omega alternates +-2 rad/s (open defect)",
                 # the single-integrator leader at dt = 0.005: eps ~ 1, its y velocity flips
                 # between 0.5 and -0.44 for 11 periods at t = 4.66 s beside its hard rows
                 "lookahead_mixed_safety@0.005": "saturated task row beside the hard rows: a run "
                                                 "of 11 alternating periods (open defect)"}


def _runs():
    for path in SPECS:
        for dt in (0.01, 0.005):
            known = KNOWN_CHATTER.get(path.stem) or KNOWN_CHATTER.get(f"{path.stem}@{dt:g}")
            marks = [pytest.mark.xfail(strict=True, reason=known)] if known else []
            yield pytest.param(path, dt, id=f"{path.stem}-{dt:g}", marks=marks)


def _continuous(spec):
    agents = tuple(dataclasses.replace(a, tuning=dataclasses.replace(
        a.tuning, constraint="continuous")) for a in spec.agents)
    return dataclasses.replace(spec, agents=agents)


@pytest.mark.slow
@pytest.mark.parametrize("path,dt", list(_runs()))
def test_sampled_loop_does_not_chatter_and_keeps_its_guarantee(path, dt):
    spec = dataclasses.replace(load_spec(path), dt=dt)
    design = api.build(spec)  # as `simulate` builds it: with the design step
    delta = {k: v.value for k, v in api.deltas(design).items()}
    traj = sim.simulate(design, delta)
    for name, c in team_chatter(traj).items():
        assert c.fraction <= LIMIT_FRACTION and c.longest_run <= LIMIT_RUN, (
            f"{name}: {100 * c.fraction:.2f} % alternating, run {c.longest_run}")
    before = robustness(spec, sim.simulate(api.build(_continuous(spec)), delta))
    after = robustness(spec, traj)
    for name, r in before.items():
        if r.satisfied:
            assert after[name].satisfied, f"{name}: satisfied with (CLF), not with the sampled row"
    for ab in design.agents:
        name = ab.agent.name
        g = sampled_guarantee(ab, delta[name], traj.t, traj.H[name], dt)
        if not g["guaranteed"]:
            assert g["dt_max"] is not None and g["dt_max"] < dt
            continue
        H = traj.H[name][traj.t >= g["T"]]
        H = H[np.isfinite(H)]
        assert np.all(H >= -g["level"]), (
            f"{name}: H = {H.min():.4g} < -{g['level']:.4g} after T = {g['T']:.4g}")


@pytest.mark.parametrize("bug", ["dropped", "sign"])
def test_a_broken_cap_makes_the_parked_integrators_chatter(monkeypatch, bug):
    """The check above can fail: without the cap, or with the curvature's sign flipped (so
    the cap never binds), the parked integrators alternate at their goals."""
    if bug == "dropped":
        monkeypatch.setattr(controller, "sampled_cap", lambda c, w, vv, L, dt, th: c)
    else:
        real = controller.sampled_cap
        monkeypatch.setattr(controller, "sampled_cap",
                            lambda c, w, vv, L, dt, th: real(c, w, vv, -L, dt, th))
    spec = load_spec(ROOT / "tests" / "specs" / "parked.toml")
    design = build_fixed(spec)
    traj = sim.simulate(design, {"a": 1.0, "b": 1.0})
    worst = max(c.fraction for c in team_chatter(traj).values())
    assert worst > LIMIT_FRACTION


def test_sampled_guarantee_fails_for_a_large_period():
    """Condition 'staying' fails once dt rho dips below the level: not guaranteed, with the
    largest dt for which it is."""
    spec = load_spec(ROOT / "tests" / "specs" / "parked.toml")
    ab = build_fixed(spec).agents[0]
    t = np.arange(11) * 1.0
    H = np.linspace(-0.2, 0.2, 11)
    g = sampled_guarantee(ab, 1.0, t, H, 1.0)
    assert not g["guaranteed"] and 0 < g["dt_max"] < 1.0
    g2 = sampled_guarantee(ab, 1.0, t, H, g["dt_max"] * 0.99)
    assert g2["guaranteed"]


def test_continuous_option_builds_the_papers_row():
    spec = _continuous(load_spec(ROOT / "tests" / "specs" / "parked.toml"))
    ab = build_fixed(spec).agents[0]
    ctrl = controller.Controller(ab, 1.0)
    x = np.array([2.001, 1.0])
    row = ctrl.task_row(x, 20.0, ab.mask(20.0))
    assert row.c == row.c_continuous and not ctrl.sampled


@pytest.mark.slow
@pytest.mark.parametrize("path", sorted((ROOT / "tests" / "specs").glob("*.toml")),
                         ids=lambda p: p.stem)
def test_python_and_c_closed_loops_are_bit_identical(path, monkeypatch, tmp_path):
    import cbuild
    monkeypatch.setenv("TFCBF_CACHE", str(cbuild.tfcbf_cache_dir()))
    from tfcbf_gen.report import texts as reports
    data = reports.compare_data(tfcbf_gen.build(path))
    assert data["max_abs_state_error"] == 0.0 and data["max_abs_input_error"] == 0.0


def test_the_guarantee_check_fails_when_a3_is_replaced_by_delta():
    """On the conflict spec the slack lets agent a's H fall far below the continuous-time
    level; the sampled statement accounts for it through a3, and the check of the test above
    fails when a3 is dropped (delta used instead)."""
    from tfcbf_gen.design import fixedtime_exact
    spec = load_spec(ROOT / "tests" / "specs" / "conflict.toml")
    design = build_fixed(spec)
    delta = {k: v.value for k, v in api.deltas(design).items()}
    traj = sim.simulate(design, delta)
    ab = design.agents[0]
    g = sampled_guarantee(ab, delta["a"], traj.t, traj.H["a"], spec.dt)
    after = traj.H["a"][traj.t >= g["T"]]
    assert g["guaranteed"] and np.all(after >= -g["level"])
    t = ab.agent.tuning
    wrong = fixedtime_exact.exact_bounds(t.alpha, t.beta, t.mu, delta["a"])
    assert g["a3"] > delta["a"]
    assert np.any(traj.H["a"][traj.t >= wrong.T] < -wrong.target)


@pytest.mark.parametrize("line,where,what", [
    ('constraint = "discrete"', "defaults.constraint", "discrete"),
    ("sampled_step = 0.0", "defaults.sampled_step", "(0, 1]"),
    ("sampled_step = 1.5", "defaults.sampled_step", "(0, 1]"),
])
def test_bad_constraint_options_are_located_errors(line, where, what):
    from tfcbf_gen.errors import SpecError
    from tfcbf_gen.spec.load import parse_spec
    text = (ROOT / "tests" / "specs" / "parked.toml").read_text()
    text = text.replace("[analysis]", f"[defaults]\n{line}\n\n[analysis]", 1)
    with pytest.raises(SpecError) as exc:
        parse_spec(text, "bad.toml")
    assert where in str(exc.value.render("bad.toml")) and what in str(exc.value.render("bad.toml"))


def test_simulate_prints_the_chatter_summary_as_json(tmp_path, capsys, monkeypatch):
    import json
    from tfcbf_gen.cli import main as cli
    monkeypatch.setenv("TFCBF_CACHE", str(tmp_path / "cache"))
    out = tmp_path / "run.csv"
    assert cli.main(["simulate", str(ROOT / "tests" / "specs" / "parked.toml"), "-o", str(out),
                     "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["trajectory"] == str(out)
    assert set(data["agents"]) == {"a", "b"}
    for entry in data["agents"].values():
        assert set(entry) == {"alternating_fraction", "longest_run", "periods", "max_jump"}
        assert entry["alternating_fraction"] <= LIMIT_FRACTION


def test_check_and_bounds_warn_for_the_continuous_row(tmp_path, capsys, monkeypatch):
    from tfcbf_gen.cli import main as cli
    from tfcbf_gen.report import texts as reports
    monkeypatch.setenv("TFCBF_CACHE", str(tmp_path / "cache"))
    text = (ROOT / "tests" / "specs" / "parked.toml").read_text()
    path = tmp_path / "parked_ct.toml"
    # the tuning the fixed rules give when the design step is not asked (every value
    # written out): with it the paper's row alternates at the goals
    fixed = ('[defaults]\nconstraint = "continuous"\nalpha = 1.0\nbeta = 1.0\nmu = 4.0\n'
             'eta = 5.0\n\n[barrier]\ngamma_inf_fraction = 0.5\ngamma0_fraction = -1.0\n\n')
    path.write_text(text.replace("[analysis]", fixed + "[analysis]", 1))
    assert cli.main(["check", str(path)]) == 0
    assert "constraint continuous" in capsys.readouterr().out
    data = reports.bounds_data(tfcbf_gen.build(path))
    for name, e in data["agents"].items():
        assert e["constraint"] == "continuous"
        assert e["sampled_loop"]["chatter"]["alternating_fraction"] > LIMIT_FRACTION
        assert any("alternates" in w for w in e["warnings"]), e["warnings"]
