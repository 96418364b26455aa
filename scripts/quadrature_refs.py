"""High-precision references for the fixed-time quadrature (tests/test_fixedtime.py,
HARD_CASES): the uniform time to reach a level,

    T(V_t) = integral_{V_t}^{inf} dV / (a1 V^(1+1/mu) + a2 V^(1-1/mu) - a3),

by mpmath's tanh-sinh quadrature at 40 significant digits, for the same double-precision
target ``V_t`` that ``fixedtime_exact.exact_bounds`` uses (``target_factor * V*``, or 0 when
``V* = 0``).  The substitutions are those of the module, independent of its code:
``s = V^(1/mu)`` on ``V <= 1`` (integrand ``mu s^(mu-1) / f(s^mu)``) and ``u = V^(-1/mu)``
on ``V >= 1`` (integrand ``mu u^(-mu-1) / f(u^-mu)``), with the interval split
geometrically towards the target, where the integrand is nearly singular.

    python3 scripts/quadrature_refs.py            # print the table of HARD_CASES
    python3 scripts/quadrature_refs.py --check    # compare with tests/test_fixedtime.py

Needs mpmath (a dependency of the tests: pip install mpmath).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import mpmath as mp

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from tfcbf_gen.design.fixedtime_exact import exact_bounds  # noqa: E402

DIGITS = 40

from test_fixedtime import HARD_CASES  # noqa: E402

# (a1, a2, mu, a3, target_factor or None): the inputs of tests/test_fixedtime.py's cases
CASES = [case[:-1] for case in HARD_CASES]


def reference_T(a1, a2, mu, a3, target) -> mp.mpf:
    """The integral above at DIGITS digits for the (double) target."""
    with mp.workdps(DIGITS + 10):
        a1, a2, mu, a3, vt = (mp.mpf(v) for v in (a1, a2, mu, a3, target))

        def f(V):
            return a1 * V ** (1 + 1 / mu) + a2 * V ** (1 - 1 / mu) - a3

        def geometric(lo, hi):  # points accumulating at lo: lo + (hi - lo) 10^-k
            return [lo] + [lo + (hi - lo) * mp.mpf(10) ** -k for k in range(30, 0, -1)] + [hi]

        total = mp.mpf(0)
        if vt < 1:
            s_lo = vt ** (1 / mu)
            total += mp.quad(lambda s: mu * s ** (mu - 1) / f(s ** mu), geometric(s_lo, 1))
        u_hi = 1 if vt < 1 else vt ** (-1 / mu)
        # u in (0, u_hi]: u = u_hi is the target end when vt >= 1
        pts = geometric(u_hi, 0)[::-1] if vt >= 1 else [0, u_hi]
        total += mp.quad(lambda u: mu * u ** (-mu - 1) / f(u ** -mu), pts)
        return +total


def table() -> list[tuple]:
    rows = []
    for a1, a2, mu, a3, factor in CASES:
        e = exact_bounds(a1, a2, mu, a3, factor) if factor else exact_bounds(a1, a2, mu, a3)
        rows.append((a1, a2, mu, a3, factor, reference_T(a1, a2, mu, a3, e.target)))
    return rows


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--check", action="store_true",
                   help="compare with HARD_CASES of tests/test_fixedtime.py (rel. 1e-15)")
    args = p.parse_args()
    rows = table()
    if not args.check:
        for *case, T in rows:
            print(f"    ({', '.join(repr(c) for c in case)}, {mp.nstr(T, 17)}),")
        return 0
    bad = 0
    for (*case, T), ref in zip(rows, HARD_CASES, strict=True):
        rel = abs(float(T) - ref[-1]) / ref[-1]
        ok = rel <= 1e-15
        bad += not ok
        print(f"{'ok ' if ok else 'BAD'} {case}: mpmath {mp.nstr(T, 20)}, stored {ref[-1]!r}, "
              f"rel {rel:.1e}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
