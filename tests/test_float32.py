"""The float32 build of every hand-written runtime file (README "Generated C": the runtime
builds as float32 with ``-DTFCBF_REAL_FLOAT -Wdouble-promotion -Werror``), with gcc and
clang, each source on its own and every header in one translation unit.  (The CasADi
files have their own gates with the firmware build.)"""

from __future__ import annotations

import pytest

import cbuild

SOURCES = sorted(p.name for p in cbuild.RUNTIME_DIR.glob("*.c"))
HEADERS = sorted(p.name for p in cbuild.RUNTIME_DIR.glob("*.h"))
FLOAT = ["TFCBF_REAL_FLOAT"]


def test_the_runtime_is_what_this_file_builds():
    assert {"tfcbf_qp.c", "tfcbf_status.c", "tfcbf_step.c"} <= set(SOURCES)
    assert "-Wdouble-promotion" in cbuild.WARNING_FLAGS and "-Werror" in cbuild.WARNING_FLAGS


@pytest.mark.parametrize("cc_name", ["gcc", "clang"])
@pytest.mark.parametrize("source", SOURCES)
def test_runtime_source_builds_as_float32(cc_name, source, tmp_path):
    cc = cbuild.require_compiler(cc_name)
    for opt in ("-O0", "-O2"):
        cbuild.compile_object(cbuild.RUNTIME_DIR / source, tmp_path / f"{source}{opt}.o",
                              cc=cc, defines=FLOAT, opt=opt)


@pytest.mark.parametrize("cc_name", ["gcc", "clang"])
def test_runtime_headers_build_as_float32(cc_name, tmp_path):
    cc = cbuild.require_compiler(cc_name)
    tu = tmp_path / "headers.c"
    tu.write_text("".join(f'#include "{h}"\n' for h in HEADERS)
                  # fails to compile unless the define made tfcbf_real a float
                  + "typedef char tfcbf_real_is_float[sizeof(tfcbf_real) == sizeof(float) "
                  "? 1 : -1];\n")
    cbuild.compile_object(tu, tmp_path / "headers.o", cc=cc, defines=FLOAT)
