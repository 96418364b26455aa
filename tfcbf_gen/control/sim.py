r"""Closed-loop simulation (the Python harness): sampled controllers, ZOH, RK4 or Euler plant.

At ``t_i = i dt`` every agent ``k`` reads the states of ``V_k``, solves its QP and holds
``u_k`` over ``[t_i, t_i + dt)``.  The plant of the paper's eq. (1),

    xdot_k = f_k(x_k) + g_k(x_k) u_k + c_k(x),

is integrated over the period with one classical RK4 step (or one Euler step).  ``c_k`` is
the plant-only coupling of ``[coupling]`` (docs/method.md §7.3), unknown to the controllers:

    repulsion:  c_k(x) = sum_{j != k} gain (p_k - p_j) exp(-|p_k - p_j|^2 / sigma^2)
                on the position components, 0 elsewhere.

The C harness (``tfcbf_gen/harness/tfcbf_harness.c``) implements the same scheme with the same
operation order; :func:`tfcbf_gen.report.texts.compare_data` (``tfcbf-gen compare``) checks that the two agree.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from ..io import columns as schema
from ..synthesis.barrier import Design
from ..synthesis.prepare import xbar_map
from .controller import Controller
from ..synthesis.fastfn import Evaluator
from ..synthesis.plant import plant_function  # noqa: F401 - also sim.plant_function, as before
from ..io.progress import Progress
from ..errors import Diverged
from .qp import QPError
from ..spec.types import Spec


@dataclass(frozen=True)
class Trajectory:
    """One row per controller sample: ``t``, then per agent ``x``, ``u``, ``H``, ``eps``."""

    spec: Spec
    t: np.ndarray  # (N,)
    x: dict[str, np.ndarray]  # agent -> (N, n)
    u: dict[str, np.ndarray]  # agent -> (N, m)
    H: dict[str, np.ndarray]  # agent -> (N,)
    eps: dict[str, np.ndarray]
    grad_norm: dict[str, np.ndarray]  # |dH/dxbar| (full) per sample, for delta estimates
    grad_norm_neighbours: dict[str, np.ndarray]  # |dH/dx_j|, j != k
    seconds: float = 0.0  # wall time of the run

    def columns(self) -> list[str]:
        return schema.spec_columns(self.spec)

    def matrix(self) -> np.ndarray:
        parts = [self.t[:, None]]
        for a in self.spec.agents:
            n = a.name
            parts += [self.x[n], self.u[n], self.H[n][:, None], self.eps[n][:, None]]
        return np.hstack(parts)


def rk4(F, x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
    """One classical RK4 step of ``xdot = F(x, u)`` with ``u`` held (same order as C)."""
    h2 = dt / 2.0
    k1 = F(x, u)[0].copy()
    k2 = F(x + h2 * k1, u)[0].copy()
    k3 = F(x + h2 * k2, u)[0].copy()
    k4 = F(x + dt * k3, u)[0].copy()
    return x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def euler(F, x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
    return x + dt * F(x, u)[0]


def simulate(design: Design, deltas: dict[str, float], qp: str = "tiny",
             progress: bool | str = False) -> Trajectory:
    """Run the closed loop of ``design`` over the horizon with the given ``delta_k``."""
    spec = design.spec
    from ..synthesis.safety import build_rows
    ctrls = [Controller(b, deltas[b.agent.name], qp, safety=build_rows(spec, b))
             for b in design.agents]
    F = Evaluator(plant_function(spec))
    step = rk4 if spec.integrator == "rk4" else euler
    sizes = [a.model.n for a in spec.agents]
    starts = np.cumsum([0] + sizes)
    slots = {a.name: slice(starts[i], starts[i + 1]) for i, a in enumerate(spec.agents)}
    picks = [np.array(xbar_map(spec, b.neighbours)) for b in design.agents]
    nsteps = spec.steps
    N = nsteps + 1
    x = np.concatenate([np.asarray(a.x0, dtype=float) for a in spec.agents])
    X = np.empty((N, x.size))
    U = {a.name: np.empty((N, a.model.m)) for a in spec.agents}
    H = {a.name: np.empty(N) for a in spec.agents}
    E = {a.name: np.empty(N) for a in spec.agents}
    G = {a.name: np.empty(N) for a in spec.agents}
    GN = {a.name: np.empty(N) for a in spec.agents}
    bar = Progress(nsteps, progress)
    t0 = time.perf_counter()
    ts = np.arange(N) * spec.dt
    for i in range(N):
        t = i * spec.dt
        X[i] = x
        us = []
        for ctrl, pick, b in zip(ctrls, picks, design.agents):
            name = b.agent.name
            try:
                r = ctrl.step(x[pick], t)
            except QPError as exc:  # the loop reached states the controller cannot take
                raise Diverged(f"the closed loop diverged: agent {name} at t = {t:g} s: "
                               f"{exc}") from None
            U[name][i], H[name][i], E[name][i] = r.u, r.H, r.eps
            full = float(np.dot(r.dH_dxbar, r.dH_dxbar))
            own = r.dH_dxbar[b.own]
            G[name][i] = math.sqrt(full)
            GN[name][i] = math.sqrt(max(full - float(np.dot(own, own)), 0.0))
            us.append(r.u)
        if i < nsteps:
            x = step(F, x, np.concatenate(us), spec.dt)
            if not np.all(np.isfinite(x)):
                raise Diverged(f"the closed loop diverged: the state became non-finite at "
                                 f"t = {t + spec.dt:g} s")
        bar.update(i)
    bar.close()
    secs = time.perf_counter() - t0
    return Trajectory(spec, ts, {a.name: X[:, slots[a.name]] for a in spec.agents}, U, H, E,
                      G, GN, secs)
