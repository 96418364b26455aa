"""Issue 24, item 8 (paths) and item 9 (the folder's own build, the emulator's path).

* Item 8: the C back end (``simulate --backend c``, ``compare``) works whatever the cache
  path is: relative and holding spaces, the default under a ``HOME`` with a space, absolute
  with a space, and with the harness sources themselves under a path with a space.  make
  splits paths at spaces, so the build copies the harness and the generated folder into one
  working folder and gives make relative names only; the harness Makefile refuses a path
  with a space instead of building something else.
* Item 9: running ``make`` in a generated folder (and in its ``example/``) makes files a
  later ``generate`` into the same folder must not be blocked by.  The manifest lists what
  the folder's Makefiles make, by exact name (``products``); a regeneration removes those
  (as ``make clean`` would) and still refuses anything else, ``generate --check`` ignores
  them, and ``make clean`` removes exactly them (no longer ``*.o *.a``).
* Item 9: the M4 runner (tests/m4run.py, benchmarks/bench_m4.py) and ``example/Makefile``'s
  ``run-m4`` take the emulator from ``$QEMU`` (else qemu-system-arm on PATH), with a clear
  message when it is missing.
"""

from __future__ import annotations

import json
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import pytest

import cbuild
import m4run
from hardening_io import CLI
from tfcbf_gen.errors import TfcbfError
from tfcbf_gen.io import folders

NAME = "path_one"


@pytest.fixture()
def spec(tmp_path) -> Path:
    p = tmp_path / f"{NAME}.toml"
    p.write_text(cbuild.one_agent_spec(NAME))
    return p


def _cli(*args, cwd, env, timeout=600):
    return subprocess.run(CLI + [str(a) for a in args], capture_output=True, text=True,
                          cwd=cwd, env=env, timeout=timeout)


def _c_backend_works(spec: Path, cwd: Path, env: dict) -> None:
    """simulate --backend c writes its CSV, compare agrees bit for bit (exit 0)."""
    sim = _cli("simulate", spec, "--backend", "c", "-o", "c.csv", cwd=cwd, env=env)
    assert sim.returncode == 0, sim.stderr
    assert (cwd / "c.csv").read_text().startswith("t,")
    cmp = _cli("compare", spec, cwd=cwd, env=env)
    assert cmp.returncode == 0, cmp.stderr
    assert "-> ok" in cmp.stdout, cmp.stdout


def _harness_builds(cache: Path) -> list[Path]:
    return sorted(p for p in (cache / "harness").glob(f"{NAME}-*") if p.is_dir())


# ---------------------------------------------------------------------------- item 8


def test_item8_relative_cache_path_with_spaces(spec, tmp_path):
    work = tmp_path / "work"
    work.mkdir()
    env = cbuild.tfcbf_env(TFCBF_CACHE="relative dir with space")
    _c_backend_works(spec, work, env)
    builds = _harness_builds(work / "relative dir with space")
    assert len(builds) == 1 and (builds[0] / "build" / "harness").is_file(), builds


def test_item8_default_cache_under_a_home_with_a_space(spec, tmp_path):
    home = tmp_path / "x y" / "home"
    home.mkdir(parents=True)
    env = {k: v for k, v in cbuild.tfcbf_env().items() if k != "TFCBF_CACHE"}
    env["HOME"] = str(home)
    _c_backend_works(spec, tmp_path, env)
    assert len(_harness_builds(home / ".cache" / "tfcbf_gen")) == 1


def test_item8_absolute_cache_path_with_a_space(spec, tmp_path):
    cache = tmp_path / "abs cache dir"
    _c_backend_works(spec, tmp_path, cbuild.tfcbf_env(TFCBF_CACHE=str(cache)))
    assert len(_harness_builds(cache)) == 1


def test_item8_harness_sources_under_a_path_with_a_space(tmp_path, monkeypatch):
    """An installed package under a folder with a space (a venv in "My Projects")."""
    from tfcbf_gen import api
    from tfcbf_gen.harness import build
    from tfcbf_gen.harness.folder import controller_files
    from tfcbf_gen.harness.run import harness_dir
    hdir = tmp_path / "site packages" / "harness"
    shutil.copytree(harness_dir(), hdir)
    monkeypatch.setenv("TFCBF_CACHE", str(tmp_path / "a cache"))
    spec = tmp_path / f"{NAME}.toml"
    spec.write_text(cbuild.one_agent_spec(NAME))
    design = api.build(spec)
    exe = build.build(NAME, controller_files(design, api.deltas(design)), hdir)
    out = subprocess.run([str(exe), "-"], capture_output=True, text=True, check=True).stdout
    assert out.startswith("t,") and len(out.splitlines()) > 10


def test_item8_harness_makefile_refuses_a_path_with_a_space(tmp_path):
    """Run by hand with a path make would split: a clear error, not a build of something
    else (the tool itself never passes one)."""
    from tfcbf_gen.harness.run import harness_dir
    gen = tmp_path / "with space" / "paper_example"
    shutil.copytree(cbuild.ROOT / "generated" / "paper_example", gen)
    proc = subprocess.run(["make", "-s", "-C", str(harness_dir()), f"GEN={gen}",
                           "NAME=paper_example", f"BUILD={tmp_path / 'b'}"],
                          capture_output=True, text=True)
    assert proc.returncode != 0
    assert "must be paths without spaces" in proc.stderr, proc.stderr
    assert not (tmp_path / "b").exists()


# ---------------------------------------------------------------------------- item 9


def _tree(root: Path) -> set[str]:
    return {p.relative_to(root).as_posix() for p in root.rglob("*") if not p.is_dir()}


def _make(folder: Path, *targets: str) -> None:
    cbuild.run(["make", "-s", *targets], cwd=folder, quiet=False)


def _generate(spec: Path, out: Path, *extra) -> subprocess.CompletedProcess:
    return _cli("generate", spec, "-o", out, *extra, cwd=spec.parent, env=cbuild.tfcbf_env())


def test_item9_make_products_do_not_block_a_regeneration(spec, tmp_path):
    g = tmp_path / "gen"
    assert _generate(spec, g).returncode == 0
    generated = _tree(g)
    products = set(json.loads((g / "manifest.json").read_text())["products"])
    _make(g, "all", "sim")
    _make(g / "example", "host")
    _make(g / "example", "host", "REAL=float")
    made = _tree(g) - generated
    assert {f"lib{NAME}.a", f"lib{NAME}_sim.a", f"{NAME}.o", "example/example_host",
            "example/example_host_float"} <= made
    assert made <= products, made - products  # every product is listed by name
    proc = _generate(spec, g)
    assert proc.returncode == 0, proc.stderr
    assert "removed the build products" in proc.stderr and f"lib{NAME}.a" in proc.stderr
    assert _tree(g) == generated  # the products went with the old sources
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".gen")] == []


def test_item9_files_of_the_user_still_block_and_nothing_is_deleted(spec, tmp_path):
    g = tmp_path / "gen"
    assert _generate(spec, g).returncode == 0
    _make(g, "all")
    (g / "my_main.o").write_bytes(b"mine")       # an object of the user's, not a product
    (g / "example" / "notes.txt").write_text("mine")
    (g / "build").mkdir()
    before = {p: (g / p).read_bytes() for p in _tree(g)}
    proc = _generate(spec, g)
    assert proc.returncode == 2, proc.stderr
    for name in ("my_main.o", "example/notes.txt", "build/"):
        assert name in proc.stderr, proc.stderr
    assert f"lib{NAME}.a" not in proc.stderr  # a product is not a stranger
    assert {p: (g / p).read_bytes() for p in _tree(g)} == before and (g / "build").is_dir()


def test_item9_a_product_name_holding_a_folder_is_not_a_product(spec, tmp_path):
    g = tmp_path / "gen"
    assert _generate(spec, g).returncode == 0
    (g / f"lib{NAME}.a").mkdir()
    (g / f"lib{NAME}.a" / "keep.txt").write_text("mine")
    proc = _generate(spec, g)
    assert proc.returncode == 2 and f"lib{NAME}.a/" in proc.stderr, proc.stderr
    assert (g / f"lib{NAME}.a" / "keep.txt").read_text() == "mine"


def test_item9_check_ignores_the_products_but_not_the_rest(spec, tmp_path):
    g = tmp_path / "gen"
    assert _generate(spec, g).returncode == 0
    _make(g, "all", "sim")
    _make(g / "example", "host")
    proc = _generate(spec, g, "--check")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    (g / "example" / "extra.c").write_text("")
    proc = _generate(spec, g, "--check")
    assert proc.returncode == 1 and "example/extra.c" in proc.stdout + proc.stderr
    (g / "example" / "extra.c").unlink()
    (g / f"{NAME}.c").write_text("edited\n")
    proc = _generate(spec, g, "--check")
    assert proc.returncode == 1 and f"{NAME}.c" in proc.stdout + proc.stderr
    assert f"lib{NAME}.a" not in proc.stdout + proc.stderr


def test_item9_make_clean_removes_exactly_the_products(spec, tmp_path):
    g = tmp_path / "gen"
    assert _generate(spec, g).returncode == 0
    generated = _tree(g)
    (g / "vendor.o").write_bytes(b"the user's")   # `rm -f *.o *.a` deleted these
    (g / "libvendor.a").write_bytes(b"the user's")
    _make(g, "all", "sim")
    _make(g, "clean")
    assert _tree(g) == generated | {"vendor.o", "libvendor.a"}


def test_item9_the_checked_in_folders_list_their_products():
    for name in ("paper_example", "paper_example_04"):
        doc = json.loads((cbuild.ROOT / "generated" / name / "manifest.json").read_text())
        assert f"lib{name}.a" in doc["products"] and "example/example_host" in doc["products"]
        assert not set(doc["products"]) & set(doc["files"])


def test_item9_a_manifest_whose_products_leave_the_folder_is_not_ours(tmp_path):
    outside = tmp_path / "precious.o"
    outside.write_bytes(b"keep")
    g = tmp_path / "g"
    files = {"a.c": b"int a;\n",
             "manifest.json": json.dumps({"tool": "tfcbf_gen", "files": ["a.c", "manifest.json"],
                                          "products": ["../precious.o"]}).encode()}
    g.mkdir()
    for rel, data in files.items():
        (g / rel).write_bytes(data)
    (g / "a.o").write_bytes(b"x")
    with pytest.raises(TfcbfError, match="not written by tfcbf-gen"):
        folders.write_folder(files, g)
    assert outside.read_bytes() == b"keep" and (g / "a.o").is_file()


# ----------------------------------------------------------------------- item 9: QEMU


def _fake_qemu(folder: Path) -> Path:
    """A stand-in emulator that prints its arguments."""
    folder.mkdir(parents=True, exist_ok=True)
    exe = folder / "fake-qemu"
    exe.write_text("#!/bin/sh\necho fake-qemu \"$@\"\n")
    exe.chmod(exe.stat().st_mode | stat.S_IXUSR)
    return exe


def test_item9_m4run_takes_the_emulator_from_QEMU(tmp_path, monkeypatch):
    fake = _fake_qemu(tmp_path / "my tools")
    monkeypatch.setenv("QEMU", str(fake))
    assert m4run.qemu() == str(fake)
    out = m4run.run(tmp_path / "prog.elf", "m4")
    assert out.startswith("fake-qemu -M mps2-an386 ") and out.split()[-1].endswith("prog.elf")


def test_item9_m4run_says_what_to_do_when_the_emulator_is_missing(tmp_path, monkeypatch):
    monkeypatch.setenv("PATH", str(tmp_path))  # no qemu-system-arm here
    monkeypatch.delenv("QEMU", raising=False)
    with pytest.raises(cbuild.CompilerNotFound, match=r"not on PATH.*QEMU=/path/to/"):
        m4run.qemu()
    monkeypatch.setenv("QEMU", str(tmp_path / "nowhere" / "qemu-system-arm"))
    with pytest.raises(cbuild.CompilerNotFound, match="QEMU=.*is not an executable"):
        m4run.run(tmp_path / "prog.elf", "m4")


def test_item9_example_run_m4_uses_QEMU(tmp_path):
    """`make run-m4 QEMU=...` runs that emulator (a path with a space too); a missing one is
    one clear line and exit status 127 from the recipe."""
    ex = tmp_path / "paper_example" / "example"
    shutil.copytree(cbuild.ROOT / "generated" / "paper_example", ex.parent)
    cbuild.find_tool("arm-none-eabi-gcc")
    fake = _fake_qemu(tmp_path / "emu dir")
    proc = subprocess.run(["make", "-s", "run-m4", "REAL=float", f"QEMU={fake}"], cwd=ex,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("fake-qemu -M mps2-an386 "), proc.stdout
    assert proc.stdout.split()[-2:] == ["-kernel", "example_m4_float.elf"], proc.stdout
    missing = tmp_path / "nowhere" / "qemu-system-arm"
    proc = subprocess.run(["make", "-s", "run-m4", "REAL=float", f"QEMU={missing}"], cwd=ex,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode != 0
    assert f"run-m4: {missing} not found" in proc.stderr and "QEMU=" in proc.stderr


if __name__ == "__main__":
    sys.exit(pytest.main([__file__, "-q"]))
