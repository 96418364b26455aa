"""The C closed loop: build the C harness against a generated controller and run it.

The harness sources (``tfcbf_harness.c`` and its ``Makefile``) ship inside the package, in
``tfcbf_gen/harness/``, so an installed wheel runs ``simulate --backend c`` as a checkout
does.  The controller is generated into a cache folder keyed by the content of every
generated file and of the harness sources, and built there with ``make``; a later run with
the same controller reuses the executable.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
from pathlib import Path

from . import barrier, codegen
from .errors import Diverged, EnvironmentProblem, TfcbfError, output_error


# The harness exits 1 when a controller step returns an error status or the plant becomes
# non-finite (the closed loop diverged), 2 when it cannot write its output.
HARNESS_DIVERGED = 1


def harness_dir() -> Path:
    """The folder holding ``tfcbf_harness.c`` and its ``Makefile`` (package data)."""
    here = Path(__file__).resolve().parent / "harness"
    if not (here / "tfcbf_harness.c").is_file():
        raise EnvironmentProblem(f"the C harness sources are not at {here}; the installation is "
                         "incomplete (reinstall tfcbf_gen)")
    return here


def build_harness(design: barrier.Design, delta) -> Path:
    """Generate the controller into a cache folder keyed by its content and build the C
    harness against it with make; returns the executable (reused when nothing changed)."""
    files = codegen.generate_files(design, delta)
    hdir = harness_dir()
    key = hashlib.sha256()
    for rel in sorted(files):
        key.update(rel.encode() + b"\0" + files[rel])
    key.update((hdir / "tfcbf_harness.c").read_bytes() + (hdir / "Makefile").read_bytes())
    cache = Path(os.environ.get("TFCBF_CACHE", Path.home() / ".cache" / "tfcbf_gen"))
    root = cache / f"{design.spec.name}-{key.hexdigest()[:16]}"
    exe = root / "build" / "harness"
    if exe.is_file():
        return exe
    src = root / design.spec.name
    codegen.write_folder(files, src)
    try:
        proc = subprocess.run(["make", "-s", "-C", str(hdir), f"GEN={src}",
                               f"NAME={design.spec.name}", f"BUILD={root / 'build'}"],
                              capture_output=True, text=True)
    except FileNotFoundError:
        raise EnvironmentProblem("the C backend needs make and a C compiler; make is not "
                                 "installed (scripts/setup.sh installs both)") from None
    if proc.returncode != 0:
        raise EnvironmentProblem(f"building the C harness failed:\n{proc.stdout}{proc.stderr}")
    return exe


def run_c(design: barrier.Design, delta, out: Path):
    """Run the C closed loop; writes the CSV to ``out`` and returns it as a Table."""
    from .trajio import read_csv
    exe = build_harness(design, delta)
    if out.is_dir():
        raise TfcbfError(f"{out} is a directory; give a file name for the trajectory CSV")
    tmp = out.with_name(f".{out.name}.tmp")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        try:
            proc = subprocess.run([str(exe), str(tmp)], capture_output=True, text=True)
        except OSError as exc:  # e.g. a damaged executable in the cache
            raise EnvironmentProblem(f"cannot run the C harness {exe}: "
                                     f"{exc.strerror or exc}") from None
        if proc.returncode == HARNESS_DIVERGED:
            raise Diverged(f"the C closed loop diverged: {proc.stderr.strip()}")
        if proc.returncode != 0:
            raise EnvironmentProblem(f"the C harness failed: {proc.stderr.strip()}")
        os.replace(tmp, out)
    except OSError as exc:
        raise output_error(exc, out, "the trajectory CSV") from None
    finally:
        tmp.unlink(missing_ok=True)
    return read_csv(out)
