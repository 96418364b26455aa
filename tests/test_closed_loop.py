"""Python harness: the closed loop of tfcbf_gen.control.sim against the theory and against itself.

* The fixed-time claim (the paper's Proposition 1 / Lemma 1, docs/method.md §5): after ``T_k``,
  ``H^k(t) >= -eps_max``.  The bound does not depend on the initial condition, so it holds
  from ``t = 0`` without restarting the clock at a switch: a removal only makes ``H`` jump
  up (``V = max(0, -H)`` down), and solutions of the scalar comparison system are ordered,
  so ``V`` stays below the comparison solution started at ``V = inf`` at ``t = 0``.
* The exact and the OSQP QP back ends.
* ZOH and the integrators (RK4 and Euler) against exact solutions.
* docs/method.md §6.3: with the paper's slack weight 1 the slack takes the task.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from tfcbf_gen.design import fixedtime_exact, fixedtime_paper
from tfcbf_gen.control.closed_loop import resolve_deltas
from tfcbf_gen.design.analysis import fixed_time_bounds
from builds import build_fixed
from tfcbf_gen.control.controller import Controller
from tfcbf_gen.synthesis.fastfn import Evaluator
from tfcbf_gen.control.sim import euler, plant_function, rk4, simulate
from tfcbf_gen.spec.load import load_spec, parse_spec

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "specs" / "paper_example.toml"
PAPER_04 = ROOT / "specs" / "paper_example_04.toml"


class Run:
    def __init__(self, design, deltas, traj):
        self.design, self.deltas, self.traj = design, deltas, traj
        self.plant = plant_function(design.spec)


_CACHE: dict[str, Run] = {}


def paper_run(path: Path) -> Run:
    """The paper example with the delta of resolve_deltas (trajectory fixed point)."""
    key = str(path)
    if key not in _CACHE:
        design = build_fixed(load_spec(path))
        deltas = {k: v.value for k, v in resolve_deltas(design).items()}
        _CACHE[key] = Run(design, deltas, simulate(design, deltas))
    return _CACHE[key]


# ----------------------------------------------------------------- the fixed-time claim


def omni_g(theta: float, R: float = 0.02, L: float = 0.2) -> np.ndarray:
    """g(x) = Rot_z(theta) (B^T)^{-1} R of the paper's Section IV, with a numerical inverse."""
    c, s = math.cos(math.pi / 6), math.sin(math.pi / 6)
    B = np.array([[0.0, c, -c], [-1.0, s, s], [L, L, L]])
    rot = np.array([[math.cos(theta), -math.sin(theta), 0.0],
                    [math.sin(theta), math.cos(theta), 0.0], [0.0, 0.0, 1.0]])
    return rot @ np.linalg.inv(B.T) * R


def input_matrix(agent, x) -> np.ndarray:
    """g_k(x_k) of the built-in models (f_k = 0 for both)."""
    model = agent.model
    if model.kind == "omnidirectional":
        return omni_g(x[2], model.param("R"), model.param("L"))
    assert model.kind == "single_integrator"
    return np.eye(model.n)


def diagnose(run: Run, ab, i: int) -> dict:
    """What the theory's premise looks like at sample i of agent ab.

    Hdot = dH/dx_k g_k u_k + dH/dt + d, where d = dH/dxbar . xbar_dot - dH/dx_k g_k u_k is
    the part the controller does not know (neighbours' motion and the plant coupling).
    The QP enforces dH/dx_k g_k u_k + dH/dt >= delta - rho(H) - eps, hence
    Hdot >= -rho(H) - (eps - delta - d); the paper's bound with a3 = delta needs
    eps - delta - d <= delta, i.e. the measured |d| against delta and the slack eps."""
    spec, traj = run.design.spec, run.traj
    t = float(traj.t[i])
    x = np.concatenate([traj.x[a.name][i] for a in spec.agents])
    u = np.concatenate([traj.u[a.name][i] for a in spec.agents])
    xdot = np.asarray(run.plant(x, u), dtype=float).ravel()
    sizes = [a.model.n for a in spec.agents]
    starts = dict(zip([a.name for a in spec.agents], np.cumsum([0] + sizes)))
    pick = np.concatenate([np.arange(starts[n], starts[n] + spec.agent(n).model.n)
                           for n in ab.neighbours])
    xbar = x[pick]
    H, dk, dbar, dHdt = ab.evaluate(xbar, t)
    name = ab.agent.name
    own = input_matrix(ab.agent, traj.x[name][i]) @ traj.u[name][i]
    d = float(dbar @ xdot[pick] - dk @ own)
    delta = run.deltas[name]
    eps = float(traj.eps[name][i])
    return {"agent": name, "t": t, "H": H, "disturbance d": d, "|d|": abs(d),
            "delta": delta, "slack eps": eps, "eps - delta - d (<= delta needed)":
            eps - delta - d}


def check_level(run: Run, ab, level: float, T: float, what: str) -> None:
    """H^k(t) >= -level for every sample t >= T; on failure, say where and why."""
    traj = run.traj
    H = traj.H[ab.agent.name]
    after = traj.t >= T
    assert after.any(), f"{what}: T = {T:.4g} s is beyond the horizon"
    bad = np.flatnonzero(after & (H < -level))
    i = int(bad[0]) if bad.size else int(np.argmin(np.where(after, H, np.inf)))
    info = diagnose(run, ab, i)
    assert math.isfinite(info["disturbance d"]) and info["H"] == pytest.approx(H[i])
    if bad.size:
        worst = int(bad[np.argmin(H[bad])])
        raise AssertionError(
            f"{what}: agent {ab.agent.name}, T_k = {T:.4g} s: {bad.size} samples with "
            f"H < -eps_max = {-level:.6g}; first {info}; lowest {diagnose(run, ab, worst)}")


@pytest.mark.slow
@pytest.mark.parametrize("path", [PAPER, PAPER_04], ids=["alpha=beta=1", "alpha=beta=0.4"])
def test_fixed_time_bound_holds_on_the_simulation(path):
    run = paper_run(path)
    d, traj = run.design, run.traj
    for ab in d.agents:
        name = ab.agent.name
        delta = run.deltas[name]
        bounds = fixed_time_bounds(d, ab, delta)
        exact = bounds["exact"]
        check_level(run, ab, exact["target"], exact["T"],
                    f"exact bound (V_t = {exact['target']:.4g}, delta = {delta})")
        # the paper's eps_max: eq. (T) as printed where it is a valid bound (the third
        # branch, equal gains), otherwise the exact time to reach the paper's level
        paper = bounds["paper"]
        t = ab.agent.tuning
        if paper["branch"] == fixedtime_paper.BRANCH_BELOW:
            T_paper = paper["T"]
        else:
            T_paper = fixedtime_exact.time_to_reach(t.alpha, t.beta, t.mu, delta, math.inf,
                                              paper["eps_max"])
        check_level(run, ab, paper["eps_max"], T_paper,
                    f"paper eps_max = {paper['eps_max']:.5g} ({paper['branch']})")
        # the delta used is the trajectory fixed point of C~ max |dH/dxbar| (rounded up)
        sup = float(np.max(traj.grad_norm[name])) * ab.agent.tuning.c_tilde
        assert delta >= sup - 1e-12, f"{name}: delta = {delta} < C~ max |dH/dxbar| = {sup}"
        # the horizon covers T_k: the check is not vacuous
        assert exact["T"] < 0.5 * d.spec.horizon


FAR = """
name = "far"
[time]
horizon = 12.0
dt = 0.01
[barrier]
gamma0_fraction = -4.0
[analysis]
domain = { lower = [-30.0, -30.0], upper = [30.0, 30.0] }
[[agents]]
name = "a"
model = "single_integrator"
params = { dim = 2 }
x0 = [-20.0, -20.0]
task = "G[6,12](norm(a.p - b.p) <= 2) & F[3,9](norm(a.p - [4, 0]) <= 3)"
[[agents]]
name = "b"
model = "single_integrator"
params = { dim = 2 }
x0 = [20.0, 15.0]
task = "F[2,10](norm(b.p - [2, 1]) <= 2)"
"""


def test_fixed_time_bound_from_far_outside():
    """The bound does not depend on x0: starting at H(0) ~ -43 and -13 (no input bounds),
    H still reaches -eps_max before the same T_k and stays above it."""
    design = build_fixed(parse_spec(FAR))
    deltas = {k: v.value for k, v in resolve_deltas(design).items()}
    run = Run(design, deltas, simulate(design, deltas))
    for ab in design.agents:
        assert run.traj.H[ab.agent.name][0] < -10.0  # really far outside
        exact = fixed_time_bounds(design, ab, deltas[ab.agent.name])["exact"]
        check_level(run, ab, exact["target"], exact["T"], "exact bound, far start")


# --------------------------------------------------------------------- QP back ends


@pytest.mark.slow
def test_qp_back_ends_agree_on_the_paper_example():
    """tiny vs OSQP, same delta.  Step by step on identical states the two QPs agree to
    rounding; in closed loop they agree to 1e-5 for as long as the loop itself is well
    conditioned.  That horizon is measured, not assumed: a 1e-13 m change of one initial
    position, with the exact solver, marks where rounding-level differences start to grow
    (around t = 71 s agent r1 sits near the top of its barrier, where the own gradient
    nearly vanishes and the QP input turns with it).  Over the whole 90 s the OSQP run and
    the perturbed exact run both end up ~1.7e-2 m from the exact run, so 1e-5 over the
    full horizon is not a property of any solver that differs from it in the last bits."""
    run = paper_run(PAPER)
    d, tiny = run.design, run.traj
    osqp = simulate(d, run.deltas, "osqp")
    text = d.spec.source
    assert text.count("x0 = [0.0, -3.0, 0.0]") == 1
    bumped = build_fixed(parse_spec(text.replace("x0 = [0.0, -3.0, 0.0]",
                                           "x0 = [0.0, -3.0000000000001, 0.0]")))
    ref = simulate(bumped, run.deltas, "tiny")

    def deviation(a, b):
        return np.max([np.max(np.abs(a.x[n] - b.x[n]), axis=1) for n in run.deltas], axis=0)

    dev, sens = deviation(tiny, osqp), deviation(tiny, ref)
    grown = np.flatnonzero(sens > 1e-9)
    t_c = tiny.t[grown[0]] if grown.size else math.inf
    assert t_c >= 60.0, f"the closed loop is ill-conditioned already at t = {t_c:.4g} s"
    window = tiny.t < t_c
    assert np.max(dev[window]) <= 1e-5, (
        f"tiny vs OSQP states differ by {np.max(dev[window]):.3e} before t = {t_c:.4g} s "
        f"(at t = {tiny.t[np.argmax(np.where(window, dev, 0))]:.4g} s)")
    # over the whole run OSQP is no worse than a rounding-level perturbation of x0
    assert np.max(dev) <= 10 * np.max(sens) + 1e-5, (np.max(dev), np.max(sens))
    # step by step, on the same states, both back ends give the same inputs
    for ab in d.agents:
        name = ab.agent.name
        ct, co = Controller(ab, run.deltas[name], "tiny"), Controller(ab, run.deltas[name], "osqp")
        X = np.hstack([tiny.x[n] for n in ab.neighbours])
        for i in range(0, len(tiny.t), 7):
            a, b = ct.step(X[i], float(tiny.t[i])), co.step(X[i], float(tiny.t[i]))
            np.testing.assert_array_equal(a.u, tiny.u[name][i])
            scale = max(1.0, float(np.max(np.abs(a.u))))
            assert np.max(np.abs(a.u - b.u)) <= 1e-8 * scale, (name, tiny.t[i], a.u, b.u)
            assert abs(a.eps - b.eps) <= 1e-8 * max(1.0, a.eps)


# ------------------------------------------------------------------ ZOH and integrators

SINGLE = """
name = "zoh"
[time]
horizon = {horizon}
dt = {dt}
integrator = "{integrator}"
[[agents]]
name = "a"
model = "single_integrator"
params = {{ dim = 2 }}
x0 = [0.0, 0.0]
u_max = 2.0
task = "F[0.5,1.5](norm(a.p - [1, 0.5]) <= 0.2)"
"""

LINEAR = """
name = "lin"
[time]
horizon = {horizon}
dt = {dt}
integrator = "{integrator}"
[[agents]]
name = "a"
model = "custom"
states = ["s1", "s2"]
inputs = ["v1", "v2"]
outputs = {{ p = ["s1", "s2"] }}
f = ["-s1", "-2 * s2"]
g = [["1", "0"], ["0", "1"]]
x0 = [1.5, -1.0]
u_max = 5.0
task = "F[0.5,1.5](norm(a.p - [1, 1]) <= 0.2)"
"""

A = np.diag([-1.0, -2.0])


def exact_zoh(x, u, dt):
    """x(t + dt) of xdot = A x + u with u held: e^{A dt} x + A^{-1} (e^{A dt} - I) u."""
    E = np.diag(np.exp(np.diag(A) * dt))
    return E @ x + np.linalg.solve(A, (E - np.eye(2)) @ u)


@pytest.mark.parametrize("step", [rk4, euler], ids=["rk4", "euler"])
def test_single_integrator_with_constant_input_is_exact(step):
    spec = parse_spec(SINGLE.format(horizon=2.0, dt=0.01, integrator="rk4"))
    F = Evaluator(plant_function(spec))  # the plant as simulate() evaluates it
    u = np.array([0.7, -1.3])
    x = np.array([0.25, -0.5])
    for _ in range(200):
        x = step(F, x, u, 0.01)
    np.testing.assert_allclose(x, [0.25 + 2.0 * 0.7, -0.5 - 2.0 * 1.3], rtol=0, atol=1e-12)


def test_simulation_holds_the_input_over_each_period():
    spec = parse_spec(SINGLE.format(horizon=2.0, dt=0.01, integrator="rk4"))
    traj = simulate(build_fixed(spec), {"a": 1.0})
    x, u = traj.x["a"], traj.u["a"]
    assert np.max(np.abs(u)) > 0.1  # the controller really acts
    np.testing.assert_allclose(np.diff(x, axis=0), 0.01 * u[:-1], rtol=0, atol=1e-13)


def test_euler_and_rk4_orders_on_a_linear_model():
    """Global error at t = 1 for xdot = A x + u, u constant: O(dt) and O(dt^4)."""
    spec = parse_spec(LINEAR.format(horizon=2.0, dt=0.01, integrator="rk4"))
    F = Evaluator(plant_function(spec))  # the plant as simulate() evaluates it
    x0, u = np.array([1.5, -1.0]), np.array([0.5, -0.3])
    exact = exact_zoh(x0, u, 1.0)
    errors = {}
    for name, step in (("euler", euler), ("rk4", rk4)):
        errs = []
        for N in (10, 20, 40):
            x = x0.copy()
            for _ in range(N):
                x = step(F, x, u, 1.0 / N)
            errs.append(float(np.max(np.abs(x - exact))))
        errors[name] = errs
    for ratio in np.array(errors["euler"][:-1]) / np.array(errors["euler"][1:]):
        assert 1.8 < ratio < 2.2, errors
    for ratio in np.array(errors["rk4"][:-1]) / np.array(errors["rk4"][1:]):
        assert 14.0 < ratio < 18.0, errors


@pytest.mark.parametrize("integrator", ["euler", "rk4"])
def test_simulated_steps_have_the_expected_local_error(integrator):
    """Every simulated period against the exact ZOH map from the recorded (x_i, u_i).
    Leading local errors (Taylor series of e^{A dt}): Euler dt^2/2 A (A x + u),
    RK4 dt^5/120 A^4 (A x + u)."""
    dt = 0.05
    spec = parse_spec(LINEAR.format(horizon=2.0, dt=dt, integrator=integrator))
    traj = simulate(build_fixed(spec), {"a": 1.0})
    x, u = traj.x["a"], traj.u["a"]
    assert np.max(np.abs(u)) > 0.1
    order, coef = (2, 0.5) if integrator == "euler" else (5, 1.0 / 120.0)
    checked = 0
    for i in range(len(traj.t) - 1):
        rate = A @ x[i] + u[i]
        lead = coef * dt**order * np.linalg.matrix_power(A, order - 1) @ rate
        res = exact_zoh(x[i], u[i], dt) - x[i + 1]
        for c in range(2):
            if abs(lead[c]) > 1e-12:
                assert abs(res[c] - lead[c]) <= 0.15 * abs(lead[c]) + 1e-14, (
                    integrator, traj.t[i], res, lead)
                checked += 1
    assert checked > len(traj.t)  # most components were checked


# ----------------------------------------------------------- the paper's slack weight 1


@pytest.mark.slow
def test_slack_weight_one_lets_the_slack_take_the_task():
    """docs/method.md §6.3: with p = 1 the slack takes eps/c = 1/(|a|^2 + 1) of every active
    constraint; |a| = |dH/dp_k g_k| <= 0.01633 |dH/dp_k| (translational singular value of
    the omni robot's g) and |dH/dp_k| <= 1 (convex combination of unit gradients), so the
    share is at least 1/(1 + 0.01633^2) > 99.9 %, and the robots hardly move."""
    run = paper_run(PAPER)
    text = run.design.spec.source
    assert len(re.findall(r"^slack_weight = 1e6", text, flags=re.M)) == 1
    slow = build_fixed(parse_spec(re.sub(r"^slack_weight = 1e6", "slack_weight = 1.0", text,
                                   flags=re.M)))
    assert all(ab.agent.tuning.slack_weight == 1.0 for ab in slow.agents)
    traj = simulate(slow, run.deltas)
    fast = run.traj
    sigma = np.linalg.svd(omni_g(0.0)[:2], compute_uv=False)
    assert sigma == pytest.approx([0.01633, 0.01633], rel=1e-3)
    bound = 1.0 / (1.0 + sigma[0] ** 2)
    max_eps = max(float(np.max(traj.eps[n])) for n in run.deltas)
    assert max_eps > 1.0, max_eps
    moved = 0
    for ab in slow.agents:
        name = ab.agent.name
        p = traj.x[name][:, :2]
        dev = float(np.max(np.linalg.norm(p - p[0], axis=1)))
        assert dev < 0.5, (name, dev)
        fast_disp = float(np.linalg.norm(fast.x[name][-1, :2] - fast.x[name][0, :2]))
        if fast_disp > 1.0:
            moved += 1
            slow_disp = float(np.linalg.norm(p[-1] - p[0]))
            assert slow_disp < 0.1 * fast_disp, (name, slow_disp, fast_disp)
            # the task is lost: H stays negative after the recovery time of the p = 1e6 run
            assert np.min(traj.H[name][traj.t > 20]) < 0
        # share of the slack in every active constraint a.u + eps = c
        X = np.hstack([traj.x[n] for n in ab.neighbours])
        for i in np.flatnonzero(traj.eps[name] > 1e-9)[::25]:
            _, dk, _, _ = ab.evaluate(X[i], float(traj.t[i]))
            a = dk @ omni_g(traj.x[name][i][2])
            au = float(a @ traj.u[name][i])
            share = traj.eps[name][i] / (traj.eps[name][i] + au)
            assert share >= bound - 1e-9, (name, traj.t[i], share, bound)
    assert moved >= 2  # r1 and r2 move several metres with p = 1e6
