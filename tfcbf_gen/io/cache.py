"""Validated on-disk caches under :func:`tfcbf_gen.io.fsio.cache_root`.

An entry is a JSON document ``{"key": K, "sha256": S, "payload": P}`` written atomically
(:func:`tfcbf_gen.io.fsio.write_bytes`); ``S`` is the SHA-256 of the canonical JSON of ``P``.
:func:`load` returns ``P`` only if the file is a regular file of bounded size, parses, was
stored under the same key ``K``, has an intact checksum and passes the caller's
``validate``; anything else (truncated, edited, a NaN, an agent missing) is a miss, and the
caller recomputes and stores the entry again.  A cache that cannot be written (read-only
home) only costs the recomputation.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any, Callable

from ..errors import TfcbfError
from .fsio import cache_root, read_bytes, write_bytes

MAX_ENTRY_BYTES = 1 << 20


def _digest(payload: Any) -> str:
    text = json.dumps(payload, sort_keys=True, allow_nan=False, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def entry_path(*parts: str) -> Path:
    return cache_root().joinpath(*parts)


def load(path: Path, key: str, validate: Callable[[Any], bool]) -> Any | None:
    """The payload stored at ``path`` under ``key``, or None if absent or invalid."""
    try:
        doc = json.loads(read_bytes(path, MAX_ENTRY_BYTES, "cache entry"),
                         parse_constant=lambda c: float("nan"))
    except (TfcbfError, ValueError):
        return None
    if not isinstance(doc, dict) or doc.get("key") != key or "payload" not in doc:
        return None
    payload = doc["payload"]
    try:
        intact = doc.get("sha256") == _digest(payload)
    except ValueError:  # a NaN slipped into the payload
        return None
    return payload if intact and validate(payload) else None


def store(path: Path, key: str, payload: Any) -> bool:
    """Store ``payload`` (JSON without NaN) under ``key``; False if the cache is unwritable."""
    doc = {"key": key, "sha256": _digest(payload), "payload": payload}
    try:
        write_bytes(path, (json.dumps(doc, sort_keys=True, allow_nan=False) + "\n").encode(),
                    "cache entry")
    except TfcbfError:
        return False
    return True
