"""Trajectory CSV files (docs/pipeline.md §5).

Header row, then one row per controller sample ``t = 0, dt, ..., horizon``; the columns are
those of :mod:`tfcbf_gen.io.columns`.  Numbers are written with ``repr`` (shortest round-trip
text of the double), so a
file read back gives the same doubles.  The C harness writes ``%.17g``, which reads back to
the same doubles too.
"""

from __future__ import annotations

import math
import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import columns as schema
from ..errors import SpecError
from .fsio import ReadError, atomic_file, describe, open_text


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
    """Write atomically (:mod:`tfcbf_gen.io.fsio`): a partial file never replaces an existing
    one, and a link at ``path`` is replaced, not written through."""
    with atomic_file(path, "trajectory CSV") as raw:
        fh = io.TextIOWrapper(raw, encoding="utf-8", newline="")
        fh.write(",".join(columns) + "\n")
        for row in data:
            fh.write(",".join(_fmt(v) for v in row) + "\n")
        fh.flush()
        fh.detach()


MAX_ROWS = 10_000_001  # the period cap of spec.py (1e7) plus the sample at t = 0
MAX_LINE = 1 << 20  # characters of one line (a row of ~40,000 numbers)
_CHUNK = 16_384  # rows parsed into one block before it is set aside


def _fail(path: Path, where: str, what: str) -> SpecError:
    exc = SpecError(where, what)
    exc.filename = str(path)
    return exc


def _lines(path: Path, fh):
    """(line number, text) of the non-blank lines, each at most MAX_LINE characters."""
    number = 0
    while True:
        number += 1
        try:
            line = fh.readline(MAX_LINE + 1)
        except UnicodeDecodeError as exc:
            raise _fail(path, f"line {number}", f"not UTF-8 text ({exc.reason})") from None
        except OSError as exc:
            raise _fail(path, "", f"cannot read the trajectory: {describe(exc)}") from None
        if not line:
            return
        if len(line) > MAX_LINE:
            raise _fail(path, f"line {number}", f"longer than {MAX_LINE:,} characters")
        if line.strip():
            yield number, line.rstrip("\r\n")


def read_csv(path: str | Path) -> Table:
    """Read a trajectory CSV, streaming: memory is the returned array plus one block of
    rows.  At most :data:`MAX_ROWS` samples.  Problems raise SpecError with the line number
    and the file's name (``exc.filename``)."""
    path = Path(path)
    try:
        with open_text(path, "trajectory") as fh:
            return _parse(path, _lines(path, fh))
    except ReadError as exc:
        raise _fail(path, "", str(exc)) from None


def _parse(path: Path, lines) -> Table:
    try:
        first, header = next(lines)
    except StopIteration:
        raise _fail(path, "", "the trajectory file is empty") from None
    columns = tuple(c.strip() for c in header.split(","))
    if not columns or columns[0] != schema.TIME or len(set(columns)) != len(columns):
        raise _fail(path, f"line {first}", "the header must start with 't' and name each "
                                           "column once")
    ncol = len(columns)
    blocks, block, rows = [], np.empty((_CHUNK, ncol)), 0
    last_t, k = -math.inf, 0
    for i, ln in lines:
        cells = ln.split(",")
        if len(cells) != ncol:
            raise _fail(path, f"line {i}", f"{len(cells)} values for {ncol} columns")
        if rows >= MAX_ROWS:
            raise _fail(path, f"line {i}", f"more than {MAX_ROWS:,} samples (the limit of "
                                           "the tool: 10,000,000 periods)")
        try:
            block[k] = [float(c) for c in cells]
        except ValueError:
            raise _fail(path, f"line {i}", "a value is not a number") from None
        t = float(block[k, 0])
        if not (math.isfinite(t) and t > last_t):
            raise _fail(path, f"line {i}", "times (column t) must be finite and strictly "
                                           f"increasing, got {t!r} after {last_t!r}")
        last_t, k, rows = t, k + 1, rows + 1
        if k == _CHUNK:
            blocks.append(block)
            block, k = np.empty((_CHUNK, ncol)), 0
    if rows == 0:
        raise _fail(path, "", "the trajectory has a header but no samples")
    return Table(columns, np.concatenate(blocks + [block[:k]]), str(path))
