"""The constraint data and the Goldfarb-Idnani factors of :mod:`tfcbf_gen.control.qpn` (Python twin
of the static helpers of runtime/tfcbf_qpn.c: the same operations in the same order).

Constraint ``j`` of a problem with ``n`` variables and ``ng`` general rows ``G z >= b``:
``j < ng`` the general row ``G[j]``; ``ng <= j < ng + n`` the lower bound ``z_i >= zl_i``
(row ``e_i``, ``i = j - ng``); ``ng + n <= j`` the upper bound ``-z_i >= -zu_i``.
"""

from __future__ import annotations

import math

TOL = 1e-13  # TFCBF_QPN_TOL (double build): violation test, relative
DEP = 1e-26  # TFCBF_QPN_DEP: dependence test, |d_2|^2 <= DEP |d|^2
_INF = math.inf


class _Problem:
    """n variables, ng general rows ``G z >= b`` (row-major lists), bounds ``zl <= z <= zu``."""

    __slots__ = ("n", "ng", "G", "b", "d", "zn", "zl", "zu")

    def __init__(self, n, ng, G, b, d, zn, zl, zu):
        self.n, self.ng, self.G, self.b, self.d = n, ng, G, b, d
        self.zn, self.zl, self.zu = zn, zl, zu

    def var(self, j):
        if j < self.ng + self.n:
            return j - self.ng, 1.0
        return j - self.ng - self.n, -1.0

    def rhs(self, j):
        if j < self.ng:
            return self.b[j]
        if j < self.ng + self.n:
            return self.zl[j - self.ng]
        return -self.zu[j - self.ng - self.n]

    def dot(self, j, v):
        s = 0.0
        a = 0.0
        if j < self.ng:
            G, n = self.G, self.n
            for l in range(n):
                s = s + G[j * n + l] * v[l]
                a = a + abs(G[j * n + l] * v[l])
        else:
            i, sign = self.var(j)
            s = sign * v[i]
            a = abs(v[i])
        return s, a

    def axpy(self, j, w, acc):
        if j < self.ng:
            G, n = self.G, self.n
            for l in range(n):
                acc[l] = acc[l] + w * G[j * n + l]
        else:
            i, sign = self.var(j)
            acc[i] = acc[i] + w * sign

    def primal(self, W, lam, p, lam_p):
        acc = [0.0] * self.n
        for a in range(len(W)):
            self.axpy(W[a], lam[a], acc)
        if p >= 0:
            self.axpy(p, lam_p, acc)
        z = [self.zn[l] + acc[l] / self.d[l] for l in range(self.n)]
        for a in range(len(W)):  # an active bound holds exactly
            if W[a] >= self.ng:
                l, sign = self.var(W[a])
                z[l] = self.zl[l] if sign > 0.0 else self.zu[l]
        return z

    def pick(self, W, z):
        worst, best = 0.0, -1
        for j in range(self.ng + 2 * self.n):
            b = self.rhs(j)
            if not -_INF < b < _INF or j in W:
                continue
            s, mag = self.dot(j, z)
            s = s - b
            if s < -TOL * (mag + abs(b)) and s < worst:
                worst, best = s, j
        return best


def _rot(a: float, b: float):
    """Givens rotation (c, s, h) with c a + s b = h, -s a + c b = 0 (h = 0: identity)."""
    h = math.sqrt(a * a + b * b)
    if not h > 0.0:
        return 1.0, 0.0, 0.0
    return a / h, b / h, h


class _Factor:
    """J (n x n) and R (upper triangular, k x k) with J^T G_W^T = [R; 0], J J^T = D^-1
    (Goldfarb-Idnani); row-major lists, R stored n x n."""

    def __init__(self, P: _Problem):
        n = P.n
        self.n, self.P, self.k = n, P, 0
        self.J = [0.0] * (n * n)
        for i in range(n):
            self.J[i * n + i] = 1.0 / math.sqrt(P.d[i])
        self.R = [0.0] * (n * n)

    def project(self, j):
        """J^T g_j."""
        n, J, P = self.n, self.J, self.P
        d = [0.0] * n
        if j < P.ng:
            for c in range(n):
                s = 0.0
                for i in range(n):
                    s = s + J[i * n + c] * P.G[j * n + i]
                d[c] = s
        else:
            i, sign = P.var(j)
            for c in range(n):
                d[c] = sign * J[i * n + c]
        return d

    def dual_step(self, d):
        """r = R^-1 d[:k] (back substitution)."""
        k, n, R = self.k, self.n, self.R
        r = [0.0] * k
        for i in range(k - 1, -1, -1):
            s = d[i]
            for c in range(i + 1, k):
                s = s - R[i * n + c] * r[c]
            r[i] = s / R[i * n + i]
        return r

    def _rotate_columns(self, a, b, c, s):
        n, J = self.n, self.J
        for i in range(n):
            x, y = J[i * n + a], J[i * n + b]
            J[i * n + a] = c * x + s * y
            J[i * n + b] = -s * x + c * y

    def add(self, d):
        """Append the constraint with J^T g = d: rotate d[k+1:] into d[k]."""
        n, k = self.n, self.k
        for j in range(n - 1, k, -1):
            c, s, h = _rot(d[j - 1], d[j])
            if h > 0.0:
                d[j - 1], d[j] = h, 0.0
                self._rotate_columns(j - 1, j, c, s)
        for i in range(k + 1):
            self.R[i * n + k] = d[i]
        self.k = k + 1

    def drop(self, l):
        """Remove active constraint l and restore the triangle of R."""
        n, R = self.n, self.R
        k = self.k
        for c in range(l, k - 1):
            for i in range(k):
                R[i * n + c] = R[i * n + c + 1]
        for i in range(k):
            R[i * n + k - 1] = 0.0
        for j in range(l, k - 1):
            c, s, h = _rot(R[j * n + j], R[(j + 1) * n + j])
            if not h > 0.0:
                continue
            for col in range(j, k - 1):
                x, y = R[j * n + col], R[(j + 1) * n + col]
                R[j * n + col] = c * x + s * y
                R[(j + 1) * n + col] = -s * x + c * y
            R[(j + 1) * n + j] = 0.0
            self._rotate_columns(j, j + 1, c, s)
        self.k = k - 1

    def polish(self, W):
        """The multipliers of the equality-constrained optimum on W from the factors (no
        Gram matrix): ``y = R^-T (b_W - G_W znom)``, ``lam = R^-1 y``."""
        n, k, P, R = self.n, self.k, self.P, self.R
        y = [0.0] * k
        for i in range(k):
            s, _ = P.dot(W[i], P.zn)
            s = P.rhs(W[i]) - s
            for c in range(i):
                s = s - R[c * n + i] * y[c]
            y[i] = s / R[i * n + i]
        return self.dual_step(y)
