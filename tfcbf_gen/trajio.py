"""Trajectory CSV files (docs/pipeline.md §5).

Header row, then one row per controller sample ``t = 0, dt, ..., horizon``; the columns are
those of :mod:`tfcbf_gen.columns`.  Numbers are written with ``repr`` (shortest round-trip
text of the double), so a
file read back gives the same doubles.  The C harness writes ``%.17g``, which reads back to
the same doubles too.
"""

from __future__ import annotations

import math
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import columns as schema
from .errors import SpecError, TfcbfError, output_error


@dataclass(frozen=True)
class Table:
    """A trajectory read from CSV: column names and an (N, len(columns)) array."""

    columns: tuple[str, ...]
    data: np.ndarray
    path: str

    def column(self, name: str) -> np.ndarray:
        return self.data[:, self.columns.index(name)]

    def block(self, agent: str, kind: str) -> np.ndarray:
        """The ``x`` or ``u`` columns of ``agent`` as an (N, k) array."""
        return self.data[:, schema.block_indices(self.columns, agent, kind)]


def _fmt(v: float) -> str:
    if math.isnan(v):
        return "nan"
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return repr(float(v))


def write_csv(path: str | Path, columns: list[str], data: np.ndarray) -> None:
    """Write atomically: a partial file never replaces an existing one."""
    path = Path(path)
    if path.is_dir():
        raise TfcbfError(f"{path} is a directory; give a file name for the trajectory CSV")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".csv", dir=path.parent)
    except OSError as exc:
        raise output_error(exc, path, "the trajectory CSV") from None
    try:
        with os.fdopen(fd, "w", newline="") as fh:
            fh.write(",".join(columns) + "\n")
            for row in data:
                fh.write(",".join(_fmt(v) for v in row) + "\n")
        os.replace(tmp, path)
    except BaseException as exc:
        if os.path.exists(tmp):
            os.unlink(tmp)
        if isinstance(exc, OSError):
            raise output_error(exc, path, "the trajectory CSV") from None
        raise


def read_csv(path: str | Path) -> Table:
    """Read a trajectory CSV; problems raise SpecError with the line number."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise SpecError("", f"cannot read the trajectory: {exc}") from None
    lines = [(i, ln) for i, ln in enumerate(text.splitlines(), start=1) if ln.strip()]
    if not lines:
        raise SpecError("", "the trajectory file is empty")
    first, header = lines[0]
    columns = tuple(c.strip() for c in header.split(","))
    if not columns or columns[0] != schema.TIME or len(set(columns)) != len(columns):
        raise SpecError(f"line {first}", "the header must start with 't' and name each column "
                                         "once")
    rows = []
    for i, ln in lines[1:]:
        cells = ln.split(",")
        if len(cells) != len(columns):
            raise SpecError(f"line {i}", f"{len(cells)} values for {len(columns)} columns")
        try:
            rows.append([float(c) for c in cells])
        except ValueError:
            raise SpecError(f"line {i}", "a value is not a number") from None
    if not rows:
        raise SpecError("", "the trajectory has a header but no samples")
    data = np.array(rows, dtype=float)
    if not np.all(np.isfinite(data[:, 0])) or np.any(np.diff(data[:, 0]) <= 0):
        raise SpecError("t", "times must be finite and strictly increasing")
    return Table(columns, data, str(path))
