"""The relative-degree-two models (``unicycle``, ``double_integrator``) against references
that do not come from the tool (docs/method.md §8):

1. kinematics: the team plant integrated by the simulators' RK4 against the closed forms
   (circular arc of a unicycle under constant (v, omega); p + v t + a t^2/2 of a double
   integrator), and the control point's rate against J(theta) (v, omega), det J = l, and
   v + tau a, by finite differences;
2. the Lipschitz rules (lang.lipschitz) against sampled slopes, the margins of a loaded
   team, and the direction of the tightening (h_tight = h - m);
3. the double integrator's velocity row: |v| <= v_max between the samples (exact ZOH
   sub-steps), the contraction hv(dt) >= (1 - kappa dt) hv(0), and that the row is what
   holds the speed (without it the same loop runs far above v_max);
4. the closed loops of tests/specs/lookahead_*.toml through the CLI: the task as written is
   satisfied at the physical p (robustness monitor, cross-checked here), the chatter metric
   stays below 1 %, h(p) >= h_tight(q) at every sample, |p - q| <= offset, [safety] at p;
5. Python-C parity (`compare`, bit for bit) on a unicycle, a double integrator and a mixed
   team with [safety];
6. refusals: exit 2, a located message, nothing written.

Every CLI run of the module is started at once by the ``cli`` fixture (a pool of three
workers, so that the runs overlap).  The far-goal specs lookahead_di_fast / lookahead_uni_far
carry two strict xfails: their inputs alternate every period (open defects, see there)."""

from __future__ import annotations

import concurrent.futures
import json
import math
import os
import re
import subprocess
import sys
import zlib
from pathlib import Path

import numpy as np
import pytest

import tfcbf_gen
from tfcbf_gen import api
from tfcbf_gen.control.chatter import team_chatter
from tfcbf_gen.errors import SpecError
from tfcbf_gen.control.sim import rk4
from tfcbf_gen.io.trajio import read_csv
from tfcbf_gen.lang.expr import NUMPY, evaluate
from tfcbf_gen.lang.lipschitz import Unbounded, lipschitz
from tfcbf_gen.lang.parser import parse_expr
from tfcbf_gen.lang.syntax import AgentRef, Always, Eventually, Name, Until, children
from tfcbf_gen.models.dynamics import dynamics_function
from tfcbf_gen.spec.load import load_spec, parse_spec
from tfcbf_gen.synthesis.fastfn import Evaluator
from tfcbf_gen.synthesis.plant import plant_function
from tfcbf_gen.synthesis.prepare import xbar_map
from tfcbf_gen.synthesis.safety import RowEvaluator, build_rows

from builds import build_fixed

ROOT = Path(__file__).resolve().parents[1]
SPECS = ROOT / "tests" / "specs"
AGENTS = "[" + "[agents]]"  # spec texts are put together by spec_text()


def spec_text(name: str, agents: list[str], extra: str = "", horizon: float = 2.0,
              dt: float = 0.01) -> str:
    """A spec: [time], ``extra`` tables, then one ``[[agents]]`` table per entry."""
    parts = [f'name = "{name}"', "[time]", f"horizon = {horizon}", f"dt = {dt}", extra]
    parts += [f"{AGENTS}\n{a}" for a in agents]
    return "\n".join(parts) + "\n"


def unicycle(name="r1", l=0.1, x0="[0.0, 0.0, 0.0]", task="F[1,2](norm(r1.p - [1, 1]) <= 0.5)",
             box='u_max = [1.0, 2.0]\nu_min = [-1.0, -2.0]'):
    return (f'name = "{name}"\nmodel = "unicycle"\nparams = {{ l = {l} }}\nx0 = {x0}\n'
            f'{box}\ntask = "{task}"')


def double_integrator(name="r1", params="dim = 2, tau = 0.2, v_max = 1.0",
                      x0="[0.0, 0.0, 0.0, 0.0]", box="u_max = 2.0",
                      task="F[1,2](norm(r1.p - [1, 1]) <= 0.5)"):
    return (f'name = "{name}"\nmodel = "double_integrator"\nparams = {{ {params} }}\n'
            f'x0 = {x0}\n{box}\ntask = "{task}"')


def single_integrator(name="r1", x0="[0.0, 0.0]", task="F[1,2](norm(r1.p - [1, 1]) <= 0.5)"):
    return (f'name = "{name}"\nmodel = "single_integrator"\nparams = {{ dim = 2 }}\n'
            f'x0 = {x0}\nu_max = 0.5\ntask = "{task}"')


# ====================================================================== the CLI runs

# test 4: closed loops (simulate, then robustness on its CSV) -> spec stem
SIMULATED = ("lookahead_uni_reach", "lookahead_uni_obstacle", "lookahead_di_reach",
             "lookahead_di_obstacle", "lookahead_di_follow", "lookahead_mixed_safety")
# test 5: Python-C parity
COMPARED = ("lookahead_uni_reach", "lookahead_di_fast", "lookahead_mixed_safety")

# test 6: refusals: key -> (spec text, WHERE, a part of WHAT, offending text or None)
REFUSALS = {
    "di_no_box": (spec_text("di_no_box", [double_integrator(box="")]),
                  "agents[0].u_max", "needs a finite acceleration box", None),
    "di_box_without_zero": (spec_text("di_box_without_zero", [double_integrator(
        box="u_max = [2.0, 2.0]\nu_min = [0.5, -2.0]")]),
        "agents[0].u_min", "must contain 0 inside", None),
    "di_kappa_dt": (spec_text("di_kappa_dt", [double_integrator(
        params="dim = 2, tau = 0.2, v_max = 1.0, kappa_v = 200")]),
        "agents[0].params.kappa_v", "kappa_v dt = 2 > 1", None),
    "di_too_fast": (spec_text("di_too_fast", [double_integrator(x0="[0.0, 0.0, 0.8, 0.8]")]),
                    "agents[0].x0", "initial speed 1.13137 exceeds params.v_max = 1", None),
    # kappa_v v_max^2 = 5 * 0.12^2 = 0.072 < dt A^2 = 0.01 * 8
    "di_vmax_kappa": (spec_text("di_vmax_kappa", [double_integrator(
        params="dim = 2, tau = 0.2, v_max = 0.12")]),
        "agents[0].params.kappa_v", "cannot be met at rest", None),
    # braking: 2 v_max min(-u_min, u_max) = 2 * 3 * 0.01 = 0.06 < dt A^2 = 0.01 * 8
    "di_vmax_brake": (spec_text("di_vmax_brake", [double_integrator(
        params="dim = 2, tau = 0.2, v_max = 3.0",
        box="u_max = [2.0, 2.0]\nu_min = [-0.01, -2.0]")]),
        "agents[0].params.v_max", "cannot always be met", None),
    "uni_theta": (spec_text("uni_theta", [unicycle(
        task="F[1,2](norm(r1.p - [1, 1]) <= 0.5) & G[0,2](r1.theta <= 3)")]),
        "agents[0].task", "'r1.theta' of a look-ahead agent", "r1.theta"),
    "di_v": (spec_text("di_v", [double_integrator(
        task="F[1,2](norm(r1.p - [1, 1]) <= 0.5) & G[0,2](norm(r1.v) <= 1)")]),
        "agents[0].task", "'r1.v' of a look-ahead agent", "r1.v"),
    "uni_x": (spec_text("uni_x", [unicycle(task="F[1,2](r1.x[0] >= 0.5)")]),
              "agents[0].task", "'r1.x' of a look-ahead agent", "r1.x"),
    "other_theta": (spec_text("other_theta", [
        single_integrator(task="G[0,2](norm(r1.p - r2.p) <= 3) & F[1,2](r2.theta >= 1)"),
        unicycle(name="r2", x0="[1.0, 0.0, 0.0]", task="F[1,2](norm(r2.p - [1, 1]) <= 0.5)")]),
        "agents[0].task", "'r2.theta' of a look-ahead agent", "r2.theta"),
    "uni_sumsq": (spec_text("uni_sumsq", [unicycle(task="F[1,2](sumsq(r1.p - [1, 1]) <= 1)")]),
                  "agents[0].task", "sumsq(...) of a look-ahead agent's position has no global "
                                    "Lipschitz bound", "sumsq(r1.p - [1, 1])"),
    "di_sqrt": (spec_text("di_sqrt", [double_integrator(
        task="F[1,2](sqrt(r1.p[0] + 5) >= 2)")]),
        "agents[0].task", "sqrt(...) of a look-ahead agent's position", "sqrt(r1.p[0] + 5)"),
    "uni_log": (spec_text("uni_log", [unicycle(task="F[1,2](log(r1.p[0] + 5) >= 1)")]),
                "agents[0].task", "log(...) of a look-ahead agent's position",
                "log(r1.p[0] + 5)"),
    "uni_exp": (spec_text("uni_exp", [unicycle(task="F[1,2](exp(r1.p[0]) <= 2)")]),
                "agents[0].task", "exp(...) of a look-ahead agent's position", "exp(r1.p[0])"),
    # a product of two state-dependent factors never reaches the Lipschitz rules: the
    # curvature check refuses it first (unknown curvature), at the same place
    "uni_product": (spec_text("uni_product", [unicycle(
        task="F[1,2](r1.p[0] * r1.p[1] >= 0.5)")]),
        "agents[0].task", "is of unknown curvature, not concave", "r1.p[0] * r1.p[1] >= 0.5"),
    "follow_product": (spec_text("follow_product", [
        single_integrator(task="F[1,2](r1.p[0] * r2.p[0] <= 2)"),
        unicycle(name="r2", x0="[1.0, 0.0, 0.0]", task="F[1,2](norm(r2.p - [1, 1]) <= 0.5)")]),
        "agents[0].task", "is of unknown curvature, not concave", "r1.p[0] * r2.p[0] <= 2"),
    # tightened to an empty set: radius 0.3 < l = 0.5; radius == offset; the squared form
    "uni_no_room": (spec_text("uni_no_room", [unicycle(
        l=0.5, task="F[1,2](norm(r1.p - [1, 1]) <= 0.3)")]),
        "agents[0].task", "leaves no room in a radius of 0.3", "norm(r1.p - [1, 1]) <= 0.3"),
    "di_no_room_equal": (spec_text("di_no_room_equal", [double_integrator(
        task="G[0,2](norm(r1.p) <= 0.2)")]),
        "agents[0].task", "leaves no room in a radius of 0.2", "norm(r1.p) <= 0.2"),
    "di_no_room_squared": (spec_text("di_no_room_squared", [double_integrator(
        params="dim = 2, tau = 0.5, v_max = 1.0", task="F[1,2](0.3 >= norm(r1.p - [1, 1]))")],
        extra='[barrier]\npredicate_form = "squared"'),
        "agents[0].task", "leaves no room in a radius of 0.3", "0.3 >= norm(r1.p - [1, 1])"),
    # [safety] at x0 on the control points: |p - c| = 0.62 > 0.5 but |q - c| = 0.52 < 0.6
    "uni_x0_obstacle": (spec_text("uni_x0_obstacle", [unicycle(
        task="F[1,2](norm(r1.p - [0, 1]) <= 0.5)")],
        extra="[safety]\nobstacles = [{ center = [0.62, 0.0], radius = 0.5 }]"),
        "agents[0].x0", "inside its radius 0.5 + 0.1", None),
    # two unicycles facing each other 0.35 apart: |q1 - q2| = 0.15 < 0.2 + 0.1 + 0.1
    "uni_x0_pair": (spec_text("uni_x0_pair", [
        unicycle(task="F[1,2](norm(r1.p - [0, 1]) <= 0.5)"),
        unicycle(name="r2", x0="[0.35, 0.0, 3.141592653589793]",
                 task="F[1,2](norm(r2.p - [0, -1]) <= 0.5)")],
        extra="[safety]\nmin_distance = 0.2"),
        "agents[1].x0", "closer than [safety].min_distance = 0.2 + 0.2", None),
}


def _env() -> dict[str, str]:
    return {k: v for k, v in os.environ.items() if k != "TFCBF_DEBUG"}


def _run(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "tfcbf_gen", *args], cwd=cwd, env=_env(),
                          capture_output=True, text=True, timeout=600)


def _simulate_and_judge(stem: str, folder: Path):
    spec = SPECS / f"{stem}.toml"
    csv = folder / f"{stem}.csv"
    sim = _run(["simulate", str(spec), "-o", str(csv)], folder)
    rob = _run(["robustness", str(spec), str(csv), "--json"], folder) if sim.returncode == 0 \
        else None
    return sim, rob, csv


def _refusal(key: str, folder: Path):
    here = folder / key
    here.mkdir()
    (here / f"{key}.toml").write_text(REFUSALS[key][0])
    r = _run(["simulate", f"{key}.toml", "-o", "out.csv"], here)
    return r, sorted(p.name for p in here.iterdir())


@pytest.fixture(scope="module")
def cli(tmp_path_factory):
    """key -> future of every CLI run of this module, all started here."""
    folder = tmp_path_factory.mktemp("lookahead_cli")
    pool = concurrent.futures.ThreadPoolExecutor(max_workers=3)
    jobs = {}
    # the slow ones first
    for stem in COMPARED:
        jobs[f"compare:{stem}"] = pool.submit(_run, ["compare", str(SPECS / f"{stem}.toml")],
                                              folder)
    for stem in SIMULATED:
        jobs[f"sim:{stem}"] = pool.submit(_simulate_and_judge, stem, folder)
    for key in REFUSALS:
        jobs[f"refuse:{key}"] = pool.submit(_refusal, key, folder)
    yield jobs
    pool.shutdown(wait=True, cancel_futures=True)


# ================================================================ 1. kinematics

def _plant(text: str):
    spec = parse_spec(text, "kinematics.toml")
    return spec, Evaluator(plant_function(spec))


@pytest.mark.parametrize("v, omega", [(0.8, 1.3), (-0.6, -2.0), (1.0, 0.0)])
def test_unicycle_follows_the_circular_arc_under_constant_inputs(v, omega):
    """RK4 over 2000 steps of 1.5 ms against the closed form of the arc (straight line for
    omega = 0): px = px0 + v/omega (sin(th0 + omega t) - sin th0), py = py0 - v/omega
    (cos(th0 + omega t) - cos th0), theta = th0 + omega t."""
    spec, F = _plant(spec_text("kin_uni", [unicycle(l=0.25, x0="[0.3, -0.2, 0.4]")]))
    x0 = np.array(spec.agents[0].x0)
    u = np.array([v, omega])
    dt, steps = 1.5e-3, 2000
    x = x0.copy()
    X = [x]
    for _ in range(steps):
        x = rk4(F, x, u, dt)
        X.append(x)
    X = np.array(X)
    t = dt * np.arange(steps + 1)
    th0 = x0[2]
    th = th0 + omega * t
    if omega != 0.0:
        px = x0[0] + v / omega * (np.sin(th) - np.sin(th0))
        py = x0[1] - v / omega * (np.cos(th) - np.cos(th0))
    else:
        px, py = x0[0] + v * t * np.cos(th0), x0[1] + v * t * np.sin(th0)
    assert np.max(np.abs(X[:, 0] - px)) < 1e-10
    assert np.max(np.abs(X[:, 1] - py)) < 1e-10
    assert np.max(np.abs(X[:, 2] - th)) < 1e-12
    # the arc really turned (a plant with omega ignored would fail the theta check above)
    assert abs(X[-1, 2] - th0) == pytest.approx(abs(omega) * dt * steps)


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_double_integrator_matches_the_exact_zoh_solution(dim):
    """p(t) = p0 + v0 t + a t^2/2, v(t) = v0 + a t with a held: RK4 is exact on this
    polynomial flow, so 300 steps agree to rounding."""
    rng = np.random.default_rng(dim)
    p0, v0 = rng.uniform(-1, 1, dim), rng.uniform(-0.4, 0.4, dim) / math.sqrt(dim)
    a = rng.uniform(-2, 2, dim)
    box = f"[{', '.join(['-10.0'] * dim)}]"
    text = spec_text(f"kin_di{dim}", [double_integrator(
        params=f"dim = {dim}, tau = 0.2, v_max = 1.0",
        x0="[" + ", ".join(repr(float(c)) for c in np.concatenate([p0, v0])) + "]",
        task="F[1,2](r1.p <= 1)" if dim == 1 else
             f"F[1,2](norm(r1.p - [{', '.join(['1'] * dim)}]) <= 0.5)")],
        extra=f"[analysis]\ndomain = {{ lower = {box}, upper = {box.replace('-', '')} }}")
    spec, F = _plant(text)
    model = spec.agents[0].model
    assert model.n == 2 * dim and model.m == dim
    x = np.concatenate([p0, v0])
    dt, steps = 0.01, 300
    for k in range(1, steps + 1):
        x = rk4(F, x, a, dt)
        t = k * dt
        assert np.allclose(x[:dim], p0 + v0 * t + 0.5 * a * t * t, rtol=0, atol=1e-12)
        assert np.allclose(x[dim:], v0 + a * t, rtol=0, atol=1e-12)


def test_unicycle_control_point_rate_is_J_theta_u_with_det_l():
    """Along the exact arc, the central difference of q = Model.control_point(x) equals
    J(theta) (v, omega), J = [[cos, -l sin], [sin, l cos]]; |p - q| = l exactly; J measured
    from the plant at random states has det J = l; and the barrier's q (CasADi
    control_output) is the same point."""
    import casadi as ca
    l = 0.25
    spec, F = _plant(spec_text("kin_q", [unicycle(l=l, x0="[0.3, -0.2, 0.4]")]))
    model = spec.agents[0].model
    v, omega, th0 = 0.7, -1.1, 0.4
    h = 1e-4
    t = np.arange(0, 3, h)
    th = th0 + omega * t
    X = np.column_stack([0.3 + v / omega * (np.sin(th) - np.sin(th0)),
                         -0.2 - v / omega * (np.cos(th) - np.cos(th0)), th])
    q = model.control_point(X)
    assert np.allclose(np.linalg.norm(q - X[:, :2], axis=1), l, rtol=0, atol=1e-15)
    rate = (q[2:] - q[:-2]) / (2 * h)
    c, s = np.cos(th[1:-1]), np.sin(th[1:-1])
    expected = np.column_stack([c * v - l * s * omega, s * v + l * c * omega])
    assert np.max(np.abs(rate - expected)) < 1e-6
    rng = np.random.default_rng(1)
    xs = ca.SX.sym("x", 3)
    q_barrier = ca.Function("q", [xs], [model.control_output("p", xs)])
    for _ in range(20):
        x = np.array([*rng.uniform(-3, 3, 2), rng.uniform(-7, 7)])
        J = np.column_stack([(model.control_point(rk4(F, x, e, 1e-5))
                              - model.control_point(rk4(F, x, e, -1e-5))) / 2e-5
                             for e in np.eye(2)])
        c, s = math.cos(x[2]), math.sin(x[2])
        assert np.allclose(J, [[c, -l * s], [s, l * c]], rtol=0, atol=1e-8)
        assert np.linalg.det(J) == pytest.approx(l, abs=1e-8)
        assert np.allclose(np.asarray(q_barrier(x)).ravel(), model.control_point(x),
                           rtol=0, atol=1e-15)


def test_double_integrator_control_point_rate_is_v_plus_tau_a():
    """q = p + tau v along the exact ZOH solution: dq/dt = v + tau a (central differences
    are exact on the quadratic p), |p - q| = tau |v|, and the barrier's q is the same."""
    import casadi as ca
    tau = 0.35
    spec, _ = _plant(spec_text("kin_dq", [double_integrator(
        params=f"dim = 2, tau = {tau}, v_max = 1.0")]))
    model = spec.agents[0].model
    p0, v0, a = np.array([0.2, -0.1]), np.array([0.3, 0.5]), np.array([-1.5, 0.7])
    h = 1e-3
    t = np.arange(0, 2, h)[:, None]
    X = np.hstack([p0 + v0 * t + 0.5 * a * t * t, v0 + a * t])
    q = model.control_point(X)
    assert np.allclose(np.linalg.norm(q - X[:, :2], axis=1),
                       tau * np.linalg.norm(X[:, 2:], axis=1), rtol=0, atol=1e-15)
    rate = (q[2:] - q[:-2]) / (2 * h)
    assert np.allclose(rate, X[1:-1, 2:] + tau * a, rtol=0, atol=1e-9)
    xs = ca.SX.sym("x", 4)
    q_barrier = ca.Function("q", [xs], [model.control_output("p", xs)])
    for x in X[::200]:
        assert np.allclose(np.asarray(q_barrier(x)).ravel(), model.control_point(x),
                           rtol=0, atol=1e-15)


# ============================================================= 2. Lipschitz rules

LIP_CONSTANTS = {"goal": np.array([1.0, 2.0]), "k": np.array(-3.0)}
MOVING = frozenset({"r1", "r2"})  # the look-ahead agents; r3 is of relative degree one

# expression -> the bound the rules must give (docs/method.md §8.3)
LIP_CASES = {
    "norm(r1.p - [3, 2])": {"r1": 1.0},
    "norm(2 * (r1.p - [1, 0]))": {"r1": 2.0},
    "0.5 - norm(r1.p - r2.p - [0.5, 0])": {"r1": 1.0, "r2": 1.0},
    "dot([3, 4], r1.p)": {"r1": 5.0},
    "dot(r1.p, [3, 4]) / (-2)": {"r1": 2.5},
    "r1.p[0] - 3 * r1.p[1]": {"r1": 4.0},
    "norm([r1.p[0] - 1, 2 * r1.p[1]]) / 4": {"r1": math.sqrt(5.0) / 4},
    "sin(r1.p[0]) + cos(r2.p[1]) - norm(r2.p)": {"r1": 1.0, "r2": 2.0},
    "k * norm(r1.p - goal)": {"r1": 3.0},
    "norm(r1.p - r3.p) + exp(r3.p[0]) - sumsq(r3.p)": {"r1": 1.0},
    "-(r2.p[1] / 0.5) + [1, 2][0]": {"r2": 2.0},
}


def _lip_constant(node):
    return evaluate(node, NUMPY, lambda n: NUMPY.constant(LIP_CONSTANTS[n.name]))


def _h(expr, P):
    """The expression at per-agent positions P[name] (N x 2), one value per sample."""
    def lookup(node):
        if isinstance(node, Name):
            return NUMPY.constant(LIP_CONSTANTS[node.name])
        return NUMPY.samples(P[node.agent])
    return np.broadcast_to(evaluate(expr, NUMPY, lookup), (len(P["r1"]), 1))[:, 0]


@pytest.mark.parametrize("text", list(LIP_CASES))
def test_lipschitz_bound_holds_on_sampled_pairs(text):
    """The rules give the expected constants, and |h(X) - h(Y)| <= sum_a L_a |x_a - y_a|
    on 20000 random pairs (far, near and one-agent-at-a-time), the inequality (8.3) uses."""
    expr = parse_expr(text, "expr")
    L = lipschitz(expr, MOVING, _lip_constant)
    assert L.keys() == LIP_CASES[text].keys()
    for a, value in LIP_CASES[text].items():
        assert L[a] == pytest.approx(value, rel=1e-12)
    rng = np.random.default_rng(zlib.crc32(text.encode()))
    N = 5000
    worst = 0.0
    for scale, which in ((3.0, None), (1e-3, None), (1.0, "r1"), (1.0, "r2")):
        X = {a: rng.normal(0, 3, (N, 2)) for a in ("r1", "r2", "r3")}
        Y = {a: (X[a] + rng.normal(0, scale, (N, 2)) if a in MOVING and which in (None, a)
                 else X[a]) for a in X}
        lhs = np.abs(_h(expr, X) - _h(expr, Y))
        rhs = sum(L.get(a, 0.0) * np.linalg.norm(X[a] - Y[a], axis=1) for a in MOVING)
        assert np.all(lhs <= rhs * (1 + 1e-9) + 1e-12), text
        worst = max(worst, float(np.max(lhs / np.maximum(rhs, 1e-300))))
    assert worst > 0.3, f"{text}: the sampled slopes never approach the bound"


def test_lipschitz_of_a_distance_is_exactly_one_and_attained():
    """norm(p - c): L == 1, attained along a ray from c (not loose); dot(c, p): |c|, attained
    along c."""
    for text, L, direction in (("norm(r1.p - [3, 2])", 1.0, np.array([0.6, 0.8])),
                               ("dot([3, 4], r1.p)", 5.0, np.array([0.6, 0.8]))):
        expr = parse_expr(text, "expr")
        assert lipschitz(expr, MOVING, _lip_constant) == {"r1": L}
        s = np.linspace(0.5, 5, 50)[:, None]
        X = {"r1": np.array([3.0, 2.0]) + s * direction, "r2": np.zeros((50, 2))}
        Y = {"r1": X["r1"] + 0.25 * direction, "r2": X["r2"]}
        slope = np.abs(_h(expr, X) - _h(expr, Y)) / 0.25
        assert np.allclose(slope, L, rtol=1e-12)


@pytest.mark.parametrize("text, culprit", [
    ("sumsq(r1.p - [1, 1])", "sumsq(r1.p - [1, 1])"),
    ("3 - sqrt(r1.p[0] + 5)", "sqrt(r1.p[0] + 5)"),
    ("exp(r1.p[0]) + 1", "exp(r1.p[0])"),
    ("log(norm(r2.p) + 1)", "log(norm(r2.p) + 1)"),
    ("r1.p[0] * r1.p[1]", "r1.p[0] * r1.p[1]"),
    ("r3.p[0] * r1.p[0]", "r3.p[0] * r1.p[0]"),
    ("1 / r1.p[0]", "1 / r1.p[0]"),
    ("r1.theta - 1", "r1.theta"),
])
def test_lipschitz_refuses_what_has_no_global_bound(text, culprit):
    """No rule applies: Unbounded, at the node that stops the rules (its span names it)."""
    expr = parse_expr(text, "expr")
    with pytest.raises(Unbounded) as info:
        lipschitz(expr, MOVING, _lip_constant)
    start, end = info.value.node.span
    assert text[start:end] == culprit


def _pairs(agent):
    """(predicate as written, predicate enforced) over the agent's task, in task order."""
    for written, enforced in zip(agent.task.operators, agent.enforced_task.operators):
        assert type(written) is type(enforced)
        if isinstance(written, Until):
            groups = ((written.left, enforced.left), (written.right, enforced.right))
        else:
            assert isinstance(written, (Always, Eventually))
            groups = ((written.psi, enforced.psi),)
        for ws, es in groups:
            assert len(ws) == len(es)
            yield from zip(ws, es)


def _rho(pred, lookup):
    """rhs - lhs (``<=``) or lhs - rhs (``>=``), one value per sample."""
    with np.errstate(all="ignore"):
        lhs, rhs = evaluate(pred.lhs, NUMPY, lookup), evaluate(pred.rhs, NUMPY, lookup)
    return np.asarray(rhs - lhs if pred.op == "<=" else lhs - rhs, dtype=float)[:, 0]


def test_margins_of_a_loaded_team_and_the_direction_of_the_tightening():
    """A team of a single integrator s1, a unicycle u1 (o = l = 0.1) and a double
    integrator d1 (o = tau v_max = 0.3): each predicate's margin is sum_a L_a o_a, and the
    enforced predicate function is exactly the written one minus the margin, for <= and >=
    alike (evaluated at random states)."""
    text = spec_text("margins", [
        single_integrator(name="s1", task="G[0,5](norm(s1.p - u1.p) <= 4) & "
                                          "F[1,4](dot([3, 4], d1.p) >= -1)"),
        unicycle(name="u1", x0="[1.0, 0.0, 0.0]",
                 task="F[1,4](norm(u1.p - d1.p - [1, 0]) <= 2)"),
        double_integrator(name="d1", params="dim = 2, tau = 0.2, v_max = 1.5",
                          x0="[0.0, 1.0, 0.0, 0.0]",
                          task="(norm(d1.p) <= 5) U[1,4] (d1.p[0] - 2 * d1.p[1] >= -3)"),
        single_integrator(name="s2", x0="[0.0, -1.0]",
                          task="F[1,2](norm(s2.p - s1.p) <= 1)")], horizon=5.0)
    spec = parse_spec(text, "margins.toml")
    expected = {"s1": (0.1, 5 * 0.3), "u1": (0.1 + 0.3,), "d1": (0.3, 3 * 0.3), "s2": ()}
    rng = np.random.default_rng(7)
    states = {a.name: rng.normal(0, 2, (500, a.model.n)) for a in spec.agents}

    def lookup(node):
        idx = list(spec.agent(node.agent).model.output_indices(node.output))
        return NUMPY.samples(states[node.agent][:, idx])

    for a in spec.agents:
        assert a.margins == pytest.approx(expected[a.name], rel=1e-12), a.name
        if not expected[a.name]:
            assert a.control_task is None and a.enforced_task is a.task
            continue
        pairs = list(_pairs(a))
        assert len(pairs) == len(a.margins)
        for (w, e), m in zip(pairs, a.margins):
            assert np.allclose(_rho(e, lookup), _rho(w, lookup) - m, rtol=0, atol=1e-12)


# ============================================================ 3. the velocity row

@pytest.fixture(scope="module")
def di_fast():
    spec = load_spec(SPECS / "lookahead_di_fast.toml")
    design = tfcbf_gen.build(spec)
    return spec, design, api.simulate(design)


def test_velocity_row_keeps_the_speed_below_v_max_between_samples(di_fast):
    """Each period re-integrated in 50 exact sub-steps (v(s) = v_i + s a_i, a_i held):
    |v(s)| <= v_max everywhere; the plant's next sample is that solution's end; and the
    task drives the agent to within 1 % of v_max (the row is not vacuous)."""
    spec, _, traj = di_fast
    model, dt = spec.agents[0].model, spec.dt
    v_max = model.param("v_max")
    x, a = traj.x["r1"], traj.u["r1"]
    v = x[:, 2:]
    s = np.linspace(0, dt, 51)[None, :, None]
    sub = v[:-1, None, :] + s * a[:-1, None, :]
    speed = np.linalg.norm(sub, axis=2)
    assert speed.max() <= v_max * (1 + 1e-9), speed.max()
    assert np.allclose(sub[:, -1], v[1:], rtol=0, atol=1e-12)
    assert np.allclose(x[1:, :2], x[:-1, :2] + dt * v[:-1] + 0.5 * dt * dt * a[:-1],
                       rtol=0, atol=1e-12)
    assert np.linalg.norm(v, axis=1).max() >= 0.99 * v_max
    # and it stays there for a while: the row binds during seconds, not once
    assert np.sum(np.linalg.norm(v, axis=1) >= 0.99 * v_max) * dt >= 2.0


def test_velocity_row_as_written_in_the_method_holds_at_every_sample(di_fast):
    """The row of docs/method.md (8.2), evaluated here from its formula:
    -2 v.a >= -kappa (hv - dt A^2/kappa) with hv = v_max^2 - |v|^2 and
    A^2 = sum_i max(-u_min_i, u_max_i)^2 (to the QP's tolerance), it binds at some samples,
    and its consequence hv(t + dt) >= (1 - kappa dt) hv(t) holds at every step."""
    spec, _, traj = di_fast
    agent = spec.agents[0]
    model, dt = agent.model, spec.dt
    v_max, kappa = model.param("v_max"), model.param("kappa_v")
    A2 = sum(max(-lo, hi) ** 2 for lo, hi in zip(agent.u_min, agent.u_max))
    assert A2 == 8.0
    v, a = traj.x["r1"][:, 2:], traj.u["r1"]
    hv = v_max ** 2 - np.sum(v * v, axis=1)
    lhs = -2 * np.sum(v * a, axis=1)
    rhs = -kappa * (hv - dt * A2 / kappa)
    assert np.all(lhs - rhs >= -1e-7), np.min(lhs - rhs)
    assert np.sum(np.abs(lhs - rhs) < 1e-6) >= 100  # binding, many times
    assert np.all(hv[1:] >= (1 - kappa * dt) * hv[:-1] - 1e-9)
    assert np.all(hv >= -1e-12)


def test_velocity_row_is_what_holds_the_speed(di_fast, monkeypatch):
    """The same designed loop without the hard rows (build_rows -> None): the task alone
    drives the agent far above v_max, so the bound above is the row's doing."""
    spec, design, _ = di_fast
    import tfcbf_gen.synthesis.safety as safety
    monkeypatch.setattr(safety, "build_rows", lambda spec, ab: None)
    traj = api.simulate(design)
    assert np.linalg.norm(traj.x["r1"][:, 2:], axis=1).max() > 2.0 * spec.agents[0].model.param(
        "v_max")


def test_velocity_row_definition_with_an_asymmetric_box():
    """The row's h and gain for a box u_min = [-0.5, -3], u_max = [2, 1]: label
    'velocity r1', gain kappa_v, h = v_max^2 - |v|^2 - dt A^2 / kappa_v with A^2 = 2^2 + 3^2
    (not the smaller sides), dh/dx = (0, 0, -2 v), and the row (A, c) = (-2 v, -kappa h)."""
    text = spec_text("vrow", [double_integrator(
        params="dim = 2, tau = 0.3, v_max = 1.5, kappa_v = 4",
        box="u_max = [2.0, 1.0]\nu_min = [-0.5, -3.0]")])
    spec = parse_spec(text, "vrow.toml")
    ab = build_fixed(spec).agents[0]
    rows = build_rows(spec, ab)
    assert rows.labels == ("velocity r1",) and rows.gains == (4.0,)
    ev = RowEvaluator(rows, 4, 2)
    dyn = Evaluator(dynamics_function(spec.agents[0].model))
    rng = np.random.default_rng(3)
    for _ in range(10):
        x = np.concatenate([rng.uniform(-2, 2, 2), rng.uniform(-1, 1, 2)])
        f, g = dyn(x)
        A, c, h = ev(x, 0.0, f.tolist(), g.tolist())
        expected_h = 1.5 ** 2 - x[2:] @ x[2:] - 0.01 * 13.0 / 4.0
        assert h[0] == pytest.approx(expected_h, abs=1e-14)
        assert np.allclose(A, -2 * x[2:], rtol=0, atol=1e-14)
        assert c[0] == pytest.approx(-4.0 * expected_h, abs=1e-13)


@pytest.mark.parametrize("v_max, ok", [(0.12, False), (0.13, True)])
def test_velocity_row_feasibility_threshold(v_max, ok):
    """kappa_v v_max^2 >= dt A^2: with kappa_v = 5, dt = 0.01, A^2 = 8 the threshold is
    v_max = sqrt(0.016) = 0.1265."""
    text = spec_text("vthr", [double_integrator(params=f"dim = 2, tau = 0.2, v_max = {v_max}",
                                                task="F[1,2](norm(r1.p - [0.3, 0.3]) <= 0.1)")])
    if ok:
        parse_spec(text, "vthr.toml")
    else:
        with pytest.raises(SpecError, match="cannot be met at rest"):
            parse_spec(text, "vthr.toml")


# Known defect (found by this module, not tuned away): when the speed limit is what keeps a
# double integrator from its deadline, the task row is infeasible (eps > 0) while the
# velocity row binds; the exact QP then sits on a vertex of the box and the velocity row and
# picks the side by the sign of the tiny component of dH/dq across v: the velocity turns by
# ~0.02 rad per period and the input flips between (-0.97, 2) and (0.97, -2) every period
# (about 60 % of the periods, runs of ~350, |du| = 4 = the whole box).  The same with
# [defaults] c_tilde = 0 (delta = 0).  strict: remove the mark with the fix.
DI_CHATTER = ("double integrator at v_max with a saturated task row: the input alternates "
              "between two box vertices every period (open defect)")


@pytest.mark.xfail(strict=True, reason=DI_CHATTER)
def test_double_integrator_at_full_speed_does_not_chatter(di_fast):
    spec, _, traj = di_fast
    c = team_chatter(traj)["r1"]
    assert c.fraction <= 0.01 and c.longest_run <= 10, c


# Known defect of the same kind for the unicycle with the default tuning: far from the goal
# the task row saturates the box (eps ~ 20), v = 1 and omega = +-2 by the sign of the
# bearing error of q, which flips every period (theta oscillates by +-0.01 rad about the
# bearing).  With c_tilde = 0 it disappears (0.14 %).  strict: remove the mark with the fix.
UNI_CHATTER = ("unicycle far from its goal with a saturated task row: omega alternates "
               "+-2 rad/s every period (open defect)")


@pytest.mark.xfail(strict=True, reason=UNI_CHATTER)
def test_unicycle_far_from_its_goal_does_not_chatter():
    spec = load_spec(SPECS / "lookahead_uni_far.toml")
    traj = api.simulate(tfcbf_gen.build(spec))
    assert api.robustness(spec, traj)["r1"].satisfied  # the task itself is met
    c = team_chatter(traj)["r1"]
    assert c.fraction <= 0.01 and c.longest_run <= 10, c


# ================================================ 4. closed loops, judged at the positions

CHATTER_LINE = re.compile(r"^agent (\S+): alternating periods ([0-9.]+) % of (\d+), "
                          r"longest run (\d+), max \|du\| (\S+)")


@pytest.fixture(scope="module")
def loops(cli):
    """stem -> (spec, simulate result, robustness JSON, CSV table)."""
    out = {}
    for stem in SIMULATED:
        sim, rob, csv = cli[f"sim:{stem}"].result()
        assert sim.returncode == 0, f"{stem}: {sim.stdout}{sim.stderr}"
        assert rob is not None and rob.returncode == 0, f"{stem}: {rob.stderr}"
        out[stem] = (load_spec(SPECS / f"{stem}.toml"), sim, json.loads(rob.stdout),
                     read_csv(csv))
    return out


def _states(spec, table):
    return {a.name: table.block(a.name, "x") for a in spec.agents}


def _lookup(spec, states, control_points: bool):
    consts = {k: np.asarray(v, dtype=float) for k, v in spec.constants}

    def lookup(node):
        if isinstance(node, Name):
            return NUMPY.constant(consts[node.name])
        model = spec.agent(node.agent).model
        x = states[node.agent]
        if node.output == "p" and control_points:
            return NUMPY.samples(model.control_point(x))
        return NUMPY.samples(x[:, list(model.output_indices(node.output))])
    return lookup


def _mentioned(op) -> set[str]:
    """The agents the predicates of an F or G operator mention."""
    def walk(node):
        if isinstance(node, AgentRef):
            return {node.agent}
        return set().union(*(walk(c) for c in children(node)))
    return set().union(*(walk(p.lhs) | walk(p.rhs) for p in op.psi))


def _own_robustness(op, t, lookup, dt):
    """The written operator's robustness at t = 0 from the CSV states (F: max, G: min over
    the closed window)."""
    inside = (t >= op.interval.a - 1e-9 * dt) & (t <= op.interval.b + 1e-9 * dt)
    rho = np.minimum.reduce([_rho(p, lookup) for p in op.psi])[inside]
    return float(rho.max() if isinstance(op, Eventually) else rho.min())


@pytest.mark.parametrize("stem", SIMULATED)
def test_task_as_written_is_satisfied_at_the_positions(loops, stem):
    """`robustness --json`: every agent satisfied; each operator's value equals the one
    computed here from the CSV's physical positions (not the control points)."""
    spec, _, data, table = loops[stem]
    t = table.column("t")
    at_p = _lookup(spec, _states(spec, table), control_points=False)
    at_q = _lookup(spec, _states(spec, table), control_points=True)
    for a in spec.agents:
        got = data["agents"][a.name]
        assert got["satisfied"] is True and got["robustness"] > 0, (a.name, got)
        for op, reported in zip(a.task.operators, got["operators"]):
            mine = _own_robustness(op, t, at_p, spec.dt)
            assert reported["robustness"] == pytest.approx(mine, abs=1e-12), reported
            if any(spec.agent(n).model.kind == "unicycle" for n in _mentioned(op)):
                # the monitor reads p, not q (|p - q| = l always: the values differ)
                assert abs(_own_robustness(op, t, at_q, spec.dt) - mine) > 1e-6


@pytest.mark.parametrize("stem", SIMULATED)
def test_closed_loop_input_does_not_chatter(loops, stem):
    """The chatter line `simulate` prints: below 1 % alternating periods for every agent."""
    spec, sim, _, _ = loops[stem]
    found = {}
    for line in sim.stdout.splitlines():
        m = CHATTER_LINE.match(line)
        if m:
            found[m.group(1)] = (float(m.group(2)), int(m.group(4)))
    assert set(found) == {a.name for a in spec.agents}, sim.stdout
    for name, (percent, run) in found.items():
        assert percent < 1.0, f"{stem}: agent {name}: {percent} % alternating (run {run})"
        assert "<- the input alternates" not in sim.stdout


@pytest.mark.parametrize("stem", SIMULATED)
def test_tightened_predicate_at_q_implies_the_written_one_at_p(loops, stem):
    """At every sample: |p - q| <= offset for each look-ahead agent, h_written(p) >=
    h_enforced(q) for every predicate (docs/method.md (8.3), norm form), hence the
    written predicate holds at p wherever the enforced one holds at q (which it does at some
    samples: not vacuous)."""
    spec, _, _, table = loops[stem]
    states = _states(spec, table)
    for a in spec.agents:
        if a.model.lookahead:
            q = a.model.control_point(states[a.name])
            p = states[a.name][:, list(a.model.output_indices("p"))]
            gap = np.linalg.norm(p - q, axis=1)
            assert gap.max() <= a.model.offset * (1 + 1e-9), (a.name, gap.max())
    at_p = _lookup(spec, states, control_points=False)
    at_q = _lookup(spec, states, control_points=True)
    checked = 0
    for a in spec.agents:
        pairs = list(_pairs(a))
        margins = a.margins if a.control_task is not None else (0.0,) * len(pairs)
        assert len(margins) == len(pairs)
        for (written, enforced), m in zip(pairs, margins):
            hp, hq = _rho(written, at_p), _rho(enforced, at_q)
            # (8.3) both ways: |h(p) - h(q)| <= m, so h(p) - h_tight(q) is in [0, 2m]
            assert np.all(hp >= hq - 1e-12), (a.name, float(np.min(hp - hq)))
            assert np.all(hp - hq <= 2 * m + 1e-12), (a.name, float(np.max(hp - hq)), m)
            holds = hq >= 0
            assert holds.any(), f"{a.name}: the enforced predicate never holds"
            assert np.all(hp[holds] >= 0)
            checked += m > 0
    assert checked >= 1


def _row_slacks(spec, table):
    """agent -> (row labels, A_r u - c_r at every CSV sample, c_r): the hard rows of
    synthesis.safety evaluated at the recorded states and applied inputs."""
    states = np.hstack([table.block(a.name, "x") for a in spec.agents])
    out = {}
    for ab in build_fixed(spec).agents:
        a = ab.agent
        rows = build_rows(spec, ab)
        ev = RowEvaluator(rows, a.model.n, a.model.m)
        dyn = Evaluator(dynamics_function(a.model))
        pick = np.array(xbar_map(spec, ab.neighbours))
        u = table.block(a.name, "u")
        slack, cs = [], []
        for i, t in enumerate(table.column("t")):
            xb = states[i, pick]
            f, g = dyn(xb[ab.own])
            A, c, _ = ev(xb, t, f.tolist(), g.tolist())
            A = np.reshape(A, (rows.count, a.model.m))
            slack.append(A @ u[i] - np.asarray(c))
            cs.append(c)
        out[a.name] = (rows.labels, np.array(slack), np.array(cs))
    return out


@pytest.mark.parametrize("stem", [s for s in SIMULATED if "obstacle" in s or "safety" in s])
def test_safety_holds_at_the_positions(loops, stem):
    """[safety] at the physical positions: every obstacle cleared and pairs at least
    min_distance apart (the rows work on control points with grown distances); every hard
    row is met by the recorded input at every sample, and each obstacle (and pair) row
    binds at some samples (the constraint did work on this run)."""
    spec, _, _, table = loops[stem]
    states = _states(spec, table)
    s = spec.safety
    pos = {a.name: states[a.name][:, list(a.model.output_indices("p"))] for a in spec.agents}
    names = list(pos)
    for i, n in enumerate(names):
        model = spec.agent(n).model
        for o in s.obstacles:
            clearance = np.linalg.norm(pos[n] - np.asarray(o.center), axis=1) - o.radius
            assert clearance.min() >= 0, (n, clearance.min())
            q = model.control_point(states[n])
            grown = np.linalg.norm(q - np.asarray(o.center), axis=1) - (o.radius + model.offset)
            assert grown.min() >= 0, (n, grown.min())
        for m in names[i + 1:]:
            d = np.linalg.norm(pos[n] - pos[m], axis=1)
            assert d.min() >= s.min_distance, (n, m, d.min())
    binding = {}
    for n, (labels, slack, c) in _row_slacks(spec, table).items():
        scale = 1.0 + np.abs(c)
        assert np.all(slack >= -1e-6 * scale), (n, labels, float(np.min(slack / scale)))
        for r, label in enumerate(labels):
            kind = label.split()[0]
            count = int(np.sum(np.abs(slack[:, r]) <= 1e-7 * scale[:, r]))
            binding[kind] = binding.get(kind, 0) + count
    assert binding.get("obstacle", 0) >= 10, binding
    if s.min_distance > 0:
        assert binding.get("pair", 0) >= 10, binding


# ================================================================= 5. parity

@pytest.mark.parametrize("stem", COMPARED)
def test_python_and_c_closed_loops_agree_bit_for_bit(cli, stem):
    import cbuild
    cbuild.find_cc()  # a missing compiler is a failure here, not a skip
    r = cli[f"compare:{stem}"].result()
    assert r.returncode == 0, f"{stem}: {r.stdout}{r.stderr}"
    assert "(bit for bit) -> ok" in r.stdout, r.stdout
    deviations = re.findall(r"max \|[^|]+\| = (\S+)", r.stdout)
    assert len(deviations) == 5 and all(float(d) == 0.0 for d in deviations), r.stdout


def test_parity_specs_exercise_the_hard_rows():
    """What the compare runs cover: the DI's velocity row binds (multi-row QP), the mixed
    team has pair and obstacle rows on a unicycle's control point."""
    spec = load_spec(SPECS / "lookahead_mixed_safety.toml")
    design = build_fixed(spec)
    labels = {ab.agent.name: build_rows(spec, ab).labels for ab in design.agents}
    assert labels == {"r1": ("pair r1-r2", "obstacle 0"), "r2": ("pair r2-r1", "obstacle 0")}
    spec = load_spec(SPECS / "lookahead_di_fast.toml")
    assert build_rows(spec, build_fixed(spec).agents[0]).labels == ("velocity r1",)


# =============================================================== 6. refusals

@pytest.mark.parametrize("key", list(REFUSALS))
def test_refused_with_a_located_message_and_nothing_written(cli, key):
    _, where, what, offending = REFUSALS[key]
    r, files = cli[f"refuse:{key}"].result()
    assert r.returncode == 2, f"{key}: exit {r.returncode}\n{r.stdout}{r.stderr}"
    assert r.stdout == ""
    assert "Traceback" not in r.stderr and "internal error" not in r.stderr
    assert files == [f"{key}.toml"], files  # no CSV, no out/ folder
    lines = r.stderr.rstrip("\n").split("\n")
    prefix = f"{key}.toml: error: {where}: "
    assert lines[0].startswith(prefix), lines[0]
    assert what in lines[0], lines[0]
    if offending is None:
        assert len(lines) == 1, r.stderr
        return
    assert len(lines) == 3, r.stderr
    assert re.match(re.escape(prefix) + r"line 1, column \d+: ", lines[0]), lines[0]
    source, carets = lines[1], lines[2]
    at = carets.index("^")
    n = len(carets) - at
    assert carets[at:] == "^" * n
    assert source[at:at + n] == offending, (source, carets)


# ====================================== 7. bounds never claims what a run of it violates


def _disc_values(traj, spec, name, centre, radius, control_point: bool):
    """radius - |x - centre| along the run, x the position p (or the control point q),
    from the recorded states and the model's closed forms (not through the barrier)."""
    model = spec.agent(name).model
    x = traj.x[name]
    pts = model.control_point(x) if control_point else x[:, list(model.output_indices("p"))]
    return radius - np.linalg.norm(pts - np.asarray(centre, dtype=float), axis=1)


def test_bounds_claims_satisfaction_only_where_the_run_satisfies_the_task():
    """A unicycle spec for which `bounds` claims satisfaction: the run satisfies the task as
    written at the positions (monitor, and the disc distance computed here), and the
    tightened disc holds at the control point from each deadline on, which is what the
    claim is about.  Then the same with the deadlines too close, which `bounds` does not
    claim and gives its reasons for."""
    from tfcbf_gen.report.texts import bounds_data
    spec = load_spec(SPECS / "lookahead_uni_guaranteed.toml")
    design = tfcbf_gen.build(spec)
    g = bounds_data(design)["agents"]["r1"]["guarantee"]
    assert g["satisfaction_guaranteed"] and g["reasons"] == []
    traj = api.simulate(design)
    assert api.robustness(spec, traj)["r1"].satisfied
    ab = design.agents[0]
    assert [d.tstar for d in ab.terms] == [6.0, 9.0]
    at_p = _disc_values(traj, spec, "r1", [2, 1], 0.6, control_point=False)
    at_q = _disc_values(traj, spec, "r1", [2, 1], 0.6 - 0.1, control_point=True)
    t = traj.t
    assert at_q[np.searchsorted(t, 6.0 - 1e-9)] >= 0.0        # F: at its deadline
    assert np.all(at_q[(t >= 9.0 - 1e-9) & (t <= 10.0)] >= 0.0)  # G: over its interval
    assert np.all(at_p >= at_q - 1e-12)  # (8.3): the written disc at p is never worse

    close = spec_text("close", [unicycle(task="F[1,2](norm(r1.p - [2, 1]) <= 0.6) & "
                                              "G[2,3](norm(r1.p - [2, 1]) <= 0.6)")],
                      horizon=3.0)
    design = tfcbf_gen.build(parse_spec(close, "close.toml"))
    g = bounds_data(design)["agents"]["r1"]["guarantee"]
    assert not g["satisfaction_guaranteed"] and g["reasons"], g


def test_bounds_never_claims_task_satisfaction_beside_the_velocity_row():
    """A double integrator's velocity row can override its task row: `bounds` keeps the
    verdict it would give without the row apart and does not claim satisfaction."""
    from tfcbf_gen.report.texts import bounds_data
    design = tfcbf_gen.build(load_spec(SPECS / "lookahead_di_reach.toml"))
    e = bounds_data(design)["agents"]["r1"]
    assert e["guarantee"]["satisfaction_guaranteed"] is False
    assert "satisfaction_guaranteed_without_velocity_row" in e["guarantee"]
    assert "override the task row" in e["lookahead"]["velocity_row"]
    assert e["lookahead"]["margins"] and all(m > 0 for m in e["lookahead"]["margins"])


def test_the_analytic_delta_bounds_the_gradient_through_control_points():
    """delta_method = "analytic" for predicates on control points (the Jacobian of q in the
    state varies with theta): the a-priori bound C |dq/dx| is at least the largest gradient
    Latin-hypercube sampling finds, and is finite (it was refused before: check passed and
    generate failed)."""
    from tfcbf_gen.design import analysis
    spec = load_spec(ROOT / "specs" / "mixed_follow.toml")
    design = tfcbf_gen.build(spec, policy="fixed")
    for ab in design.agents:
        bound = analysis.delta_analytic(design, ab).value
        sampled = analysis.delta_sampled(design, ab).value
        assert bound is not None and math.isfinite(bound), ab.agent.name
        assert bound >= sampled, (ab.agent.name, bound, sampled)
    uni = design.agents[1]
    assert analysis.delta_analytic(design, uni).value <= 1.001 * math.sqrt(2 * 1.01) + 1e-3
