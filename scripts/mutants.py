"""Mutation check: does the test suite catch small, plausible bugs?

Each mutant is a list of exact text replacements (file, old text, new text) applied to a
temporary copy of the repository; the tests the mutant names are run on that copy, with
the byte comparison of the checked-in generated/ deselected (a C or Python change that
alters the generated files would be caught by it trivially; a catch here is behavioural).
A mutant is *caught* when at least one test fails.  The unmutated copy is run first
(the same test selections must pass there, else a catch means nothing).

    python3 scripts/mutants.py                 # all mutants, a markdown table on stdout
    python3 scripts/mutants.py drift_sign_py_c # only the named ones

Exit code: 0 when every mutant is caught; 1 when one survives; 2 when an old text is not
found exactly once in its file (the code moved: update the mutant, do not skip it).
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PY, C = "tfcbf_gen/", "tfcbf_gen/codegen/runtime/"
# The only test that compares bytes with the checked-in generated/ folders.
DESELECT = "not test_checked_in_folders_are_up_to_date"


@dataclass(frozen=True)
class Mutant:
    name: str
    what: str
    edits: tuple[tuple[str, str, str], ...]  # (file, exact old text, new text)
    tests: tuple[str, ...]  # test files to run
    select: str = ""  # optional extra -k expression (to keep a run short)


MUTANTS = [
    Mutant("drift_sign_py_c", "sign of dH/dx_k f_k in the constraint, Python and C",
           ((PY + "control/controller.py", "lf += dk[r] * f[r]", "lf -= dk[r] * f[r]"),
            (C + "tfcbf_step.c", "lf += dH_dx[r] * f[r];", "lf -= dH_dx[r] * f[r];")),
           ("tests/test_references.py",)),
    Mutant("drift_sign_c_only", "sign of dH/dx_k f_k in the C step only",
           ((C + "tfcbf_step.c", "lf += dH_dx[r] * f[r];", "lf -= dH_dx[r] * f[r];"),),
           ("tests/test_references.py", "tests/test_codegen.py", "tests/test_c_parity.py"),
           "drift or c_step_equals_python_step or small_team"),
    Mutant("omni_B_transpose", "B instead of B^T in the omnidirectional input matrix",
           ((PY + "models/dynamics.py", "@ B * R", "@ B.T * R"),), ("tests/test_references.py",)),
    Mutant("omni_rotation_transpose", "Rot_z(theta)^T instead of Rot_z(theta)",
           ((PY + "models/dynamics.py", "ca.horzcat(ca.cos(th), -ca.sin(th), 0)",
             "ca.horzcat(ca.cos(th), ca.sin(th), 0)"),
            (PY + "models/dynamics.py", "ca.horzcat(ca.sin(th), ca.cos(th), 0)",
             "ca.horzcat(-ca.sin(th), ca.cos(th), 0)")),
           ("tests/test_references.py",)),
    Mutant("input_row_transpose_py_c", "a = dH/dx g read with g row-major, Python and C",
           ((PY + "control/controller.py", "s += dk[r] * g[i * n + r]", "s += dk[r] * g[r * self.m + i]"),
            (C + "tfcbf_step.c", "s += dH_dx[r] * g[i * cfg->n + r];",
             "s += dH_dx[r] * g[r * cfg->m + i];")),
           ("tests/test_references.py",)),
    Mutant("rho_exponent_py_c", "rho(r) = alpha r^g1 + beta r^g1 for r > 0, Python and C",
           ((PY + "design/fixedtime_paper.py", "return alpha * math.pow(r, g1) + beta * math.pow(r, g2)",
             "return alpha * math.pow(r, g1) + beta * math.pow(r, g1)"),
            (C + "tfcbf_step.c", "return alpha * TFCBF_POW(r, gamma1) + beta * TFCBF_POW(r, gamma2);",
             "return alpha * TFCBF_POW(r, gamma1) + beta * TFCBF_POW(r, gamma1);")),
           ("tests/test_references.py",)),
    Mutant("rho_negative_sign_py_c", "rho(r) for r < 0 with the sign of r > 0, Python and C",
           ((PY + "design/fixedtime_paper.py",
             "return -(alpha * math.pow(s, g1) + beta * math.pow(s, g2))",
             "return (alpha * math.pow(s, g1) + beta * math.pow(s, g2))"),
            (C + "tfcbf_step.c", "return r < TFCBF_R(0.0) ? -v : v;", "return v;")),
           ("tests/test_references.py",)),
    Mutant("delta_sign_py_c", "c = -delta - rho - ..., Python and C",
           ((PY + "control/controller.py", "c = self.delta - rho(", "c = -self.delta - rho("),
            (C + "tfcbf_step.c", "c = cfg->delta - tfcbf_rho(", "c = -cfg->delta - tfcbf_rho(")),
           ("tests/test_references.py",)),
    Mutant("dHdt_sign_py_c", "c = ... + dH/dt (sign of the time derivative), Python and C",
           ((PY + "control/controller.py", "- dHdt - lf", "+ dHdt - lf"),
            (C + "tfcbf_step.c", "- dH_dt - lf;", "+ dH_dt - lf;")),
           ("tests/test_references.py",)),
    Mutant("mask_open_interval_py_c", "a term active on [0, s_j) instead of [0, s_j], "
                                      "Python and C",
           ((PY + "synthesis/barrier.py", "1.0 if t <= d.term.deactivation else 0.0",
             "1.0 if t < d.term.deactivation else 0.0"),
            (C + "tfcbf_step.c", "if (t <= deactivation[j]) {", "if (t < deactivation[j]) {")),
           ("tests/test_barrier.py",)),
    Mutant("monitor_open_interval", "the monitor's window [a, b) instead of [a, b]",
           ((PY + "report/robustness.py", "(s.t <= interval.b + s.tol)", "(s.t < interval.b - s.tol)"),),
           ("tests/test_robustness.py",)),
    Mutant("until_strict", "strict until: psi1 not required at the instant psi2 holds",
           ((PY + "report/robustness.py", "np.minimum(right, running)[inside]",
             "np.minimum(right, np.concatenate(([np.inf], running[:-1])))[inside]"),),
           ("tests/test_robustness.py",)),
    Mutant("guarantee_strict_margin", "satisfaction guaranteed only for a margin > 0",
           ((PY + "design/analysis.py", "not before_T and worst >= 0", "not before_T and worst > 0"),),
           ("tests/test_guarantee.py",)),
    Mutant("guarantee_deadline_at_T", "a deadline at T counted as before T",
           ((PY + "design/analysis.py", "if d.tstar < T_x0:", "if d.tstar <= T_x0:"),),
           ("tests/test_guarantee.py",)),
    Mutant("guarantee_level_sign", "margin gamma(t*) + level instead of - level",
           ((PY + "design/analysis.py", "margins.append(d.gamma(d.tstar) - level)",
             "margins.append(d.gamma(d.tstar) + level)"),),
           ("tests/test_guarantee.py",)),
    Mutant("qp_breakpoint_py_c", "a component leaving the box at lo counted as free, "
                                 "Python and C",
           ((PY + "control/qp.py", "if t_out <= lo:", "if t_out < lo:"),
            (C + "tfcbf_qp.c", "if (t_out <= lo) {", "if (t_out < lo) {")),
           ("tests/test_qp.py",)),
    Mutant("rk4_stage_py_c", "RK4's third stage from k1 instead of k2, Python plant and C "
                             "harness",
           ((PY + "control/sim.py", "k3 = F(x + h2 * k2, u)[0].copy()", "k3 = F(x + h2 * k1, u)[0].copy()"),
            (PY + "harness/tfcbf_harness.c", "tmp[i] = x[i] + h2 * k2[i];",
             "tmp[i] = x[i] + h2 * k1[i];")),
           ("tests/test_references.py",)),
    Mutant("monitor_predicate_sign", "the monitor's robustness of <= as lhs - rhs",
           ((PY + "report/robustness.py", '(rhs - lhs if pred.op == "<=" else lhs - rhs)',
             '(lhs - rhs if pred.op == "<=" else rhs - lhs)'),),
           ("tests/test_robustness.py",)),
    Mutant("sampled_cap_py_c", "the sampled row's cap theta w / (dt kappa) instead of "
                               "theta w^2 / (dt kappa), Python and C",
           ((PY + "control/controller.py", "cap = theta * w * w / (dt * kappa)",
             "cap = theta * w / (dt * kappa)"),
            (C + "tfcbf_step.c", "cap = theta * w * w / (dt * kappa);",
             "cap = theta * w / (dt * kappa);")),
           ("tests/test_sampled.py",)),
    Mutant("compare_states_only", "compare decides on the states only",
           ((PY + "report/texts.py", "failed = [k for k in COMPARED if not err[k] <= tol]",
             'failed = [k for k in ("x",) if not err[k] <= tol]'),),
           ("tests/test_c_parity.py",), "not paper_example and not command_json"),
]


class MutantError(RuntimeError):
    pass


def copy_repo(dest: Path) -> None:
    """The working tree's tracked and untracked (not ignored) files."""
    out = subprocess.run(["git", "ls-files", "-co", "--exclude-standard", "-z"], cwd=ROOT,
                         capture_output=True, check=True).stdout.decode()
    for rel in filter(None, out.split("\0")):
        src = ROOT / rel
        if src.is_file():
            (dest / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / rel)


def apply(m: Mutant, root: Path, write: bool = True) -> None:
    """Apply the edits in ``root`` (``write=False``: only check that each old text is
    there exactly once); raises MutantError naming the file and the text."""
    texts: dict[str, str] = {}
    for rel, old, new in m.edits:
        path = root / rel
        if not path.is_file():
            raise MutantError(f"mutant {m.name}: no file {rel}")
        text = texts.get(rel, path.read_text(encoding="utf-8"))
        n = text.count(old)
        if n != 1:
            raise MutantError(f"mutant {m.name}: {rel} holds the old text {n} times (needs "
                              f"exactly 1): {old!r}")
        texts[rel] = text.replace(old, new)
    if write:
        for rel, text in texts.items():
            (root / rel).write_text(text, encoding="utf-8")


def run_tests(root: Path, tests, select: str, cache: Path) -> tuple[int, list[str], float]:
    env = {k: v for k, v in os.environ.items() if k != "TFCBF_DEBUG"}
    env.update(PYTHONPATH=str(root), TFCBF_CACHE=str(cache), PYTHONDONTWRITEBYTECODE="1")
    expr = DESELECT + (f" and ({select})" if select else "")
    cmd = [sys.executable, "-m", "pytest", "-q", "-rf", "-p", "no:cacheprovider", "-k", expr,
           *tests]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=root, env=env, capture_output=True, text=True)
    failed = re.findall(r"^FAILED (\S+)", proc.stdout, re.M)
    return proc.returncode, failed, time.perf_counter() - t0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("names", nargs="*", help="mutants to run (default: all)")
    p.add_argument("--no-baseline", action="store_true",
                   help="skip the run of the unmutated copy")
    args = p.parse_args(argv)
    chosen = [m for m in MUTANTS if not args.names or m.name in args.names]
    unknown = set(args.names) - {m.name for m in MUTANTS}
    if unknown:
        print(f"unknown mutants: {', '.join(sorted(unknown))}", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory(prefix="tfcbf-mutants-") as tmp:
        tmp = Path(tmp)
        clean = tmp / "clean"
        copy_repo(clean)
        try:  # every old text must be found before anything runs
            for m in chosen:
                apply(m, clean, write=False)
        except MutantError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        if not args.no_baseline:
            groups = sorted({(m.tests, m.select) for m in chosen})
            for tests, select in groups:
                rc, failed, secs = run_tests(clean, tests, select, tmp / "cache-clean")
                print(f"baseline {' '.join(tests)} [{select or 'all'}]: "
                      f"{'passed' if rc == 0 else 'FAILED'} ({secs:.0f} s)", file=sys.stderr)
                if rc != 0:
                    print(f"error: the unmutated copy fails {failed or rc}; fix that first",
                          file=sys.stderr)
                    return 2
        rows, survivors = [], 0
        for m in chosen:
            work = tmp / m.name
            shutil.copytree(clean, work)
            apply(m, work)
            rc, failed, secs = run_tests(work, m.tests, m.select, tmp / f"cache-{m.name}")
            caught = rc != 0
            survivors += not caught
            names = ", ".join(f.split("::", 1)[-1] for f in failed[:4])
            if len(failed) > 4:
                names += f" (+{len(failed) - 4} more)"
            if caught and not failed:
                names = f"pytest exit {rc}"
            rows.append(f"| {m.name} | {m.what} | {' '.join(t.split('/')[-1] for t in m.tests)}"
                        f" | {'caught' if caught else '**SURVIVED**'} | {names} | {secs:.0f} s |")
            print(rows[-1], file=sys.stderr)
            shutil.rmtree(work, ignore_errors=True)
    print("| mutant | change | tests run | result | failing tests | time |")
    print("|---|---|---|---|---|---|")
    print("\n".join(rows))
    return 1 if survivors else 0


if __name__ == "__main__":
    sys.exit(main())
