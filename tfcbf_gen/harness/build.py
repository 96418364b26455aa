"""The C harness build cache: one executable per generated controller, validated on reuse.

The executable for a controller lives in ``<cache root>/harness/<spec name>-<key>/``, where
``key`` hashes every generated file and the harness sources.  A build runs in a fresh
temporary folder beside it and is renamed into place only when ``make`` succeeded.  The
harness sources and the generated folder are copied into that folder and ``make`` runs in
it (its working directory) with relative names only (``GEN=<name> BUILD=build``): make
splits paths at spaces, so no path of the cache (``$TFCBF_CACHE``, ``$HOME``, relative or
holding spaces) may reach it or the compiler.  A stamp
(:mod:`tfcbf_gen.io.cache` entry) then records the executable's SHA-256.  On reuse the
executable must match its stamp: a truncated or edited cache (a killed build, a full disk,
a stray edit) is rebuilt instead of being run.  Concurrent builds of one controller
serialise on :func:`tfcbf_gen.io.folders.target_lock`.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from ..io import cache
from ..errors import EnvironmentProblem
from ..io.fsio import cache_root, describe, write_bytes
from ..io.folders import target_lock

SOURCES = ("tfcbf_harness.c", "Makefile")


def _sha256(path: Path) -> str | None:
    h = hashlib.sha256()
    try:
        with open(path, "rb") as fh:
            for chunk in iter(lambda: fh.read(1 << 20), b""):
                h.update(chunk)
    except OSError:
        return None
    return h.hexdigest()


def _valid(root: Path, key: str) -> Path | None:
    exe = root / "build" / "harness"
    stamp = cache.load(root / "stamp.json", key, lambda p: isinstance(p, dict)
                       and isinstance(p.get("sha256"), str))
    if stamp is None or not exe.is_file() or exe.is_symlink():
        return None
    return exe if _sha256(exe) == stamp["sha256"] else None


def build(name: str, files: dict[str, bytes], hdir: Path) -> Path:
    """The harness executable for the controller ``files`` (built with ``hdir``'s make)."""
    key_h = hashlib.sha256()
    for rel in sorted(files):
        key_h.update(rel.encode() + b"\0" + files[rel])
    for src in SOURCES:
        key_h.update((hdir / src).read_bytes())
    for var in ("CC", "CFLAGS"):  # make takes them from the environment
        key_h.update(f"\0{var}={os.environ.get(var, '')}".encode())
    key = key_h.hexdigest()[:16]
    # absolute, so that the executable run later does not depend on the working directory
    root = Path(os.path.abspath(cache_root())) / "harness" / f"{name}-{key}"
    exe = _valid(root, key)
    if exe is not None:
        return exe
    try:
        root.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise EnvironmentProblem(f"cannot create the harness cache {root.parent}: "
                                 f"{describe(exc)}") from None
    with target_lock(root):
        exe = _valid(root, key)  # a concurrent run may have built it meanwhile
        if exe is None:
            exe = _build_fresh(name, files, hdir, root, key)
    return exe


def _build_fresh(name: str, files: dict[str, bytes], hdir: Path, root: Path, key: str) -> Path:
    sys.stderr.write(f"building the C harness for {name} ...\n")
    tmp = Path(tempfile.mkdtemp(prefix=f".{root.name}.build-", dir=root.parent))
    try:
        for rel, data in files.items():
            write_bytes(tmp / name / rel, data, "generated file")
        for rel in SOURCES:
            write_bytes(tmp / rel, (hdir / rel).read_bytes(), "C harness source")
        try:  # relative names only, in tmp (see the module docstring)
            proc = subprocess.run(["make", "-s", f"GEN={name}", f"NAME={name}", "BUILD=build"],
                                  cwd=tmp, capture_output=True, text=True)
        except FileNotFoundError:
            raise EnvironmentProblem("the C backend needs make and a C compiler; make is not "
                                     "installed (scripts/setup.sh installs both)") from None
        if proc.returncode != 0:
            raise EnvironmentProblem(f"building the C harness failed:\n{proc.stdout}"
                                     f"{proc.stderr}")
        digest = _sha256(tmp / "build" / "harness")
        if root.exists():
            shutil.rmtree(root)  # an invalid earlier build of ours
        os.rename(tmp, root)
    except OSError as exc:
        raise EnvironmentProblem(f"cannot build the C harness in {root.parent}: "
                                 f"{describe(exc)}") from None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    cache.store(root / "stamp.json", key, {"sha256": digest})
    return root / "build" / "harness"
