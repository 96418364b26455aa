"""Tests of tfcbf_gen.report.robustness: the discrete-time STL semantics on sampled trajectories.

Expected values are written by hand from the definitions (trajectories chosen so that the
predicate values are known in closed form), and random small cases are checked against a
naive second implementation written here with plain Python loops over sample indices.
"""

from __future__ import annotations

import json
import math
import random

import numpy as np
import pytest

from tfcbf_gen.errors import SpecError
from tfcbf_gen.report.robustness import (AgentRobustness, OperatorRobustness, robustness,
                                         robustness_json)
from tfcbf_gen.control.sim import Trajectory
from tfcbf_gen.spec.load import parse_spec
from tfcbf_gen.io.trajio import Table, read_csv, write_csv


# ------------------------------------------------------------------------------ helpers


def make_spec(tasks: dict[str, str], *, constants: str = "", horizon: float = 10.0,
              dt: float = 1.0, models: dict[str, str] | None = None):
    """A spec of planar single integrators (or the given model lines) with these tasks."""
    models = models or {}
    parts = [f'name = "rob"\n[time]\nhorizon = {horizon!r}\ndt = {dt!r}\n']
    if constants:
        parts.append(f"[constants]\n{constants}\n")
    for name, task in tasks.items():
        model = models.get(name, 'model = "single_integrator"\nparams = { dim = 2 }\n'
                                 'x0 = [0.0, 0.0]')
        parts.append(f'[[agents]]\nname = "{name}"\n{model}\ntask = """\n{task}\n"""\n')
    return parse_spec("\n".join(parts))


def make_trajectory(spec, t, states: dict[str, np.ndarray]) -> Trajectory:
    t = np.asarray(t, dtype=float)
    n = t.size
    zeros = {a.name: np.zeros(n) for a in spec.agents}
    return Trajectory(spec=spec, t=t,
                      x={k: np.asarray(v, dtype=float).reshape(n, -1) for k, v in states.items()},
                      u={a.name: np.zeros((n, a.model.m)) for a in spec.agents},
                      H=dict(zeros), eps=dict(zeros), grad_norm=dict(zeros),
                      grad_norm_neighbours=dict(zeros))


def as_table(traj: Trajectory) -> Table:
    return Table(tuple(traj.columns()), traj.matrix(), "mem.csv")


def line(t, v=(1.0, 0.0), p0=(0.0, 0.0)) -> np.ndarray:
    """A single integrator moving linearly: p(t) = p0 + v t, as (N, 2)."""
    t = np.asarray(t, dtype=float)[:, None]
    return np.asarray(p0) + t * np.asarray(v)


def rho_of(spec, traj, agent="a"):
    return robustness(spec, traj)[agent]


# ----------------------------------------------------------------- hand-computed values


def test_always_is_the_minimum_over_the_closed_interval():
    # p(t) = (t, 0), c = (5, 0): |p - c| = 5 - t for t <= 5, so rho(t) = 4 - (5 - t) = t - 1.
    spec = make_spec({"a": "G[2,4](norm(a.p - c) <= 4)"}, constants="c = [5.0, 0.0]")
    t = np.arange(11.0)
    r = rho_of(spec, make_trajectory(spec, t, {"a": line(t)}))
    assert r.operators[0].robustness == pytest.approx(1.0, abs=1e-12)  # at t = 2
    assert r.robustness == pytest.approx(1.0, abs=1e-12)
    assert r.satisfied


def test_eventually_is_the_maximum_over_the_closed_interval():
    spec = make_spec({"a": "F[2,4](norm(a.p - c) <= 4)"}, constants="c = [5.0, 0.0]")
    t = np.arange(11.0)
    r = rho_of(spec, make_trajectory(spec, t, {"a": line(t)}))
    assert r.robustness == pytest.approx(3.0, abs=1e-12)  # at t = 4, the right end


def test_distance_in_closed_form_on_a_diagonal_line():
    # p(t) = (3t/5, 4t/5) moves at unit speed away from 0: |p| = t.
    spec = make_spec({"a": "G[1,3](norm(a.p) <= 5) & F[0,2](norm(a.p) <= 0.5)"})
    t = np.arange(0.0, 10.5, 0.5)
    r = rho_of(spec, make_trajectory(spec, t, {"a": line(t, v=(0.6, 0.8))}))
    g, f = (o.robustness for o in r.operators)
    assert g == pytest.approx(5 - 3, abs=1e-12)
    assert f == pytest.approx(0.5 - 0, abs=1e-12)
    assert r.robustness == pytest.approx(0.5, abs=1e-12)


def test_both_interval_endpoints_are_included():
    # x = t: G[15,90](x >= 0) is min at t = 15, F[0,15](x >= 0) max at t = 15.
    spec = make_spec({"a": "G[15,90](a.p[0] >= 0) & F[0,15](a.p[0] >= 0)"},
                     horizon=90.0, dt=0.01)
    for t in (np.arange(9001) * 0.01, np.concatenate([[0.0], np.cumsum(np.full(9000, 0.01))])):
        # the cumulative sum puts "15" at 14.999999999999725: still the sample t = 15
        x = np.column_stack([np.round(t, 9), np.zeros_like(t)])
        g, f = (o.robustness for o in rho_of(spec, make_trajectory(spec, t, {"a": x})).operators)
        assert g == pytest.approx(15.0, abs=1e-9)  # 15.01 if t = 15 were left out
        assert f == pytest.approx(15.0, abs=1e-9)  # 14.99 if t = 15 were left out


def test_greater_equal_is_lhs_minus_rhs_and_less_equal_is_rhs_minus_lhs():
    spec = make_spec({"a": "G[0,0](a.p[0] >= 1) & G[0,0](a.p[0] <= 1) & G[0,0](3 >= a.p[1])"})
    t = np.arange(11.0)
    x = np.tile([4.0, 1.0], (t.size, 1))
    ops = [o.robustness for o in rho_of(spec, make_trajectory(spec, t, {"a": x})).operators]
    assert ops == pytest.approx([4 - 1, 1 - 4, 3 - 1], abs=1e-12)


def test_conjunction_inside_psi_is_the_pointwise_minimum():
    # x = t; psi = (x >= 1 & x <= 3): rho_psi(t) = min(t - 1, 3 - t), max 1 at t = 2.
    spec = make_spec({"a": "F[0,10](a.p[0] >= 1 & a.p[0] <= 3)"
                           " & G[1,3](a.p[0] >= 1 & a.p[0] <= 3)"})
    t = np.arange(0.0, 10.25, 0.25)
    f, g = (o.robustness for o in rho_of(spec, make_trajectory(spec, t, {"a": line(t)})).operators)
    assert f == pytest.approx(1.0, abs=1e-12)
    assert g == pytest.approx(0.0, abs=1e-12)  # at both ends


def test_vector_constant_and_dot():
    # static p = (0, 0), c = (3, 4): |p - c| = 5; dot(p - c, d) with d = (1, 1) is -7.
    spec = make_spec({"a": "G[0,10](norm(a.p - c) <= 10) & F[0,10](dot(a.p - c, d) >= -9)"},
                     constants="c = [3.0, 4.0]\nd = [1.0, 1.0]")
    t = np.arange(11.0)
    g, f = (o.robustness for o in rho_of(spec, make_trajectory(spec, t, {"a": np.zeros((11, 2))}))
            .operators)
    assert g == pytest.approx(5.0, abs=1e-12)
    assert f == pytest.approx(2.0, abs=1e-12)


def test_task_is_the_minimum_over_operators_and_unsatisfied_when_negative():
    spec = make_spec({"a": "G[0,10](a.p[0] <= 20) & F[5,6](a.p[0] >= 7.5)"})
    t = np.arange(11.0)
    r = rho_of(spec, make_trajectory(spec, t, {"a": line(t)}))
    assert [o.robustness for o in r.operators] == pytest.approx([10.0, -1.5])
    assert r.robustness == pytest.approx(-1.5)
    assert not r.satisfied
    assert r.operators[1].text == "F[5,6](a.p[0] >= 7.5)"


def test_exact_norm_not_smoothed():
    # at p = c the exact norm is 0: rho = 1 exactly (the barrier's smoothed norm is not used)
    spec = make_spec({"a": "G[0,2](norm(a.p - c) <= 1)"}, constants="c = [2.0, -1.0]")
    t = np.arange(11.0)
    x = np.tile([2.0, -1.0], (t.size, 1))
    assert rho_of(spec, make_trajectory(spec, t, {"a": x})).robustness == 1.0


def test_until_hand_computed():
    # x = t; psi1: x <= 6 (6 - t), psi2: x >= 4 (t - 4):
    # max_{t'} min(t' - 4, min_{t'' <= t'} (6 - t'')) = max min(t' - 4, 6 - t') = 1 at t' = 5
    spec = make_spec({"a": "(a.p[0] <= 6) U[0,10] (a.p[0] >= 4)"})
    t = np.arange(11.0)
    assert rho_of(spec, make_trajectory(spec, t, {"a": line(t)})).robustness == pytest.approx(1.0)


def test_until_is_non_strict_psi1_must_hold_at_the_switching_instant():
    # x = 0 before t = 5, 10 from t = 5 on; psi1: x <= 1, psi2: x >= 9.  psi2 first holds at
    # t' = 5 where psi1 fails (rho1 = -9): non-strict gives -9; a strict until would give 1.
    spec = make_spec({"a": "(a.p[0] <= 1) U[0,10] (a.p[0] >= 9)"})
    t = np.arange(11.0)
    x = np.column_stack([np.where(t < 5, 0.0, 10.0), np.zeros_like(t)])
    assert rho_of(spec, make_trajectory(spec, t, {"a": x})).robustness == pytest.approx(-9.0)


def test_until_left_part_is_required_from_time_zero():
    # psi1 (x <= 1) fails only at t = 1, before the interval [3,6]: that counts.
    spec = make_spec({"a": "(a.p[0] <= 1) U[3,6] (a.p[1] >= 0)"})
    t = np.arange(11.0)
    x = np.column_stack([np.where(t == 1, 3.0, 0.0), np.full_like(t, 2.0)])
    assert rho_of(spec, make_trajectory(spec, t, {"a": x})).robustness == pytest.approx(-2.0)
    x[1, 0] = 0.0  # then psi1 has margin 1 everywhere, psi2 margin 2: min = 1
    assert rho_of(spec, make_trajectory(spec, t, {"a": x})).robustness == pytest.approx(1.0)


def test_two_agents_relative_task():
    # a at (t, 0), b at (0, 1): |a - b + g| with g = (0, 1): |(t, 0)| = t
    spec = make_spec({"a": "G[0,2](norm(a.p - b.p + g) <= 3)",
                      "b": "F[4,8](norm(b.p - a.p) <= 5)"}, constants="g = [0.0, 1.0]")
    t = np.arange(11.0)
    traj = make_trajectory(spec, t, {"a": line(t), "b": np.tile([0.0, 1.0], (11, 1))})
    r = robustness(spec, traj)
    assert list(r) == ["a", "b"]
    assert r["a"].robustness == pytest.approx(1.0)  # 3 - 2 at t = 2
    assert r["b"].robustness == pytest.approx(5 - math.sqrt(17))  # at t = 4


def test_scalar_output_and_state_index_of_an_omnidirectional_robot():
    omni = 'model = "omnidirectional"\nparams = { R = 0.02, L = 0.2 }\nx0 = [0.0, 0.0, 0.0]'
    spec = make_spec({"r": "G[0,4](r.theta <= 1) & F[0,4](r.x[2] >= 0.3) "
                           "& G[0,4](norm(r.p) <= 2)"}, models={"r": omni})
    t = np.arange(11.0)
    x = np.column_stack([np.zeros(11), np.ones(11), 0.1 * t])  # theta = 0.1 t
    ops = [o.robustness for o in rho_of(spec, make_trajectory(spec, t, {"r": x}), "r").operators]
    assert ops == pytest.approx([1 - 0.4, 0.4 - 0.3, 2 - 1])


# ----------------------------------------------------------------------------- errors


def test_missing_column_is_a_spec_error_naming_it():
    spec = make_spec({"a": "G[0,2](norm(a.p - b.p) <= 3)", "b": "G[0,2](b.p[0] <= 3)"})
    t = np.arange(11.0)
    table = as_table(make_trajectory(spec, t, {"a": line(t), "b": line(t)}))
    keep = [i for i, c in enumerate(table.columns) if c != "b.x1"]
    broken = Table(tuple(table.columns[i] for i in keep), table.data[:, keep], "traj.csv")
    with pytest.raises(SpecError, match=r"b\.x1"):
        robustness(spec, broken)


def test_interval_without_samples_is_a_spec_error():
    spec = make_spec({"a": "G[2.3,2.7](a.p[0] <= 3)"})
    t = np.arange(11.0)
    with pytest.raises(SpecError, match=r"\[2\.3,2\.7\].*no sample") as exc:
        robustness(spec, make_trajectory(spec, t, {"a": line(t)}))
    assert "agents[0].task" in str(exc.value)


def test_trajectory_shorter_than_the_interval_is_undetermined():
    """Issue 13 item 8: a run cut before the task's end decides nothing."""
    spec = make_spec({"a": "F[6,8](a.p[0] <= 3)"})
    t = np.arange(6.0)
    r = robustness(spec, make_trajectory(spec, t, {"a": line(t)}))["a"]
    assert r.satisfied is None and math.isnan(r.robustness)
    assert "needs samples on [6, 8]" in r.reason and not r.operators[0].covered
    t = np.arange(7.5, step=0.5)  # reaches into the window, not to its end: still undetermined
    assert robustness(spec, make_trajectory(spec, t, {"a": line(t)}))["a"].satisfied is None
    t = np.arange(9.0)  # covers it: decided
    assert robustness(spec, make_trajectory(spec, t, {"a": line(t)}))["a"].satisfied is not None


def test_rejects_other_inputs():
    spec = make_spec({"a": "F[6,8](a.p[0] <= 3)"})
    with pytest.raises(TypeError):
        robustness(spec, np.zeros((3, 3)))


# ------------------------------------------------------------------------------- JSON


def test_json_shape_and_nan_as_null():
    spec = make_spec({"a": "G[0,2](a.p[0] <= 3) & F[0,2](a.p[1] >= 1)"})
    t = np.arange(11.0)
    x = line(t)
    doc = robustness_json(robustness(spec, make_trajectory(spec, t, {"a": x})))
    assert doc == {"agents": {"a": {
        "robustness": -1.0, "satisfied": False,
        "operators": [{"text": "G[0,2](a.p[0] <= 3)", "robustness": 1.0},
                      {"text": "F[0,2](a.p[1] >= 1)", "robustness": -1.0}]}}}
    json.dumps(doc, allow_nan=False)
    # a NaN robustness (an operator the samples do not cover) is null
    r = robustness(spec, make_trajectory(spec, t[:2], {"a": x[:2]}))
    assert math.isnan(r["a"].robustness) and r["a"].satisfied is None
    doc = robustness_json(r)
    assert doc["agents"]["a"]["robustness"] is None
    assert doc["agents"]["a"]["operators"][0]["robustness"] is None
    json.dumps(doc, allow_nan=False)
    # a NaN state is no verdict at all (issue 24 item 2; it used to give "violated")
    x[1, 0] = np.nan
    with pytest.raises(SpecError, match=r"a\.x0 = nan"):
        robustness(spec, make_trajectory(spec, t, {"a": x}))


def test_results_are_frozen():
    r = AgentRobustness("a", 1.0, True, (OperatorRobustness("G[0,1](a.p[0] <= 1)", 1.0),))
    with pytest.raises(AttributeError):
        r.robustness = 2.0  # type: ignore[misc]


# ------------------------------------------------------------------ CSV and table input


def test_csv_round_trip_gives_the_same_numbers(tmp_path):
    spec = make_spec({"a": "G[1,3](norm(a.p - b.p) <= 3) & (a.p[0] <= 2) U[1,4] (a.p[1] >= 0.5)",
                      "b": "F[0,5](norm(b.p - c) <= 1)"}, constants="c = [0.1, 0.2]",
                     dt=0.1)
    rng = np.random.default_rng(1)
    t = np.arange(101) * 0.1
    traj = make_trajectory(spec, t, {"a": rng.normal(size=(101, 2)),
                                     "b": rng.normal(size=(101, 2))})
    path = tmp_path / "traj.csv"
    write_csv(path, traj.columns(), traj.matrix())
    table = read_csv(path)
    assert robustness(spec, table) == robustness(spec, traj)
    assert robustness(spec, as_table(traj)) == robustness(spec, traj)


# ------------------------------------------------ naive reference on random trajectories

# predicate templates: task text and a plain-Python predicate function of (a, b) positions
C = (0.3, -0.2)
PREDICATES = [
    ("norm(a.p - c) <= {r}", lambda a, b, r: r - math.hypot(a[0] - C[0], a[1] - C[1])),
    ("norm(a.p - b.p) <= {r}", lambda a, b, r: r - math.hypot(a[0] - b[0], a[1] - b[1])),
    ("a.p[0] - b.p[1] >= {r}", lambda a, b, r: (a[0] - b[1]) - r),
    ("dot(a.p, c) <= {r}", lambda a, b, r: r - (a[0] * C[0] + a[1] * C[1])),
    ("{r} >= a.p[1] + 2 * b.p[0]", lambda a, b, r: r - (a[1] + 2 * b[0])),
]


def naive_psi(psi, a, b, i):
    return min(fn(a[i], b[i], r) for fn, r in psi)


def naive_operator(kind, ia, ib, psis, a, b):
    """Semantics at t = 0 by loops over sample indices ia..ib (both included)."""
    if kind == "G":
        return min(naive_psi(psis[0], a, b, i) for i in range(ia, ib + 1))
    if kind == "F":
        return max(naive_psi(psis[0], a, b, i) for i in range(ia, ib + 1))
    best = -math.inf
    for i in range(ia, ib + 1):
        left = min(naive_psi(psis[0], a, b, l) for l in range(0, i + 1))
        best = max(best, min(naive_psi(psis[1], a, b, i), left))
    return best


def random_case(rng: random.Random, n_samples: int, dt: float):
    ops_text, ops_naive = [], []
    for _ in range(rng.randint(1, 3)):
        kind = rng.choice("GFU")
        ia = rng.randint(0, n_samples - 1)
        ib = rng.randint(ia, n_samples - 1)
        psis_text, psis_fn = [], []
        for _ in range(2 if kind == "U" else 1):
            chosen = [rng.choice(PREDICATES) for _ in range(rng.randint(1, 2))]
            rs = [round(rng.uniform(0.5, 2.0), 3) for _ in chosen]
            psis_text.append(" & ".join(tpl.format(r=r) for (tpl, _), r in zip(chosen, rs)))
            psis_fn.append([(fn, r) for (_, fn), r in zip(chosen, rs)])
        iv = f"[{ia * dt!r},{ib * dt!r}]"
        if kind == "U":
            ops_text.append(f"({psis_text[0]}) U{iv} ({psis_text[1]})")
        else:
            ops_text.append(f"{kind}{iv}({psis_text[0]})")
        ops_naive.append((kind, ia, ib, psis_fn))
    return " & ".join(ops_text), ops_naive


@pytest.mark.parametrize("seed", range(40))
def test_matches_a_naive_implementation_on_random_trajectories(seed):
    rng = random.Random(seed)
    dt, n_samples = 0.1, 31
    text, naive = random_case(rng, n_samples, dt)
    spec = make_spec({"a": text, "b": "G[0,1](norm(b.p) <= 10)"}, horizon=3.0, dt=dt,
                     constants=f"c = [{C[0]!r}, {C[1]!r}]")
    t = np.arange(n_samples) * dt
    nrng = np.random.default_rng(seed)
    a = np.cumsum(nrng.normal(scale=0.3, size=(n_samples, 2)), axis=0)
    b = np.cumsum(nrng.normal(scale=0.3, size=(n_samples, 2)), axis=0)
    r = robustness(spec, make_trajectory(spec, t, {"a": a, "b": b}))["a"]
    al, bl = a.tolist(), b.tolist()
    expected = [naive_operator(kind, ia, ib, psis, al, bl) for kind, ia, ib, psis in naive]
    assert [o.robustness for o in r.operators] == pytest.approx(expected, rel=1e-12, abs=1e-12)
    assert r.robustness == pytest.approx(min(expected), rel=1e-12, abs=1e-12)
    assert r.satisfied == (min(expected) >= 0)


# ------------------------------------------------- regressions: per-sample scalars vs constants


def test_norm_of_a_scalar_component_is_per_sample():
    """norm(a.x[0]) is |x_0(t_i)| at each sample, not a norm over all samples."""
    spec = make_spec({"a": "G[0,4](norm(a.x[0]) <= 3)"}, horizon=4.0)
    t = np.arange(5.0)
    traj = make_trajectory(spec, t, {"a": line(t)})  # x_0 = t
    r = robustness(spec, traj)["a"]
    assert r.robustness == pytest.approx(3.0 - 4.0)  # worst sample t = 4: 3 - |4|


def test_constant_vector_times_scalar_state_broadcasts_per_sample():
    """g1 * a.x[0] (a constant vector scaled by a per-sample scalar) passes the curvature
    check, so the monitor must evaluate it too."""
    spec = make_spec({"a": "F[0,4](norm(g1 * a.x[0] - a.p) <= 1)"}, constants="g1 = [2.0, 0.0]",
                     horizon=4.0)
    t = np.arange(5.0)
    traj = make_trajectory(spec, t, {"a": line(t)})  # p = (t, 0): g1 x0 - p = (t, 0)
    r = robustness(spec, traj)["a"]
    assert r.robustness == pytest.approx(1.0)  # best sample t = 0: 1 - 0
