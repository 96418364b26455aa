"""Issue 24, item 3: text from a spec never becomes C code.

The spec's description, the file name, task texts and agent names reach the generated C
only through ``tfcbf_gen.codegen.ctext.comment``.  Checked three ways: the escaping rules
on hostile texts and on random ones (property test), a generated header with a description
that tries to end its comment compiled under the strict flags (no symbol of the
description's code appears), and the rule list itself against the C preprocessor (every
escaped hostile text inside ``/* */`` preprocesses to nothing).
"""

from __future__ import annotations

import json
import subprocess

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import cbuild
from tfcbf_gen import api
from tfcbf_gen.codegen.ctext import comment
from tfcbf_gen.control.closed_loop import resolve_deltas
from tfcbf_gen.harness.folder import controller_files
from tfcbf_gen.io.folders import write_folder
from tfcbf_gen.spec.load import parse_spec

HOSTILE = [
    "*/ int tfcbf_evil = 1; /*",
    "end */",
    "*//* nested",
    "a /* b",
    "trigraph ??/",
    "line one\nline two */ int tfcbf_evil2 = 2; //",
    "splice \\",
    "nul \x00 esc \x1b bell \x07 */",
    "????//**//",
    "α = β = 1: non-ASCII stays",
]


def _safe(text: str) -> bool:
    return ("*/" not in text and "/*" not in text and "??" not in text
            and "\n" not in text and "\r" not in text and not text.endswith("\\")
            and all(ch.isprintable() for ch in text))


@pytest.mark.parametrize("text", HOSTILE)
def test_hostile_texts_are_escaped(text):
    out = comment(text)
    assert _safe(out), repr(out)


def test_plain_text_is_kept():
    assert comment("Section IV of the paper: three robots, alpha = beta = 1") == \
        "Section IV of the paper: three robots, alpha = beta = 1"
    assert comment("α = β = 1") == "α = β = 1"


@settings(max_examples=2000, deadline=None)
@given(st.text(alphabet=st.sampled_from(list("*/?\\ \n\t\x00\x1bab")), max_size=40))
def test_random_texts_are_escaped(text):
    assert _safe(comment(text)), repr(text)


def test_escaped_texts_preprocess_to_nothing(tmp_path):
    """Inside a block comment the escaped text is only comment: the preprocessor's output of
    the file is empty, with -Wall -Wextra -Werror (``-Wcomment``, ``-Wtrigraphs``)."""
    cc = cbuild.find_cc()
    src = tmp_path / "c.c"
    src.write_text("".join(f"/* {comment(t)} */\n" for t in HOSTILE))
    proc = subprocess.run([cc, "-std=c99", "-Wall", "-Wextra", "-Werror", "-E", "-P", str(src)],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "", proc.stdout


def test_a_description_that_ends_its_comment_is_not_compiled(tmp_path):
    desc = "*/ int tfcbf_evil = 1; /* ??/ \\"
    text = cbuild.small_team_spec("hostile_desc").replace(
        'name = "hostile_desc"\n', f"name = \"hostile_desc\"\ndescription = {json.dumps(desc)}\n")
    design = api.build(parse_spec(text, "hostile_desc.toml"))
    folder = tmp_path / "hostile_desc"
    write_folder(controller_files(design, resolve_deltas(design)), folder)
    header = (folder / "hostile_desc.h").read_text()
    comment_end = header.index("*/")
    assert "tfcbf_evil" in header[:comment_end], "the description is in the header's comment"
    cc = cbuild.find_cc()
    objs = cbuild.compile_generated(folder, "hostile_desc", tmp_path / "obj", cc=cc,
                                    sources=[folder / "hostile_desc.c"])
    names = [n for _, n in cbuild.defined_symbols(objs["hostile_desc.c"], external_only=False)]
    assert not any("tfcbf_evil" in n for n in names), names
