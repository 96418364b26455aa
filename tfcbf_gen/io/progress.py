"""A progress bar for the long computations (closed loops, maximisations over a grid)."""

from __future__ import annotations

import sys


class Progress:
    """A one-line progress bar on a terminal (stderr); silent otherwise.  ``enabled`` may be
    the label to show ("delta estimate, run 2") instead of "simulating"."""

    def __init__(self, total: int, enabled: bool | str):
        self.total, self.enabled, self.last = max(total, 1), bool(enabled), -1
        self.enabled = self.enabled and sys.stderr.isatty()
        self.label = enabled if isinstance(enabled, str) else "simulating"

    def update(self, i: int) -> None:
        if not self.enabled:
            return
        pct = 100 * i // self.total
        if pct != self.last:
            self.last = pct
            bar = "#" * (pct // 4)
            sys.stderr.write(f"\r{self.label} [{bar:<25}] {pct:3d}%")
            sys.stderr.flush()

    def close(self) -> None:
        if self.enabled:
            sys.stderr.write("\r" + " " * (len(self.label) + 35) + "\r")
