"""The generated folder as its README and example/ describe it, checked on the host.

* the README's status table lists every status, and the rows that say "nothing written"
  are true of the step (u, eps and H untouched);
* a NaN or infinite input raises no floating-point exception (gcc, clang; double, float);
* the public tfcbf_step_solve still checks weights and bounds;
* the step's work arrays are sized by CasADi's <fn>_SZ_* macros;
* the Makefile, CMakeLists.txt and example/Makefile name only files the folder holds;
* example/main.c's states are those of the Python closed loop.

The compile gates and link safety are in tests/test_firmware_build.py, the QEMU runs in
tests/test_firmware_m4.py.  Missing tools fail (cbuild.CompilerNotFound), they never skip.
"""

from __future__ import annotations

import json
import re
import subprocess

import numpy as np
import pytest

import cbuild
from tfcbf_gen import api
from tfcbf_gen.codegen import generate as codegen
from tfcbf_gen.harness.folder import controller_files

ROOT = cbuild.ROOT
PAPER = ROOT / "generated" / "paper_example"


FENV_C = r"""
#include <fenv.h>
#include <math.h>
#include <stdio.h>

#include "paper_example.h"

#pragma STDC FENV_ACCESS ON

/* Every entry of xbar and t in turn set to +inf, -inf and NaN: status TFCBF_ERR_NONFINITE
 * and no floating-point exception raised (an FPU trap would fire on one). */
int main(void)
{
    const tfcbf_real bad[3] = {(tfcbf_real)INFINITY, -(tfcbf_real)INFINITY, (tfcbf_real)NAN};
    tfcbf_real x[9] = {0, 0, 0, 1, 1, 0, -1, 2, 0};
    tfcbf_real u[3], eps, H, keep;
    int i, k, status, fails = 0;
    for (i = -1; i < 9; ++i) {
        for (k = 0; k < 3; ++k) {
            tfcbf_real t = TFCBF_R(1.0);
            if (i < 0) {
                t = bad[k];
            } else {
                keep = x[i];
                x[i] = bad[k];
            }
            feclearexcept(FE_ALL_EXCEPT);
            status = paper_example_r1_step(x, t, u, &eps, &H);
            if (status != TFCBF_ERR_NONFINITE || fetestexcept(FE_ALL_EXCEPT & ~FE_INEXACT)) {
                printf("entry %d value %d: status %d, exceptions 0x%x\n", i, k, status,
                       (unsigned)fetestexcept(FE_ALL_EXCEPT));
                ++fails;
            }
            if (i >= 0) {
                x[i] = keep;
            }
        }
    }
    return fails != 0;
}
"""


@pytest.mark.parametrize("cc_name", ["gcc", "clang"])
@pytest.mark.parametrize("real", ["double", "float"])
def test_a_non_finite_state_raises_no_floating_point_exception(cc_name, real, tmp_path):
    """The step's entry check tests the encodings of t and xbar, so a NaN or infinite input
    returns TFCBF_ERR_NONFINITE without a floating-point operation on it: no exception
    flag is raised (firmware that enables the invalid-operation trap would otherwise take
    it).  A check written as x - x or x * 0 fails this test."""
    cc = cbuild.require_compiler(cc_name)
    src = tmp_path / "fenv.c"
    src.write_text(FENV_C)
    exe = tmp_path / "fenv"
    defs = ["-DTFCBF_REAL_FLOAT"] if real == "float" else []
    files = cbuild.generated_sources(PAPER, "paper_example")["controller"]
    cbuild.run([cc, "-O2", "-std=c99", "-ffp-contract=off", *defs, f"-I{PAPER}", src, *files,
                "-o", exe, "-lm"], quiet=False)
    proc = subprocess.run([str(exe)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout


def test_the_folder_readme_lists_every_status_and_what_the_outputs_hold(tmp_path):
    """Every status of tfcbf_types.h (and the hard rows' TFCBF_QPN_INFEASIBLE) has a row in
    the folder README's table, and the rows that say "nothing written" are true of the step:
    a NULL pointer, a NaN or infinite input and t < 0 leave u, eps and H as they were."""
    readme = (PAPER / "README.md").read_text()
    table = readme[readme.index("| status | meaning | outputs |"):]
    table = table[:table.index("\n\n")]
    rows = re.findall(r"^\| (-?\d+)(?:, (-?\d+))? ", table, re.M)
    listed = {int(v) for row in rows for v in row if v}
    header = (PAPER / "tfcbf_types.h").read_text()
    codes = {int(v) for v in re.findall(r"\bTFCBF_[A-Z_]+ = (-?\d+)", header)}
    assert codes | {2} == listed, (codes, listed)
    src = tmp_path / "untouched.c"
    src.write_text(r"""
#include <math.h>
#include <stdio.h>
#include "paper_example.h"
int main(void)
{
    tfcbf_real x[9] = {0, 0, 0, 1, 1, 0, -1, 2, 0};
    tfcbf_real u[3] = {7, 7, 7}, eps = 7, H = 7;
    int s[4];
    s[0] = paper_example_r1_step(x, -1.0, u, &eps, &H);
    s[1] = paper_example_r1_step(x, (tfcbf_real)NAN, u, &eps, &H);
    x[5] = (tfcbf_real)INFINITY;
    s[2] = paper_example_r1_step(x, 1.0, u, &eps, &H);
    s[3] = paper_example_r1_step(0, 1.0, u, &eps, &H);
    printf("%d %d %d %d %g %g %g %g %g\n", s[0], s[1], s[2], s[3], (double)u[0], (double)u[1],
           (double)u[2], (double)eps, (double)H);
    return 0;
}
""")
    cc = cbuild.require_compiler("gcc")
    exe = tmp_path / "untouched"
    files = cbuild.generated_sources(PAPER, "paper_example")["controller"]
    cbuild.run([cc, "-O2", "-std=c99", f"-I{PAPER}", src, *files, "-o", exe, "-lm"], quiet=False)
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["-8", "-2", "-2", "-1", "7", "7", "7", "7", "7"], out
    for code, text in ((-8, "nothing written"), (-2, "nothing written"), (-1, "nothing written")):
        row = next(line for line in table.splitlines() if line.startswith(f"| {code} "))
        assert row.rstrip(" |").endswith(text), row


def test_step_solve_still_checks_the_weights_and_the_box(tmp_path):
    """tfcbf_step_solve (public) rejects bad weights and bounds as before; only the
    generated step's own path (tfcbf_step_finish) trusts its constant data."""
    src = tmp_path / "solve.c"
    src.write_text(r"""
#include <stdio.h>
#include "tfcbf_step.h"
int main(void)
{
    tfcbf_real q_bad[2] = {1.0, 0.0}, q[2] = {1.0, 1.0};
    tfcbf_real lo[2] = {-1.0, 2.0}, hi[2] = {1.0, 1.0}, lo_ok[2] = {-1.0, -1.0};
    tfcbf_real a[2] = {1.0, 1.0}, work[4], u[2], eps;
    tfcbf_agent_config cfg = {0};
    int s1, s2, s3;
    cfg.n = 2; cfg.m = 2; cfg.p = 1; cfg.slack_weight = 1.0;
    cfg.input_weight = q_bad; cfg.u_min = lo_ok; cfg.u_max = hi;
    s1 = tfcbf_step_solve(&cfg, a, 1.0, work, u, &eps);
    cfg.input_weight = q; cfg.u_min = lo;
    s2 = tfcbf_step_solve(&cfg, a, 1.0, work, u, &eps);
    cfg.u_min = lo_ok;
    s3 = tfcbf_step_solve(&cfg, a, 1.0, work, u, &eps);
    printf("%d %d %d\n", s1, s2, s3);
    return 0;
}
""")
    cc = cbuild.require_compiler("gcc")
    exe = tmp_path / "solve"
    cbuild.run([cc, "-O2", "-std=c99", f"-I{PAPER}", src, PAPER / "tfcbf_step.c",
                PAPER / "tfcbf_qp.c", "-o", exe, "-lm"], quiet=False)
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["-3", "-4", "0"], out  # TFCBF_ERR_WEIGHT, TFCBF_ERR_BOUNDS, TFCBF_OK


def test_work_arrays_come_from_casadis_sz_macros():
    """Every work array of a step is sized by CasADi's own <fn>_SZ_* macros (whose values
    are what the generated C needs), not by a number from Function.sz_w()."""
    text = (PAPER / "paper_example.c").read_text()
    decls = re.findall(r"^\s+(?:const )?(?:tfcbf_real|int) \*?(w|iw|arg|res)\[([^\]]*)\];", text,
                       re.M)
    assert len(decls) >= 4 * 3, decls
    for var, size in decls:
        kind = {"w": "W", "iw": "IW", "arg": "ARG", "res": "RES"}[var]
        assert re.fullmatch(r"[\w(), ]+", size) and not re.fullmatch(r"\d+", size), size
        for fn in ("barrier", "dyn", "curv"):
            assert f"_{fn}_SZ_{kind}" in size, (var, size)
    header = (PAPER / "paper_example_fns.h").read_text()
    assert "#define paper_example_r1_barrier_SZ_W 0" in header


def test_every_source_the_build_files_list_is_in_the_folder(tmp_path):
    """The folder's Makefile, CMakeLists.txt and example/Makefile name only files the folder
    holds, also for a [safety] table that yields no hard row (no min_distance, no obstacle:
    no hard-row runtime is copied, and none may be listed)."""
    text = (ROOT / "tests" / "specs" / "safety_swap.toml").read_text()
    text = text.replace("min_distance = 0.6\n", "").replace(
        "obstacles = [ { center = [0.0, 0.0], radius = 0.5 } ]\n", "")
    spec = tmp_path / "norows.toml"
    spec.write_text(text.replace('name = "safety_swap"', 'name = "norows"'))
    for path in (spec, ROOT / "tests" / "specs" / "safety_swap.toml"):
        design = api.build(path)
        files = controller_files(design, api.deltas(design))
        for build in ("Makefile", "CMakeLists.txt", "example/Makefile"):
            named = set(re.findall(r"\b(tfcbf_\w+)\.[co]\b", files[build].decode()))
            missing = {n for n in named if f"{n}.c" not in files}
            assert not missing, (design.spec.name, build, missing)
        assert ("tfcbf_qpn.c" in files) == (path.name == "safety_swap.toml")


def test_the_example_states_are_those_of_the_python_closed_loop():
    """example/main.c's states are the Python closed loop's at t = 0, 0.5, 1, 1.5 s (plus one
    inactive call after the last deactivation, on the last state)."""
    from tfcbf_gen.synthesis.prepare import xbar_map
    from tfcbf_gen.control.samples import record_samples
    design = api.build(ROOT / "specs" / "paper_example.toml")
    man = json.loads((PAPER / "manifest.json").read_text())
    delta = {a["name"]: a["delta"] for a in man["agents"]}
    samples = record_samples(design, delta)  # no hard rows in this spec
    traj = api.simulate(design, delta=delta)
    x = np.concatenate([traj.x[a.name] for a in design.spec.agents], axis=1)
    for b in design.agents:
        rows = samples[b.agent.name]
        assert [s.t for s in rows] == [0.0, 0.5, 1.0, 1.5, 91.0]
        for s in rows[:-1]:
            i = round(s.t / design.spec.dt)
            assert s.t == traj.t[i]
            assert list(s.xbar) == x[i, xbar_map(design.spec, b.neighbours)].tolist()
    main = (PAPER / "example" / "main.c").read_text()
    s = samples["r1"][1]
    assert "{" + ", ".join(f"TFCBF_R({codegen.c_real(v if abs(v) >= 1e-30 else 0.0)})"
                           for v in s.xbar) + "}" in main
