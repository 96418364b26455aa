"""The C closed loop: build the C harness against a generated controller and run it.

The harness sources (``tfcbf_harness.c`` and its ``Makefile``) ship inside the package, in
``tfcbf_gen/harness/``, so an installed wheel runs ``simulate --backend c`` as a checkout
does.  The controller is generated into a cache folder keyed by the content of every
generated file and of the harness sources, and built there with ``make``; a later run with
the same controller reuses the executable after checking it against its stamp
(:mod:`tfcbf_gen.harness.build`).
"""

from __future__ import annotations

import subprocess
from pathlib import Path

from ..synthesis import barrier
from .folder import controller_files
from ..errors import Diverged, EnvironmentProblem


# The harness exits 1 when a controller step returns an error status or the plant becomes
# non-finite (the closed loop diverged), 2 when it cannot write its output.
HARNESS_DIVERGED = 1


def harness_dir() -> Path:
    """The folder holding ``tfcbf_harness.c`` and its ``Makefile`` (package data)."""
    here = Path(__file__).resolve().parent
    if not (here / "tfcbf_harness.c").is_file():
        raise EnvironmentProblem(f"the C harness sources are not at {here}; the installation is "
                         "incomplete (reinstall tfcbf_gen)")
    return here


def build_harness(design: barrier.Design, delta) -> Path:
    """The harness executable for ``design``'s controller, from the validated build cache
    (:mod:`tfcbf_gen.harness.build`): reused when nothing changed, rebuilt when invalid."""
    from .build import build
    return build(design.spec.name, controller_files(design, delta), harness_dir())


def run_c(design: barrier.Design, delta, out: Path):
    """Run the C closed loop; writes the CSV to ``out`` atomically (:mod:`tfcbf_gen.io.fsio`:
    the harness writes to stdout, into an exclusive temporary) and returns it as a Table."""
    from ..io.fsio import atomic_file
    from ..io.trajio import read_csv
    exe = build_harness(design, delta)
    with atomic_file(out, "trajectory CSV") as fh:
        try:
            proc = subprocess.run([str(exe), "-"], stdout=fh, stderr=subprocess.PIPE, text=True)
        except OSError as exc:  # e.g. a damaged executable in the cache
            raise EnvironmentProblem(f"cannot run the C harness {exe}: "
                                     f"{exc.strerror or exc}") from None
        if proc.returncode == -2:  # SIGINT reached the harness too
            raise KeyboardInterrupt
        if proc.returncode == HARNESS_DIVERGED:
            raise Diverged(f"the C closed loop diverged: {proc.stderr.strip()}")
        if proc.returncode != 0:
            raise EnvironmentProblem("the C harness failed: " + (proc.stderr.strip() or (
                f"killed by signal {-proc.returncode}" if proc.returncode < 0 else
                f"exit status {proc.returncode}, no message")))
    return read_csv(out)
