r"""Fixed-time convergence bounds for the comparison inequality of Lemma 1 (RFxT).

The paper (Lemma 1, eq. (fx)) and its Proposition 1 reduce everything to the scalar
comparison inequality for ``V = max(0, -H)``::

    Vdot <= -a1 V^b1 - a2 V^b2 + a3,     b1 = 1 + 1/mu,  b2 = 1 - 1/mu,  mu > 1,
    a1 = alpha > 0,  a2 = beta > 0,  a3 = delta (any real).

Write ``f(V) = a1 V^b1 + a2 V^b2 - a3``; ``f`` is strictly increasing on ``V >= 0``.
Two families of numbers are computed here.

**The paper's closed forms** (:func:`paper_bounds`), exactly as printed: eq. (T) for the
time bound ``T_k``, eq. (D) for the set ``D_k`` and Proposition 1 / eq. (D3) for
``eps_max`` (so that ``H >= -eps_max`` after ``T_k``).  Some of them are not valid bounds
(docs/method.md §5.1, §5.2); :func:`paper_bounds` documents which, and
:func:`corrected_first_branch`, :func:`equality_branch` and
:func:`corrected_equality_branch` give the repaired versions.

**The exact comparison values** (:func:`exact_bounds`, :func:`time_to_reach`):

* the ultimate bound ``V*``, the unique positive root of ``f(V*) = 0`` (``V* = 0`` when
  ``a3 <= 0``).  ``V(t) -> [0, V*]`` and every level set ``{V <= V_t}``, ``V_t >= V*``, is
  forward invariant;
* the uniform (initial-condition-free) time to reach a target ``V_t > V*``::

      T(V_t) = integral_{V_t}^{inf} dV / f(V)        (finite because b1 > 1).

  Every solution of the inequality started anywhere reaches ``{V <= V_t}`` before
  ``T(V_t)``, and the solution of the equality started from ``V0 -> inf`` needs exactly
  ``T(V_t)``: no smaller uniform bound exists.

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

__all__ = [
    "BRANCH_ABOVE",
    "BRANCH_EQUAL",
    "BRANCH_BELOW",
    "BRANCH_NONPOSITIVE",
    "EQUALITY_RTOL",
    "PaperBounds",
    "BranchBound",
    "ExactBounds",
    "paper_branch",
    "paper_bounds",
    "corrected_first_branch",
    "equality_branch",
    "corrected_equality_branch",
    "ultimate_bound",
    "time_to_reach",
    "exact_bounds",
    "design_gains",
]

BRANCH_ABOVE = "delta>2sqrt(ab)"
BRANCH_EQUAL = "delta=2sqrt(ab)"
BRANCH_BELOW = "delta<2sqrt(ab)"
BRANCH_NONPOSITIVE = "delta<=0"

#: relative tolerance of the test ``delta == 2 sqrt(alpha beta)``
EQUALITY_RTOL = 1e-12

_QUAD_EPSREL = 1e-12
_QUAD_LIMIT = 500


# --------------------------------------------------------------------------- results


@dataclass(frozen=True)
class PaperBounds:
    """The paper's closed forms, evaluated exactly as printed.

    Fields:
        branch: one of ``"delta>2sqrt(ab)"``, ``"delta=2sqrt(ab)"``, ``"delta<2sqrt(ab)"``,
            ``"delta<=0"`` (the case distinction of eq. (T), (D), (D3)).
        eps_max: Proposition 1 / eq. (D3): ``H >= -eps_max`` is claimed after ``T``
            (``D_k = {V <= eps_max}``, eq. (D)); ``0`` in the ``delta<=0`` case.
        T: eq. (T) as printed (see :func:`paper_bounds` for which branches are valid).
        k: the constant ``k_k > 1`` (used by the equality branch only).
        k1, k2: ``k_{1k}``, ``k_{2k}`` of the third branch, else ``None``.
        b, c: ``b_k <= c_k``, the positive roots of ``a1 s^2 - a3 s + a2`` as the Lemma
            states them (first and equality branch), else ``None``.
    """

    branch: str
    eps_max: float
    T: float
    k: float
    k1: float | None = None
    k2: float | None = None
    b: float | None = None
    c: float | None = None


@dataclass(frozen=True)
class BranchBound:
    """A time bound ``T`` to reach ``D = {V <= D_bound}``; ``s_target = D_bound^(1/mu)``."""

    T: float
    D_bound: float
    s_target: float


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


# --------------------------------------------------------------------------- validation


def _finite(name: str, value: float) -> float:
    if isinstance(value, bool):
        raise ValueError(f"{name} must be a real number, got {value!r}")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number, got {value!r}") from None
    if not math.isfinite(x):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return x


def _gains(alpha: float, beta: float, mu: float, a3: float) -> tuple[float, ...]:
    alpha, beta = _finite("alpha", alpha), _finite("beta", beta)
    mu, a3 = _finite("mu", mu), _finite("delta (a3)", a3)
    if not mu > 1.0:
        raise ValueError(f"mu must be > 1 (b2 = 1 - 1/mu must be in (0, 1)), got {mu!r}")
    if not alpha > 0.0:
        raise ValueError(f"alpha (a1) must be > 0, got {alpha!r}")
    if not beta > 0.0:
        raise ValueError(f"beta (a2) must be > 0, got {beta!r}")
    return alpha, beta, mu, a3


def _k(k: float) -> float:
    k = _finite("k", k)
    if not k > 1.0:
        raise ValueError(f"k (the paper's k_k) must be > 1, got {k!r}")
    return k


# --------------------------------------------------------------------------- paper


def paper_branch(alpha: float, beta: float, mu: float, delta: float) -> str:
    """The case of eq. (T)/(D)/(D3) that applies; equality up to ``EQUALITY_RTOL``."""
    alpha, beta, _, delta = _gains(alpha, beta, mu, delta)
    two_sqrt = 2.0 * math.sqrt(alpha * beta)
    if delta <= 0.0:
        return BRANCH_NONPOSITIVE
    if abs(delta - two_sqrt) <= EQUALITY_RTOL * two_sqrt:
        return BRANCH_EQUAL
    return BRANCH_ABOVE if delta > two_sqrt else BRANCH_BELOW


def _positive_roots(a1: float, a2: float, a3: float) -> tuple[float, float]:
    """Roots ``r1 <= r2`` of ``a1 s^2 - a3 s + a2`` (``a3 >= 2 sqrt(a1 a2)``), stably."""
    disc = math.sqrt(max(a3 * a3 - 4.0 * a1 * a2, 0.0))
    r2 = (a3 + disc) / (2.0 * a1)
    return a2 / (a1 * r2), r2


def paper_bounds(
    alpha: float, beta: float, mu: float, delta: float, k: float = 1.1
) -> PaperBounds:
    r"""Eq. (T), eq. (D)/(D3) and Proposition 1's ``eps_max``, exactly as printed.

    With ``a1 = alpha``, ``a2 = beta``, ``a3 = delta``::

        a3 > 2 sqrt(a1 a2):  T = mu/(a1 (c - b)) ln(|1 + c| / |1 + b|),
                             eps_max = ((a3 + sqrt(a3^2 - 4 a1 a2)) / (2 a1))^mu = c^mu
        a3 = 2 sqrt(a1 a2):  T = mu / (sqrt(a1 a2) (k - 1)),  eps_max = k^mu (a2/a1)^(mu/2)
        0 <= a3 < 2 sqrt(a1 a2):
                             T = mu/(a1 k1) (pi/2 - atan k2),  eps_max = a3/(2 sqrt(a1 a2)),
                             k1 = sqrt((4 a1 a2 - a3^2)/(4 a1^2)),
                             k2 = -a3 / sqrt(4 a1 a2 - a3^2)
        a3 <= 0:             T = mu pi / (2 sqrt(a1 a2)),  eps_max = 0

    ``b <= c`` are the *positive* roots of ``a1 s^2 - a3 s + a2``, as the Lemma states.

    Validity (docs/method.md §5.1/§5.2, checked numerically in ``tests/test_fixedtime.py``):

    * first branch: **not a valid bound.**  With positive roots, ``T`` is the time of the
      sign-flipped system ``Vdot = -a1 V^b1 - a2 V^b2 - a3 V`` down to ``V = 1``; e.g.
      ``mu=4, a1=a2=0.4, a3=0.9713`` gives 4.671 s while the comparison system needs 4.900 s
      to reach ``D``.  With the negative roots (the proof's convention) ``T < 0``.
      Moreover ``V* <= c^mu`` only holds when ``c >= 1``; for ``c < 1`` the printed ``D`` is
      never reached.  Use :func:`corrected_first_branch`.
    * equality branch: valid if ``k sqrt(a2/a1) >= 1`` (always for ``a1 = a2``); otherwise
      ``D`` may lie below ``V*``.  See :func:`corrected_equality_branch`.
    * third branch: the proof linearises ``a3 <= a3 V``, valid for ``V >= 1`` only; ``T`` is
      ``integral_0^inf dV/(a1 V^b1 + a2 V^b2 - a3 V)``, a valid bound on the time to reach
      ``{V <= 1}``, **not** to reach ``D = {V <= eps_max}`` (``eps_max < 1``): with unequal
      gains ``D`` can be reached later than ``T`` or only asymptotically (its boundary is
      ``V*`` when ``a3/(2 sqrt(a1 a2)) = (a2/a1)^(mu/2)``, the AM-GM equality case).
      With ``a1 = a2`` no violation was found, but the ratio (true time to ``D``)/``T``
      tends to 1 as ``a3 -> 0`` (empirical).  ``eps_max >= V*`` always holds (AM-GM).
    * ``a3 <= 0``: valid; exact (the time from ``V = inf`` to ``0``) for ``a3 = 0``.
    """
    alpha, beta, mu, delta = _gains(alpha, beta, mu, delta)
    k = _k(k)
    branch = paper_branch(alpha, beta, mu, delta)
    sqrt_ab = math.sqrt(alpha * beta)
    if branch == BRANCH_NONPOSITIVE:
        return PaperBounds(branch, 0.0, mu * math.pi / (2.0 * sqrt_ab), k)
    if branch == BRANCH_BELOW:
        gap = 4.0 * alpha * beta - delta * delta
        k1 = math.sqrt(gap / (4.0 * alpha * alpha))
        k2 = -delta / math.sqrt(gap)
        T = mu / (alpha * k1) * (math.pi / 2.0 - math.atan(k2))
        return PaperBounds(branch, delta / (2.0 * sqrt_ab), T, k, k1=k1, k2=k2)
    if branch == BRANCH_EQUAL:
        root = math.sqrt(beta / alpha)
        eps_max = k**mu * (beta / alpha) ** (mu / 2.0)
        return PaperBounds(branch, eps_max, mu / (sqrt_ab * (k - 1.0)), k, b=root, c=root)
    b, c = _positive_roots(alpha, beta, delta)
    T = mu / (alpha * (c - b)) * math.log(abs(1.0 + c) / abs(1.0 + b))
    return PaperBounds(branch, c**mu, T, k, b=b, c=c)


def corrected_first_branch(
    alpha: float, beta: float, mu: float, delta: float, k: float = 1.1
) -> BranchBound:
    r"""Valid replacement of the first branch of eq. (T) (docs/method.md §5.2 item 1).

    For ``a3 > 2 sqrt(a1 a2)`` let ``r1 < r2`` be the positive roots of
    ``a1 s^2 - a3 s + a2`` and ``s1 = max(1, k r2)``, ``k > 1``.  For ``V >= 1``,
    ``a3 <= a3 V``; with ``V = s^mu`` the linearised system needs
    ``integral_{s1}^{inf} mu ds / (a1 (s - r1)(s - r2))``, hence::

        T <= mu / (a1 (r2 - r1)) ln((s1 - r1) / (s1 - r2)),    D = {V <= s1^mu}.

    ``k -> 1`` sends ``T -> inf`` (``r2^mu`` itself takes infinite time).  The bound is
    valid but loose: it is the exact time of the linearised system, not of the original.
    """
    alpha, beta, mu, delta = _gains(alpha, beta, mu, delta)
    k = _k(k)
    if paper_branch(alpha, beta, mu, delta) != BRANCH_ABOVE:
        raise ValueError(
            "corrected_first_branch needs delta > 2 sqrt(alpha beta) "
            f"(got delta={delta!r}, 2 sqrt(alpha beta)={2.0 * math.sqrt(alpha * beta)!r})"
        )
    r1, r2 = _positive_roots(alpha, beta, delta)
    s1 = max(1.0, k * r2)
    T = mu / (alpha * (r2 - r1)) * math.log((s1 - r1) / (s1 - r2))
    return BranchBound(T, s1**mu, s1)


def equality_branch(alpha: float, beta: float, mu: float, k: float = 1.1) -> BranchBound:
    r"""Second branch of eq. (T)/(D) as printed (``a3 = 2 sqrt(a1 a2)``)::

        T = mu / (sqrt(a1 a2) (k - 1)),    D = {V <= k^mu (a2/a1)^(mu/2)}.

    This is the linearised bound ``integral_{k c}^{inf} mu ds / (a1 (s - c)^2)`` with the
    double root ``c = sqrt(a2/a1)``; the linearisation needs ``k c >= 1``.  If ``k c < 1``
    the printed ``D`` can lie below ``V*`` (never reached), use
    :func:`corrected_equality_branch`.
    """
    alpha, beta, mu, _ = _gains(alpha, beta, mu, 0.0)
    k = _k(k)
    c = math.sqrt(beta / alpha)
    return BranchBound(mu / (math.sqrt(alpha * beta) * (k - 1.0)), (k * c) ** mu, k * c)


def corrected_equality_branch(alpha: float, beta: float, mu: float, k: float = 1.1) -> BranchBound:
    r"""Valid equality-branch bound: ``s1 = max(1, k c)``, ``c = sqrt(a2/a1)``::

        T = mu / (a1 (s1 - c)),    D = {V <= s1^mu}.

    Equal to :func:`equality_branch` when ``k c >= 1``.
    """
    alpha, beta, mu, _ = _gains(alpha, beta, mu, 0.0)
    k = _k(k)
    c = math.sqrt(beta / alpha)
    s1 = max(1.0, k * c)
    return BranchBound(mu / (alpha * (s1 - c)), s1**mu, s1)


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


def rho(r: float, alpha: float, beta: float, g1: float, g2: float) -> float:
    """The fixed-time term of eq. (rho), with sgn(0) = 0; +-inf where C's pow overflows
    (Python's math.pow raises instead)."""
    try:
        if r > 0.0:
            return alpha * math.pow(r, g1) + beta * math.pow(r, g2)
        if r < 0.0:
            s = -r
            return -(alpha * math.pow(s, g1) + beta * math.pow(s, g2))
    except OverflowError:
        return math.inf if r > 0.0 else -math.inf
    return 0.0
