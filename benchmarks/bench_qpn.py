#!/usr/bin/env python3
"""Benchmark of the multi-row QP ([safety]): the exact dual active-set solver against DAQP,
CasADi's qrqp and OSQP's generated code on the same instances, and the cost of the
generated step per extra hard row.

    python3 benchmarks/bench_qpn.py [--quick] [--daqp DIR]

Instances: every QP of the safety closed loops (tests/specs/safety_swap*.toml) that the
one-row fast path could not answer (the multi-row solver ran), and random feasible
instances per row count (tests/qpn_family.py).  DAQP is built from its C sources (DIR:
a checkout or bare mirror of github.com/darnstrom/daqp; without it DAQP is skipped).
Times are medians of per-solve means over passes (one process at a time on a shared
machine: compare the ratios within one run).  Accuracy: max |u - u_exact| over the
instances, with u_exact from tfcbf_qpn (whose KKT residuals tests/test_qpn.py checks).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
for p in (ROOT, ROOT / "tests", ROOT / "benchmarks"):
    if str(p) not in sys.path:
        sys.path.insert(0, str(p))

from bench import (BUILD, CSRC, callgrind_ir, parse_lines, record, run, sample_indices,  # noqa
                   write_inputs)
import qpn_family  # noqa: E402
from tfcbf_gen import api
from tfcbf_gen.control import safety_step  # noqa: E402
from tfcbf_gen.harness.folder import controller_files
from tfcbf_gen.io.folders import write_folder

SPECS = [ROOT / "tests" / "specs" / "safety_swap.toml",
         ROOT / "tests" / "specs" / "safety_swap_omni.toml"]
RUNTIME = ROOT / "tfcbf_gen" / "codegen" / "runtime"
CFLAGS = ["-O2", "-std=c99", "-ffp-contract=off"]


# ------------------------------------------------------------------ instances


def recorded_instances(spec_path: Path) -> dict:
    """The multi-row QPs of a closed loop (fast path failed), as arrays."""
    rows = []
    orig = safety_step.solve_rows

    def spy(A, c, q, p, lb, ub, unom=None):
        rows.append((np.array(A, float), np.array(c, float), np.array(q, float), float(p),
                     np.array(lb, float), np.array(ub, float)))
        return orig(A, c, q, p, lb, ub, unom)

    safety_step.solve_rows = spy
    try:
        api.simulate(api.load_spec(spec_path))
    finally:
        safety_step.solve_rows = orig
    A, c, q, p, lb, ub = (np.array([r[i] for r in rows]) for i in range(6))
    return {"A": A, "c": c, "q": q, "p": p, "lb": lb, "ub": ub}


def synthetic(m: int, r: int, n: int, seed: int) -> dict:
    """Random instances with m inputs and r hard rows that are feasible (status 0)."""
    from tfcbf_gen.control.qpn import solve_rows
    rng = np.random.default_rng(seed)
    d = qpn_family.family(rng, 4 * n, m, r)
    d["unom"][:] = 0.0
    keep = [k for k in range(4 * n) if solve_rows(*qpn_family.instance(d, k)).status == 0][:n]
    return {f: d[f][keep] for f in ("A", "c", "q", "p", "lb", "ub")}


def write_instances(path: Path, d: dict) -> None:
    N, rows, m = d["A"].shape
    parts = [np.array([N, m, rows - 1], dtype="<i8").tobytes()]
    for k in range(N):
        parts.append(np.concatenate([d["A"][k].ravel(), d["c"][k], d["q"][k], [d["p"][k]],
                                     d["lb"][k], d["ub"][k]]).astype("<f8").tobytes())
    path.write_bytes(b"".join(parts))


def read_solutions(path: Path, N: int, m: int):
    x = np.fromfile(path, dtype="<f8").reshape(N, m + 2)
    return x[:, :m], x[:, m], x[:, m + 1].astype(int)


# --------------------------------------------------------------------- solvers


def build_own(out: Path) -> Path:
    exe = out / "bench_qpn_own"
    srcs = [RUNTIME / f for f in ("tfcbf_qpn.c", "tfcbf_qpn_core.c", "tfcbf_qp.c",
                                  "tfcbf_status.c")]
    run(["gcc", *CFLAGS, "-DBENCH_OWN", "-I", RUNTIME, CSRC / "bench_qpn.c", *srcs, "-o", exe,
         "-lm"])
    return exe


def build_daqp(out: Path, daqp: Path | None) -> Path | None:
    """DAQP from its sources (git tree at ``daqp``: a bare mirror is read with git)."""
    if daqp is None:
        return None
    src = out / "daqp_src"
    if not src.is_dir():
        if (daqp / "src").is_dir():
            src = daqp
        elif (daqp / "HEAD").is_file():
            src.mkdir(parents=True)
            tar = subprocess.run(["git", f"--git-dir={daqp}", "archive", "HEAD", "src",
                                  "include"], capture_output=True, check=True).stdout
            subprocess.run(["tar", "-x", "-C", str(src)], input=tar, check=True)
        else:
            return None
    exe = out / "bench_qpn_daqp"
    run(["gcc", "-O2", "-std=gnu99", "-ffp-contract=off", "-DBENCH_DAQP", "-I",
         src / "include", CSRC / "bench_qpn.c", *sorted((src / "src").glob("*.c")), "-o",
         exe, "-lm"])
    return exe


def build_qrqp(out: Path, m: int, r: int) -> Path:
    import casadi as ca
    n = m + 1
    H = ca.DM.eye(n).sparsity()
    A = ca.DM.ones(r + 1, n).sparsity()
    S = ca.conic("qrqp", "qrqp", {"h": H, "a": A},
                 {"print_iter": False, "print_header": False, "print_info": False,
                  "error_on_fail": False})
    if S.sz_w() > 200000 or S.sz_iw() > 20000 or S.sz_arg() > 64 or S.sz_res() > 64:
        raise RuntimeError("qrqp work larger than the benchmark's static arrays")
    d = out / f"qrqp_{m}_{r}"
    d.mkdir(parents=True, exist_ok=True)
    cg = ca.CodeGenerator("qrqp_gen.c", {"with_header": True, "casadi_int": "long long"})
    cg.add(S)
    cg.generate(str(d) + "/")
    exe = d / "bench_qpn_qrqp"
    run(["gcc", "-O2", "-std=gnu99", "-ffp-contract=off", "-DBENCH_QRQP", "-I", d,
         CSRC / "bench_qpn.c", d / "qrqp_gen.c", "-o", exe, "-lm"])
    return exe


def build_osqp(out: Path, d: dict, label: str, settings: dict) -> Path:
    """OSQP codegen (embedded mode 2) for the shape of ``d``: z = (u, eps), rows [A_0 1],
    [A_k 0] >= c, the u box; all pattern entries stored."""
    import osqp
    import scipy.sparse as sp
    N, rows, m = d["A"].shape
    n = m + 1
    idx, ptr = [], [0]
    for i in range(m):
        idx += list(range(rows)) + [rows + i]
        ptr.append(len(idx))
    idx.append(0)
    ptr.append(len(idx))
    ax = np.ones(len(idx))
    j = 0
    for i in range(m):
        for k in range(rows):
            ax[j] = d["A"][0, k, i] if d["A"][0, k, i] != 0.0 else 1e-3
            j += 1
        j += 1
    Amat = sp.csc_matrix((ax, np.array(idx), np.array(ptr)), shape=(rows + m, n))
    P = sp.diags(np.append(d["q"][0], d["p"][0])).tocsc()
    lo = np.concatenate([d["c"][0], np.maximum(d["lb"][0], -osqp.constant("OSQP_INFTY"))])
    hi = np.concatenate([np.full(rows, np.inf), d["ub"][0]])
    s = osqp.OSQP()
    s.setup(P, np.zeros(n), Amat, lo, hi, verbose=False, **settings)
    dst = out / f"osqp_{label}"
    if dst.exists():
        import shutil
        shutil.rmtree(dst)
    s.codegen(str(dst), parameters="matrices", prefix="bq_", extension_name=None,
              force_rewrite=True, include_codegen_src=True)
    exe = dst / "bench_qpn_osqp"
    srcs = sorted((dst / "src").glob("*.c")) + [dst / "bq_workspace.c"]
    run(["gcc", "-O2", "-DBENCH_OSQP", "-I", dst / "inc" / "public", "-I",
         dst / "inc" / "private", "-I", dst, CSRC / "bench_qpn.c", *srcs, "-o", exe, "-lm"])
    return exe


def infeasible(d: dict, u: np.ndarray, eps: np.ndarray, tol: float = 1e-6) -> np.ndarray:
    """Instances whose answer violates a row or the box by more than ``tol`` (relative)."""
    g = np.einsum("nrm,nm->nr", d["A"], u)
    g[:, 0] += eps
    scale = 1.0 + np.abs(d["c"]) + np.einsum("nrm,nm->nr", np.abs(d["A"]), np.abs(u))
    rows = np.any(g - d["c"] < -tol * scale, axis=1)
    box = np.any((u < d["lb"] - tol * (1 + np.abs(u))) | (u > d["ub"] + tol * (1 + np.abs(u))),
                 axis=1)
    return rows | box | (eps < -tol)


def instructions(exe: Path, inst: Path, N: int) -> float:
    """Instructions per solve (callgrind): the difference of runs with 2 and 1 timed
    passes, divided by the instance count (deterministic, unlike the times)."""
    sol = inst.with_suffix(".cg.out")
    one = callgrind_ir([exe, inst, 1, sol], inst.with_suffix(".cg1"))
    two = callgrind_ir([exe, inst, 2, sol], inst.with_suffix(".cg2"))
    return (two - one) / N


def measure(exe: Path, inst: Path, batches: int, d: dict, exact, tol: float = 1e-6):
    """Time one solver; its answers: status != 0 or a violation beyond ``tol`` (relative)
    counts as not solved, the others are compared with the exact solution."""
    N, _, m = d["A"].shape
    sol = inst.with_suffix(f".{exe.name}.out")
    out = run([exe, inst, batches, sol]).stdout
    t = parse_lines(out.replace("time ", "time x "), "time")["x"]
    u, eps, st = read_solutions(sol, N, m)
    ok = (st == 0) & ~infeasible(d, u, eps, tol)
    du = float(np.max(np.abs(u[ok] - exact[ok]), initial=0.0)) if exact is not None else 0.0
    return {"ns": t["median_ns"], "failed": int((~ok).sum()), "max_du": du}


# ------------------------------------------------------------------- step cost


STEP_VARIANTS = [  # (label, hard rows per agent, [safety] table for safety_swap.toml)
    ("no [safety]", 0, None),
    ("obstacle only", 1, "min_distance = 0.0\nkappa = 2.0\nobstacles = [ { center = [0.0, "
                         "0.0], radius = 0.5 } ]"),
    ("pairs + obstacle", 4, None),  # the spec as it is
    ("pairs + 4 obstacles", 7, "min_distance = 0.6\nkappa = 2.0\nobstacles = [ { center = "
                               "[0.0, 0.0], radius = 0.5 }, { center = [3.5, 0.0], radius = "
                               "0.2 }, { center = [-3.5, 0.0], radius = 0.2 }, { center = "
                               "[0.0, 3.5], radius = 0.2 } ]"),
]


def step_variant(text: str, table: str | None, keep: bool) -> str:
    head, rest = text.split("\n[safety]\n")
    tail = "\n[constants]" + rest.split("[constants]", 1)[1]
    if not keep:
        return head + tail
    if table is None:
        return text
    return head + "\n[safety]\n" + table + "\n" + tail


def step_cost(out: Path, batches: int) -> list[dict]:
    """Median ns per generated step call along the closed loop, per variant."""
    from tfcbf_gen.spec.load import parse_spec
    text = SPECS[0].read_text()
    rows = []
    for label, r, table in STEP_VARIANTS:
        spec = parse_spec(step_variant(text, table, r > 0))
        design = api.build(spec)
        delta = api.deltas(design)
        _, recs = record(design, {k: v.value for k, v in delta.items()})
        idx = sample_indices(len(recs[0].records), 1000)
        inputs = out / f"step_{r}.bin"
        write_inputs(inputs, recs, idx)
        gen = out / f"gen_{r}" / spec.name
        write_folder(controller_files(design, delta), gen)
        name = spec.name
        srcs = [gen / f"{name}.c", gen / f"{name}_fns.c", gen / f"{name}_team.c",
                gen / f"{name}_plant.c", gen / "tfcbf_step.c", gen / "tfcbf_qp.c",
                gen / "tfcbf_status.c", CSRC / "bench_step.c"]
        srcs += [gen / f for f in ("tfcbf_qpn.c", "tfcbf_qpn_core.c", "tfcbf_safety.c") if (gen / f).exists()]
        exe = out / f"bench_step_{r}"
        run(["gcc", "-O2", "-std=c99", "-I", gen, "-I", CSRC,
             f"-DTFCBF_TEAM_HEADER=\"{name}_team.h\"", f"-DTFCBF_TEAM={name}_team", *srcs,
             "-o", exe, "-lm"])
        res = parse_lines(run([exe, "time", inputs, batches]).stdout, "step")
        rows.append({"label": label, "rows": r,
                     "step_ns": float(np.mean([v["median_ns"] for v in res.values()]))})
    return rows


# ------------------------------------------------------------------------ main


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--daqp", type=Path, default=None,
                    help="a DAQP source tree or bare git mirror (default: DAQP is skipped)")
    args = ap.parse_args(argv)
    batches = 5 if args.quick else 51
    out = BUILD / "qpn"
    out.mkdir(parents=True, exist_ok=True)
    own = build_own(out)
    daqp = build_daqp(out, args.daqp)
    sets = [(f"recorded: {p.stem} closed loop", recorded_instances(p)) for p in SPECS]
    for r in (1, 2, 4, 6, 8, 10):
        sets.append((f"random, m = 3, r = {r}", synthetic(3, r, 300 if args.quick else 1000, r)))
    print("| instances | N | own (ns) | DAQP (ns) | own / DAQP (instructions) | qrqp codegen "
          "(ns) | OSQP codegen tight / loose (ns) | max abs u - u_own: DAQP / qrqp / OSQP "
          "tight / loose | not solved |")
    print("|---|---|---|---|---|---|---|---|---|")
    for label, d in sets:
        N, rows, m = d["A"].shape
        inst = out / (label.replace(" ", "_").replace(":", "").replace(",", "")
                      .replace("=", "") + ".bin")
        write_instances(inst, d)
        res = {"own": measure(own, inst, batches, d, None)}
        exact = read_solutions(inst.with_suffix(f".{own.name}.out"), N, m)[0]
        if daqp is not None:
            res["daqp"] = measure(daqp, inst, batches, d, exact)
        res["qrqp"] = measure(build_qrqp(out, m, rows - 1), inst, batches, d, exact)
        if label.startswith("recorded"):
            for tag, st, tol in (("tight", dict(eps_abs=1e-10, eps_rel=1e-10,
                                                max_iter=50_000, polishing=False,
                                                warm_starting=True), 1e-6),
                                 ("loose", dict(eps_abs=1e-5, eps_rel=1e-5, max_iter=4000,
                                                polishing=False, warm_starting=True), 1e-3)):
                res[f"osqp_{tag}"] = measure(build_osqp(out, d, f"{m}_{tag}", st), inst,
                                             batches, d, exact, tol)

        def cell(key, field, fmt):
            return fmt.format(res[key][field]) if key in res else "-"
        ir_own = instructions(own, inst, N)
        ir_daqp = instructions(daqp, inst, N) if daqp is not None else float("nan")
        print(f"| {label} | {N} | {res['own']['ns']:.0f} | {cell('daqp', 'ns', '{:.0f}')} | "
              f"{ir_own:.0f} / {ir_daqp:.0f} | {cell('qrqp', 'ns', '{:.0f}')} | {cell('osqp_tight', 'ns', '{:.0f}')} / "
              f"{cell('osqp_loose', 'ns', '{:.0f}')} | {cell('daqp', 'max_du', '{:.1e}')} / "
              f"{cell('qrqp', 'max_du', '{:.1e}')} / {cell('osqp_tight', 'max_du', '{:.1e}')} / "
              f"{cell('osqp_loose', 'max_du', '{:.1e}')} | "
              + ", ".join(f"{k} {v['failed']}" for k, v in res.items() if v["failed"]) + " |")
    print()
    print("| generated step (safety_swap.toml) | hard rows per agent | C step (ns, mean of "
          "agents) |")
    print("|---|---|---|")
    for row in step_cost(out, batches):
        print(f"| {row['label']} | {row['rows']} | {row['step_ns']:.0f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
