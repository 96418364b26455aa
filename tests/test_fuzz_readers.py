"""Fuzz targets for the two readers of untrusted files (issue 13): the spec reader and the
trajectory CSV reader.  Any input either parses or raises SpecError -- never another
exception, never a hang.

Bounded for CI: ``TFCBF_FUZZ_EXAMPLES`` examples per target (default 150, a few seconds in
all); raise it for a longer local run, e.g. ``TFCBF_FUZZ_EXAMPLES=20000 pytest -q
tests/test_fuzz_readers.py``.  Inputs are derived from the real spec and CSV formats
(mutations of the paper example and of a valid CSV) as well as raw text/bytes.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from tfcbf_gen.errors import SpecError
from tfcbf_gen.spec.load import load_spec, parse_spec
from tfcbf_gen.io.trajio import read_csv

ROOT = Path(__file__).resolve().parents[1]
PAPER = (ROOT / "specs" / "paper_example.toml").read_text()
CSV = "t,a.x0,a.x1,a.u0,a.u1,a.H,a.eps\n" + "".join(
    f"{i * 0.1!r},{i!r}.5,-1e-3,0,0,{-i!r},0\n" for i in range(6))
FUZZ = settings(max_examples=int(os.environ.get("TFCBF_FUZZ_EXAMPLES", "150")), deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])

TOKENS = ["=", "[", "]", "{", "}", ",", '"', "\n", "#", ".", "-", "e", "1e308", "nan", "inf",
          "-inf", "0", "1", "1e-320", "[[agents]]", "[time]", "[barrier]", "&", "|", "(", ")",
          "G[", "F[", "U[", "norm(", "\\", "\ufeff", "\x00", "'''", "\"\"\"", "true"]


@st.composite
def mutated(draw, base: str):
    """``base`` with a few random splices: deletions, duplications, token insertions."""
    text = base
    for _ in range(draw(st.integers(1, 6))):
        i = draw(st.integers(0, len(text)))
        j = draw(st.integers(i, min(len(text), i + 40)))
        kind = draw(st.sampled_from(["delete", "insert", "duplicate", "replace"]))
        if kind == "delete":
            text = text[:i] + text[j:]
        elif kind == "insert":
            text = text[:i] + draw(st.sampled_from(TOKENS) | st.text(max_size=8)) + text[i:]
        elif kind == "duplicate":
            text = text[:j] + text[i:j] + text[j:]
        else:
            text = text[:i] + draw(st.sampled_from(TOKENS)) + text[j:]
    return text


def _parse(text: str) -> None:
    try:
        parse_spec(text, "fuzz.toml")
    except SpecError as exc:
        assert exc.render("fuzz.toml").startswith("fuzz.toml: error: ")


@FUZZ
@given(mutated(PAPER))
def test_fuzz_spec_reader_mutations(text):
    _parse(text)


@FUZZ
@given(st.text(max_size=400))
def test_fuzz_spec_reader_raw_text(text):
    _parse(text)


@FUZZ
@given(st.binary(max_size=300))
def test_fuzz_spec_file_bytes(tmp_path, data):
    p = tmp_path / "f.toml"
    p.write_bytes(data)
    try:
        load_spec(p)
    except SpecError:
        pass


def _read(tmp_path: Path, data: bytes) -> None:
    p = tmp_path / "t.csv"
    p.write_bytes(data)
    try:
        table = read_csv(p)
    except SpecError as exc:
        assert exc.filename == str(p)
        return
    assert table.columns[0] == "t" and table.data.shape[1] == len(table.columns)
    assert table.data.shape[0] >= 1


@FUZZ
@given(mutated(CSV))
def test_fuzz_csv_reader_mutations(tmp_path, text):
    _read(tmp_path, text.encode("utf-8", "surrogatepass"))


@FUZZ
@given(st.binary(max_size=300))
def test_fuzz_csv_reader_bytes(tmp_path, data):
    _read(tmp_path, data)


def test_fuzz_targets_see_both_outcomes(tmp_path):
    """The generators are not degenerate: valid inputs parse, broken ones are refused."""
    parse_spec(PAPER)
    _read(tmp_path, CSV.encode())
    with pytest.raises(SpecError):
        parse_spec(PAPER.replace("[time]", "[time"))
    with pytest.raises(SpecError):
        read_csv_text = tmp_path / "bad.csv"
        read_csv_text.write_text(CSV.replace("0.1", "x", 1))
        read_csv(read_csv_text)
