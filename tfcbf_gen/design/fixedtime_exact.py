r"""Exact fixed-time comparison bounds for Lemma 1 (RFxT), by quadrature, and the gain
design built on them.

The comparison inequality for ``V = max(0, -H)`` (Lemma 1, eq. (fx))::

    Vdot <= -a1 V^b1 - a2 V^b2 + a3,     b1 = 1 + 1/mu,  b2 = 1 - 1/mu,  mu > 1,
    a1 = alpha > 0,  a2 = beta > 0,  a3 = delta (any real),

with ``f(V) = a1 V^b1 + a2 V^b2 - a3`` strictly increasing on ``V >= 0``.  The paper's
closed forms for it, and their errata, are in :mod:`tfcbf_gen.design.fixedtime_paper`.

**The exact comparison values** (:func:`exact_bounds`, :func:`time_to_reach`):

* the ultimate bound ``V*``, the unique positive root of ``f(V*) = 0`` (``V* = 0`` when
  ``a3 <= 0``).  ``V(t) -> [0, V*]`` and every level set ``{V <= V_t}``, ``V_t >= V*``, is
  forward invariant;
* the uniform (initial-condition-free) time to reach a target ``V_t > V*``::

      T(V_t) = integral_{V_t}^{inf} dV / f(V)        (finite because b1 > 1).

  Every solution of the inequality started anywhere reaches ``{V <= V_t}`` before
  ``T(V_t)``, and the solution of the equality started from ``V0 -> inf`` needs exactly
  ``T(V_t)``: no smaller uniform bound exists.

:func:`design_gains` inverts them: the smallest equal gains ``alpha = beta`` whose ``V*``
and ``T`` meet a requested residual level and time.

Quadrature.  With ``s = V^(1/mu)`` the integrand becomes ``mu / D(s)``,
``D(s) = a1 s^2 + a2 - a3 s^(1-mu)``; with ``u = V^(-1/mu)`` it becomes ``mu / g(u)``,
``g(u) = a1 + a2 u^2 - a3 u^(mu+1)`` on the finite interval ``u in (0, 1]`` (``V >= 1``).
Near the target the integrand has a log-like near-singularity (``f(V*) = 0``); the
quadrature is split geometrically in the distance to the root.  The relative accuracy is
about 1e-12 for ``V_t >= 1.0001 V*``; closer to ``V*`` the problem itself is
ill-conditioned (relative error ``~ 1e-16 V*/(V_t - V*)`` from rounding ``V*``).

All functions are pure functions of floats; invalid arguments raise :class:`ValueError`.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

from scipy import integrate, optimize

from .fixedtime_paper import _finite, _gains

__all__ = [
    "ExactBounds",
    "ultimate_bound",
    "time_to_reach",
    "exact_bounds",
    "design_gains",
]

_QUAD_EPSREL = 1e-12
_QUAD_LIMIT = 500


# --------------------------------------------------------------------------- results


@dataclass(frozen=True)
class ExactBounds:
    """Exact comparison values.

    Fields:
        V_star: the ultimate bound, root of ``a1 V^b1 + a2 V^b2 = a3`` (``0`` if ``a3 <= 0``).
        target: the level ``V_t`` the time is computed for (``eps_max := V_t``).
        T: ``integral_{V_t}^{inf} dV / (a1 V^b1 + a2 V^b2 - a3)``, the uniform time to
            reach ``{V <= V_t}`` (forward invariant).
    """

    V_star: float
    target: float
    T: float


# --------------------------------------------------------------------------- exact


def _root_s(a1: float, a2: float, mu: float, a3: float) -> float:
    """``s* = V*^(1/mu) > 0``, root of ``F(s) = a1 s^(mu+1) + a2 s^(mu-1) - a3`` (a3 > 0)."""

    def F(s: float) -> float:
        return a1 * s ** (mu + 1.0) + a2 * s ** (mu - 1.0) - a3

    # each term alone is <= a3 at the root
    hi = 2.0 * min((a3 / a1) ** (1.0 / (mu + 1.0)), (a3 / a2) ** (1.0 / (mu - 1.0)))
    if not hi ** mu >= 1e-300 or not math.isfinite(hi ** mu):
        raise ValueError(
            f"the ultimate bound V* for a1={a1!r}, a2={a2!r}, mu={mu!r}, a3={a3!r} "
            "is outside the double-precision range"
        )
    s = optimize.brentq(F, 0.0, hi, xtol=1e-300, rtol=4.0 * 2.0**-52, maxiter=500)
    lo, up = s * (1.0 - 1e-14), s * (1.0 + 1e-14)  # polish to adjacent doubles
    if F(lo) >= 0.0 or F(up) <= 0.0:
        return s
    for _ in range(200):
        mid = 0.5 * (lo + up)
        if mid <= lo or mid >= up:
            break
        if F(mid) < 0.0:
            lo = mid
        else:
            up = mid
    return lo if -F(lo) <= F(up) else up


def ultimate_bound(alpha: float, beta: float, mu: float, a3: float) -> float:
    """``V*``: the unique positive root of ``a1 V^b1 + a2 V^b2 = a3``; ``0`` if ``a3 <= 0``.

    ``V* <= a3 / (2 sqrt(a1 a2))`` (AM-GM); ``V* <= r2^mu`` only when ``r2 >= 1``.
    """
    a1, a2, mu, a3 = _gains(alpha, beta, mu, a3)
    if a3 <= 0.0:
        return 0.0
    return _root_s(a1, a2, mu, a3) ** mu


def _denominators(a1: float, a2: float, mu: float, a3: float):
    """``D(s) = f(s^mu) s^(1-mu)`` (``V = s^mu``) and ``g(u) = u^2 D(1/u)`` (``V = u^-mu``)."""

    def D(s: float) -> float:
        if s <= 0.0:  # reached only for a3 <= 0 (the limit s -> 0+)
            return a2 if a3 == 0.0 else math.inf
        return a1 * s * s + a2 - a3 * s ** (1.0 - mu)

    def g(u: float) -> float:
        return a1 + a2 * u * u - a3 * u ** (mu + 1.0)

    return D, g


def _quad(func, lo: float, hi: float) -> float:
    if hi <= lo:
        return 0.0
    with warnings.catch_warnings():
        warnings.simplefilter("error", integrate.IntegrationWarning)
        try:
            val, _ = integrate.quad(
                func, lo, hi, epsabs=0.0, epsrel=_QUAD_EPSREL, limit=_QUAD_LIMIT
            )
        except integrate.IntegrationWarning:  # pragma: no cover - fall back, looser request
            warnings.simplefilter("ignore", integrate.IntegrationWarning)
            val, _ = integrate.quad(func, lo, hi, epsabs=0.0, epsrel=1e-10, limit=2000)
    return val


def _breakpoints(lo: float, hi: float, pivot: float, step: float) -> list[float]:
    """``lo, pivot + step 10^j (j = 1, 2, ...) inside (lo, hi), hi``; negative ``step`` mirrors."""
    pts, j = [], 1
    while True:
        x = pivot + step * 10.0**j
        if not lo < x < hi:
            break
        pts.append(x)
        j += 1
    return [lo, *sorted(pts), hi]


def _integral(
    a1: float, a2: float, mu: float, a3: float, s_star: float, lo: float, hi: float
) -> float:
    """``integral_lo^hi dV / f(V)`` for ``V* < lo < hi <= inf`` (``lo >= 0`` if ``a3 <= 0``).

    Pieces: ``s = V^(1/mu)`` on ``V <= 1``, ``u = V^(-1/mu)`` on ``V >= 1``; each piece is
    split geometrically in the distance to the root (log-like near-singularity at the
    target) or, for ``a3 < 0``, around ``s_c = (|a3|/a2)^(1/(mu-1))`` (where the ``a3`` term
    takes over near ``V = 0``).
    """
    D, g = _denominators(a1, a2, mu, a3)
    total = 0.0
    if lo < 1.0:  # V in [lo, min(hi, 1)]  <->  s in [lo^(1/mu), min(hi,1)^(1/mu)]
        s_lo, s_hi = lo ** (1.0 / mu), min(hi, 1.0) ** (1.0 / mu)
        if a3 > 0.0:
            pts = _breakpoints(s_lo, s_hi, s_star, s_lo - s_star)
        elif a3 < 0.0:
            pts = _breakpoints(s_lo, s_hi, 0.0, 1e-4 * (-a3 / a2) ** (1.0 / (mu - 1.0)))
        else:
            pts = [s_lo, s_hi]
        total += sum(_quad(lambda s: mu / D(s), x0, x1) for x0, x1 in zip(pts, pts[1:]))
    if hi > 1.0:  # V in [max(lo, 1), hi]  <->  u in [hi^(-1/mu), max(lo,1)^(-1/mu)]
        u_lo = 0.0 if math.isinf(hi) else hi ** (-1.0 / mu)
        u_hi = max(lo, 1.0) ** (-1.0 / mu)
        pts = [u_lo, u_hi]
        if a3 > 0.0:
            u_star = 1.0 / s_star
            pts = _breakpoints(u_lo, u_hi, u_star, -(u_star - u_hi))
        total += sum(_quad(lambda u: mu / g(u), x0, x1) for x0, x1 in zip(pts, pts[1:]))
    return total


def _level(name: str, value: float, allow_inf: bool = False) -> float:
    try:
        x = float(value) if not isinstance(value, bool) else math.nan
    except (TypeError, ValueError):
        x = math.nan
    if math.isnan(x) or (math.isinf(x) and not (allow_inf and x > 0)) or x < 0.0:
        raise ValueError(f"{name} must be a finite level >= 0, got {value!r}")
    return x


def time_to_reach(
    alpha: float, beta: float, mu: float, a3: float, V_from: float, V_to: float
) -> float:
    """Comparison time from ``V_from`` down to ``V_to``: ``integral_{V_to}^{V_from} dV/f(V)``.

    ``V_from = math.inf`` gives the uniform bound.  Returns ``0.0`` if ``V_to >= V_from``
    and ``math.inf`` if ``V_to <= V*`` (for ``a3 > 0``): the level is never reached.
    """
    a1, a2, mu, a3 = _gains(alpha, beta, mu, a3)
    V_from = _level("V_from", V_from, allow_inf=True)
    V_to = _level("V_to", V_to)
    if V_to >= V_from:
        return 0.0
    s_star = _root_s(a1, a2, mu, a3) if a3 > 0.0 else 0.0
    if a3 > 0.0 and V_to <= s_star**mu:
        return math.inf
    if a3 == 0.0 and V_to == 0.0 and math.isinf(V_from):
        return mu * math.pi / (2.0 * math.sqrt(a1 * a2))
    return _integral(a1, a2, mu, a3, s_star, V_to, V_from)


def exact_bounds(
    alpha: float,
    beta: float,
    mu: float,
    a3: float,
    target_factor: float = 1.1,
    *,
    target: float | None = None,
) -> ExactBounds:
    r"""``V*``, the target ``V_t`` and the uniform time ``T(V_t)`` (docs/method.md §5.3).

    ``V_t = target_factor * V*`` unless ``target`` is given (it must exceed ``V*``).  For
    ``a3 <= 0``: ``V* = 0``, default ``V_t = 0``, and
    ``T = integral_0^inf dV/(a1 V^b1 + a2 V^b2 + |a3|)``, which equals the closed form
    ``mu pi / (2 sqrt(a1 a2))`` for ``a3 = 0`` (returned exactly) and is smaller for
    ``a3 < 0``.
    """
    a1, a2, mu, a3 = _gains(alpha, beta, mu, a3)
    V_star = ultimate_bound(a1, a2, mu, a3)
    if target is None:
        factor = _finite("target_factor", target_factor)
        if not factor > 1.0:
            raise ValueError(
                f"target_factor must be > 1 (V* itself takes infinite time), got {factor!r}"
            )
        V_t = factor * V_star
    else:
        V_t = _level("target", target)
        if a3 > 0.0 and not V_t > V_star:
            raise ValueError(f"target {V_t!r} must exceed the ultimate bound V* = {V_star!r}")
    return ExactBounds(V_star, V_t, time_to_reach(a1, a2, mu, a3, math.inf, V_t))


def design_gains(
    mu: float, a3: float, eps_des: float, T_des: float, target_factor: float = 1.1
) -> tuple[float, float]:
    r"""Gains ``alpha = beta = s`` with ``target_factor V*(s) <= eps_des`` and ``T(s) <= T_des``.

    ``T(s) = exact_bounds(s, s, mu, a3, target_factor).T`` (docs/method.md §5.3).

    * ``V*(s)`` decreases strictly in ``s`` (``f`` grows pointwise), so the residual
      condition is ``s >= s_eps = a3 / (v^b1 + v^b2)``, ``v = eps_des / target_factor``.
    * ``T(s)`` decreases strictly in ``s`` when ``a3 <= 0`` (fixed target 0, pointwise
      larger decay).  For ``a3 > 0`` the target ``target_factor V*(s)`` moves down as ``s``
      grows and ``T(s)`` is **not** monotone in general: for ``mu`` close to 1 it rises
      over a band ``a3/s ~ 1`` (``mu = 1.2, a3 = 1``: ``T = 3.304`` s at ``s = 0.77`` but
      ``3.507`` s at ``s = 1.19``); in the scans it was monotone for ``mu >= 1.7``.

    The search walks up from ``s_eps`` on a geometric grid (ratio ``2^(1/8)``) to the first
    grid point meeting ``T_des`` and bisects the last step, so the result is the smallest
    gain meeting both conditions (up to narrow dips between grid points).  Both conditions
    hold at the returned gain; where ``T`` is not monotone a *larger* gain can miss
    ``T_des`` slightly.  Raises ``ValueError`` if the request is impossible
    (``eps_des <= 0`` with ``a3 > 0``, or ``T_des <= 0``).
    """
    mu = _gains(1.0, 1.0, mu, a3)[2]
    a3 = _finite("a3", a3)
    eps_des, T_des = _finite("eps_des", eps_des), _finite("T_des", T_des)
    factor = _finite("target_factor", target_factor)
    if not factor > 1.0:
        raise ValueError(f"target_factor must be > 1, got {factor!r}")
    if not T_des > 0.0:
        raise ValueError(
            f"T_des must be > 0 (no gain reaches the target in zero time), got {T_des!r}"
        )
    if a3 > 0.0 and not eps_des > 0.0:
        raise ValueError(
            f"eps_des must be > 0 when a3 = {a3!r} > 0: the residual V* > 0 for every gain"
        )
    if eps_des < 0.0:
        raise ValueError(f"eps_des must be >= 0, got {eps_des!r}")

    def time(s: float) -> float:
        return exact_bounds(s, s, mu, a3, factor).T

    if a3 <= 0.0:  # T monotone; the a3 = 0 answer mu pi / (2 T_des) is an upper bound
        hi = mu * math.pi / (2.0 * T_des)
        lo = 0.5 * hi
        while time(lo) <= T_des:
            lo, hi = 0.5 * lo, lo
        return (s := _bisect(time, T_des, lo, hi)), s
    v = eps_des / factor
    s_eps = a3 / (v ** (1.0 + 1.0 / mu) + v ** (1.0 - 1.0 / mu))
    while factor * ultimate_bound(s_eps, s_eps, mu, a3) > eps_des:  # rounding
        s_eps = math.nextafter(s_eps, math.inf)
    if time(s_eps) <= T_des:
        return s_eps, s_eps
    lo, hi = s_eps, s_eps * 2.0**0.125
    while time(hi) > T_des:
        lo, hi = hi, hi * 2.0**0.125
        if hi > 1e300:  # pragma: no cover - T(s) -> 0 as s -> inf
            raise ValueError("design_gains: no finite gain meets T_des")
    return (s := _bisect(time, T_des, lo, hi)), s


def _bisect(time, T_des: float, lo: float, hi: float) -> float:
    """Shrink ``[lo, hi]`` keeping ``time(lo) > T_des >= time(hi)``; return ``hi``."""
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if not lo < mid < hi or hi - lo <= 1e-13 * hi:
            break
        if time(mid) > T_des:
            lo = mid
        else:
            hi = mid
    return hi
