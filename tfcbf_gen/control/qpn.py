r"""The per-agent QP with several rows: the task row (softened by ``eps``) and hard rows.

Problem (``runtime/tfcbf_qpn.h`` states it in full)::

    min_{u, eps}  1/2 sum_i q_i (u_i - unom_i)^2 + 1/2 p eps^2
    s.t.          A_0 . u + eps >= c_0,    A_k . u >= c_k  (k = 1..r, hard),
                  lb <= u <= ub,           eps >= 0.

Method: the dual active-set method of Goldfarb and Idnani (1983) on ``z = (u, eps)`` with
``D = diag(q, p)``, in its stable form: factors ``J``, ``R`` with ``J^T G_W^T = [R; 0]``
and ``J J^T = D^-1``, updated by Givens rotations when a constraint joins or leaves the
active set ``W`` (no Gram matrix).  Each iteration takes the most violated constraint
``p``, ``d = J^T g_p``, and steps along ``dz = J_2 d_2``, ``r = R^-1 d_1`` by the full
step (``p`` joins ``W``) or the largest step keeping the multipliers >= 0 (the blocking
one leaves).  Every full step raises the dual objective strictly, so no active set
recurs: at most ``(n + 1) sum_{k <= n} C(N, k)`` iterations for ``n`` variables and ``N``
finite constraints (:func:`iteration_cap`; only a rounding-induced cycle could reach it).

Infeasible hard rows (within the box): status ``STATUS_INFEASIBLE`` (2, not an error) and
the solution of the fallback ``min 1/2 sum q_i (u_i - unom_i)^2 + 1/2 p sum s_k^2``,
``A_k u + s_k >= c_k``, ``s >= 0``, in the box (task row dropped); ``eps = max(0, c_0 -
A_0 u)``.

:func:`solve_rows` is the Python twin of ``tfcbf_qpn_solve`` (runtime/tfcbf_qpn.c): Python
floats, the same operations in the same order, so the two agree bit for bit.  No numpy in
the arithmetic (its summation order differs).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .qpn_factor import DEP, _Factor, _Problem
from .qp import (STATUS_ERR_ARG, STATUS_ERR_NONFINITE, STATUS_ERR_NUMERIC, STATUS_MESSAGES,
                 STATUS_OK, QPError, check_weights_box, floats, solve_tiny)

STATUS_INFEASIBLE = 2  # TFCBF_QPN_INFEASIBLE
_INF = math.inf
_INFEASIBLE, _NUMERIC = 1, 2


@dataclass(frozen=True)
class RowsSolution:
    """``u`` (m,), ``eps``, ``lam`` (r + 1,) multipliers of the rows, ``status``, ``iters``."""

    u: np.ndarray
    eps: float
    lam: np.ndarray
    status: int
    iters: int


def iteration_cap(n: int, N: int) -> int:
    """``(n + 1) sum_{k <= n} C(N, k)``, capped at 2^31 - 1 (as ``qpn_cap`` in C)."""
    term, total = 1.0, 1.0
    for k in range(1, min(n, N) + 1):
        term = term * float(N - k + 1) / float(k)
        total = total + term
    total = total * float(n + 1)
    return int(total) if total < 2147483647.0 else 2147483647


def _warm(P: _Problem, F: _Factor, m: int, A, c, q, p, lb, ub, un):
    """Start of the main problem at the one-row optimum (``qpn_warm``): the task row alone
    with the box, solved exactly by :func:`tfcbf_gen.control.qp.solve_tiny`. Its active set (the
    task row if its multiplier is > 0, the bounds where u is clipped with a multiplier > 0,
    from stationarity q_i (u_i - unom_i) = lam a_i + mu_lower - mu_upper) with those
    multipliers is optimal for its subproblem: a valid Goldfarb-Idnani start."""
    try:
        sol = solve_tiny(A[:m], c[0], q, p, lb, ub, un)
    except QPError:  # overflow in the one-row solve: start cold
        return [], []
    u, lam0 = sol.u.tolist(), sol.lam
    W: list[int] = []
    lam: list[float] = []
    if lam0 > 0.0:
        W.append(0)
        lam.append(lam0)
    for i in range(m):
        mu_l = q[i] * (lb[i] - un[i]) - lam0 * A[i]
        mu_u = lam0 * A[i] - q[i] * (ub[i] - un[i])
        if u[i] == lb[i] and mu_l > 0.0:
            W.append(P.ng + i)
            lam.append(mu_l)
        elif u[i] == ub[i] and mu_u > 0.0:
            W.append(P.ng + P.n + i)
            lam.append(mu_u)
    Wk: list[int] = []
    lk: list[float] = []
    for j, x in zip(W, lam):
        d = F.project(j)
        tot, tail = 0.0, 0.0
        for i in range(P.n):
            tot = tot + d[i] * d[i]
            if i >= F.k:
                tail = tail + d[i] * d[i]
        if tail > DEP * tot and F.k < P.n:
            F.add(d)
            Wk.append(j)
            lk.append(x)
    return Wk, lk


def _dense(P: _Problem, iters: list[int], warm=None):
    """(code, z, lamg): code 0, _INFEASIBLE or _NUMERIC; ``warm`` the arguments of
    :func:`_warm` (main problem) or None (cold start at the unconstrained minimum)."""
    n = P.n
    cap = iteration_cap(n, P.ng + 2 * n)
    F = _Factor(P)
    W: list[int] = []
    lam: list[float] = []
    if warm is not None:
        W, lam = _warm(P, F, *warm)
    z = P.primal(W, lam, -1, 0.0)
    p = P.pick(W, z)
    while p >= 0:
        lam_p = 0.0
        while True:
            iters[0] += 1
            if iters[0] > cap:
                return _NUMERIC, z, None
            k = F.k
            d = F.project(p)
            r = F.dual_step(d)
            tot, tail = 0.0, 0.0
            for i in range(n):
                tot = tot + d[i] * d[i]
                if i >= k:
                    tail = tail + d[i] * d[i]
            dependent = not tail > DEP * tot or k == n
            sp, _ = P.dot(p, z)
            sp = sp - P.rhs(p)
            t1 = _INF
            if not dependent:
                t1 = -sp / tail if sp < 0.0 else 0.0
            t2, blk = _INF, -1
            for a in range(k):
                if r[a] > 0.0:
                    x = lam[a] / r[a]
                    if x < t2:
                        t2, blk = x, a
            if blk < 0 and dependent:
                return _INFEASIBLE, z, None
            t = t1 if t1 <= t2 else t2
            for a in range(k):
                lam[a] = lam[a] - t * r[a]
            lam_p = lam_p + t
            if t1 <= t2:  # full step: p joins W
                F.add(d)
                W.append(p)
                lam.append(lam_p)
                z = P.primal(W, lam, -1, lam_p)
                break
            F.drop(blk)  # partial step: the blocking constraint leaves W
            del W[blk]
            del lam[blk]
            z = P.primal(W, lam, p, lam_p)
        p = P.pick(W, z)
    lam = F.polish(W)
    z = P.primal(W, lam, -1, 0.0)
    lamg = [0.0] * P.ng
    for a in range(len(W)):
        if W[a] < P.ng:
            lamg[W[a]] = lam[a]
    for i in range(n):
        z[i] = P.zl[i] if z[i] < P.zl[i] else (P.zu[i] if z[i] > P.zu[i] else z[i])
        if not -_INF < z[i] < _INF:
            return _NUMERIC, z, None
    if not all(-_INF < x < _INF for x in lamg):
        return _NUMERIC, z, None
    return 0, z, lamg


def _setup(m, r, fallback, A, c, q, p, lb, ub, un) -> _Problem:
    n = m + r if fallback else m + 1
    ng = r if fallback else r + 1
    first = 1 if fallback else 0
    G = [0.0] * (ng * n)
    for k in range(ng):
        for i in range(n):
            if i < m:
                G[k * n + i] = A[(k + first) * m + i]
            else:
                G[k * n + i] = 1.0 if (i - m == k if fallback else k == 0) else 0.0
    b = [c[k + first] for k in range(ng)]
    d = [q[i] if i < m else p for i in range(n)]
    zn = [un[i] if i < m else 0.0 for i in range(n)]
    zl = [lb[i] if i < m else 0.0 for i in range(n)]
    zu = [ub[i] if i < m else _INF for i in range(n)]
    return _Problem(n, ng, G, b, d, zn, zl, zu)


def _check(m, r, A, c, q, p, lb, ub, un) -> int:
    fin = (lambda x: -_INF < x < _INF)
    if not all(fin(x) for x in A) or not all(fin(x) for x in c):
        return STATUS_ERR_NONFINITE
    return check_weights_box(m, q, p, lb, ub, un)


def solve_rows(A, c, q, p, lb, ub, unom=None) -> RowsSolution:
    """Exact solution of the multi-row QP; ``A`` is ``(r + 1, m)`` (row 0 the task row),
    ``c`` ``(r + 1,)``.  Raises :class:`QPError` (with the C status) on bad input or
    overflow; infeasible hard rows are a result (``status == STATUS_INFEASIBLE``)."""
    A_arr = np.asarray(A, dtype=float)
    if A_arr.ndim != 2 or A_arr.shape[0] < 1 or A_arr.shape[1] < 1:
        raise QPError(f"A must be (r + 1) x m with m > 0, got shape {A_arr.shape}",
                      STATUS_ERR_ARG)
    rows, m = A_arr.shape
    r = rows - 1
    Av = A_arr.ravel().tolist()
    cv = floats(c, rows, "c")
    qv, lbv, ubv = (floats(x, m, n) for x, n in ((q, "q"), (lb, "lb"), (ub, "ub")))
    unv = [0.0] * m if unom is None else floats(unom, m, "unom")
    pf = float(p)
    st = _check(m, r, Av, cv, qv, pf, lbv, ubv, unv)
    if st != STATUS_OK:
        raise QPError(f"QP input rejected: {STATUS_MESSAGES[st]}", st)
    iters = [0]
    status = STATUS_OK
    code, z, lamg = _dense(_setup(m, r, False, Av, cv, qv, pf, lbv, ubv, unv), iters,
                           (m, Av, cv, qv, pf, lbv, ubv, unv))
    if code == _INFEASIBLE:
        status = STATUS_INFEASIBLE
        code, z, lamg = _dense(_setup(m, r, True, Av, cv, qv, pf, lbv, ubv, unv), iters)
    if code != 0:
        raise QPError(f"QP failed: {STATUS_MESSAGES[STATUS_ERR_NUMERIC]} after {iters[0]} "
                      "iterations", STATUS_ERR_NUMERIC)
    u = z[:m]
    if status == STATUS_OK:
        return _solution(u, z[m], lamg, status, iters[0])
    s = cv[0]
    for i in range(m):
        s = s - Av[i] * u[i]
    return _solution(u, s if s > 0.0 else 0.0, [0.0] + lamg, status, iters[0])


def _solution(u, eps, lam, status, iters) -> RowsSolution:
    ua, la = np.array(u, dtype=float), np.array(lam, dtype=float)
    ua.flags.writeable = False
    la.flags.writeable = False
    return RowsSolution(ua, float(eps), la, status, iters)
