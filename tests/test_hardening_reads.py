"""Issue 13, hardening of what is read back: spec and CSV reads are bounded (regular
files only, a size limit that does not trust stat, a streaming CSV reader, a row cap; item
5), and cache entries are validated (checksummed entries, poisoned delta estimates
recomputed, a truncated harness executable rebuilt; item 9).

Writes and output folders are in tests/test_hardening_writes.py and
tests/test_hardening_folders.py."""

from __future__ import annotations

import hashlib
import json
import os
import time
import tracemalloc

import pytest

import cbuild
from hardening_io import SMALL, run, small_spec_file
from tfcbf_gen.io import cache
from tfcbf_gen.io import fsio
from tfcbf_gen.errors import SpecError
from tfcbf_gen.spec.load import load_spec
from tfcbf_gen.io.trajio import read_csv


@pytest.fixture()
def spec(tmp_path):
    return small_spec_file(tmp_path)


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
