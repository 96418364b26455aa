"""Issue 13, the file-system items: writes never follow planted links and leave nothing
half-written (item 1), generate never loses a user's file and swaps crash-safely (items
2-4), reads are bounded (item 5), caches are validated (item 9), clear messages (item 12).

Full-disk cases run on a 256 KiB tmpfs when this machine lets the tests mount one (root in
a container that allows it), else with ENOSPC raised by a patched ``os.fsync``."""

from __future__ import annotations

import errno
import hashlib
import json
import multiprocessing
import os
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

import cbuild
from tfcbf_gen.io import cache
from tfcbf_gen.io import fsio
from tfcbf_gen.io import folders
from tfcbf_gen.errors import SpecError, TfcbfError
from tfcbf_gen.spec.load import load_spec
from tfcbf_gen.io.trajio import read_csv, write_csv

CLI = [sys.executable, "-m", "tfcbf_gen"]
ROOT = Path(__file__).resolve().parents[1]
SMALL = cbuild.small_team_spec("hard_team")


def run(*args, cwd=None, timeout=300):
    return subprocess.run(CLI + [str(a) for a in args], capture_output=True, text=True,
                          cwd=cwd, env=cbuild.tfcbf_env(), timeout=timeout)


@pytest.fixture()
def spec(tmp_path):
    p = tmp_path / "hard_team.toml"
    p.write_text(SMALL)
    return p


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if ".tmp-" in p.name or ".new-" in p.name
                  or ".old-" in p.name)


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
    assert _leftovers(tmp_path) == [] and (tmp_path / ".t.csv.tmp").is_symlink()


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
    assert seen and seen <= {"[1.0]", "[2.0]"} and _leftovers(tmp_path) == []


def test_item1_full_disk_is_a_clean_error_and_keeps_the_old_file(full_disk):
    path = full_disk / "t.csv"
    write_csv(path, ["t", "v"], np.zeros((3, 2)))
    before = path.read_bytes()
    with pytest.raises(TfcbfError, match="No space left on device"):
        write_csv(path, ["t", "v"], np.random.default_rng(0).random((40_000, 2)))
    assert path.read_bytes() == before and _leftovers(full_disk) == []


# ------------------------------------------------------------------------- items 2-4


FILES = {"a.c": b"int a;\n", "example/main.c": b"int main(void) { return 0; }\n",
         "manifest.json": json.dumps({"tool": "tfcbf_gen", "files": [
             "a.c", "example/main.c", "manifest.json"]}).encode()}


def test_item2_user_files_are_never_deleted(tmp_path):
    g = tmp_path / "g"
    folders.write_folder(FILES, g)
    (g / "my_main.c").write_text("mine")
    (g / "build").mkdir()
    (g / "example" / "notes.txt").write_text("mine too")
    snapshot = sorted(str(p.relative_to(g)) for p in g.rglob("*"))
    with pytest.raises(TfcbfError) as info:
        folders.write_folder(dict(FILES, **{"a.c": b"int b;\n"}), g)
    for name in ("my_main.c", "build/", "example/notes.txt"):
        assert name in str(info.value)
    assert sorted(str(p.relative_to(g)) for p in g.rglob("*")) == snapshot
    assert (g / "a.c").read_bytes() == b"int a;\n" and (g / "my_main.c").read_text() == "mine"


def test_item2_cli_refuses_with_exit_2_naming_them(spec, tmp_path):
    g = tmp_path / "g"
    assert run("generate", spec, "-o", g).returncode == 0
    (g / "my_main.c").write_text("mine")
    (g / "build").mkdir()
    proc = run("generate", spec, "-o", g)
    assert proc.returncode == 2 and "my_main.c" in proc.stderr and "build/" in proc.stderr
    assert (g / "my_main.c").read_text() == "mine" and (g / "build").is_dir()


def test_item2_subfolders_are_written_and_diffed(tmp_path):
    g = tmp_path / "g"
    folders.write_folder(FILES, g)
    assert folders.diff_folder(FILES, g) == []
    (g / "example" / "main.c").write_text("changed\n")
    (g / "example" / "extra.c").write_text("")
    diff = "\n".join(folders.diff_folder(FILES, g))
    assert "g/example/main.c (on disk)" in diff and "extra file): example/extra.c" in diff
    shrunk = {k: v for k, v in FILES.items() if k != "example/main.c"}
    shrunk["manifest.json"] = json.dumps({"tool": "tfcbf_gen",
                                          "files": ["a.c", "manifest.json"]}).encode()
    (g / "example" / "extra.c").unlink()
    folders.write_folder(shrunk, g)  # a file the new generation drops disappears, with its folder
    assert sorted(p.name for p in g.iterdir()) == ["a.c", "manifest.json"]


def test_item3_symlinked_target_regenerates_the_linked_folder(tmp_path):
    real = tmp_path / "real"
    link = tmp_path / "link"
    folders.write_folder(FILES, real)
    os.symlink(real, link)
    folders.write_folder(dict(FILES, **{"a.c": b"int c;\n"}), link)
    assert link.is_symlink() and (real / "a.c").read_bytes() == b"int c;\n"
    assert _leftovers(tmp_path) == []
    os.symlink(tmp_path / "nowhere", tmp_path / "dangling")
    with pytest.raises(TfcbfError, match="not a folder"):
        folders.write_folder(FILES, tmp_path / "dangling")


def test_item3_current_directory_is_refused(spec, tmp_path):
    proc = run("generate", spec, "-o", ".", cwd=tmp_path)
    assert proc.returncode == 2 and "current directory" in proc.stderr
    assert list(tmp_path.iterdir()) == [spec]


def test_item3_undeletable_old_file_is_a_note_not_a_failure(tmp_path, monkeypatch):
    g = tmp_path / "g"
    folders.write_folder(FILES, g)
    real_unlink = os.unlink
    monkeypatch.setattr(os, "unlink", lambda p, *a, **k: (_ for _ in ()).throw(
        PermissionError(errno.EACCES, "denied")) if str(p).endswith("a.c") else real_unlink(p))
    folders.write_folder(dict(FILES, **{"a.c": b"int d;\n"}), g)  # no exception
    assert (g / "a.c").read_bytes() == b"int d;\n"


def test_item4_interrupted_build_leaves_the_old_folder(tmp_path, monkeypatch):
    g = tmp_path / "g"
    folders.write_folder(FILES, g)
    calls = []
    real = fsio.create_exclusive

    def dying(path):
        calls.append(path)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(path)
    monkeypatch.setattr(folders, "create_exclusive", dying)
    with pytest.raises(KeyboardInterrupt):
        folders.write_folder(dict(FILES, **{"a.c": b"new\n"}), g)
    assert (g / "a.c").read_bytes() == b"int a;\n" and _leftovers(tmp_path) == []


def test_item4_failure_between_two_renames_puts_the_old_folder_back(tmp_path, monkeypatch):
    """Without RENAME_EXCHANGE the swap is two renames; an error between them restores."""
    g = tmp_path / "g"
    folders.write_folder(FILES, g)
    monkeypatch.setattr(folders, "_renameat2", lambda *a: False)
    real = os.rename

    def second_fails(src, dst):
        if ".new-" in str(src):
            raise KeyboardInterrupt
        real(src, dst)
    monkeypatch.setattr(os, "rename", second_fails)
    with pytest.raises(KeyboardInterrupt):
        folders.write_folder(dict(FILES, **{"a.c": b"new\n"}), g)
    assert (g / "a.c").read_bytes() == b"int a;\n" and _leftovers(tmp_path) == []


def test_item4_kill_leftovers_are_recovered_by_the_next_run(tmp_path, capfd):
    """A kill -9 between the two renames leaves no handler to run: the target is missing,
    the old folder is .g.old-*, a partial .g.new-* may exist.  The next run restores the old
    folder, removes the partial one, says so, then regenerates."""
    g = tmp_path / "g"
    folders.write_folder(FILES, g)
    os.rename(g, tmp_path / ".g.old-0123456789abcdef")
    (tmp_path / ".g.new-deadbeef").mkdir()
    (tmp_path / ".g.new-deadbeef" / "a.c").write_text("partial")
    folders.write_folder(dict(FILES, **{"a.c": b"new\n"}), g)
    err = capfd.readouterr().err
    assert "restored" in err and "removed .g.new-deadbeef" in err
    assert (g / "a.c").read_bytes() == b"new\n" and _leftovers(tmp_path) == []


def test_item4_exchange_keeps_the_target_present(tmp_path, monkeypatch):
    """With RENAME_EXCHANGE (Linux) the target is never missing: watch it during swaps."""
    g = tmp_path / "g"
    folders.write_folder(FILES, g)
    seen_missing = []
    real = folders._renameat2

    def watched(src, dst, flags):
        ok = real(src, dst, flags)
        seen_missing.append(not (g / "manifest.json").exists())
        return ok
    monkeypatch.setattr(folders, "_renameat2", watched)
    for i in range(5):
        folders.write_folder(dict(FILES, **{"a.c": f"int v{i};\n".encode()}), g)
    assert seen_missing == [False] * 5


def _regenerate(path: str, value: int) -> None:
    for _ in range(10):
        folders.write_folder(dict(FILES, **{"a.c": f"int v{value};\n".encode()}), path)


def test_item4_concurrent_generations_serialise(tmp_path):
    g = tmp_path / "g"
    ctx = multiprocessing.get_context("fork")
    procs = [ctx.Process(target=_regenerate, args=(str(g), v)) for v in range(3)]
    for p in procs:
        p.start()
    for p in procs:
        p.join()
    assert [p.exitcode for p in procs] == [0, 0, 0]
    assert (g / "a.c").read_text() in {f"int v{v};\n" for v in range(3)}
    assert folders.diff_folder(dict(FILES, **{"a.c": (g / "a.c").read_bytes()}), g) == []
    assert _leftovers(tmp_path) == []


# ------------------------------------------------------------------------------ item 5


@pytest.mark.parametrize("path", ["/dev/zero", "fifo", "dir"])
def test_item5_spec_reads_regular_files_only_without_hanging(tmp_path, path):
    if path == "fifo":
        path = tmp_path / "fifo"
        os.mkfifo(path)
    elif path == "dir":
        path = tmp_path
    t0 = time.monotonic()
    with pytest.raises(SpecError, match="not a regular file"):
        load_spec(path)
    with pytest.raises(SpecError, match="not a regular file"):
        read_csv(path)
    assert time.monotonic() - t0 < 5


def test_item5_size_limit_does_not_trust_stat(tmp_path, monkeypatch):
    p = tmp_path / "big"
    p.write_bytes(b"#" * 5000)
    monkeypatch.setattr(os, "stat", lambda *a, **k: os.stat_result((0o100644,) + (0,) * 9))
    with pytest.raises(fsio.ReadError, match="larger than 4096 bytes"):
        fsio.read_bytes(p, 4096)


def test_item5_csv_reader_streams(tmp_path):
    """Peak memory while reading N rows is about the returned array, not ~2.3 kB per row."""
    rows, cols = 200_000, 9
    p = tmp_path / "long.csv"
    with open(p, "w") as fh:
        fh.write("t," + ",".join(f"a.x{i}" for i in range(cols - 1)) + "\n")
        line = "," + ",".join(["0.123456789012345"] * (cols - 1)) + "\n"
        for i in range(rows):
            fh.write(f"{i}{line}")
    tracemalloc.start()
    table = read_csv(p)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    array = rows * cols * 8
    assert table.data.shape == (rows, cols)
    assert peak < 2.5 * array, f"peak {peak / 1e6:.1f} MB for a {array / 1e6:.1f} MB array"


def test_item5_csv_row_cap(tmp_path, monkeypatch):
    from tfcbf_gen.io import trajio as trajio
    monkeypatch.setattr(trajio, "MAX_ROWS", 3)
    p = tmp_path / "t.csv"
    p.write_text("t,v\n" + "".join(f"{i},0\n" for i in range(5)))
    with pytest.raises(SpecError, match="more than 3 samples") as info:
        read_csv(p)
    assert info.value.filename == str(p)


# ------------------------------------------------------------------------------ item 9


def _entry(tmp_path):
    return tmp_path / "e.json"


def test_item9_cache_entries_are_validated(tmp_path):
    path = _entry(tmp_path)
    assert cache.store(path, "k", {"a": 1.0})
    assert cache.load(path, "k", lambda p: True) == {"a": 1.0}
    assert cache.load(path, "other key", lambda p: True) is None
    doc = json.loads(path.read_text())
    doc["payload"]["a"] = 2.0  # edited without the checksum
    path.write_text(json.dumps(doc))
    assert cache.load(path, "k", lambda p: True) is None
    path.write_text(path.read_text()[:20])  # truncated
    assert cache.load(path, "k", lambda p: True) is None


def test_item9_nan_or_missing_agent_in_delta_cache_is_recomputed(spec, tmp_path):
    spec.write_text(SMALL.replace("delta = 0.5", 'delta = "auto"')
                    .replace('delta_method = "fixed"', 'delta_method = "trajectory"'))
    g = tmp_path / "g"
    assert run("generate", spec, "-o", g).returncode == 0
    good = json.loads((g / "manifest.json").read_text())
    entries = list((cbuild.tfcbf_cache_dir() / "deltas").glob("hard_team-*.json"))
    assert entries
    for poison in ("nan", "missing"):
        for e in entries:
            doc = json.loads(e.read_text())
            name = sorted(doc["payload"])[0]
            if poison == "nan":  # with a checksum that matches it (computed allowing NaN)
                doc["payload"][name]["value"] = float("nan")
                text = json.dumps(doc["payload"], sort_keys=True, separators=(",", ":"))
                doc["sha256"] = hashlib.sha256(text.encode()).hexdigest()
            else:
                del doc["payload"][name]
                doc["sha256"] = cache._digest(doc["payload"])
            e.write_text(json.dumps(doc))
        proc = run("generate", spec, "-o", g)
        assert proc.returncode == 0, proc.stderr
        assert json.loads((g / "manifest.json").read_text()) == good
        assert "nan" not in (g / "hard_team.c").read_text()


def test_item9_truncated_harness_is_rebuilt(spec, tmp_path):
    assert run("simulate", spec, "--backend", "c", "-o", tmp_path / "a.csv").returncode == 0
    exes = list((cbuild.tfcbf_cache_dir() / "harness").glob("hard_team-*/build/harness"))
    assert exes
    for exe in exes:
        exe.write_bytes(exe.read_bytes()[:100])
    proc = run("simulate", spec, "--backend", "c", "-o", tmp_path / "b.csv")
    assert proc.returncode == 0, proc.stderr
    assert "building the C harness" in proc.stderr
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()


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
