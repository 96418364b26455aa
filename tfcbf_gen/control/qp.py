r"""The per-agent QP of a TFCBF controller: the problem, its KKT conditions, the exact solver.

Problem (docs/method.md §6.2; docs/method.md §6). The paper's QP (Sharifi &
Dimarogonas, Section III, subsection "QP based formulation") is ``min 1/2 z^T z``
over ``z = (u_k, eps_k)`` subject to the fixed-time CBF constraint, i.e.
``q_i = 1``, ``p = 1``, no input bounds. The tool generalises it to diagonal
input weights, a slack weight ``p`` (the spec's ``slack_weight``, which must be
large, docs/method.md §6.3), a nominal input and a box::

    min_{u, eps}  1/2 sum_i q_i (u_i - unom_i)^2 + 1/2 p eps^2
    s.t.          a . u + eps >= c,   lb_i <= u_i <= ub_i,   eps >= 0

with ``a = dH/dx_k g_k`` and ``c = delta - rho(H) - dH/dt - dH/dx_k f_k``;
``q_i > 0``, ``p > 0``, ``lb_i <= ub_i`` (either may be infinite), ``unom``
finite (default 0). It is always feasible (``eps`` large) and strictly convex.

KKT conditions. With ``lam >= 0`` the multiplier of ``a . u + eps >= c``::

    u_i(lam) = clip(unom_i + lam a_i / q_i, lb_i, ub_i),   eps(lam) = lam / p,
    lam >= 0,   phi(lam) >= c,   lam (phi(lam) - c) = 0,
    phi(lam) = a . u(lam) + lam / p.

(``eps >= 0`` is never active: ``eps = lam / p >= 0``.) Each ``a_i u_i(lam)`` is
continuous and non-decreasing, because ``u_i`` moves in the direction of
``a_i`` until it is clipped, and ``lam / p`` is strictly increasing; so ``phi`` is
continuous, piecewise affine and strictly increasing. Therefore

* if ``phi(0) = a . clip(unom, lb, ub) >= c``: ``lam = 0``, ``u = clip(unom)``,
  ``eps = 0``;
* else ``lam`` is the unique root of ``phi(lam) = c`` in ``(0, inf)``.

Algorithm (:func:`solve_tiny`, and ``tfcbf_qp_solve`` in
``runtime/tfcbf_qp.c``). Component ``i`` with ``a_i != 0`` is free for
``lam in [t_in_i, t_out_i]``: ``unom_i + lam a_i/q_i`` enters the box at
``t_in_i`` (0 when ``unom_i`` is inside) and leaves it at ``t_out_i`` (``inf``
when the bound in the direction of ``a_i`` is infinite). The finite
breakpoints ``> 0`` (at most ``2m``) are sorted (insertion sort). On each segment
``[lo, hi]`` between consecutive distinct breakpoints
``phi(lam) = base + slope * lam`` with ``slope = 1/p + sum_{free} a_i^2/q_i`` and
``base = sum_{free} a_i unom_i + sum_{clipped} a_i u_i``, recomputed on each
segment. The first segment with ``phi(hi) >= c`` (the last has ``hi = inf``)
holds the root ``lam = (c - base) / slope``, clamped to ``[lo, hi]``. Without
bounds and ``unom = 0`` this is ``lam = max(0, c) / (sum a_i^2/q_i + 1/p)``;
``a = 0`` gives ``lam = c p``. The result is exact up to rounding.

Bit-for-bit parity. :func:`solve_tiny` uses Python floats and the same
floating-point operations in the same order as the C (double build), so the two
agree bitwise; change them together. Error codes are those of
``runtime/tfcbf_types.h`` (``STATUS_*`` here, read by :mod:`tfcbf_gen.synthesis.status`); bad input raises :class:`QPError`
carrying the code the C function returns.

Extension. A second halfspace (e.g. an inter-agent collision CBF) breaks the
single-multiplier structure this solver relies on. For that case
use CasADi's ``qrqp`` conic solver (code-generates to self-contained C) or
OSQP/DAQP embedded. Behind :func:`~tfcbf_gen.control.qp_reference.make_qp` they
would all keep the same ``solve`` interface, with ``a``/``c`` becoming a matrix and a
vector; this module holds the QP and nothing else.

The OSQP reference back end, :func:`~tfcbf_gen.control.qp_reference.make_qp` and the KKT
check of a solution are in :mod:`tfcbf_gen.control.qp_reference`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..errors import TfcbfError
from ..synthesis.status import MESSAGES, Status, check_weights_box
from ..synthesis.status import finite as _isfinite

__all__ = [
    "QPSolution",
    "QPError",
    "solve_tiny",
    "TinyQP",
    "STATUS_OK",
    "STATUS_INACTIVE",
    "STATUS_ERR_ARG",
    "STATUS_ERR_NONFINITE",
    "STATUS_ERR_WEIGHT",
    "STATUS_ERR_BOUNDS",
    "STATUS_ERR_NUMERIC",
    "STATUS_ERR_EVAL",
    "STATUS_ERR_OVERFLOW",
    "STATUS_ERR_TIME",
    "STATUS_MESSAGES",
]

# The runtime's status codes (tfcbf_gen.synthesis.status reads them from tfcbf_types.h).
STATUS_OK = Status.OK
STATUS_INACTIVE = Status.INACTIVE
STATUS_ERR_ARG = Status.ERR_ARG
STATUS_ERR_NONFINITE = Status.ERR_NONFINITE
STATUS_ERR_WEIGHT = Status.ERR_WEIGHT
STATUS_ERR_BOUNDS = Status.ERR_BOUNDS
STATUS_ERR_NUMERIC = Status.ERR_NUMERIC
STATUS_ERR_EVAL = Status.ERR_EVAL
STATUS_MESSAGES = MESSAGES
STATUS_ERR_OVERFLOW = Status.ERR_OVERFLOW
STATUS_ERR_TIME = Status.ERR_TIME
QP_TOL = 1e-9  # TFCBF_QP_TOL of the double build

_INF = math.inf


class QPError(TfcbfError):
    """The QP could not be solved: bad input, overflow, or a solver failure.

    ``status`` is the runtime status code (``STATUS_*``) or, for OSQP
    failures, ``None`` with the OSQP status in the message.
    """

    def __init__(self, message: str, status: int | None = None):
        super().__init__(message)
        self.status = status


@dataclass(frozen=True)
class QPSolution:
    """Optimal ``u`` (shape ``(m,)``, read-only), slack ``eps``, multiplier ``lam``
    of ``a . u + eps >= c`` and ``status`` (0 = solved)."""

    u: np.ndarray
    eps: float
    lam: float
    status: int


# ----------------------------------------------------------------------------
# Exact solver. Every helper mirrors the static function of the same name in
# tfcbf_qp.c; keep the operations and their order identical.


def _clip(v: float, lo: float, hi: float) -> float:
    if v < lo:
        v = lo
    if v > hi:
        v = hi
    return v


def _breaks(ai: float, qi: float, lbi: float, ubi: float, ui: float):
    """(t_in, t_out, v_out) of a component with a_i != 0."""
    if ai > 0.0:
        t_in = (lbi - ui) * qi / ai if ui < lbi else 0.0
        t_out = (ubi - ui) * qi / ai if ubi < _INF else _INF
        return t_in, t_out, ubi
    t_in = (ubi - ui) * qi / ai if ui > ubi else 0.0
    t_out = (lbi - ui) * qi / ai if lbi > -_INF else _INF
    return t_in, t_out, lbi


def _free(ai, qi, lbi, ubi, ui, lo, hi):
    """(is_free, value) of a component with a_i != 0 on the segment (lo, hi)."""
    t_in, t_out, v_out = _breaks(ai, qi, lbi, ubi, ui)
    if t_out <= lo:
        return False, v_out
    if t_in >= hi:
        return False, _clip(ui, lbi, ubi)
    return True, ui


def _affine(m, a, q, p, lb, ub, un, lo, hi):
    """(base, slope) of phi on the segment (lo, hi)."""
    b = 0.0
    s = 1.0 / p
    for i in range(m):
        if a[i] == 0.0:
            continue
        free, v = _free(a[i], q[i], lb[i], ub[i], un[i], lo, hi)
        if free:
            b = b + a[i] * v
            s = s + a[i] * a[i] / q[i]
        else:
            b = b + a[i] * v
    return b, s


def _inputs(m, a, q, lb, ub, un, lo, hi, lam):
    u = [0.0] * m
    for i in range(m):
        if a[i] == 0.0:
            u[i] = _clip(un[i], lb[i], ub[i])
            continue
        free, v = _free(a[i], q[i], lb[i], ub[i], un[i], lo, hi)
        u[i] = _clip(un[i] + lam * a[i] / q[i], lb[i], ub[i]) if free else v
    return u


def _breakpoints(m, a, q, lb, ub, un):
    w = []
    for i in range(m):
        if a[i] == 0.0:
            continue
        t_in, t_out, _ = _breaks(a[i], q[i], lb[i], ub[i], un[i])
        if 0.0 < t_in < _INF:
            w.append(t_in)
        if 0.0 < t_out < _INF:
            w.append(t_out)
    for i in range(1, len(w)):  # insertion sort, ascending
        x = w[i]
        j = i - 1
        while j >= 0 and w[j] > x:
            w[j + 1] = w[j]
            j -= 1
        w[j + 1] = x
    return w


def _check(m, a, c, q, p, lb, ub, un) -> int:
    if not _isfinite(c):
        return STATUS_ERR_NONFINITE
    for i in range(m):
        if not _isfinite(a[i]):
            return STATUS_ERR_NONFINITE
    return check_weights_box(m, q, p, lb, ub, un)


def _verify(m, a, c, un, u, eps) -> int:
    """``tfcbf_qp_verify``: the answer meets ``a.u + eps >= c`` up to rounding
    (``g >= -QP_TOL * scale``, ``scale = |c| + eps + sum |a_i| (|u_i| + |unom_i|)``), or the
    status is STATUS_ERR_OVERFLOW (an intermediate such as 1/p or a_i^2/q_i overflowed)."""
    g = eps - c
    scale = abs(c) + eps
    for i in range(m):
        g = g + a[i] * u[i]
        scale = scale + abs(a[i]) * (abs(u[i]) + abs(un[i]))
    if not (_isfinite(g) and _isfinite(scale)):
        return STATUS_ERR_OVERFLOW
    return STATUS_OK if g >= -(QP_TOL * scale) else STATUS_ERR_OVERFLOW


def _overflow() -> QPError:
    return QPError(f"QP failed: {STATUS_MESSAGES[STATUS_ERR_OVERFLOW]}", STATUS_ERR_OVERFLOW)


def floats(x, m: int, name: str) -> list[float]:
    """x as a list of m Python floats; a scalar is broadcast."""
    arr = np.asarray(x, dtype=float)
    if arr.ndim == 0:
        return [float(arr)] * m
    if arr.shape != (m,):
        raise QPError(f"{name} has shape {arr.shape}, expected ({m},)", STATUS_ERR_ARG)
    return arr.tolist()


def _prepare(a, c, q, p, lb, ub, unom):
    """Validated inputs as Python floats: (m, a, c, q, p, lb, ub, unom)."""
    a_arr = np.asarray(a, dtype=float)
    if a_arr.ndim != 1 or a_arr.shape[0] == 0:
        raise QPError(f"a must be a non-empty vector, got shape {a_arr.shape}", STATUS_ERR_ARG)
    m = a_arr.shape[0]
    av = a_arr.tolist()
    qv = floats(q, m, "q")
    lbv = floats(lb, m, "lb")
    ubv = floats(ub, m, "ub")
    unv = [0.0] * m if unom is None else floats(unom, m, "unom")
    cf, pf = float(c), float(p)
    st = _check(m, av, cf, qv, pf, lbv, ubv, unv)
    if st != STATUS_OK:
        raise QPError(f"QP input rejected: {STATUS_MESSAGES[st]}", st)
    return m, av, cf, qv, pf, lbv, ubv, unv


def solve_tiny(a, c, q, p, lb, ub, unom=None) -> QPSolution:
    """Exact solution of the QP above (Python twin of ``tfcbf_qp_solve``).

    a: (m,) constraint row; c: right-hand side; q: (m,) or scalar input weights
    (> 0); p: slack weight (> 0); lb, ub: (m,) or scalar bounds (may be
    +-inf); unom: (m,) nominal input or None (= 0). Raises :class:`QPError`
    with the C status code on bad input or overflow.
    """
    m, a, c, q, p, lb, ub, un = _prepare(a, c, q, p, lb, ub, unom)
    u = [_clip(un[i], lb[i], ub[i]) for i in range(m)]
    phi0 = 0.0
    for i in range(m):
        phi0 = phi0 + a[i] * u[i]
    if phi0 >= c:  # constraint inactive at the nominal input
        if _verify(m, a, c, un, u, 0.0) != STATUS_OK:
            raise _overflow()
        return _solution(u, 0.0, 0.0, STATUS_OK)
    w = _breakpoints(m, a, q, lb, ub, un)
    lo, hi = 0.0, _INF
    b, s = 0.0, 1.0
    found = False
    for hi in w:  # first segment with phi(hi) >= c
        if hi <= lo:
            continue
        b, s = _affine(m, a, q, p, lb, ub, un, lo, hi)
        if b + s * hi >= c:
            found = True
            break
        lo = hi
    if not found:
        hi = _INF
        b, s = _affine(m, a, q, p, lb, ub, un, lo, hi)
    lam = (c - b) / s
    if lam < lo:
        lam = lo
    if lam > hi:
        lam = hi
    u = _inputs(m, a, q, lb, ub, un, lo, hi, lam)
    eps = lam / p
    if not (_isfinite(lam) and _isfinite(eps) and all(_isfinite(x) for x in u)):
        raise QPError(f"QP failed: {STATUS_MESSAGES[STATUS_ERR_NUMERIC]}", STATUS_ERR_NUMERIC)
    if _verify(m, a, c, un, u, eps) != STATUS_OK:
        raise _overflow()
    return _solution(u, eps, lam, STATUS_OK)


def _solution(u: Sequence[float], eps: float, lam: float, status: int) -> QPSolution:
    arr = np.array(u, dtype=float)
    arr.flags.writeable = False
    return QPSolution(u=arr, eps=float(eps), lam=float(lam), status=status)


class TinyQP:
    """:func:`solve_tiny` behind the back-end interface of
    :func:`~tfcbf_gen.control.qp_reference.make_qp`."""

    kind = "tiny"

    def __init__(self, m: int):
        if m <= 0:
            raise QPError(f"m must be positive, got {m}", STATUS_ERR_ARG)
        self.m = m

    def solve(self, a, c, q, p, lb, ub, unom=None) -> QPSolution:
        if np.shape(a) != (self.m,):
            raise QPError(f"a has shape {np.shape(a)}, expected ({self.m},)", STATUS_ERR_ARG)
        return solve_tiny(a, c, q, p, lb, ub, unom)
