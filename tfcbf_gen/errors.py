"""One exception type for every problem in a user's input.

A :class:`SpecError` knows *where* (the TOML path such as ``agents[0].task``, and inside a
formula the offset of the offending text) and *what*.  The command line prints it as

    FILE: error: WHERE: WHAT
        G[15,90](norm(r1.p - r4.p) <= 2)
                                ^^^^

and exits with code 2; no traceback ever reaches the user for a spec error.
"""

from __future__ import annotations

from dataclasses import dataclass


class TfcbfError(Exception):
    """Base class of every error this package raises on purpose."""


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
