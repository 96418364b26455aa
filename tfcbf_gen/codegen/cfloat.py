"""Float-clean CasADi C: every real literal and every maths call through the runtime's macros.

CasADi's ``casadi_real`` option only changes a typedef: its generated C still writes real
constants as double literals (``2.``, ``8.0000000000000004e-01``) and calls the double libm
functions (``sqrt(``, ``exp(``, ``fmin(``), so a single-precision build (``-DTFCBF_REAL_FLOAT``)
silently promotes to double in every constant and every transcendental -- on a Cortex-M4F,
whose FPU is single precision, that is software emulation.  CasADi 3.8 has no option that
changes this (its options: casadi_real, casadi_int, infinity, nan, real_min, ...; none for
literals or maths), so :func:`float_clean` rewrites the text it generates:

* every floating literal ``L`` in code becomes ``TFCBF_R(L)`` (``L`` in the double build,
  ``Lf`` in the float build, tfcbf_types.h); a literal below float's range, which the float
  build would round to 0 with a warning that ``-Werror`` makes an error, becomes an exact
  product of literals float holds (:func:`tiny_product`): the same double, and in the float
  build 0, the float nearest to it, without a warning; a literal beyond float's range is an
  error (:class:`FloatCleanError`; a checked spec cannot produce one: spec/validate.RANGES
  and spec/formulas.CONSTANT_LIMIT);
* every call of a libm function ``f(`` in :data:`MATH_MACROS` becomes ``TFCBF_F(`` (``f`` in
  the double build, ``ff`` in the float build);
* a function definition of CasADi's that ignores some of its parameters gets
  ``(void)name;`` statements for them, so the file compiles with ``-Wall -Wextra -Werror``
  (CasADi's signatures are fixed: ``arg, res, iw, w, mem``).

Comments, string literals and preprocessor lines are left alone.  In the double build the
macros expand to exactly the tokens CasADi wrote and a ``(void)x;`` statement generates no
code, so the compiled double objects are identical to those of CasADi's own text (a test
compares the disassembly).  A libm call that has no macro here is an error
(:class:`FloatCleanError`), never a silent double call.
"""

from __future__ import annotations

import math
import re

import numpy as np

from ..errors import TfcbfError

FLT_MAX = float(np.finfo(np.float32).max)  # 3.4028235e38
FLT_MIN = float(np.finfo(np.float32).tiny)  # 2^-126, the smallest normal float

# libm name -> macro of tfcbf_types.h.  Covers the formula functions (norm, sumsq, dot,
# sqrt, exp, log, sin, cos), what CasADi emits for them and for the barrier's own operations
# (casadi_sq, pow for constant powers, fmin/fmax for the gamma schedules, fabs), and the
# other elementary functions CasADi can print, so that a new formula function cannot slip
# through as a double call.
MATH_MACROS = {
    "sqrt": "TFCBF_SQRT", "exp": "TFCBF_EXP", "log": "TFCBF_LOG", "sin": "TFCBF_SIN",
    "cos": "TFCBF_COS", "tan": "TFCBF_TAN", "asin": "TFCBF_ASIN", "acos": "TFCBF_ACOS",
    "atan": "TFCBF_ATAN", "atan2": "TFCBF_ATAN2", "sinh": "TFCBF_SINH",
    "cosh": "TFCBF_COSH", "tanh": "TFCBF_TANH", "pow": "TFCBF_POW", "fabs": "TFCBF_FABS",
    "fmin": "TFCBF_FMIN", "fmax": "TFCBF_FMAX", "floor": "TFCBF_FLOOR",
    "ceil": "TFCBF_CEIL", "fmod": "TFCBF_FMOD", "erf": "TFCBF_ERF", "expm1": "TFCBF_EXPM1",
    "log1p": "TFCBF_LOG1P", "copysign": "TFCBF_COPYSIGN",
}

# Double libm names that must not survive the rewrite (C99 <math.h>).
LIBM_DOUBLE = frozenset(
    ("acos acosh asin asinh atan atan2 atanh cbrt ceil copysign cos cosh erf erfc exp exp2 "
     "expm1 fabs fdim floor fma fmax fmin fmod frexp hypot ldexp lgamma log log10 log1p log2 "
     "logb lrint lround nearbyint pow remainder rint round scalbn sin sinh sqrt tan tanh "
     "tgamma trunc").split())

# Comments, string/char literals and preprocessor lines (left alone), or code.
_SEGMENT = re.compile(r'/\*.*?\*/|//[^\n]*|"(?:\\.|[^"\\\n])*"|\'(?:\\.|[^\'\\\n])*\''
                      r'|^[ \t]*#[^\n]*(?:\\\n[^\n]*)*', re.S | re.M)
_FLOAT = re.compile(r'(?<![\w.])(?:\d+\.\d*(?:[eE][+-]?\d+)?|\.\d+(?:[eE][+-]?\d+)?'
                    r'|\d+[eE][+-]?\d+)(?![\w.])')
_CALL = re.compile(r'(?<![\w.>])([A-Za-z_]\w*)(\s*\()')
# A function definition: return type, name, parameter list, opening brace.
_DEF = re.compile(r'^([A-Za-z_][\w \t\*]*?\b([A-Za-z_]\w*)\s*\(([^()]*)\)\s*)\{', re.M)
_PARAM = re.compile(r'([A-Za-z_]\w*)\s*$')


class FloatCleanError(TfcbfError):
    """CasADi wrote something the float-clean rewrite does not know how to handle."""


def _code(text: str, edit) -> str:
    """Apply ``edit`` to the code between comments, strings and preprocessor lines."""
    out, pos = [], 0
    for m in _SEGMENT.finditer(text):
        out.append(edit(text[pos:m.start()]))
        out.append(m.group(0))
        pos = m.end()
    out.append(edit(text[pos:]))
    return "".join(out)


def float_zero(v: float) -> bool:
    """``v`` is nonzero but float (round to nearest) holds it as 0: |v| <= 2^-150.  A C
    literal of it in the float build is "truncated to zero" (gcc -Woverflow, clang
    -Wliteral-range)."""
    return v != 0.0 and _to_float(v) == 0.0


def float_overflow(v: float) -> bool:
    """``v`` is finite but beyond float's range: its float literal is +-inf ("exceeds the
    range of float")."""
    return math.isfinite(v) and not math.isfinite(_to_float(v))


def _to_float(v: float) -> float:
    """``v`` rounded to float (to nearest, ties to even, as a C compiler reads a literal)."""
    with np.errstate(over="ignore", under="ignore"):
        return float(np.float32(v))


def tiny_product(v: float) -> str:
    """For ``v`` with :func:`float_zero`: ``(TFCBF_R(m)*TFCBF_R(s)*...)``, ``m = v / s^j``
    with ``s = 2^-126`` (float's smallest normal number), every factor a normal float.  In
    double the product is exactly ``v`` (scaling by powers of two is exact, and the compiler
    folds it), in float it is 0: ``fl(m)`` is at most ``2^(126 j - 150)`` (rounding is
    monotone, and that power of two is a float), so every partial product stays at most
    the matching power of two and the last one, at most ``2^-150``, rounds to 0 -- the float
    nearest ``v``, which is what the float build means by it, and no literal underflows."""
    assert float_zero(v), v
    m, j = v, 0
    while abs(m) < 2.0 ** -60:
        m *= 2.0 ** 126
        j += 1
    return "(" + "*".join([f"TFCBF_R({c_real(m)})"] + [f"TFCBF_R({c_real(FLT_MIN)})"] * j) + ")"


def _literal(text: str) -> str:
    v = float(text)
    if float_zero(v):
        return tiny_product(v)
    if float_overflow(v):
        raise FloatCleanError(f"CasADi's C holds the constant {text}, beyond float's range "
                              f"({FLT_MAX:.8g}): the float build cannot hold it")
    return f"TFCBF_R({text})"


def _rewrite(code: str) -> str:
    code = _FLOAT.sub(lambda m: _literal(m.group(0)), code)

    def call(m: re.Match) -> str:
        name = m.group(1)
        if name in MATH_MACROS:
            return MATH_MACROS[name] + m.group(2)
        if name in LIBM_DOUBLE:
            raise FloatCleanError(f"CasADi's C calls {name}(), which has no TFCBF_ macro in "
                                  "tfcbf_gen.codegen.cfloat.MATH_MACROS / tfcbf_types.h")
        return m.group(0)

    return _CALL.sub(call, code)


def _body_end(text: str, start: int) -> int:
    """Index just after the '}' closing the block whose '{' is at ``start``."""
    depth = 0
    for i in range(start, len(text)):
        if text[i] == "{":
            depth += 1
        elif text[i] == "}":
            depth -= 1
            if depth == 0:
                return i + 1
    raise FloatCleanError("unbalanced braces in CasADi's C")


def _void_unused(text: str) -> str:
    """Insert ``(void)p;`` for each parameter a function definition does not use."""
    out, pos = [], 0
    for m in _DEF.finditer(text):
        params = [p.strip() for p in m.group(3).split(",")]
        if params in ([""], ["void"]):
            continue
        names = [_PARAM.search(p).group(1) for p in params]
        brace = m.end() - 1
        end = _body_end(text, brace)
        stripped = _SEGMENT.sub(" ", text[brace + 1:end])
        unused = [n for n in names if not re.search(rf'(?<![\w.>]){n}(?!\w)', stripped)]
        if not unused:
            continue
        out.append(text[pos:brace + 1])
        out.append("\n  " + " ".join(f"(void){n};" for n in unused))
        pos = brace + 1
    out.append(text[pos:])
    return "".join(out)


def float_clean(c_text: str) -> str:
    """CasADi's C text with real literals and maths calls through the TFCBF_ macros and no
    unused parameters (module docstring).  Idempotent on its own output."""
    if "TFCBF_R(" in c_text:
        return c_text
    return _void_unused(_code(c_text, _rewrite))


def remaining_double(c_text: str) -> list[str]:
    """Floating literals outside TFCBF_R(...) and double libm calls left in code (for the
    tests): empty for a float-clean file."""
    found: list[str] = []

    def scan(code: str) -> str:
        for m in _FLOAT.finditer(code):
            if not code[:m.start()].endswith("TFCBF_R("):
                found.append(m.group(0))
        found.extend(m.group(1) + "(" for m in _CALL.finditer(code)
                     if m.group(1) in LIBM_DOUBLE)
        return code

    _code(c_text, scan)
    return found


def c_real(v: float) -> str:
    """A C floating literal that reads back as exactly ``v`` (for use inside TFCBF_R).  A
    value the float build cannot hold as a literal (:func:`float_zero`,
    :func:`float_overflow`) is an error: the spec's ranges (spec/validate.RANGES) keep every
    number written this way, x0, bounds, weights, gains, times, 0 or a normal float."""
    if math.isinf(v):
        return "TFCBF_INF" if v > 0 else "-TFCBF_INF"
    if float_zero(v) or float_overflow(v):
        raise FloatCleanError(f"the value {v!r} of the generated C is beyond float's range "
                              f"(largest {FLT_MAX:.8g}): its literal would be "
                              f"{'0' if float_zero(v) else 'infinite'} in the float build")
    text = repr(float(v))
    return text if ("." in text or "e" in text or "n" in text) else text + ".0"
