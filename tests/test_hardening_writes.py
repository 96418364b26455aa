"""Issue 13, hardening of file writes: a write never follows a planted link and leaves
nothing half-written, its temporaries are exclusive and unpredictable, modes follow the
umask, concurrent writers never mix, a full disk is a clean error that keeps the old file
(item 1); the C harness reports a write error (item 12).

Output folders (items 2-4) are in tests/test_hardening_folders.py, reads and caches (items
5, 9) in tests/test_hardening_reads.py.

Full-disk cases run on a 256 KiB tmpfs when this machine lets the tests mount one (root in
a container that allows it), else with ENOSPC raised by a patched ``os.fsync``."""

from __future__ import annotations

import errno
import multiprocessing
import os
import subprocess

import numpy as np
import pytest

from hardening_io import SMALL, leftovers, run, small_spec_file
from tfcbf_gen.io import fsio
from tfcbf_gen.io import folders
from tfcbf_gen.errors import TfcbfError
from tfcbf_gen.io.trajio import read_csv, write_csv


@pytest.fixture()
def spec(tmp_path):
    return small_spec_file(tmp_path)


@pytest.fixture()
def full_disk(tmp_path, monkeypatch):
    """A folder on a full file system: a real 256 KiB tmpfs if mountable, else ENOSPC
    from a patched os.fsync (the last step before the rename)."""
    mnt = tmp_path / "tiny"
    mnt.mkdir()
    mounted = os.geteuid() == 0 and subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(mnt)],
        capture_output=True).returncode == 0
    if not mounted:
        real = os.fsync

        def fsync(fd):
            if os.fstat(fd).st_size > 64 * 1024:
                raise OSError(errno.ENOSPC, "No space left on device")
            return real(fd)
        monkeypatch.setattr(os, "fsync", fsync)
    yield mnt
    if mounted:
        subprocess.run(["umount", "-l", str(mnt)], check=False)


# ------------------------------------------------------------------------------ item 1


def test_item1_write_never_follows_a_planted_link(tmp_path):
    victim = tmp_path / "victim"
    victim.write_text("x\n")
    os.symlink(victim, tmp_path / ".t.csv.tmp")  # the fixed name of the old code
    target = tmp_path / "t.csv"
    os.symlink(victim, target)  # and the output name itself a link
    write_csv(target, ["t", "a"], np.array([[0.0, 1.0], [1.0, 2.0]]))
    assert victim.read_text() == "x\n"
    assert not target.is_symlink() and target.read_text().startswith("t,a\n")
    assert leftovers(tmp_path) == [] and (tmp_path / ".t.csv.tmp").is_symlink()


def test_item1_temporaries_are_exclusive_and_unpredictable(tmp_path):
    names = {fsio.temp_name(tmp_path / "f").name for _ in range(100)}
    assert len(names) == 100
    planted = fsio.temp_name(tmp_path / "f")
    planted.write_text("someone else's")
    with pytest.raises(FileExistsError):  # O_EXCL: never opens an existing file
        fsio.create_exclusive(planted)


def test_item1_simulate_c_through_a_planted_link(spec, tmp_path):
    victim = tmp_path / "victim"
    victim.write_text("x\n")
    os.symlink(victim, tmp_path / ".t.csv.tmp")
    proc = run("simulate", spec, "--backend", "c", "-o", "t.csv", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert victim.read_text() == "x\n" and not (tmp_path / "t.csv").is_symlink()
    assert read_csv(tmp_path / "t.csv").data.shape[0] == 801


@pytest.mark.parametrize("umask", [0o022, 0o077, 0o002])
def test_item1_modes_follow_the_umask(tmp_path, umask):
    old = os.umask(umask)
    try:
        fsio.write_bytes(tmp_path / "f.csv", b"x")
        folders.write_folder({"a.c": b"", "manifest.json": b"{}", "example/main.c": b""},
                             tmp_path / "g")
    finally:
        os.umask(old)
    assert (tmp_path / "f.csv").stat().st_mode & 0o777 == 0o666 & ~umask
    assert (tmp_path / "g" / "example" / "main.c").stat().st_mode & 0o777 == 0o666 & ~umask
    assert (tmp_path / "g").stat().st_mode & 0o777 == 0o777 & ~umask


def _writer(path: str, value: int) -> None:
    data = np.column_stack([np.arange(2000.0), np.full(2000, float(value))])
    for _ in range(30):
        write_csv(path, ["t", "v"], data)


def test_item1_concurrent_writers_never_mix(tmp_path):
    path = tmp_path / "t.csv"
    procs = [multiprocessing.get_context("fork").Process(target=_writer, args=(str(path), v))
             for v in (1, 2)]
    for p in procs:
        p.start()
    seen = set()
    while any(p.is_alive() for p in procs):
        if path.exists():
            seen.add(np.unique(read_csv(path).data[:, 1]).tolist().__repr__())
    for p in procs:
        p.join()
    assert seen and seen <= {"[1.0]", "[2.0]"} and leftovers(tmp_path) == []


def test_item1_full_disk_is_a_clean_error_and_keeps_the_old_file(full_disk):
    path = full_disk / "t.csv"
    write_csv(path, ["t", "v"], np.zeros((3, 2)))
    before = path.read_bytes()
    with pytest.raises(TfcbfError, match="No space left on device"):
        write_csv(path, ["t", "v"], np.random.default_rng(0).random((40_000, 2)))
    assert path.read_bytes() == before and leftovers(full_disk) == []


# ----------------------------------------------------------------------------- item 12


def test_item12_c_harness_reports_a_full_disk(tmp_path):
    """The harness writes the CSV to stdout; a write error (here /dev/full) is exit 2 with
    the reason, never exit 0 with a short file."""
    from tfcbf_gen import api
    from tfcbf_gen.harness import run as c_harness
    from tfcbf_gen.spec.load import parse_spec
    design = api.build(parse_spec(SMALL))
    exe = c_harness.build_harness(design, api.deltas(design))
    with open("/dev/full", "wb") as full:
        proc = subprocess.run([str(exe), "-"], stdout=full, stderr=subprocess.PIPE, text=True)
    assert proc.returncode == 2 and "No space left on device" in proc.stderr
