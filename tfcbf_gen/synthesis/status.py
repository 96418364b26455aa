"""Status codes of the C runtime, mirrored from its sources (the one Python copy).

``runtime/tfcbf_types.h`` defines ``enum tfcbf_status`` and ``runtime/tfcbf_status.c`` the
text of each code; both ship with the package and are read here, so the Python controller,
the Python QP and the C cannot disagree.  0 is success, positive codes are non-error
conditions (1: no barrier term is active), negative codes are errors (docs/c_api.md §3).
"""

from __future__ import annotations

import enum
import math
import re
from importlib import resources

_RUNTIME = resources.files("tfcbf_gen") / "codegen" / "runtime"  # read as data: no import of codegen
_ENUM = re.compile(r"\bTFCBF_([A-Z_]+)\s*=\s*(-?\d+)")
_CASE = re.compile(r'case\s+TFCBF_([A-Z_]+)\s*:\s*return\s+"([^"]*)"\s*;')


def _read() -> tuple[dict[str, int], dict[str, str]]:
    header = (_RUNTIME / "tfcbf_types.h").read_text()
    body = header[header.index("typedef enum tfcbf_status"):]
    codes = {name: int(value) for name, value in _ENUM.findall(body[:body.index("}")])}
    texts = dict(_CASE.findall((_RUNTIME / "tfcbf_status.c").read_text()))
    if not codes or set(codes) != set(texts):
        raise RuntimeError("runtime/tfcbf_types.h and runtime/tfcbf_status.c disagree on the "
                           f"status codes: {sorted(codes)} vs {sorted(texts)}")
    return codes, texts


_CODES, _TEXTS = _read()

#: ``Status.OK``, ``Status.INACTIVE``, ``Status.ERR_ARG``, ... with the C values
Status = enum.IntEnum("Status", _CODES, module=__name__)
Status.__doc__ = "The C runtime's ``tfcbf_status`` (``TFCBF_<NAME>``) as an IntEnum."

#: code -> the text ``tfcbf_status_message`` returns
MESSAGES: dict[int, str] = {int(Status[name]): text for name, text in _TEXTS.items()}


# ------------------------------------------------------------------ the QP's data contract
# The checks the exact QPs run on their weights and box (``tfcbf_qp_check_weights_box`` in
# runtime/tfcbf_qp.c), shared by the Python solvers (control) and by the generator, which
# refuses a configuration the trusted C entry would not check (codegen).


def finite(x: float) -> bool:
    """Neither NaN nor infinite (the C's test, shared with control.qp)."""
    return -math.inf < x < math.inf


def check_weights_box(m, q, p, lb, ub, un) -> int:
    """``tfcbf_qp_check_weights_box``: the checks every exact QP shares, after its rows:
    finite weights and nominal input, then weights > 0, then a non-empty box."""
    if not finite(p):
        return Status.ERR_NONFINITE
    for i in range(m):
        if not (finite(q[i]) and finite(un[i])):
            return Status.ERR_NONFINITE
    if not p > 0.0:
        return Status.ERR_WEIGHT
    for i in range(m):
        if not q[i] > 0.0:
            return Status.ERR_WEIGHT
    for i in range(m):
        if not lb[i] <= ub[i] or lb[i] >= math.inf or ub[i] <= -math.inf:
            return Status.ERR_BOUNDS
    return Status.OK
