"""Typed readers for values of a parsed TOML table: each checks one value and raises a
:class:`~tfcbf_gen.errors.SpecError` naming its TOML path when it is not what is expected."""

from __future__ import annotations

import math
import re
from typing import Any

from ..errors import SpecError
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
    if not math.isfinite(v):
        raise SpecError(where, f"expected a finite number, got {v}")
    return float(v)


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


# Accepted ranges of the real parameters (README "Parameter limits").  They keep every
# intermediate of the barrier (gamma_0 = fraction r_j, rho(H) ~ |H|^(1 + 1/mu)) and of the
# QP (1/p, a_i^2/q_i, c p) many orders of magnitude inside double precision for barrier
# values up to the sup-h limit (1e9, synthesis.prepare.SUP_H_LIMIT), so that every spec that passes
# `check` also simulates and generates.
RANGES = {
    "alpha": (0.0, 1e6), "beta": (0.0, 1e6), "eta": (1e-3, 1e6), "c_tilde": (0.0, 1e6),
    "delta": (0.0, 1e9), "slack_weight": (1e-6, 1e12), "input_weight": (1e-6, 1e6),
    "gamma0_fraction": (-1e3, 1.0), "lindemann_margin": (0.0, 1e6), "decay_factor": (1.0, 1e3),
    "r_des": (0.0, 1e6), "smoothing": (1e-12, 1.0), "eventually_time": (0.0, 1e9),
    "gain": (0.0, 1e3), "sigma": (1e-3, 1e3),
}


MAX_MAGNITUDE = 1e9  # |x0|, |domain|, finite |u_min|, |u_max|: keeps h(x0) and H finite


def bounded(values: tuple[float, ...], where: str) -> tuple[float, ...]:
    """``values`` if every finite one has magnitude at most MAX_MAGNITUDE."""
    for i, x in enumerate(values):
        if math.isfinite(x) and abs(x) > MAX_MAGNITUDE:
            raise SpecError(f"{where}[{i}]", f"{x!r} exceeds the magnitude {MAX_MAGNITUDE:g} the "
                                             "tool accepts (README, Parameter limits)")
    return values


def in_range(x: float, key: str, where: str) -> float:
    """``x`` if it lies in RANGES[key] (bounds as the checks before it left them)."""
    lo, hi = RANGES[key]
    if not lo <= x <= hi:
        raise SpecError(where, f"{x!r} is outside the accepted range [{lo:g}, {hi:g}] of "
                               f"{key} (README, Parameter limits)")
    return x
