"""Every file the tool writes or reads goes through here: atomic, link-safe, bounded.

Writing a file ``path`` (:func:`write_bytes`, :func:`atomic_file`):

1. a temporary file is created in ``path``'s own directory under an unpredictable name
   (``.<name>.tmp-<16 random hex digits>``) with ``O_CREAT | O_EXCL | O_NOFOLLOW``: it is
   always a new inode of ours, never a file or link someone planted;
2. the data are written and ``fsync``-ed;
3. the temporary file is renamed over ``path`` (``rename(2)`` replaces the directory
   entry; a symbolic link at ``path`` is replaced, never written through) and the directory
   is ``fsync``-ed.

So a reader sees the old file or the complete new one, never a mix, and an interrupted or
failed write (full disk, Ctrl-C) leaves the old file and no temporary behind.  Files are
created with mode ``0666 & ~umask``, like any ordinary program's output.

Reading (:func:`read_bytes`, :func:`open_text`): regular files only (a FIFO or device is
refused without blocking: the file is opened with ``O_NONBLOCK`` and checked with
``fstat`` before a byte is read), and at most ``limit + 1`` bytes are read whatever ``stat``
says, so ``/dev/zero`` or a growing file cannot exhaust memory.

Errors are :class:`~tfcbf_gen.errors.TfcbfError` naming the file and what happened
(``No space left on device``), never a raw ``OSError``.

The cache root (:func:`cache_root`) is defined here and nowhere else.
"""

from __future__ import annotations

import contextlib
import io
import os
import secrets
import stat
from pathlib import Path
from typing import IO, Iterator

from ..errors import TfcbfError, output_error

_WRITE_FLAGS = (os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0)
                | getattr(os, "O_CLOEXEC", 0))
_READ_FLAGS = (os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))


def cache_root() -> Path:
    """``$TFCBF_CACHE``, else ``~/.cache/tfcbf_gen``: the delta cache, the C harness builds
    and the lock files of :mod:`tfcbf_gen.io.folders`."""
    env = os.environ.get("TFCBF_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "tfcbf_gen"


def describe(exc: OSError) -> str:
    """A short reason for an OSError: the system's text ("No space left on device")."""
    return exc.strerror or str(exc)


def write_error(exc: OSError, path, what: str, tail: str = "") -> TfcbfError:
    """The error for ``exc`` while writing ``path`` (``what``: "the trajectory CSV"): exit 2
    for a path that cannot be a file, exit 4 for the machine's problems (full disk,
    permissions), named after ``path`` (:func:`tfcbf_gen.errors.output_error`)."""
    return output_error(exc, path, what, tail)


def temp_name(path: Path, kind: str = "tmp") -> Path:
    """``.<name>.<kind>-<random>`` beside ``path`` (64 random bits: not guessable)."""
    return path.with_name(f".{path.name}.{kind}-{secrets.token_hex(8)}")


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass  # some file systems cannot sync a directory; the rename is still atomic
    finally:
        os.close(fd)


def create_exclusive(path: Path) -> int:
    """A new file at ``path`` (``O_EXCL | O_NOFOLLOW``, mode ``0666 & ~umask``); its fd."""
    return os.open(path, _WRITE_FLAGS, 0o666)


@contextlib.contextmanager
def atomic_file(path: str | Path, what: str = "file") -> Iterator[IO[bytes]]:
    """``with atomic_file(p) as fh: fh.write(...)``: ``p`` appears complete or not at all.

    ``what`` names the file in messages ("trajectory CSV", "figure").  On any exception,
    Ctrl-C included, the temporary file is removed and ``p`` is unchanged."""
    path = Path(path)
    if path.is_dir() and not path.is_symlink():
        raise TfcbfError(f"{path} is a directory; give a file name for the {what}")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise write_error(exc, path, f"the {what}") from None
    tmp = temp_name(path)
    try:
        fd = create_exclusive(tmp)
    except OSError as exc:
        raise write_error(exc, path, f"the {what}") from None
    try:
        with os.fdopen(fd, "wb") as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(exc, OSError):
            raise write_error(exc, path, f"the {what}", "; the previous file, if any, is "
                              "unchanged") from None
        raise
    _fsync_dir(path.parent)


def write_bytes(path: str | Path, data: bytes, what: str = "file") -> None:
    """Write ``data`` to ``path`` atomically (see :func:`atomic_file`)."""
    with atomic_file(path, what) as fh:
        fh.write(data)


class ReadError(TfcbfError):
    """A file could not be read: not a regular file, too large, or an OS error."""


def _open_regular(path: Path, what: str) -> int:
    try:
        fd = os.open(path, _READ_FLAGS)
    except OSError as exc:
        raise ReadError(f"cannot read the {what}: {describe(exc)}") from None
    st = os.fstat(fd)
    if not stat.S_ISREG(st.st_mode):
        os.close(fd)
        kind = ("a directory" if stat.S_ISDIR(st.st_mode) else
                "a FIFO" if stat.S_ISFIFO(st.st_mode) else
                "a device" if stat.S_ISCHR(st.st_mode) or stat.S_ISBLK(st.st_mode) else
                "a socket" if stat.S_ISSOCK(st.st_mode) else "not a regular file")
        raise ReadError(f"cannot read the {what}: it is {kind}, not a regular file")
    if hasattr(os, "set_blocking"):
        os.set_blocking(fd, True)
    return fd


def read_bytes(path: str | Path, limit: int, what: str = "file") -> bytes:
    """At most ``limit`` bytes of the regular file ``path``; larger is a :class:`ReadError`.

    Reads ``limit + 1`` bytes at most, so the limit holds even where ``stat`` lies."""
    fd = _open_regular(Path(path), what)
    try:
        with os.fdopen(fd, "rb") as fh:
            data = fh.read(limit + 1)
    except OSError as exc:
        raise ReadError(f"cannot read the {what}: {describe(exc)}") from None
    if len(data) > limit:
        raise ReadError(f"the {what} is larger than {limit} bytes")
    return data


@contextlib.contextmanager
def open_text(path: str | Path, what: str = "file") -> Iterator[IO[str]]:
    """The regular file ``path`` as UTF-8 text (a leading byte-order mark is dropped),
    for streaming readers that enforce their own limits."""
    fd = _open_regular(Path(path), what)
    raw = os.fdopen(fd, "rb")
    try:
        yield io.TextIOWrapper(raw, encoding="utf-8-sig", newline="")
    finally:
        raw.close()
