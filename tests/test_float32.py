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


@pytest.mark.parametrize("cc_name", ["gcc", "clang"])
def test_float_rho_is_accurate_and_needs_no_powf(cc_name, tmp_path):
    """The float build of tfcbf_rho writes r^gamma = exp(gamma log r) (no powf: ~280
    instructions per step and 1.9 KB of flash on a Cortex-M4F).  Against the exact value
    (double pow of the same float inputs) each term is within its stated relative error
    (3 |gamma log r| + 2) 2^-24, the weighted sum within that plus three roundings; the sign
    is odd, rho(0) = 0; overflow to +inf where r^gamma1 exceeds FLT_MAX; the double build
    still calls pow (the Python reference's operation)."""
    import ctypes
    import math

    import numpy as np

    cc = cbuild.require_compiler(cc_name)
    src = [cbuild.RUNTIME_DIR / "tfcbf_step.c", cbuild.RUNTIME_DIR / "tfcbf_qp.c",
           cbuild.RUNTIME_DIR / "tfcbf_status.c"]
    lib = ctypes.CDLL(str(cbuild.build_shared(src, tmp_path / "rho.so", cc=cc, defines=FLOAT)))
    f = lib.tfcbf_rho
    f.argtypes = [ctypes.c_float] * 5
    f.restype = ctypes.c_float
    obj = cbuild.compile_object(cbuild.RUNTIME_DIR / "tfcbf_step.c", tmp_path / "step_f.o",
                                cc=cc, defines=FLOAT, opt="-O2")
    undefined = cbuild.undefined_symbols(obj)
    assert "powf" not in undefined and {"expf", "logf"} <= set(undefined), undefined
    dbl = cbuild.compile_object(cbuild.RUNTIME_DIR / "tfcbf_step.c", tmp_path / "step_d.o",
                                cc=cc, opt="-O2")
    assert "pow" in cbuild.undefined_symbols(dbl)

    u = 2.0 ** -24
    worst = ratio = 0.0
    for mu in (1.5, 4.0, 11.0):
        g1, g2 = (float(np.float32(1.0 + 1.0 / mu)), float(np.float32(1.0 - 1.0 / mu)))
        for alpha, beta in ((1.0, 1.0), (0.37, 2.5)):
            for r in np.geomspace(1e-6, 1e6, 241).astype(np.float32):
                r = float(r)
                t1, t2 = alpha * r ** g1, beta * r ** g2
                exact = t1 + t2
                got = f(r, alpha, beta, g1, g2)
                assert f(-r, alpha, beta, g1, g2) == -got
                err1 = (3.0 * abs(g1 * math.log(r)) + 2.0) * u
                err2 = (3.0 * abs(g2 * math.log(r)) + 2.0) * u
                bound = (t1 * err1 + t2 * err2) + 3.0 * u * exact
                assert abs(got - exact) <= bound, (mu, alpha, r, got, exact)
                worst = max(worst, abs(got - exact) / exact)
                ratio = max(ratio, abs(got - exact) / bound)
    assert f(0.0, 1.0, 1.0, 1.25, 0.75) == 0.0
    assert math.isinf(f(3e38, 1.0, 1.0, 1.25, 0.75))
    print(f"float rho: worst relative error {worst:.2e}, {ratio:.2f} of the bound")
    assert worst < 2e-6
