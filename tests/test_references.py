"""Independent references for the dynamics and for the controller's barrier condition.

Everything the package computes here is compared with formulas written in this file from
the paper, not taken from the package:

* the omnidirectional kinematics of the paper's Section IV,
  ``xdot = Rot_z(theta) (B^T)^{-1} R u`` with a numerical inverse of ``B^T``, against
  ``models`` at headings theta != 0, and against a simulated closed loop that turns;
* the continuous-time condition the QP imposes at each sample (the paper's constraint (CLF)
  with the fixed-time term of eq. (rho); selected explicitly where the spec offers another
  QP row),

      d/dt H(x(t), t) |_{t = t_k^+}  >=  -rho(H(x_k, t_k)) + delta - eps_k,

  on a model with drift, checked along the simulated trajectory (Python and C) by finite
  differences of ``H`` over a short stretch of the held-input flow.  The flow is integrated
  here with the reference ``f`` and ``g``; only ``H`` itself (the object the condition is
  about) is evaluated by the package.  The controller's own formula for the constraint
  (``a = dH/dx g``, ``c = delta - rho - dH/dt - dH/dx f``) is not used.

Discretisation tolerance of the derivative.  With ``phi(s) = H(x(s), s)`` on the held-input
flow, the forward difference ``D(h) = (phi(t_k + h) - phi(t_k)) / h`` has the expansion
``D(h) = phi'(t_k) + h phi''/2 + O(h^2)``, so ``R = 2 D(h/2) - D(h)`` is ``phi'(t_k) + O(h^2)``
and ``|D(h) - D(h/2)| = h |phi''| / 4 + O(h^2)`` bounds the error of ``R`` (which is
``O(h^2)``) with a wide margin for ``h = 1e-4``.  Rounding of ``H`` (relative 1e-15, values
of order 1) adds at most ``4e-15 / h`` to ``D``; the QP is exact up to rounding of the
constraint (1e-12 here).  The tolerance used is ``|D(h) - D(h/2)| + 1e-9``.  A stretch that
crosses a switching instant (a term removed) is skipped: ``H`` jumps up there.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tfcbf_gen import api
from tfcbf_gen.harness import run as c_harness
from builds import build_fixed
from tfcbf_gen.models.dynamics import builtin, dynamics_function
from tfcbf_gen.report.robustness import robustness
from tfcbf_gen.control.sim import simulate
from tfcbf_gen.spec.load import parse_spec

H_STEP = 1e-4


# ------------------------------------------------------------------ reference formulas


def paper_omni_g(theta: float, R: float, L: float) -> np.ndarray:
    """Section IV: g(x) = Rot_z(theta) (B^T)^{-1} R, with B as printed in the paper and a
    numerical inverse (no use of the orthogonality of B's rows)."""
    c, s = math.cos(math.pi / 6), math.sin(math.pi / 6)
    B = np.array([[0.0, c, -c], [-1.0, s, s], [L, L, L]])
    rot = np.array([[math.cos(theta), -math.sin(theta), 0.0],
                    [math.sin(theta), math.cos(theta), 0.0],
                    [0.0, 0.0, 1.0]])
    return rot @ np.linalg.inv(B.T) * R


def paper_rho(r: float, alpha: float, beta: float, mu: float) -> float:
    """Eq. (rho): alpha sgn(r)|r|^{1+1/mu} + beta sgn(r)|r|^{1-1/mu}."""
    a = abs(r)
    return math.copysign(alpha * a ** (1 + 1 / mu) + beta * a ** (1 - 1 / mu), r) if r else 0.0


def rk4_fine(rate, x: np.ndarray, u: np.ndarray, T: float, n: int) -> np.ndarray:
    """``n`` RK4 steps of ``xdot = rate(x, u)`` over ``T`` with ``u`` held."""
    h = T / n
    for _ in range(n):
        k1 = rate(x, u)
        k2 = rate(x + h / 2 * k1, u)
        k3 = rate(x + h / 2 * k2, u)
        k4 = rate(x + h * k3, u)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


# A damped, biased integrator with a constant non-symmetric input matrix: the drift pulls
# the agent towards (0, 0.375), away from its goal, so -dH/dx f is large while it holds the
# goal and the constraint is active there.
DRIFT_F = lambda x: np.array([-0.8 * x[0], -0.8 * x[1] + 0.3])  # noqa: E731
DRIFT_G = np.array([[1.0, 0.4], [0.0, 1.5]])
DRIFT_SPEC = """\
name = "drift_ref"
[time]
horizon = 8.0
dt = 0.01
integrator = "rk4"
[defaults]
delta = 0.3
slack_weight = 1e4
[analysis]
delta_method = "fixed"
domain = { lower = [-4.0, -4.0], upper = [4.0, 4.0] }
[constants]
goal = [2.0, 1.0]
[[agents]]
name = "a"
model = "custom"
states = ["px", "py"]
inputs = ["vx", "vy"]
outputs = { p = ["px", "py"] }
f = ["-0.8 * px", "-0.8 * py + 0.3"]
g = [["1.0", "0.4"], ["0.0", "1.5"]]
x0 = [0.0, 0.0]
u_max = 5.0
task = "F[0,3](norm(a.p - goal) <= 0.4) & G[3,8](norm(a.p - goal) <= 0.8)"
"""


def drift_rate(x, u):
    return DRIFT_F(x) + DRIFT_G @ u


# One omnidirectional robot that must turn (theta from 0.8 to >= 2) and reach a goal: the
# closed loop runs at headings far from 0, where a wrong rotation or a transposed B moves
# the robot elsewhere.
OMNI_R, OMNI_L = 0.02, 0.2
TURN_SPEC = """\
name = "turn_ref"
[time]
horizon = 10.0
dt = 0.01
integrator = "rk4"
[defaults]
delta = 0.2
slack_weight = 1e6
[barrier]
predicate_form = "squared"    # smooth at the centre of the heading interval
[analysis]
delta_method = "fixed"
domain = { lower = [-4.0, -4.0], upper = [4.0, 4.0] }
[constants]
goal = [1.5, -1.0]
[[agents]]
name = "r"
model = "omnidirectional"
params = { R = 0.02, L = 0.2 }
x0 = [0.0, 0.5, 0.8]
u_max = 200.0
task = "F[0,6](norm(r.p - goal) <= 0.3) & G[4,10](norm([r.theta - 2.5]) <= 0.6)"
"""


def omni_rate(x, u):
    return paper_omni_g(x[2], OMNI_R, OMNI_L) @ u


# ------------------------------------------------------------------------- the model


def test_omnidirectional_model_is_the_papers_kinematics():
    """models' g(x) equals Rot_z(theta) (B^T)^{-1} R at headings all around the circle."""
    model = builtin("omnidirectional", {"R": OMNI_R, "L": OMNI_L})
    fn = dynamics_function(model)
    rng = np.random.default_rng(3)
    for theta in [0.0, 0.3, -1.1, 2.0, math.pi, 4.4, *rng.uniform(-7, 7, 20)]:
        x = np.array([rng.uniform(-3, 3), rng.uniform(-3, 3), theta])
        f, g = fn(x)
        assert np.array_equal(np.asarray(f).ravel(), np.zeros(3))
        np.testing.assert_allclose(np.asarray(g), paper_omni_g(theta, OMNI_R, OMNI_L),
                                   rtol=0, atol=1e-15)


def test_the_closed_loop_tests_reference_agrees():
    """The other copy of the reference (test_closed_loop.omni_g) is the same formula."""
    from test_closed_loop import omni_g
    for theta in (0.0, 0.7, -2.5):
        np.testing.assert_allclose(omni_g(theta), paper_omni_g(theta, 0.02, 0.2), atol=1e-15)


# ------------------------------------------------------------------- closed loops


def continuous(text: str) -> str:
    """The spec with the paper's continuous-time constraint (CLF) selected where the spec
    format offers a choice of the QP row ([defaults] constraint = "continuous"): the
    condition checked here is that constraint's."""
    return text.replace("[defaults]\n", '[defaults]\nconstraint = "continuous"\n', 1)


def _runs(text: str, tmp_path):
    spec = parse_spec(continuous(text), str(tmp_path / "ref.toml"))
    design = build_fixed(spec)
    deltas = api.deltas(design)
    py = simulate(design, {k: v.value for k, v in deltas.items()})
    return spec, design, deltas, py


def _series(traj, name: str):
    """(t, x, u, H, eps) of agent ``name`` from a Trajectory or a C-harness Table."""
    if hasattr(traj, "x") and isinstance(traj.x, dict):
        return traj.t, traj.x[name], traj.u[name], traj.H[name], traj.eps[name]
    return (traj.column("t"), traj.block(name, "x"), traj.block(name, "u"),
            traj.column(f"{name}.H"), traj.column(f"{name}.eps"))


def check_plant(traj, name: str, rate, dt: float) -> None:
    """Each recorded x_{k+1} is the reference flow from x_k with u_k held over dt (the
    package integrates with one RK4 step: local error O(dt^5), about 1e-10 here)."""
    _, x, u, _, _ = _series(traj, name)
    worst = 0.0
    for k in range(len(x) - 1):
        ref = rk4_fine(rate, x[k], u[k], dt, 16)
        worst = max(worst, float(np.max(np.abs(ref - x[k + 1]))))
    assert worst < 1e-7, f"the plant does not follow the reference dynamics: {worst:.3g}"


def check_barrier_condition(traj, design, deltas, name: str, rate) -> int:
    """The continuous condition at every sample (module docstring); returns how many
    samples had the constraint active (slack or an input on the constraint)."""
    ab = design.agent(name)
    tun = ab.agent.tuning
    delta = deltas[name].value
    t, x, u, H, eps = _series(traj, name)
    switches = np.array(ab.switching)
    active = 0
    failures = []
    for k in range(len(t) - 1):
        tk = float(t[k])
        if not math.isfinite(H[k]) or np.any((switches >= tk) & (switches <= tk + H_STEP)):
            continue
        H0 = ab.evaluate(x[k], tk)[0]
        assert H0 == pytest.approx(H[k], abs=1e-12)

        def D(h):
            xh = rk4_fine(rate, x[k], u[k], h, 4)
            return (ab.evaluate(xh, tk + h)[0] - H0) / h
        d1, d2 = D(H_STEP), D(H_STEP / 2)
        deriv = 2 * d2 - d1
        need = -paper_rho(H0, tun.alpha, tun.beta, tun.mu) + delta - float(eps[k])
        tol = abs(d1 - d2) + 1e-9
        if deriv < need - tol:
            failures.append((tk, deriv, need, tol))
        if deriv < need + 1e-6:
            active += 1
    assert not failures, (f"agent {name}: dH/dt >= -rho(H) + delta - eps fails at "
                          f"{len(failures)} samples; first (t, dH/dt, bound, tol) = "
                          f"{failures[0]}")
    return active


@pytest.fixture(scope="module")
def drift_runs(tmp_path_factory):
    return _runs(DRIFT_SPEC, tmp_path_factory.mktemp("drift"))


def test_barrier_condition_with_drift_python(drift_runs):
    """Damped integrator: the condition holds along the Python closed loop, with the
    constraint active on a large part of the run (drift opposing the task), and the task
    is satisfied."""
    spec, design, deltas, py = drift_runs
    check_plant(py, "a", drift_rate, spec.dt)
    active = check_barrier_condition(py, design, deltas, "a", drift_rate)
    assert active > 200, f"the constraint was active at {active} samples only"
    # the drift matters where the constraint is active: |dH/dx f| is not small there
    ab = design.agent("a")
    lf = [abs(float(ab.evaluate(xk, float(tk))[1] @ DRIFT_F(xk)))
          for tk, xk in zip(py.t[400:800:40], py.x["a"][400:800:40])]
    assert min(lf) > 0.3, lf
    assert robustness(spec, py)["a"].robustness > 0


def test_barrier_condition_with_drift_c(drift_runs, tmp_path):
    """The same check on the C closed loop (the generated step and the C harness), which is
    also the Python loop bit for bit: a closed loop where the drift term matters."""
    spec, design, deltas, py = drift_runs
    c = c_harness.run_c(design, deltas, tmp_path / "c.csv")
    check_plant(c, "a", drift_rate, spec.dt)
    assert check_barrier_condition(c, design, deltas, "a", drift_rate) > 200
    assert robustness(spec, c)["a"].robustness > 0
    for got, ref in zip(_series(c, "a"), _series(py, "a")):
        assert np.array_equal(got, ref)


def test_turning_omnidirectional_closed_loop(tmp_path):
    """The robot turns by more than 1.2 rad while it moves to its goal; every period follows
    the paper's kinematics, the barrier condition holds at every sample, the task holds."""
    spec, design, deltas, py = _runs(TURN_SPEC, tmp_path)
    theta = py.x["r"][:, 2]
    assert theta[0] == 0.8 and theta.max() - theta[0] > 1.2
    check_plant(py, "r", omni_rate, spec.dt)
    assert check_barrier_condition(py, design, deltas, "r", omni_rate) > 50
    rob = robustness(spec, py)["r"]
    assert rob.satisfied and rob.robustness > 0.05, rob
    c = c_harness.run_c(design, deltas, tmp_path / "c.csv")  # the C loop turns the same way
    for got, ref in zip(_series(c, "r"), _series(py, "r")):
        assert np.array_equal(got, ref)
    # a usable input: changes of u reverse direction in fewer than 5 % of the periods
    du = np.diff(py.u["r"][len(theta) // 2:], axis=0)
    flips = np.mean(np.any(du[1:] * du[:-1] < -1e-6, axis=1))
    assert flips < 0.05, flips
