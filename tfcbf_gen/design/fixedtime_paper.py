r"""The paper's closed forms for the fixed-time comparison inequality of Lemma 1 (RFxT),
their errata, and the fixed-time term ``rho`` of eq. (rho).

The paper (Lemma 1, eq. (fx)) and its Proposition 1 reduce everything to the scalar
comparison inequality for ``V = max(0, -H)``::

    Vdot <= -a1 V^b1 - a2 V^b2 + a3,     b1 = 1 + 1/mu,  b2 = 1 - 1/mu,  mu > 1,
    a1 = alpha > 0,  a2 = beta > 0,  a3 = delta (any real).

Write ``f(V) = a1 V^b1 + a2 V^b2 - a3``; ``f`` is strictly increasing on ``V >= 0``.

**The paper's closed forms** (:func:`paper_bounds`), exactly as printed: eq. (T) for the
time bound ``T_k``, eq. (D) for the set ``D_k`` and Proposition 1 / eq. (D3) for
``eps_max`` (so that ``H >= -eps_max`` after ``T_k``).  Some of them are not valid bounds
(docs/method.md §5.1, §5.2); :func:`paper_bounds` documents which, and
:func:`corrected_first_branch`, :func:`equality_branch` and
:func:`corrected_equality_branch` give the repaired versions.

The exact comparison values (the ultimate bound ``V*``, the uniform time ``T(V_t)``) and
the gain design built on them are in :mod:`tfcbf_gen.design.fixedtime_exact`, which shares
the argument checks defined here.

:func:`rho` is the fixed-time term of eq. (rho),
``rho(r) = alpha sgn(r) |r|^g1 + beta sgn(r) |r|^g2``, as the controller row and the
analyses evaluate it.

All bounds are pure functions of floats; invalid arguments raise :class:`ValueError`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = [
    "BRANCH_ABOVE",
    "BRANCH_EQUAL",
    "BRANCH_BELOW",
    "BRANCH_NONPOSITIVE",
    "EQUALITY_RTOL",
    "PaperBounds",
    "BranchBound",
    "paper_branch",
    "paper_bounds",
    "corrected_first_branch",
    "equality_branch",
    "corrected_equality_branch",
]

BRANCH_ABOVE = "delta>2sqrt(ab)"
BRANCH_EQUAL = "delta=2sqrt(ab)"
BRANCH_BELOW = "delta<2sqrt(ab)"
BRANCH_NONPOSITIVE = "delta<=0"

#: relative tolerance of the test ``delta == 2 sqrt(alpha beta)``
EQUALITY_RTOL = 1e-12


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


# --------------------------------------------------------------------------- rho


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
