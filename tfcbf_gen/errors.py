"""One exception type for every problem in a user's input.

A :class:`SpecError` knows *where* (the TOML path such as ``agents[0].task``, and inside a
formula the offset of the offending text) and *what*.  The command line prints it as

    FILE: error: WHERE: WHAT
        G[15,90](norm(r1.p - r4.p) <= 2)
                                ^^^^

and exits with code 2; no traceback ever reaches the user for a spec error.
"""

from __future__ import annotations

import errno
from dataclasses import dataclass


class TfcbfError(Exception):
    """Base class of every error this package raises on purpose.

    ``exit_code`` is what the command line exits with (2: bad input, unless a subclass says
    otherwise); ``filename`` names the file the problem is in, when that is not the spec the
    command was given (a trajectory CSV, an output path).
    """

    exit_code = 2
    filename: str | None = None


@dataclass(frozen=True)
class Location:
    """Where a problem is: a TOML path, and optionally a span inside a text at that path."""

    path: str
    text: str | None = None  # the formula or expression the span points into
    start: int = 0
    end: int = 0

    def line_col(self) -> tuple[int, int]:
        """1-based line and column of ``start`` inside ``text``."""
        assert self.text is not None
        before = self.text[: self.start]
        line = before.count("\n") + 1
        col = self.start - (before.rfind("\n") + 1) + 1
        return line, col


class SpecError(TfcbfError):
    """A problem in a spec file (or a trajectory file), with its location."""

    def __init__(self, where: str | Location, what: str):
        self.location = where if isinstance(where, Location) else Location(where)
        self.what = what
        super().__init__(self.render())

    def render(self, filename: str | None = None) -> str:
        loc = self.location
        where = loc.path
        excerpt = ""
        if loc.text is not None:
            line, col = loc.line_col()
            where = f"{where}: line {line}, column {col}"
            excerpt = _caret_excerpt(loc.text, loc.start, loc.end)
        head = f"{filename}: error: " if filename else "error: "
        if where:
            head += f"{where}: "
        return head + self.what + excerpt


def _caret_excerpt(text: str, start: int, end: int, width: int = 100) -> str:
    """The source line holding ``start`` with carets under ``[start, end)`` (clipped)."""
    line_start = text.rfind("\n", 0, start) + 1
    line_end = text.find("\n", start)
    if line_end < 0:
        line_end = len(text)
    col = start - line_start
    # Keep very long lines readable: show a window around the offending column.
    lo = max(0, col - width // 2)
    shown = text[line_start + lo : min(line_end, line_start + lo + width)]
    prefix = "..." if lo > 0 else ""
    n_carets = max(1, min(end, line_end) - start)
    n_carets = min(n_carets, max(1, len(shown) - (col - lo)))
    caret_pad = " " * (len(prefix) + col - lo)
    shown = shown.replace("\t", " ")
    return f"\n    {prefix}{shown}\n    {caret_pad}{'^' * n_carets}"


class CheckFailed(TfcbfError):
    """A comparison or regeneration check did not pass (exit code 1)."""

    exit_code = 1


class EnvironmentProblem(TfcbfError):
    """The input is fine but the machine cannot do the job (exit code 4): no ``make`` or C
    compiler, the C harness does not build or run, an output file cannot be written."""

    exit_code = 4

    def __init__(self, what: str, filename: str | None = None):
        super().__init__(what)
        self.filename = filename


# A path that runs through a file, or names a folder where a file is needed: the argument
# is wrong (exit 2).  Any other OSError on an output (permissions, a full or read-only
# disk, I/O) is the machine's (exit 4).
_BAD_PATH_ERRNOS = frozenset({errno.ENOTDIR, errno.EEXIST, errno.EISDIR, errno.ENAMETOOLONG})


def output_error(exc: OSError, path, what: str, tail: str = "") -> TfcbfError:
    """The error for ``exc`` raised while writing the output ``path``, named after it:
    "PATH: error: cannot write WHAT: REASON" (then ``tail``)."""
    cls = TfcbfError if exc.errno in _BAD_PATH_ERRNOS else EnvironmentProblem
    err = cls(f"cannot write {what}: {exc.strerror or exc}{tail}")
    err.filename = str(path)
    return err


class Diverged(TfcbfError):
    """The spec is valid but its closed loop is not (exit code 5): the simulated state became
    non-finite, or a controller returned an error status during the simulation."""

    exit_code = 5
