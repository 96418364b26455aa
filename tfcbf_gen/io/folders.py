"""Writing and diffing a generated folder: crash-safe swap, user files never deleted, a lock.

:func:`write_folder` replaces a folder ``out`` by exactly a set of generated files
(relative POSIX paths, sub-folders allowed: ``example/main.c``):

* **Nothing of the user's is deleted.**  ``out`` must be absent, empty, or a folder an
  earlier generation wrote (it holds our ``manifest.json``) and that holds nothing but the
  files that manifest lists: its ``files`` (what generation wrote) and its ``products``
  (what the folder's own Makefiles make, by exact name: ``<name>.o``, ``lib<name>.a``,
  ``example/example_host``, ...; derived from the listed files, so they are removed with
  them, as ``make clean`` would, and ``make`` rebuilds them).  A file or folder the user
  added (``my_main.c``, ``build/``) makes generation refuse
  (:class:`~tfcbf_gen.errors.TfcbfError`, exit 2), naming them, with nothing changed: move
  them out, or generate elsewhere.
* **Crash-safe.**  The new folder is built beside ``out`` (``.<name>.new-<random>``, files
  ``fsync``-ed), then swapped in with one ``renameat2(RENAME_EXCHANGE)`` (Linux >= 3.15):
  at every instant ``out`` is the complete old or the complete new folder.  The old folder,
  now under the temporary name, is then removed file by file from its manifest.  Where the
  exchange is not available (other kernels, some network file systems) the swap is two
  renames, ``out -> .<name>.old-<random>`` then the new folder to ``out``; a crash between
  them leaves ``out`` missing and the old folder under that name, and the next run puts it
  back before doing anything else.
* **Leftovers** of an interrupted run (``.<name>.new-*``, ``.<name>.old-*``) are removed by
  the next run on the same target, which says so on stderr.
* **Concurrent runs** on one target serialise on a lock file (``fcntl.flock``) in the cache
  root, keyed by the target's absolute path; the second waits, saying so.
* **Symbolic links.**  If ``out`` itself is a symbolic link to a folder, the folder it points
  to is the target (the link stays a link and keeps pointing at the regenerated folder); a
  link to anything else is refused.  Links inside the tree are never followed.
* The current directory (``-o .``) or a folder containing it is refused: it cannot be
  swapped under the running shell.
"""

from __future__ import annotations

import contextlib
import ctypes
import difflib
import errno
import glob
import hashlib
import json
import os
import shutil
import stat
import sys
import tempfile
from pathlib import Path, PurePosixPath
from typing import Iterator

from ..errors import TfcbfError
from .fsio import cache_root, create_exclusive, describe, read_bytes, temp_name, write_error

MANIFEST = "manifest.json"
_AT_FDCWD = -100
_RENAME_NOREPLACE, _RENAME_EXCHANGE = 1, 2


def _note(text: str) -> None:
    sys.stderr.write(f"note: {text}\n")


# ------------------------------------------------------------------------- renameat2


def _renameat2(src: Path, dst: Path, flags: int) -> bool:
    """renameat2(2); False when the kernel, libc or file system does not offer ``flags``."""
    try:
        fn = ctypes.CDLL(None, use_errno=True).renameat2
    except (AttributeError, OSError):
        return False
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    if fn(_AT_FDCWD, os.fsencode(src), _AT_FDCWD, os.fsencode(dst), flags) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP):
        return False
    raise OSError(err, os.strerror(err), str(dst))


# ---------------------------------------------------------------------- folder contents


def _tree(root: Path) -> tuple[set[str], set[str]]:
    """(files, folders) under ``root`` as relative POSIX paths; links are files, unfollowed."""
    files, dirs = set(), set()
    for here, subdirs, names in os.walk(root, followlinks=False):
        rel = PurePosixPath(Path(here).relative_to(root).as_posix())
        for d in list(subdirs):
            p = Path(here, d)
            (files if p.is_symlink() else dirs).add(str(rel / d))
        files.update(str(rel / n) for n in names)
    return {f.removeprefix("./") for f in files}, {d.removeprefix("./") for d in dirs}


MAX_MANIFEST_BYTES = 1 << 20  # a manifest lists some twenty files


def confined(rel: str) -> bool:
    """``rel`` names a place inside a folder: a relative POSIX path, no ``..``, no empty, ``.``
    or backslash part.  Every name the tool writes or deletes in an output folder is one."""
    p = PurePosixPath(rel)
    return (bool(rel) and not p.is_absolute() and "\\" not in rel and "\0" not in rel
            and all(part not in ("", ".", "..") for part in rel.split("/")))


def _listed(doc) -> tuple[set[str], set[str]] | None:
    """(files, products) of a parsed manifest, or None if it is not ours: ``files`` a list
    of confined names, ``products`` (absent in manifests of earlier versions) too."""
    if not isinstance(doc, dict) or doc.get("tool") != "tfcbf_gen":
        return None
    files, products = doc.get("files"), doc.get("products", [])
    if not isinstance(files, list) or not isinstance(products, list):
        return None
    if not all(isinstance(f, str) and confined(f) for f in files + products):
        return None
    return set(files) | {MANIFEST}, set(products) - set(files) - {MANIFEST}


def _manifest(root: Path) -> tuple[set[str], set[str]] | None:
    """(files, products) our manifest in ``root`` lists, or None if it is not our manifest.
    A manifest that names anything outside ``root`` (an absolute path, ``..``) is not ours:
    a planted ``manifest.json`` must not make generation delete files elsewhere."""
    try:
        return _listed(json.loads(read_bytes(root / MANIFEST, MAX_MANIFEST_BYTES, "manifest")))
    except (OSError, ValueError, TfcbfError):  # a FIFO, huge or not ours
        return None


def _manifest_files(root: Path) -> set[str] | None:
    """Every name our manifest in ``root`` lists (files and products), or None."""
    listed = _manifest(root)
    return None if listed is None else listed[0] | listed[1]


def _products_present(root: Path) -> list[str]:
    """The build products (the manifest's ``products``) really inside ``root``."""
    listed = _manifest(root)
    return sorted(listed[1] & _tree(root)[0]) if listed else []


def _foreign(root: Path) -> list[str] | None:
    """What in ``root`` no generation wrote; None if ``root`` has entries but no manifest."""
    files, dirs = _tree(root)
    if not files and not dirs:
        return []
    ours = _manifest_files(root)
    if ours is None:
        return None
    parents = {str(p) for f in ours for p in PurePosixPath(f).parents if str(p) != "."}
    extra = sorted(files - ours) + sorted(d + "/" for d in dirs - parents)
    return [e for e in extra if not any(e.startswith(x) for x in extra if x.endswith("/")
                                        and x != e)]


def _remove_generated(root: Path) -> list[str]:
    """Delete the files ``root``'s manifest lists and the folders left empty; what is left.
    ``root`` itself must be a real folder: a symbolic link (one planted at a leftover's name,
    ``.<name>.old-*``) is never followed, and nothing behind it is deleted."""
    if not _real_folder(root):
        return [root.name]
    ours = _manifest_files(root) or set()
    files, _ = _tree(root)  # what is really inside root, links unfollowed
    for rel in sorted(ours & files):  # never a name through a link or outside the folder
        with contextlib.suppress(FileNotFoundError):
            os.unlink(root / rel)
    _, dirs = _tree(root)
    for d in sorted(dirs, key=lambda s: -s.count("/")):
        with contextlib.suppress(OSError):
            os.rmdir(root / d)
    with contextlib.suppress(OSError):
        os.rmdir(root)
    return sorted(_tree(root)[0]) if root.exists() else []


# ----------------------------------------------------------------------------- locking


@contextlib.contextmanager
def target_lock(target: Path) -> Iterator[None]:
    """Hold an exclusive ``flock`` for ``target`` (absolute path) while the body runs."""
    import fcntl
    real = Path(os.path.realpath(target.parent)) / target.name  # one lock per folder
    key = hashlib.sha256(os.fsencode(real)).hexdigest()[:32]
    try:
        folder = cache_root() / "locks"
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / f"{key}.lock"
        fd = os.open(path, os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0), 0o666)
    except OSError:  # no usable cache root: lock beside the target instead
        path = target.with_name(f".{target.name}.lock")
        fd = os.open(path, os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0), 0o666)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            _note(f"waiting for another tfcbf-gen run writing {target}")
            fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # releases the lock; the file stays (deleting it would race)


def _real_folder(path: Path) -> bool:
    """``path`` is a folder and not a symbolic link to one."""
    try:
        return stat.S_ISDIR(os.lstat(path).st_mode)
    except OSError:
        return False


def _recover(target: Path) -> None:
    """Undo or clean what an interrupted run on ``target`` left beside it.  Only real
    folders count as leftovers: a symbolic link at a leftover's name is neither restored as
    the target nor emptied (it would lead to files outside the target); it is reported."""
    parent = target.parent
    stem = glob.escape(f".{target.name}")
    for p in [*parent.glob(f"{stem}.old-*"), *parent.glob(f"{stem}.new-*")]:
        if not _real_folder(p):
            _note(f"left {p} alone: it is not a folder an interrupted run left (a link or a "
                  "file); remove it yourself")
    olds = sorted((p for p in parent.glob(f"{stem}.old-*") if _real_folder(p)),
                  key=lambda p: p.stat().st_mtime)
    if not os.path.lexists(target) and olds:
        os.rename(olds[-1], target)
        _note(f"restored {target} from {olds[-1].name}, left by an interrupted run")
        olds = olds[:-1]
    for p in (p for p in parent.glob(f"{stem}.new-*") if _real_folder(p)):
        shutil.rmtree(p, ignore_errors=True)
        _note(f"removed {p.name}, a partial folder left by an interrupted run")
    for p in olds:
        kept = _remove_generated(p)
        _note(f"removed {p.name}, left by an interrupted run" if not kept else
              f"{p} (left by an interrupted run) still holds {', '.join(kept[:5])}")


# ------------------------------------------------------------------------------ writing


def _target(out: Path) -> Path:
    """The absolute folder to replace (a link to a folder is followed once)."""
    if out.is_symlink():
        real = Path(os.path.realpath(out))
        if not real.is_dir():
            raise TfcbfError(f"{out} is a symbolic link to {real}, which is not a folder")
        target = real
    else:
        target = Path(os.path.abspath(out))
    if os.path.lexists(target) and not target.is_dir():
        raise TfcbfError(f"{out} exists and is not a directory; give a folder for the C files")
    cwd = Path.cwd().resolve()
    real = target.resolve()
    if real == cwd or real in cwd.parents or target.parent == target:
        raise TfcbfError(f"{out} is the current directory or contains it; generation replaces "
                         "the whole folder, so give a subfolder (e.g. -o gen)")
    return target


def _check_names(files: dict[str, bytes]) -> None:
    for rel in files:
        if not confined(rel):
            raise TfcbfError(f"internal: generated file name {rel!r} is not a relative path")


def _build(files: dict[str, bytes], new: Path) -> None:
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(new, 0o777 & ~umask)  # mkdtemp makes 0700; a generated folder is ordinary
    for rel in sorted(files):
        path = new / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        fd = create_exclusive(path)
        with os.fdopen(fd, "wb") as fh:
            fh.write(files[rel])
            fh.flush()
            os.fsync(fh.fileno())


def write_folder(files: dict[str, bytes], out: str | Path) -> Path:
    """Replace the folder ``out`` by exactly ``files`` (see the module docstring); returns
    the folder written (``out``'s target if ``out`` is a link)."""
    out = Path(out)
    _check_names(files)
    target = _target(out)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise write_error(exc, out, "the folder") from None
    with target_lock(target):
        try:
            _recover(target)
        except OSError as exc:
            raise TfcbfError(f"cannot clean up after an interrupted run on {out}: "
                             f"{describe(exc)}") from None
        if target.is_dir():
            extra = _foreign(target)
            if extra is None:
                raise TfcbfError(f"{out} is not empty and was not written by tfcbf-gen (no "
                                 "manifest.json of ours); generation replaces the whole folder, "
                                 "so give a new or empty folder")
            if extra:
                shown = ", ".join(extra[:10]) + (f" and {len(extra) - 10} more"
                                                 if len(extra) > 10 else "")
                raise TfcbfError(f"{out} holds files tfcbf-gen did not write: {shown}; "
                                 "generation replaces the whole folder and never deletes them: "
                                 "move them out of it (nothing was changed)")
        built = _products_present(target) if target.is_dir() else []
        _swap_in(files, out, target)
        if built:
            _note(f"removed the build products of the earlier folder's Makefiles "
                  f"({', '.join(built[:5])}{' ...' if len(built) > 5 else ''}): make "
                  "rebuilds them from the new sources")
    return target


def _swap_in(files: dict[str, bytes], out: Path, target: Path) -> None:
    try:
        new = Path(tempfile.mkdtemp(prefix=f".{target.name}.new-", dir=target.parent))
    except OSError as exc:
        raise write_error(exc, out, "the folder") from None
    old = None
    try:
        _build(files, new)
        if not target.is_dir():
            if not _renameat2(new, target, _RENAME_NOREPLACE):
                os.rename(new, target)
        elif _renameat2(new, target, _RENAME_EXCHANGE):
            old = new  # the exchange put the previous folder at the temporary name
        else:
            old = temp_name(target, "old")
            os.rename(target, old)
            os.rename(new, target)
    except BaseException as exc:
        if old != new:
            shutil.rmtree(new, ignore_errors=True)
        if old is not None and old != new and not os.path.lexists(target):
            os.rename(old, target)  # the first of the two renames happened: undo it
        if isinstance(exc, OSError):
            raise write_error(exc, out, "the folder", f"; {out} is unchanged") from None
        raise
    if old is not None:
        try:
            kept = _remove_generated(old)
        except OSError as exc:
            kept = [describe(exc)]
        if kept:
            _note(f"{out} was written, but the previous version at {old} could not be fully "
                  f"removed ({', '.join(kept[:5])}); the next run retries")


# ------------------------------------------------------------------------------ diffing


def diff_folder(files: dict[str, bytes], out: str | Path, max_lines: int = 200) -> list[str]:
    """Unified diff between ``out`` on disk (sub-folders included) and a fresh generation;
    empty if identical.  A file on disk that is not generated is reported as extra, except
    the build products the fresh manifest lists (what ``make`` in the folder made: not a
    difference of the generated sources, and a regeneration removes them)."""
    out = Path(out)
    lines: list[str] = []
    on_disk = _tree(out)[0] if out.is_dir() else set()
    try:
        listed = _listed(json.loads(files.get(MANIFEST, b"")))
    except ValueError:
        listed = None
    if listed is not None:
        on_disk -= listed[1] - set(files)
    for rel in sorted(set(files) | on_disk):
        new = files.get(rel)
        path = out / rel
        old = path.read_bytes() if path.is_file() and not path.is_symlink() else None
        if old == new:
            continue
        if old is None:
            lines.append(f"missing: {rel}")
        elif new is None:
            lines.append(f"not generated (extra file): {rel}")
        else:
            lines += difflib.unified_diff(old.decode(errors="replace").splitlines(),
                                          new.decode(errors="replace").splitlines(),
                                          f"{out.name}/{rel} (on disk)",
                                          f"{out.name}/{rel} (fresh)", lineterm="", n=2)
    if len(lines) > max_lines:
        lines = lines[:max_lines] + [f"... ({len(lines) - max_lines} more lines)"]
    return lines
