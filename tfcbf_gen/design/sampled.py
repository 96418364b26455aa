r"""What the fixed-time result gives for the *sampled* loop at the spec's period ``dt``.

The continuous-time result (the paper's Theorem 1 with Proposition 1; docs/method.md §5.3) rests
on ``dH/dt >= -rho(H) - a3`` along the flow, with ``a3 = delta``; then ``V = -H`` obeys
``dV/dt <= -rho(V) + a3`` and reaches ``V_t = 1.1 V*`` within the uniform time ``T(V_t)``
(:func:`tfcbf_gen.design.fixedtime_exact.exact_bounds`).  A sampled loop only acts at
``t_i = i dt``, so the argument is redone on the samples ``H_i = H(x(t_i), t_i)``:

1. *One-step rate.*  Along the simulated sampled loop the realised rate
   ``r_i = (H_{i+1} - H_i) / dt + rho(H_i)`` is measured; ``a3_s = max(delta, max_i -r_i)``
   (over the periods where a term is active and H is finite).  Then every period obeys the
   discrete comparison ``V_{i+1} <= psi(V_i)``, ``psi(V) = V - dt rho(V) + dt a3_s``.
   This is an estimate along the closed loop, like the ``trajectory`` delta: other initial
   states can give another ``a3_s``.
2. *Reaching.*  Where ``psi`` is non-decreasing on ``[V_t, V_0]`` (``dt rho'(V) <= 1``; ``V_0``
   the largest ``-H_i`` of the run) induction gives ``V_i <= psi^i(V_0) <= V(t_i)``: the
   explicit Euler iterate of the convex, decreasing solution ``V(t)`` of
   ``dV/dt = -rho(V) + a3_s`` lies below it.  So ``V_i <= V_t`` for ``t_i >= T(V_t)``.
3. *Staying.*  Once ``H_i >= -V_t``, ``H_{i+1} >= min_{H in [-V_t, H_top]} (H - dt rho(H)) -
   dt a3_s``; when that is ``>= -V_t`` the level is never left again (``H_top``: the largest
   ``H_i`` of the run).  ``H - dt rho(H)`` dips near ``H = 0`` (``rho' -> inf`` there), so this
   is what fails first as ``dt`` grows.

If both hold: at the sampling instants ``H_i >= -V_t`` for ``t_i >= T``, with ``V*``, ``V_t``,
``T`` from ``exact_bounds(alpha, beta, mu, a3_s)``.  Otherwise "not guaranteed at this dt",
with the largest ``dt`` (bisection, ``a3_s`` kept) for which 2 and 3 hold.
"""

from __future__ import annotations

import math

import numpy as np

from . import fixedtime_exact
from .fixedtime_paper import rho

GRID = 2001  # points of the 1-D minimisation in condition 3


def _drho(V: float, alpha: float, beta: float, mu: float) -> float:
    g1, g2 = 1 + 1 / mu, 1 - 1 / mu
    V = max(V, 1e-300)
    return alpha * g1 * V ** (1 / mu) + beta * g2 * V ** (-1 / mu)


def conditions(dt: float, a3: float, V_t: float, V_0: float, H_top: float, alpha: float,
               beta: float, mu: float) -> tuple[bool, bool]:
    """(reaching, staying) of the module docstring at period ``dt``."""
    g1, g2 = 1 + 1 / mu, 1 - 1 / mu
    reach = True
    if V_0 > V_t:  # rho' is convex in V > 0: its max on [V_t, V_0] is at an end
        reach = dt * max(_drho(V_t, alpha, beta, mu), _drho(V_0, alpha, beta, mu)) <= 1.0
    hs = np.linspace(-V_t, max(H_top, -V_t), GRID)
    hs = np.concatenate([hs, [0.0]] if -V_t < 0.0 < H_top else [hs])
    lowest = min(h - dt * rho(float(h), alpha, beta, g1, g2) for h in hs) - dt * a3
    return bool(reach), bool(lowest >= -V_t)  # Python bools: JSON (bounds --json) needs them


def sampled_guarantee(ab, delta: float, t: np.ndarray, H: np.ndarray, dt: float) -> dict:
    """The sampled-loop statement for one agent from its simulated ``H_i`` at ``t_i``."""
    tu = ab.agent.tuning
    alpha, beta, mu = tu.alpha, tu.beta, tu.mu
    g1, g2 = 1 + 1 / mu, 1 - 1 / mu
    ok = np.isfinite(H[:-1]) & np.isfinite(H[1:])
    r = [(H[i + 1] - H[i]) / dt + rho(float(H[i]), alpha, beta, g1, g2)
         for i in np.flatnonzero(ok)]
    a3 = max(delta, max((-x for x in r), default=-math.inf))
    ex = fixedtime_exact.exact_bounds(alpha, beta, mu, a3)
    fin = H[np.isfinite(H)]
    V_0 = float(max(-fin.min(), 0.0)) if fin.size else 0.0
    H_top = float(fin.max()) if fin.size else 0.0
    reach, stay = conditions(dt, a3, ex.target, V_0, H_top, alpha, beta, mu)
    lo, hi = 0.0, dt
    if reach and stay:
        dt_max = None
    else:
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            if all(conditions(mid, a3, ex.target, V_0, H_top, alpha, beta, mu)):
                lo = mid
            else:
                hi = mid
        dt_max = lo
    held = reach and stay
    note = (f"at the sampling instants H >= -{ex.target:.4g} for t >= {ex.T:.4g} s"
            if held else f"not guaranteed at dt = {dt:g} s (reaching {'holds' if reach else 'fails'}"
            f", staying {'holds' if stay else 'fails'}); largest dt: {dt_max:.3g} s")
    return {"dt": dt, "a3": a3, "a3_method": "one-step rate along the simulated sampled loop",
            "V_star": ex.V_star, "level": ex.target, "T": ex.T, "guaranteed": held,
            "reaching": reach, "staying": stay, "dt_max": dt_max, "note": note}
