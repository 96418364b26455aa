"""Agent dynamics ``xdot_k = f_k(x_k) + g_k(x_k) u_k`` (the paper's eq. (1) without c_k).

Built-in models:

* ``single_integrator`` (``params = { dim = N }``): ``f = 0``, ``g = I_N``; output ``p`` is
  the whole state.
* ``omnidirectional`` (``params = { R, L }``), the three-wheeled robot of the paper's
  Section IV (Liu et al. 2008): state ``(px, py, theta)``, input the three wheel rates,

      g(x) = Rot_z(theta) (B^T)^{-1} R,   B = [[0, cos(pi/6), -cos(pi/6)],
                                               [-1, sin(pi/6),  sin(pi/6)],
                                               [L,  L,          L        ]].

  The rows of ``B`` are orthogonal, ``B B^T = diag(3/2, 3/2, 3 L^2)``, hence
  ``(B^T)^{-1} = diag(2/3, 2/3, 1/(3 L^2)) B`` exactly (docs/method.md §7.1); that form is used.
* ``unicycle`` (``params = { l }``): state ``(px, py, theta)``, input ``(v, omega)``,

      f = 0,   g(x) = [[cos theta, 0], [sin theta, 0], [0, 1]].

  ``g`` has rank 2 < 3, and the position ``p`` alone is not of relative degree one either
  (``dp/dt = v (cos theta, sin theta)``: no sideways motion).  Its *control point* is the
  look-ahead point ``q = p + l (cos theta, sin theta)``, whose rate
  ``dq/dt = J(theta) (v, omega)``, ``J = [[cos, -l sin], [sin, l cos]]``, ``det J = l``, is
  reachable in every direction (docs/method.md §8.1); ``|p - q| = l`` exactly.
* ``double_integrator`` (``params = { dim, tau, v_max, kappa_v }``): state positions then
  velocities, input accelerations: ``f = (v, 0)``, ``g = (0, I)``.  The position has relative
  degree two; its control point is ``q = p + tau v`` (``dq/dt = v + tau a``), and
  ``|p - q| = tau |v| <= tau v_max`` because the velocity row (:func:`velocity_row`) keeps
  ``|v| <= v_max`` at all times (docs/method.md §8.2).
* ``custom``: ``f`` and ``g`` given as expressions over the state names, the spec's
  constants and the model's ``params``.

For every model, :meth:`Model.control_output` is what a barrier sees of an output: the
output itself, or for the position ``p`` of ``unicycle`` and ``double_integrator`` the
control point; :attr:`Model.offset` bounds ``|p - q|`` (0 where ``q = p``).

The plant-only coupling ``c_k(x)`` (``[coupling]``) is built in :func:`team_plant` (for a Spec:
:func:`tfcbf_gen.synthesis.plant.plant_function`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..lang.expr import CasadiBackend, evaluate
from ..lang.syntax import Expr



@dataclass(frozen=True)
class Model:
    kind: str
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[tuple[str, tuple[int, ...]], ...]  # name -> state indices, sorted by name
    params: tuple[tuple[str, float], ...] = ()
    f: tuple[Expr, ...] = ()  # custom models only
    g: tuple[tuple[Expr, ...], ...] = ()
    constants: tuple[tuple[str, tuple[float, ...] | float], ...] = ()

    @property
    def n(self) -> int:
        return len(self.states)

    @property
    def m(self) -> int:
        return len(self.inputs)

    def output_indices(self, name: str) -> tuple[int, ...]:
        if name == "x":
            return tuple(range(self.n))
        return dict(self.outputs)[name]

    def output_sizes(self) -> dict[str, int]:
        """Output name -> size (0 for a one-component output, which reads as a scalar)."""
        sizes = {name: (len(idx) if len(idx) > 1 else 0) for name, idx in self.outputs}
        sizes["x"] = self.n if self.n > 1 else 0
        return sizes

    def param(self, name: str) -> float:
        return dict(self.params)[name]

    def dynamics(self, x):
        """CasADi ``(f, g)`` at the SX state column ``x`` (n x 1): ``f`` is n x 1, ``g`` n x m."""
        return _DYNAMICS[self.kind](self, x)

    @property
    def lookahead(self) -> bool:
        """Whether the barrier works on a control point ``q != p`` (relative degree two)."""
        return self.kind in LOOKAHEAD_MODELS

    @property
    def offset(self) -> float:
        """A bound on ``|p - q|`` along every trajectory: ``l`` (unicycle, exact),
        ``tau v_max`` (double integrator, with the velocity row), 0 otherwise."""
        if self.kind == "unicycle":
            return self.param("l")
        if self.kind == "double_integrator":
            return self.param("tau") * self.param("v_max")
        return 0.0

    @property
    def control_gain(self) -> float:
        """``sup_x |dq/dx|`` (spectral norm of the control point's Jacobian in the state):
        ``sqrt(1 + l^2)`` for the unicycle (``[I, l (-sin, cos)^T]``), ``sqrt(1 + tau^2)``
        for the double integrator (``[I, tau I]``), 1 where ``q = p`` (a selection)."""
        if self.kind == "unicycle":
            return math.sqrt(1.0 + self.param("l") ** 2)
        if self.kind == "double_integrator":
            return math.sqrt(1.0 + self.param("tau") ** 2)
        return 1.0

    def control_output(self, name: str, x):
        """Output ``name`` as the barriers see it, at the SX state column ``x``: the
        control point for ``p`` of a look-ahead model, the output's states otherwise."""
        import casadi as ca
        if name == "p" and self.kind == "unicycle":
            l, th = self.param("l"), x[2]
            return ca.vertcat(x[0] + l * ca.cos(th), x[1] + l * ca.sin(th))
        idx = self.output_indices(name)
        if name == "p" and self.kind == "double_integrator":
            d, tau = len(idx), self.param("tau")
            return ca.vertcat(*[x[i] + tau * x[d + i] for i in range(d)])
        return x[idx[0]] if len(idx) == 1 else ca.vertcat(*[x[i] for i in idx])

    def control_point(self, x: np.ndarray) -> np.ndarray:
        """The control point of ``p`` at numeric states ``x`` (rows: samples)."""
        x = np.asarray(x, dtype=float)
        idx = list(self.output_indices("p"))
        p = x[..., idx]
        if self.kind == "unicycle":
            l, th = self.param("l"), x[..., 2]
            return p + l * np.stack([np.cos(th), np.sin(th)], axis=-1)
        if self.kind == "double_integrator":
            d = len(idx)
            return p + self.param("tau") * x[..., d:2 * d]
        return p


def dynamics_function(model: Model, name: str = "dyn"):
    """The CasADi function ``x_k -> (f_k, g_k)`` with dense outputs (g column-major)."""
    import casadi as ca
    x = ca.SX.sym("x", model.n)
    f, g = model.dynamics(x)
    return ca.Function(name, [x], [ca.densify(f), ca.densify(g)], ["x"], ["f", "g"])


def omni_input_matrix(L: float, R: float) -> np.ndarray:
    """``(B^T)^{-1} R`` of the omnidirectional robot, body frame (theta = 0)."""
    c, s = math.cos(math.pi / 6), math.sin(math.pi / 6)
    B = np.array([[0.0, c, -c], [-1.0, s, s], [L, L, L]])
    return np.diag([2.0 / 3.0, 2.0 / 3.0, 1.0 / (3.0 * L * L)]) @ B * R


def _omni(model: Model, x):
    import casadi as ca
    M = omni_input_matrix(model.param("L"), model.param("R"))
    th = x[2]
    rot = ca.vertcat(ca.horzcat(ca.cos(th), -ca.sin(th), 0),
                     ca.horzcat(ca.sin(th), ca.cos(th), 0),
                     ca.horzcat(0, 0, 1))
    return ca.SX.zeros(3, 1), ca.mtimes(rot, ca.DM(M))


def _single_integrator(model: Model, x):
    import casadi as ca
    return ca.SX.zeros(model.n, 1), ca.SX.eye(model.n)


def _unicycle(model: Model, x):
    import casadi as ca
    th = x[2]
    g = ca.vertcat(ca.horzcat(ca.cos(th), 0), ca.horzcat(ca.sin(th), 0), ca.horzcat(0, 1))
    return ca.SX.zeros(3, 1), g


def _double_integrator(model: Model, x):
    import casadi as ca
    d = model.m
    f = ca.vertcat(*[x[d + i] for i in range(d)], ca.SX.zeros(d, 1))
    g = ca.vertcat(ca.SX.zeros(d, d), ca.SX.eye(d))
    return f, g


def _custom(model: Model, x):
    import casadi as ca
    backend = CasadiBackend()
    values = {name: ca.SX(np.asarray(v, dtype=float)) for name, v in model.constants}
    values.update({name: ca.SX(v) for name, v in model.params})
    values.update({name: x[i] for i, name in enumerate(model.states)})

    def lookup(node):
        return values[node.name]

    f = ca.vertcat(*[evaluate(e, backend, lookup) for e in model.f])
    g = ca.vertcat(*[ca.horzcat(*[evaluate(e, backend, lookup) for e in row]) for row in model.g])
    return f, g


_DYNAMICS = {"omnidirectional": _omni, "single_integrator": _single_integrator,
             "unicycle": _unicycle, "double_integrator": _double_integrator, "custom": _custom}

BUILTIN_PARAMS = {"omnidirectional": ("L", "R"), "single_integrator": ("dim",),
                  "unicycle": ("l",), "double_integrator": ("dim", "tau", "v_max", "kappa_v")}
# parameters a spec may leave out, with their values
BUILTIN_DEFAULTS = {"unicycle": {"l": 0.1}, "double_integrator": {"tau": 0.5, "kappa_v": 5.0}}
LOOKAHEAD_MODELS = ("unicycle", "double_integrator")


def builtin(kind: str, params: dict[str, float]) -> Model:
    """A built-in model from its (already validated) parameters."""
    if kind == "omnidirectional":
        return Model(kind, ("px", "py", "theta"), ("w1", "w2", "w3"),
                     (("p", (0, 1)), ("theta", (2,))),
                     tuple(sorted((k, float(v)) for k, v in params.items())))
    values = tuple(sorted((k, float(v)) for k, v in params.items()))
    if kind == "unicycle":
        return Model(kind, ("px", "py", "theta"), ("v", "omega"),
                     (("p", (0, 1)), ("theta", (2,))), values)
    dim = int(params["dim"])
    axes = "xyz"[:dim]
    if kind == "double_integrator":
        return Model(kind, tuple(f"p{a}" for a in axes) + tuple(f"v{a}" for a in axes),
                     tuple(f"a{a}" for a in axes),
                     (("p", tuple(range(dim))), ("v", tuple(range(dim, 2 * dim)))), values)
    return Model(kind, tuple(f"x{i}" for i in range(dim)), tuple(f"u{i}" for i in range(dim)),
                 (("p", tuple(range(dim))),), (("dim", float(dim)),))


def velocity_row(model: Model, dt: float, a_sq: float) -> tuple[float, float]:
    r"""The double integrator's velocity limit as a hard row ``(kappa, slack)``.

    With the acceleration ``a`` held over ``[t_i, t_i + s]``, ``v(s) = v + s a`` exactly and

        hv(s) = v_max^2 - |v(s)|^2 = hv(0) - 2 s v.a - s^2 |a|^2,

    concave in ``s``, so ``hv >= 0`` at both ends of the period holds over it.  The row

        -2 v.a >= -kappa (hv - dt A^2 / kappa),    A^2 = sum_i max(-u_min_i, u_max_i)^2 >= |a|^2,

    gives ``hv(dt) >= (1 - kappa dt) hv(0) >= 0`` for ``kappa dt <= 1`` (docs/method.md §8.2).
    It is a row of :mod:`tfcbf_gen.synthesis.safety` with ``h = hv - slack``,
    ``slack = dt A^2 / kappa`` and gain ``kappa``."""
    kappa = model.param("kappa_v")
    return kappa, dt * a_sq / kappa


def team_plant(name: str, agents: Sequence[tuple[str, Model]],
               repulsion: tuple[float, float] | None = None):
    """``(x, u) -> xdot`` of a team (``agents``: (name, model) in stacking order), coupling
    included: the plant of the simulators (Python and the generated ``<name>_plant.c``).
    ``repulsion = (gain, sigma)`` is the coupling ``c_k`` of ``[coupling] model =
    "repulsion"``, acting on the positions ``p``:
    ``c_k = sum_{j != k} gain (p_k - p_j) exp(-|p_k - p_j|^2 / sigma^2)``; the controllers do
    not know it.  The CasADi function is named ``<name>_plant``."""
    import casadi as ca
    xs = [ca.SX.sym(f"x_{a}", m.n) for a, m in agents]
    us = [ca.SX.sym(f"u_{a}", m.m) for a, m in agents]
    rates = []
    for (_, m), x, u in zip(agents, xs, us):
        f, g = m.dynamics(x)
        rates.append(f + ca.mtimes(g, u))
    if repulsion is not None:
        gain, sigma = repulsion
        pos = [ca.vertcat(*[x[i] for i in m.output_indices("p")])
               for (_, m), x in zip(agents, xs)]
        for k, (_, m) in enumerate(agents):
            push = ca.SX.zeros(pos[k].shape[0], 1)
            for j in range(len(agents)):
                if j != k:
                    dp = pos[k] - pos[j]
                    push += gain * dp * ca.exp(-ca.sumsqr(dp) / (sigma * sigma))
            idx = m.output_indices("p")
            extra = ca.SX.zeros(m.n, 1)
            for r, i in enumerate(idx):
                extra[i] = push[r]
            rates[k] = rates[k] + extra
    return ca.Function(f"{name}_plant", [ca.vertcat(*xs), ca.vertcat(*us)],
                       [ca.densify(ca.vertcat(*rates))], ["x", "u"], ["xdot"])
