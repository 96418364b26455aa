"""Ctrl-C that cannot be swallowed.

CasADi turns a KeyboardInterrupt raised during an IPOPT solve into a failed solve ("User
requested stop") and prints a warning; the caller then saw a failure, retried, and went on
with NaN.  :func:`install` (the command line calls it) makes SIGINT also set a flag, and the
solver wrappers call :func:`check` after every solve, which raises KeyboardInterrupt again
if the flag is set.  The command line turns it into exit code 130; every output is written
atomically (:mod:`tfcbf_gen.io.fsio`), so nothing half-written is left.
"""

from __future__ import annotations

import signal

_requested = False


def _handler(signum, frame) -> None:
    global _requested
    _requested = True
    raise KeyboardInterrupt


def install() -> None:
    """Route SIGINT through :func:`_handler` (main thread only)."""
    global _requested
    _requested = False
    signal.signal(signal.SIGINT, _handler)


def requested() -> bool:
    return _requested


def check() -> None:
    """Raise KeyboardInterrupt if SIGINT arrived, even if a library swallowed it."""
    if _requested:
        raise KeyboardInterrupt
