"""Issue 13, hardening of the generated output folder (items 2-4): generate never deletes a
user's file (it refuses, naming them), writes and diffs subfolders, follows a symlinked
target but refuses the current directory, and swaps the folder crash-safely: an interrupted
or failed swap leaves the old folder, a kill's leftovers are recovered by the next run, the
target is never missing with RENAME_EXCHANGE, concurrent generations serialise.

Single-file writes are in tests/test_hardening_writes.py."""

from __future__ import annotations

import errno
import json
import multiprocessing
import os

import pytest

from hardening_io import leftovers, run, small_spec_file
from tfcbf_gen.io import fsio
from tfcbf_gen.io import folders
from tfcbf_gen.errors import TfcbfError


@pytest.fixture()
def spec(tmp_path):
    return small_spec_file(tmp_path)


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
    assert leftovers(tmp_path) == []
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
    assert (g / "a.c").read_bytes() == b"int a;\n" and leftovers(tmp_path) == []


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
    assert (g / "a.c").read_bytes() == b"int a;\n" and leftovers(tmp_path) == []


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
    assert (g / "a.c").read_bytes() == b"new\n" and leftovers(tmp_path) == []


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
    assert leftovers(tmp_path) == []


# ------------------------------------------------------- issue 24, item 1 (data loss)


def _planted(g, listed: list[str]) -> None:
    """A folder that looks generated, with a manifest.json listing ``listed`` too."""
    folders.write_folder(FILES, g)
    doc = {"tool": "tfcbf_gen", "files": ["a.c", "example/main.c", "manifest.json", *listed]}
    (g / "manifest.json").write_text(json.dumps(doc))


@pytest.mark.parametrize("how", ["absolute", "dotdot", "dotdot-inside"])
def test_a_planted_manifest_never_deletes_outside_the_folder(spec, tmp_path, how):
    """generate replaces a folder it wrote before by deleting what its manifest lists: a
    manifest that names a file outside the folder makes the folder not ours (refused, exit
    2, nothing changed), so nothing outside is touched."""
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    g = tmp_path / "out" / "g"
    g.parent.mkdir()
    listed = {"absolute": str(victim), "dotdot": "../../victim.txt",
              "dotdot-inside": "example/../../../victim.txt"}[how]
    _planted(g, [listed])
    before = sorted(str(p.relative_to(g)) for p in g.rglob("*"))
    proc = run("generate", spec, "-o", g)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    assert victim.read_text() == "precious"
    assert sorted(str(p.relative_to(g)) for p in g.rglob("*")) == before


def test_a_manifest_entry_through_a_link_deletes_nothing_behind_it(tmp_path):
    """Even a manifest that lists only names inside the folder removes only what is really
    in it: a name through a symbolic link inside the folder is never deleted."""
    outside = tmp_path / "outside"
    outside.mkdir()
    (outside / "main.c").write_text("precious")
    g = tmp_path / "g"
    folders.write_folder(FILES, g)
    (g / "example" / "main.c").unlink()
    (g / "example").rmdir()
    (g / "example").symlink_to(outside, target_is_directory=True)
    assert folders._remove_generated(g) == ["example"]  # the link is left, and said so
    assert (outside / "main.c").read_text() == "precious"
    with pytest.raises(TfcbfError):  # and a generation refuses the folder (the link is not ours)
        folders.write_folder(FILES, g)


@pytest.mark.parametrize("rel, ok", [("a.c", True), ("example/main.c", True), ("", False),
                                     ("/etc/passwd", False), ("../x", False), ("a/../b", False),
                                     ("a//b", False), ("./a", False), ("a\\b", False),
                                     ("a\0b", False)])
def test_confined_names(rel, ok):
    assert folders.confined(rel) is ok


@pytest.mark.parametrize("target_exists", [True, False])
def test_a_planted_link_at_a_leftover_name_deletes_nothing_behind_it(tmp_path, target_exists):
    """A symbolic link beside the target named like an interrupted run's leftover
    (``.g.old-*``) pointing at another generated folder: the next generation neither
    empties it nor restores it as the target; the folder behind it keeps every file."""
    other = tmp_path / "elsewhere" / "other"
    folders.write_folder(FILES, other)
    before = sorted(str(p.relative_to(other)) for p in other.rglob("*"))
    out = tmp_path / "out"
    out.mkdir()
    g = out / "g"
    if target_exists:
        folders.write_folder(FILES, g)
    (out / ".g.old-planted").symlink_to(other, target_is_directory=True)
    (out / ".g.new-planted").symlink_to(other, target_is_directory=True)
    folders.write_folder(dict(FILES, **{"a.c": b"int c;\n"}), g)
    assert sorted(str(p.relative_to(other)) for p in other.rglob("*")) == before
    assert (other / "a.c").read_bytes() == b"int a;\n"
    assert not g.is_symlink() and (g / "a.c").read_bytes() == b"int c;\n"
    assert (out / ".g.old-planted").is_symlink()  # left alone, and said so
