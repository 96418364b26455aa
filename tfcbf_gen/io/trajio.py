"""Trajectory CSV files (docs/pipeline.md §5).

Header row, then one row per controller sample ``t = 0, dt, ..., horizon``; the columns are
those of :mod:`tfcbf_gen.io.columns`.  Numbers are written with ``repr`` (shortest round-trip
text of the double), so a
file read back gives the same doubles.  The C harness writes ``%.17g``, which reads back to
the same doubles too.

What the reader accepts (docs/pipeline.md §5.1), so that nothing downstream judges a damaged
file: every value finite, except a barrier column ``A.H``, which is ``inf`` when no term of
the agent is active; times on one uniform grid ``t_i = t_0 + i dt`` with ``dt = t_1 - t_0``
(:func:`off_grid`: rows missing from the middle, or edited times, are refused), and, when
the caller gives the spec's period, ``dt`` equal to it.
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
#: How far a sample time may be from its grid point ``t_0 + i dt``, relative to the size of
#: the times (at most a quarter period).  ``simulate`` and the C harness write ``i * dt``
#: rounded once (0 or 1 ulp from the grid point the reader computes); a float32 harness
#: build rounds to 6e-8 relative; one missing row moves every later sample by a whole period.
GRID_TOLERANCE = 1e-6


def off_grid(t: np.ndarray, t0: float, dt: float, first: int = 0) -> np.ndarray:
    """Mask of the times ``t`` (the samples ``first, first + 1, ...``) that are not on the
    grid ``t0 + i * dt``: farther from their grid point than ``GRID_TOLERANCE`` times
    ``max(|t0|, |t_i|)``, or than ``dt / 4``.  NaN is off the grid."""
    i = np.arange(first, first + len(t), dtype=float)
    with np.errstate(invalid="ignore", over="ignore"):
        tol = np.minimum(GRID_TOLERANCE * np.maximum(abs(t0), np.abs(t)), 0.25 * dt)
        return ~(np.abs(t - (t0 + i * dt)) <= tol)


def same_period(dt: float, expected: float) -> bool:
    """The grid spacing ``dt`` of a file is the period ``expected`` (a spec's ``dt``)."""
    return abs(dt - expected) <= GRID_TOLERANCE * expected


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


def read_csv(path: str | Path, dt: float | None = None) -> Table:
    """Read a trajectory CSV, streaming: memory is the returned array plus one block of
    rows.  At most :data:`MAX_ROWS` samples.  Values must be finite (``A.H`` may be
    ``inf``) and the times on a uniform grid; with ``dt`` (a spec's period) the grid's
    spacing must be ``dt``.  Problems raise SpecError with the line number and the file's
    name (``exc.filename``)."""
    path = Path(path)
    try:
        with open_text(path, "trajectory") as fh:
            return _parse(path, _lines(path, fh), dt)
    except ReadError as exc:
        raise _fail(path, "", str(exc)) from None


class _Checks:
    """The value and time-grid checks of :func:`read_csv`, one block of rows at a time
    (vectorised), so that the first offending line is reported whatever the block size."""

    def __init__(self, path: Path, columns: tuple[str, ...], expected_dt: float | None):
        self.path, self.columns, self.expected = path, columns, expected_dt
        self.inf_ok = np.array([bool(m) and m.group(2) == "H" for m in
                                map(schema.COLUMN.fullmatch, columns)])
        self.rows = 0  # samples checked so far
        self.t0 = self.dt = math.nan
        self.last = -math.inf

    def __call__(self, block: np.ndarray, where: np.ndarray) -> None:
        n = len(block)
        if n == 0:
            return
        t = block[:, 0]
        bad = ~np.isfinite(block)
        if self.inf_ok.any():
            bad[:, self.inf_ok] &= ~np.isposinf(block[:, self.inf_ok])
        bad_value = bad.any(axis=1)
        prev = np.concatenate(([self.last], t[:-1]))
        with np.errstate(invalid="ignore"):
            backwards = ~(t > prev)
        if self.rows == 0:
            self.t0 = float(t[0])
        spacing = np.zeros(n, dtype=bool)
        if math.isnan(self.dt) and self.rows + n >= 2:
            j = 1 - self.rows  # sample 1 is here
            self.dt = float(t[j] - self.t0)
            spacing[j] = self.expected is not None and not same_period(self.dt, self.expected)
        if self.dt > 0.0:
            grid = off_grid(t, self.t0, self.dt, self.rows)
        else:  # sample 1 is missing, not finite or not after sample 0 (reported below)
            grid = np.zeros(n, dtype=bool)
        problem = bad_value | backwards | spacing | grid
        if problem.any():
            j = int(np.argmax(problem))
            raise _fail(self.path, f"line {int(where[j])}",
                        self._what(block[j], bad[j], float(prev[j]), bool(backwards[j]),
                                   bool(spacing[j]), self.rows + j))
        self.last = float(t[-1])
        self.rows += n

    def _what(self, row, bad, prev: float, backwards: bool, spacing: bool, i: int) -> str:
        t = float(row[0])
        if bad.any():
            c = int(np.argmax(bad))
            return (f"{self.columns[c]} = {float(row[c])!r}: values must be finite (only a "
                    "barrier column A.H may be inf, when no term is active)")
        if backwards:
            return (f"times (column t) must be finite and strictly increasing, got {t!r} "
                    f"after {prev!r}")
        if spacing:
            return (f"the samples are {self.dt:.10g} s apart (t = {self.t0!r}, {t!r}), the "
                    f"spec's dt is {self.expected:.10g} s: a trajectory of another spec, or "
                    "rows are missing")
        expected = self.t0 + i * self.dt
        missing = round((t - expected) / self.dt)
        why = (f"{missing} sample{'s' if missing > 1 else ''} missing before this line"
               if missing >= 1 else "the times are not uniformly spaced")
        return (f"t = {t!r} is off the uniform time grid t = {self.t0:.12g} + i * "
                f"{self.dt:.12g} of the first two samples (sample {i} should be at "
                f"t = {expected:.12g}): " + why)


def _parse(path: Path, lines, expected_dt: float | None = None) -> Table:
    try:
        first, header = next(lines)
    except StopIteration:
        raise _fail(path, "", "the trajectory file is empty") from None
    columns = tuple(c.strip() for c in header.split(","))
    if not columns or columns[0] != schema.TIME or len(set(columns)) != len(columns):
        raise _fail(path, f"line {first}", "the header must start with 't' and name each "
                                           "column once")
    ncol = len(columns)
    check = _Checks(path, columns, expected_dt)
    blocks, block, where, rows = [], np.empty((_CHUNK, ncol)), np.empty(_CHUNK, np.int64), 0
    k = 0

    def fail(i: int, what: str) -> SpecError:
        check(block[:k], where[:k])  # an earlier line of this block may be wrong already
        return _fail(path, f"line {i}", what)

    for i, ln in lines:
        cells = ln.split(",")
        if len(cells) != ncol:
            raise fail(i, f"{len(cells)} values for {ncol} columns")
        if rows >= MAX_ROWS:
            raise fail(i, f"more than {MAX_ROWS:,} samples (the limit of the tool: "
                          "10,000,000 periods)")
        try:
            block[k] = [float(c) for c in cells]
        except ValueError:
            raise fail(i, "a value is not a number") from None
        where[k] = i
        k, rows = k + 1, rows + 1
        if k == _CHUNK:
            check(block, where)
            blocks.append(block)
            block, k = np.empty((_CHUNK, ncol)), 0
    if rows == 0:
        raise _fail(path, "", "the trajectory has a header but no samples")
    check(block[:k], where[:k])
    return Table(columns, np.concatenate(blocks + [block[:k]]), str(path))
