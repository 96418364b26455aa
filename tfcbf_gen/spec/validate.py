"""Typed readers for values of a parsed TOML table: each checks one value and raises a
:class:`~tfcbf_gen.errors.SpecError` naming its TOML path when it is not what is expected."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, replace
from typing import Any

from ..errors import Location, SpecError
from ..lang.syntax import RESERVED

IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]{0,31}")
C_KEYWORDS = frozenset("""auto break case char const continue default do double else enum
    extern float for goto if inline int long register restrict return short signed sizeof
    static struct switch typedef union unsigned void volatile while _Bool _Complex
    _Imaginary bool true false NULL main""".split())


def type_name(v: Any) -> str:
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string",
            list: "a list", dict: "a table"}.get(type(v), type(v).__name__)


def number(v: Any, where: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise SpecError(where, f"expected a number, got {type_name(v)}")
    try:
        x = float(v)
    except OverflowError:  # a TOML integer beyond double's range
        raise SpecError(where, f"expected a finite number, got an integer of {len(str(abs(v)))} "
                               "digits") from None
    if not math.isfinite(x):
        raise SpecError(where, f"expected a finite number, got {v}")
    return x


def positive(v: Any, where: str, strict: bool = True) -> float:
    x = number(v, where)
    if (x <= 0) if strict else (x < 0):
        raise SpecError(where, f"must be {'> 0' if strict else '>= 0'}, got {x!r}")
    return x


def numbers(v: Any, where: str, length: int | None = None) -> tuple[float, ...]:
    if not isinstance(v, list):
        raise SpecError(where, f"expected a list of numbers, got {type_name(v)}")
    out = tuple(number(x, f"{where}[{i}]") for i, x in enumerate(v))
    if length is not None and len(out) != length:
        raise SpecError(where, f"expected {length} numbers, got {len(out)}")
    return out


def string(v: Any, where: str) -> str:
    if not isinstance(v, str):
        raise SpecError(where, f"expected a string, got {type_name(v)}")
    return v


def choice(v: Any, where: str, options: tuple[str, ...]) -> str:
    s = string(v, where)
    if s not in options:
        raise SpecError(where, f"expected one of {', '.join(repr(o) for o in options)}, got {s!r}")
    return s


def table(v: Any, where: str) -> dict:
    if not isinstance(v, dict):
        raise SpecError(where, f"expected a table, got {type_name(v)}")
    return v


def check_keys(table: dict, where: str, allowed) -> None:
    for key in table:
        if key not in allowed:
            near = ", ".join(sorted(allowed))
            raise SpecError(f"{where}.{key}" if where else key,
                            f"unknown key '{key}' (allowed here: {near})")


def identifier(v: Any, where: str, what: str) -> str:
    s = string(v, where)
    if not IDENT.fullmatch(s):
        raise SpecError(where, f"{what} {s!r} must be a C identifier: a letter or '_', then "
                               "letters, digits or '_', at most 32 characters")
    if s in RESERVED or s in C_KEYWORDS:
        raise SpecError(where, f"{what} {s!r} is a reserved word")
    return s


# --------------------------------------------------------------------------- ranges

#: the smallest magnitude of a nonzero number in a spec: float's smallest normal number
#: (FLT_MIN, 2^-126 = 1.18e-38).  The generated C holds every number a spec gives as a
#: literal of both real types; float, the firmware build's, holds nothing nonzero below it
#: at full precision (and a literal that it rounds to 0 breaks -Werror), so a smaller
#: nonzero number is refused: write 0.
FLOAT_MIN = 2.0 ** -126
MAX_MAGNITUDE = 1e9  # |x0|, |domain|, finite |u_min|, |u_max|, constants, formula numbers
TIME_MIN = 1e-6  # s: the shortest period; a nonzero time (interval end, t*) is at least this


def fmt(v: float) -> str:
    """``v`` as the documentation writes it: ``0``, ``100``, ``0.5``, ``1e6``, ``1e-6``."""
    if v == FLOAT_MIN:
        return "2^-126"
    if v == int(v) and abs(v) < 1000:
        return str(int(v))
    if 1e-2 <= abs(v) < 1000 and len(repr(v)) <= 8:
        return repr(v)
    m, e = f"{v:.15e}".split("e")
    m = m.rstrip("0").rstrip(".")
    return f"{m}e{int(e)}"


@dataclass(frozen=True)
class Range:
    """The accepted values of one spec number: ``lo <= x <= hi`` (``<`` at an open end),
    and ``x == 0`` or ``|x| >= nonzero_min`` (FLOAT_MIN unless a key needs more, times).
    ``integer``: a whole number (TOML integer).  One table, :data:`RANGES`, enforces
    (:func:`in_range`) and documents (:meth:`text`; docs/spec.md and README, "Parameter
    limits", quote it, tests/test_docs.py checks that they do) every range."""

    lo: float
    hi: float
    lo_open: bool = False
    hi_open: bool = False
    nonzero_min: float = FLOAT_MIN
    integer: bool = False

    def __iter__(self):  # lo, hi = RANGES[key]
        return iter((self.lo, self.hi))

    def __contains__(self, x: float) -> bool:
        if (x <= self.lo) if self.lo_open else (x < self.lo):
            return False
        if (x >= self.hi) if self.hi_open else (x > self.hi):
            return False
        return x == 0 or abs(x) >= (1 if self.integer else self.nonzero_min)

    def interval(self) -> str:
        """``[1e-6, 1e7]``, ``(0, 1e6]``, ``2 to 10,000`` (integers)."""
        if self.integer:
            hi = "2^63 - 1" if self.hi == 2**63 - 1 else f"{int(self.hi):,}"
            return f"{int(self.lo):,} to {hi}"
        return (f"{'(' if self.lo_open else '['}{fmt(self.lo)}, {fmt(self.hi)}"
                f"{')' if self.hi_open else ']'}")

    def text(self, name: str = "x") -> str:
        """The range as docs/spec.md and the README write it: ``1e-6 <= x <= 1e7``,
        ``x = 0 or 1e-6 <= x <= 1e7`` (a time), ``|x| <= 1e9``, ``2 to 10,000``."""
        if self.integer:
            return self.interval()
        if self.lo == -self.hi and not (self.lo_open or self.hi_open):
            return f"|{name}| <= {fmt(self.hi)}"
        lo = f"{fmt(self.lo)} {'<' if self.lo_open else '<='} "
        hi = f" {'<' if self.hi_open else '<='} {fmt(self.hi)}"
        if self.nonzero_min > FLOAT_MIN and self.lo == 0:
            return f"{name} = 0 or {fmt(self.nonzero_min)} <= {name}{hi}"
        return f"{lo}{name}{hi}"


# Accepted ranges of every number a spec gives (README "Parameter limits", docs/spec.md),
# by key (a [defaults] key holds per agent too).  They keep every intermediate of the
# barrier (gamma_0 = fraction r_j, rho(H) ~ |H|^(1 + 1/mu), the decay l ~ 1/t*) and of the
# QP (1/p, a_i^2/q_i, c p) many orders of magnitude inside double precision for barrier
# values up to the sup-h limit (1e9, synthesis.prepare.SUP_H_LIMIT), and every literal of
# the generated C inside float's range, so that every spec that passes `check` also
# simulates and generates (tests/test_hardening_names_numbers.py tries their edges).
RANGES = {
    # [time], seconds; a task interval's ends and eventually_time are "time"
    "horizon": Range(TIME_MIN, 1e7), "dt": Range(TIME_MIN, 1e7),
    "time": Range(0.0, 1e7, nonzero_min=TIME_MIN),
    # a plain number: [constants], a number in a formula, custom params, x0, the analysis
    # domain, u_min/u_max (finite), an obstacle centre
    "number": Range(-MAX_MAGNITUDE, MAX_MAGNITUDE),
    # [defaults]
    "alpha": Range(0.0, 1e6, lo_open=True), "beta": Range(0.0, 1e6, lo_open=True),
    # mu: below 1.2 the exponent 1 - 1/mu < 1/6 and the design's ultimate bound (about
    # (delta/gain)^(mu/(mu-1))) leaves double precision for small delta; above 100 both
    # exponents are within 1 % of 1 and the paper's c^mu overflows
    "mu": Range(1.2, 100.0), "eta": Range(1e-3, 1e6), "c_tilde": Range(0.0, 1e6),
    "delta": Range(0.0, 1e9), "slack_weight": Range(1e-6, 1e12),
    "input_weight": Range(1e-6, 1e6), "sampled_step": Range(0.0, 1.0, lo_open=True),
    # [barrier]
    "gamma_inf_fraction": Range(0.0, 1.0, lo_open=True, hi_open=True),
    "gamma0_fraction": Range(-1e3, 1.0, hi_open=True), "lindemann_margin": Range(0.0, 1e6),
    "decay_factor": Range(1.0, 1e3), "r_des": Range(0.0, 1e6), "smoothing": Range(1e-12, 1.0),
    "eventually_time": Range(0.0, 1e7, nonzero_min=TIME_MIN),
    # [analysis]: k and target_factor > 1 (target_factor V* must exceed V* in double)
    "k": Range(1.0, 1e3, lo_open=True), "target_factor": Range(1.000001, 1e3),
    "samples": Range(2, 1_000_000, integer=True), "seed": Range(0, 2**63 - 1, integer=True),
    "rho_grid": Range(2, 10_000, integer=True),
    # [design]
    "fixed_time": Range(TIME_MIN, 1e7), "residual": Range(0.0, 1e9, lo_open=True),
    # [coupling]
    "gain": Range(0.0, 1e3), "sigma": Range(1e-3, 1e3),
    # [safety] (safety_kappa: per agent)
    "min_distance": Range(0.0, 1e9), "kappa": Range(1e-6, 1e6),
    "safety_kappa": Range(1e-6, 1e6), "radius": Range(0.0, 1e9, lo_open=True),
    # built-in models' params (omnidirectional R, L in m; single_integrator dim; unicycle
    # look-ahead l in m; double_integrator dim 1..3, tau in s, v_max in m/s, kappa_v in 1/s)
    "R": Range(1e-6, 1e6), "L": Range(1e-6, 1e6), "dim": Range(1, 64, integer=True),
    "l": Range(1e-6, 1e6), "tau": Range(1e-6, 1e6), "v_max": Range(1e-6, 1e6),
    "kappa_v": Range(1e-6, 1e6), "di_dim": Range(1, 3, integer=True),
}


def in_range(x: float, key: str, where: str | Location) -> float:
    """``x`` if it lies in RANGES[key], else a SpecError at ``where``."""
    r = RANGES[key]
    if x in r:
        return x
    name = {"number": "a number", "time": "a time"}.get(key, key)
    if x in replace(r, nonzero_min=0.0):  # inside the interval, but nonzero and too small
        if r.nonzero_min > FLOAT_MIN:
            why = f"a nonzero time must be at least {fmt(r.nonzero_min)} s"
        else:
            why = ("a nonzero number must be at least 2^-126 = 1.1755e-38 in magnitude "
                   "(float's smallest normal number: the generated C holds it as a literal "
                   "of the float build too)")
        raise SpecError(where, f"{x!r} is outside the accepted range of {name}: {why}"
                               + ("; write 0" if 0.0 in r else "")
                               + " (README, Parameter limits)")
    if r.lo == -r.hi:
        raise SpecError(where, f"{x!r} exceeds the magnitude {r.hi:g} the tool accepts "
                               "(README, Parameter limits)")
    raise SpecError(where, f"{x!r} is outside the accepted range {r.interval()} of {name} "
                           "(README, Parameter limits)")


def integer(v: Any, key: str, where: str) -> int:
    """A whole number (not a boolean) in RANGES[key]."""
    r = RANGES[key]
    if isinstance(v, bool) or not isinstance(v, int) or v not in r:
        raise SpecError(where, f"expected a whole number from {r.interval()}, got {v!r}")
    return v


def bounded(values: tuple[float, ...], where: str) -> tuple[float, ...]:
    """``values`` if every finite one lies in RANGES["number"] (magnitude at most
    MAX_MAGNITUDE, 0 or at least FLOAT_MIN)."""
    for i, x in enumerate(values):
        if math.isfinite(x):
            in_range(x, "number", f"{where}[{i}]")
    return values
