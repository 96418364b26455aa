"""The one JSON writer: every document the tool prints or writes goes through it.

Standard JSON (RFC 8259) has no NaN or infinity, so non-finite numbers become ``null``;
keys are sorted and indented by two spaces, so output is byte-reproducible
(``bounds --json``, ``compare --json``, ``robustness --json``, ``manifest.json``).
"""

from __future__ import annotations

import json
import math


def json_ready(data):
    """``data`` with every non-finite float replaced by None, tuples made lists and numpy
    scalars (a numpy bool or float from an analysis) made Python ones."""
    if type(data).__module__ == "numpy" and getattr(data, "ndim", None) == 0:
        data = data.item()
    if isinstance(data, float) and not math.isfinite(data):
        return None
    if isinstance(data, dict):
        return {k: json_ready(v) for k, v in data.items()}
    if isinstance(data, (list, tuple)):
        return [json_ready(v) for v in data]
    return data


def to_json(data) -> str:
    """The JSON text of ``data`` (sorted keys, indent 2, non-finite numbers as null)."""
    return json.dumps(json_ready(data), sort_keys=True, indent=2, allow_nan=False)
