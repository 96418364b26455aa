#!/usr/bin/env python3
"""Benchmark of the paper example (specs/paper_example.toml): Python and C closed loops,
the generated C step functions, the exact QP and the same QP through OSQP.

    python3 benchmarks/bench.py [--quick] [--json out.json] [--build DIR] [--spec NAME]

--spec NAME (default paper_example, the full report below) measures specs/NAME.toml and the
checked-in generated/NAME instead: the rows that apply to any spec (per-agent C step time and
callgrind instructions, the Python step and closed loop, the C closed loop; for agents with
hard rows also the step on the periods that ran the multi-row QP), with the paper example's
step measured in the same run for the ratios; the paper-specific parts, and OSQP when an
agent has hard rows, are skipped with a one-line note (main_spec).

Everything is measured in one run and printed as one table (see benchmarks/README.md).
Wall-clock numbers are medians over repetitions; the machine is shared and noisy, so
compare the ratios (measured in the same run) and the callgrind instruction counts
(deterministic) rather than absolute times across runs.  Build products and recorded
inputs go to benchmarks/build/.
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import json
import os
import platform
import re
import shutil
import statistics
import struct
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from tfcbf_gen import api
from tfcbf_gen.harness import run as c_harness
from tfcbf_gen.control import safety_step, sim  # noqa: E402
from tfcbf_gen.control.controller import Controller  # noqa: E402
from tfcbf_gen.control.qp import QPError, solve_tiny  # noqa: E402
from tfcbf_gen.control.qp_reference import OsqpQP  # noqa: E402
from tfcbf_gen.harness.folder import controller_files
from tfcbf_gen.io.folders import write_folder
from tfcbf_gen.io.folders import diff_folder
from tfcbf_gen.codegen.generate import SAFETY_RUNTIME_FILES
from tfcbf_gen.synthesis.safety import build_rows

HERE = ROOT / "benchmarks"
CSRC = HERE / "c"
BUILD = HERE / "build"
SPEC = ROOT / "specs" / "paper_example.toml"
CHECKED_IN = ROOT / "generated" / "paper_example"

N_SAMPLES = 1000     # recorded states/times (and QP instances) per agent
N_CALLGRIND = 1000   # calls per callgrind run
CFLAGS = ["-O2", "-std=c99"]  # the generated Makefile's -O2; c99: no FMA contraction

PROFILES = {
    #               Python runs  C runs  C batches  Python passes  OSQP-C batches
    "full": dict(py_runs=3, c_runs=5, c_batches=1000, py_passes=10, osqp_batches=50),
    "quick": dict(py_runs=1, c_runs=3, c_batches=30, py_passes=1, osqp_batches=5),
}

# OSQP settings.  Python: tfcbf_gen.control.qp_reference.OsqpQP's defaults (the reference the
# tool uses).
# Embedded: codegen cannot polish (polishing is compiled out of the embedded build), so the
# "tight" build has the Python tolerances without polishing, the "loose" one OSQP-typical
# embedded settings.  Every other setting is OSQP's default (adaptive rho every 50
# iterations, 10 scaling iterations, termination checked every 25 iterations).
OSQP_PYTHON = dict(eps_abs=1e-10, eps_rel=1e-10, max_iter=50_000, polishing=True,
                   polish_refine_iter=20, warm_starting=True)
OSQP_EMBEDDED = {
    "tight": dict(eps_abs=1e-10, eps_rel=1e-10, max_iter=50_000, polishing=False,
                  warm_starting=True),
    "loose": dict(eps_abs=1e-5, eps_rel=1e-5, max_iter=4000, polishing=False,
                  warm_starting=True),
}


# ----------------------------------------------------------------------------- helpers


def median(xs) -> float:
    return float(statistics.median(xs))


def run(cmd, **kw) -> subprocess.CompletedProcess:
    proc = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, **kw)
    if proc.returncode != 0:
        raise RuntimeError(f"command failed ({proc.returncode}): {' '.join(map(str, cmd))}\n"
                           f"{proc.stdout[-2000:]}{proc.stderr[-2000:]}")
    return proc


def machine() -> dict:
    model = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:
        usable = os.cpu_count()
    cc = shutil.which("gcc") or shutil.which("cc")
    cc_version = run([cc, "--version"]).stdout.splitlines()[0] if cc else "none"
    import casadi
    import osqp
    return {"cpu": model, "logical_cores": os.cpu_count(), "usable_cores": usable,
            "platform": platform.platform(), "python": platform.python_version(),
            "numpy": np.__version__, "casadi": casadi.__version__, "osqp": osqp.__version__,
            "cc": cc_version}


def parse_lines(text: str, kind: str) -> dict[str, dict[str, float]]:
    """``kind name k=v k=v ...`` lines of the C programs -> {name: {k: v}}."""
    out = {}
    for line in text.splitlines():
        parts = line.split()
        if len(parts) >= 2 and parts[0] == kind:
            out[parts[1]] = {k: float(v) for k, v in (p.split("=", 1) for p in parts[2:])}
    return out


# ------------------------------------------------------------------------ recording


class _Recorder(Controller):
    """A Controller that records every step's inputs and outputs and its QP data."""

    instances: list = []
    current = None  # the recorder whose step is running (for the multi-row QP flag)

    def __init__(self, *args, **kw):
        super().__init__(*args, **kw)
        _Recorder.instances.append(self)
        self.records = []  # (t, xbar, u, eps, H, qp) with qp = (a, c) or None
        self.multirow = []  # per record: the step ran the multi-row QP (hard rows only)
        self._qp = None
        self._multirow = False
        inner = self.qp.solve

        def solve(a, c, q, p, lb, ub, unom=None):
            self._qp = (list(a), float(c))
            return inner(a, c, q, p, lb, ub, unom)

        self.qp.solve = solve

    def step(self, xbar, t):
        self._qp = None
        self._multirow = False
        _Recorder.current = self
        r = super().step(xbar, t)
        self.records.append((float(t), np.array(xbar, dtype=float), np.array(r.u, dtype=float),
                             float(r.eps), float(r.H), self._qp))
        self.multirow.append(self._multirow)
        return r


def record(design, delta: dict[str, float]):
    """One Python closed loop (exact QP) with recording controllers; returns
    (trajectory, recorders in agent order)."""
    _Recorder.instances = []
    saved, saved_rows = sim.Controller, safety_step.solve_rows

    def solve_rows(*a, **kw):  # a hard-row agent's step past the fast path
        if _Recorder.current is not None:
            _Recorder.current._multirow = True
        return saved_rows(*a, **kw)

    sim.Controller = _Recorder
    safety_step.solve_rows = solve_rows
    try:
        traj = sim.simulate(design, delta, "tiny")
    finally:
        sim.Controller = saved
        safety_step.solve_rows = saved_rows
        _Recorder.current = None
    recs = list(_Recorder.instances)
    _Recorder.instances = []
    return traj, recs


def sample_indices(total: int, n: int) -> np.ndarray:
    return np.unique(np.linspace(0, total - 1, min(n, total)).round().astype(int))


def write_inputs(path: Path, recs, idx) -> dict:
    """The binary input file of benchmarks/c/bench_data.h; returns the per-agent samples
    as Python data (steps, QP instances with their exact solutions).  ``idx``: the sampled
    periods, the same for every agent, or a dict agent -> its own."""
    data = {"agents": []}
    blob = [struct.pack("<qq", 0x31424354, len(recs))]
    for ctrl in recs:
        m, nbar = ctrl.m, ctrl.barrier.nbar
        ix = idx[ctrl.barrier.agent.name] if isinstance(idx, dict) else idx
        steps = [ctrl.records[i] for i in ix]
        qps = []
        for (t, xbar, u, eps, H, qp) in steps:
            if qp is None:
                continue  # no active term: no QP at this sample
            a, c = qp
            sol = solve_tiny(a, c, ctrl.q, ctrl.p, ctrl.lb, ctrl.ub)
            qps.append((a, c, sol))
        blob.append(struct.pack("<qqqq", nbar, m, len(steps), len(qps)))
        consts = list(ctrl.q) + [ctrl.p] + list(ctrl.lb) + list(ctrl.ub)
        rows = [np.array(consts, dtype=float)]
        for (t, xbar, u, eps, H, qp) in steps:
            rows.append(np.concatenate([[t], xbar, u, [eps, H]]))
        for a, c, sol in qps:
            rows.append(np.concatenate([a, [c], sol.u, [sol.eps, sol.lam]]))
        blob.append(np.concatenate(rows).astype("<f8").tobytes())
        data["agents"].append({"name": ctrl.barrier.agent.name, "m": m, "steps": steps,
                               "qps": qps, "ctrl": ctrl})
    path.write_bytes(b"".join(blob))
    return data


# ---------------------------------------------------------------------- Python side


def time_python_runs(design, delta, qp: str, runs: int) -> list[float]:
    secs = []
    for _ in range(runs):
        t0 = time.perf_counter()
        sim.simulate(design, delta, qp)
        secs.append(time.perf_counter() - t0)
    return secs


def time_python_steps(design, delta, data, passes: int) -> dict[str, float]:
    """Controller.step (exact QP) alone on the recorded inputs: median us per call."""
    out = {}
    for ab, ag in zip(design.agents, data["agents"]):
        # with its hard rows, as sim.simulate builds it (None for the paper example)
        ctrl = Controller(ab, delta[ab.agent.name], "tiny", safety=build_rows(design.spec, ab))
        steps = [(xbar, t) for (t, xbar, *_rest) in ag["steps"]]
        for xbar, t in steps[:50]:
            ctrl.step(xbar, t)  # warm-up
        per = []
        for _ in range(passes):
            t0 = time.perf_counter()
            for xbar, t in steps:
                ctrl.step(xbar, t)
            per.append((time.perf_counter() - t0) / len(steps) * 1e6)
        out[ag["name"]] = median(per)
    return out


def time_python_qp(data, passes: int) -> dict:
    """solve_tiny and OsqpQP (warm-started, instances in trajectory order) per solve."""
    tiny, osqp_us, iters, err_u, err_eps, failed = {}, {}, [], 0.0, 0.0, 0
    for ag in data["agents"]:
        ctrl, qps = ag["ctrl"], ag["qps"]
        q, p, lb, ub = ctrl.q, ctrl.p, ctrl.lb, ctrl.ub
        per = []
        for _ in range(passes):
            t0 = time.perf_counter()
            for a, c, _sol in qps:
                solve_tiny(a, c, q, p, lb, ub)
            per.append((time.perf_counter() - t0) / len(qps) * 1e6)
        tiny[ag["name"]] = median(per)
        solver = OsqpQP(ctrl.m, **OSQP_PYTHON)
        for a, c, sol in qps:  # first pass: setup, accuracy and iterations
            try:
                got = solver.solve(a, c, q, p, lb, ub)
            except QPError:  # not solved: OsqpQP raises; count it, keep going
                failed += 1
                continue
            finally:
                iters.append(solver.info.iter)
            err_u = max(err_u, float(np.max(np.abs(got.u - sol.u))))
            err_eps = max(err_eps, abs(got.eps - sol.eps))
        per = []
        for _ in range(passes):
            t0 = time.perf_counter()
            for a, c, _sol in qps:
                try:
                    solver.solve(a, c, q, p, lb, ub)
                except QPError:
                    pass
            per.append((time.perf_counter() - t0) / len(qps) * 1e6)
        osqp_us[ag["name"]] = median(per)
    return {"tiny_us": tiny, "osqp_us": osqp_us, "osqp_mean_iter": float(np.mean(iters)),
            "osqp_max_iter": int(np.max(iters)), "osqp_max_du": err_u, "osqp_max_deps": err_eps,
            "osqp_failed": failed}


# --------------------------------------------------------------------------- C side


def build_step_bench(design, deltas_est) -> tuple[Path, Path, bool]:
    """Generate the controller folder (benchmarks/build/gen/<name>) and build bench_step."""
    name = design.spec.name
    files = controller_files(design, deltas_est)
    gen = BUILD / "gen" / name
    write_folder(files, gen)
    same = CHECKED_IN.is_dir() and not diff_folder(files, CHECKED_IN)
    exe = BUILD / "bench_step"
    srcs = [gen / f"{name}.c", gen / f"{name}_fns.c", gen / f"{name}_team.c",
            gen / f"{name}_plant.c", gen / "tfcbf_step.c", gen / "tfcbf_qp.c",
            gen / "tfcbf_status.c", CSRC / "bench_step.c"]
    run(["gcc", *CFLAGS, "-I", gen, "-I", CSRC, f"-DTFCBF_TEAM_HEADER=\"{name}_team.h\"",
         f"-DTFCBF_TEAM={name}_team", *srcs, "-o", exe, "-lm"])
    return exe, gen, same


def build_osqp_bench(data, label: str, settings: dict) -> Path:
    """OSQP codegen (embedded mode 2, one workspace per agent) + bench_osqp, -O2."""
    out = BUILD / f"osqp_{label}"
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    prefixes = []
    for k, ag in enumerate(data["agents"]):
        ctrl = ag["ctrl"]
        a, c, _sol = ag["qps"][0]
        qp = OsqpQP(ctrl.m, **settings)
        try:
            qp.solve(a, c, ctrl.q, ctrl.p, ctrl.lb, ctrl.ub)  # setup on the first instance
        except QPError:
            pass  # the data and settings are set up either way; codegen needs only those
        prefix = f"bq{k}_"
        qp._solver.codegen(str(out), parameters="matrices", prefix=prefix,
                           extension_name=None, force_rewrite=True,
                           include_codegen_src=(k == 0))
        prefixes.append(prefix)
    lines = ["/* generated by benchmarks/bench.py: the OSQP workspaces, one per agent */",
             "#ifndef BENCH_OSQP_SOLVERS_H", "#define BENCH_OSQP_SOLVERS_H"]
    lines += [f'#include "{p}workspace.h"' for p in prefixes]
    lines += [f"#define BENCH_N_SOLVERS {len(prefixes)}",
              "static OSQPSolver *const BENCH_SOLVERS[BENCH_N_SOLVERS] = {"
              + ", ".join(f"&{p}solver" for p in prefixes) + "};", "#endif", ""]
    (out / "bench_osqp_solvers.h").write_text("\n".join(lines))
    exe = out / "bench_osqp"
    srcs = sorted((out / "src").glob("*.c")) + [out / f"{p}workspace.c" for p in prefixes]
    run(["gcc", "-O2", "-I", out / "inc" / "public", "-I", out / "inc" / "private", "-I", out,
         "-I", CSRC, *srcs, CSRC / "bench_osqp.c", "-o", exe, "-lm"])
    return exe


def callgrind_ir(cmd: list, out_file: Path) -> int:
    run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out_file}", *cmd])
    for line in out_file.read_text().splitlines():
        if line.startswith("summary:") or line.startswith("totals:"):
            return int(line.split()[1])
    raise RuntimeError(f"no summary line in {out_file}")


def callgrind_counts(jobs: dict[str, tuple[list, list]]) -> dict[str, float]:
    """jobs: key -> (command with 0 calls, command with N_CALLGRIND calls);
    returns key -> (Ir(N) - Ir(0)) / N.  Runs two valgrinds at a time (counts are
    deterministic, so parallel runs do not disturb them)."""
    cg = BUILD / "callgrind"
    cg.mkdir(parents=True, exist_ok=True)
    tasks = {}
    with ThreadPoolExecutor(max_workers=2) as pool:
        for key, (zero, full) in jobs.items():
            tasks[key] = (pool.submit(callgrind_ir, zero, cg / f"{key}_0.out"),
                          pool.submit(callgrind_ir, full, cg / f"{key}_{N_CALLGRIND}.out"))
        return {k: (b.result() - a.result()) / N_CALLGRIND for k, (a, b) in tasks.items()}


def harness_profile(harness: Path, csv: Path, name: str, agents) -> dict:
    """Total Ir of one whole C closed loop under callgrind, and the inclusive Ir of the
    step functions, the plant and fprintf (the CSV output), from callgrind_annotate."""
    cg = BUILD / "callgrind"
    cg.mkdir(parents=True, exist_ok=True)
    out = cg / "harness.out"
    total = callgrind_ir([harness, csv], out)
    parts = {"steps": 0, "plant": 0, "fprintf": 0}
    if shutil.which("callgrind_annotate"):
        text = run(["callgrind_annotate", "--inclusive=yes", "--threshold=100", out]).stdout
        for line in text.splitlines():
            m = re.match(r"\s*([\d,]+)\s+\([^)]*\)\s+\S*?:(\S+)\s", line)
            if not m:
                continue
            ir, fn = int(m.group(1).replace(",", "")), m.group(2)
            if fn in {f"{name}_{a}_step" for a in agents}:
                parts["steps"] += ir
            elif fn == f"{name}_plant_eval":
                parts["plant"] = max(parts["plant"], ir)
            elif fn == "fprintf":
                parts["fprintf"] = max(parts["fprintf"], ir)
    return {"total": total, **parts}


@contextlib.contextmanager
def env(name: str, value: str):
    old = os.environ.get(name)
    os.environ[name] = value
    try:
        yield
    finally:
        if old is None:
            del os.environ[name]
        else:
            os.environ[name] = old


# ------------------------------------------------------------------------------ main


def team_spec(agents: int = 100, conjuncts: int = 10) -> str:
    """``agents`` single integrators in a chain, ``conjuncts`` predicates each (a reach disc,
    a distance to the previous agent, workspace half-planes), default tuning: the spec the
    design step's cost is measured on (section 6)."""
    out = ['name = "bench_team"', "[time]", "horizon = 20.0", "dt = 0.01",
           "[defaults]", "c_tilde = 0.1",
           "[analysis]", "domain = { lower = [-10.0, -10.0], "
                         f"upper = [{agents + 10.0}, 10.0] }}"]
    for i in range(agents):
        x = float(i)
        preds = [f"F[5,10](norm(a{i}.p - [{x + 0.5}, 1.0]) <= 0.5)"]
        if i:
            preds.append(f"G[12,20](norm(a{i}.p - a{i - 1}.p) <= 1.6)")
        limits = [f"a{i}.x[1] <= {5 + k}" for k in range(conjuncts - len(preds))]
        preds.append(f"G[0,20]({' & '.join(limits)})")
        out += ["[[agents]]", f'name = "a{i}"', 'model = "single_integrator"',
                "params = { dim = 2 }", f"x0 = [{x}, 0.0]", "u_max = 1.0",
                f'task = "{" & ".join(preds)}"']
    return "\n".join(out) + "\n"


def design_costs(runs: int, team: int = 100) -> dict[str, float]:
    """Section 6: wall time of ``build`` with the design step (tfcbf_gen.build) against the
    fixed rules alone (tfcbf_gen.build with policy = "fixed", the baseline, same run), for the paper example as
    written (every value given), the paper example with default tuning, and 100 agents x 10
    conjuncts with default tuning (``team`` agents; the quick profile uses 10)."""
    from functools import partial

    from tfcbf_gen.spec.load import load_spec, parse_spec
    specs = {"paper": load_spec(SPEC),
             "paper_default": load_spec(ROOT / "tests" / "specs" / "design_paper_default.toml"),
             "team": parse_spec(team_spec(team))}
    out: dict[str, float] = {}
    for key, spec in specs.items():
        n = 1 if key.startswith("team") else runs
        for label, fn in (("fixed", partial(api.build, policy="fixed")), ("design", api.build)):
            secs = []
            for _ in range(n):
                t0 = time.perf_counter()
                design = fn(spec)
                secs.append(time.perf_counter() - t0)
            out[f"build_{key}_{label}_s"] = median(secs)
        if design.report is not None:
            out[f"build_{key}_guaranteeable"] = float(sum(
                not (a.impossible or a.shortfalls) for a in design.report.agents))
            out[f"build_{key}_agents"] = float(len(design.agents))
        out[f"ratio_build_{key}"] = out[f"build_{key}_design_s"] / out[f"build_{key}_fixed_s"]
    return out


def design_rows(M: dict) -> list[str]:
    rows = ["", "6. build (Steps A-C) with the design step vs the fixed rules alone "
                "(policy 'auto' vs 'fixed', median wall time)"]
    for key, what in (("paper", "paper example as written (every value given)"),
                      ("paper_default", "paper example, default tuning"),
                      ("team", f"{M.get('build_team_agents', 0):.0f} agents x 10 conjuncts, "
                                "default tuning (1 run)")):
        extra = ""
        if f"build_{key}_agents" in M and key != "paper":
            extra = (f"; design finds no obstacle for {M[f'build_{key}_guaranteeable']:.0f} "
                     f"of {M[f'build_{key}_agents']:.0f} agents")
        rows.append(f"  {what:<62} {M[f'build_{key}_design_s']:>10.2f} s  fixed rules "
                    f"{M[f'build_{key}_fixed_s']:.2f} s ({M[f'ratio_build_{key}']:.0f} x){extra}")
    return rows


# ------------------------------------------------------------------------ --spec NAME

SPEC_ROUNDS = {"full": 5, "quick": 3}  # C timing rounds, alternating spec and paper example


def spec_folder(name: str) -> tuple[Path, Path, dict]:
    """specs/<name>.toml, the checked-in generated/<name> and its manifest."""
    if not re.fullmatch(r"[A-Za-z0-9_][A-Za-z0-9_.-]*", name):
        raise SystemExit(f"bench: --spec takes a spec name (specs/NAME.toml), got {name!r}")
    spec, gen = ROOT / "specs" / f"{name}.toml", ROOT / "generated" / name
    if not spec.is_file():
        raise SystemExit(f"bench: no spec {spec.relative_to(ROOT)}")
    if not (gen / "manifest.json").is_file():
        raise SystemExit(f"bench: {gen.relative_to(ROOT)} is not a generated folder (no "
                         f"manifest.json): tfcbf-gen generate specs/{name}.toml -o "
                         f"generated/{name}")
    return spec, gen, json.loads((gen / "manifest.json").read_text())


def build_folder_step_bench(gen: Path, name: str, exe: Path) -> Path:
    """bench_step against a checked-in folder (its multi-row QP and tfcbf_safety.c too, if
    it has hard rows), the flags of build_step_bench."""
    exe.parent.mkdir(parents=True, exist_ok=True)
    srcs = [gen / f"{name}.c", gen / f"{name}_fns.c", gen / f"{name}_team.c",
            gen / f"{name}_plant.c", gen / "tfcbf_step.c", gen / "tfcbf_qp.c",
            gen / "tfcbf_status.c"]
    srcs += [gen / f for f in SAFETY_RUNTIME_FILES if f.endswith(".c") and (gen / f).exists()]
    run(["gcc", *CFLAGS, "-I", gen, "-I", CSRC, f"-DTFCBF_TEAM_HEADER=\"{name}_team.h\"",
         f"-DTFCBF_TEAM={name}_team", *srcs, CSRC / "bench_step.c", "-o", exe, "-lm"])
    return exe


def build_folder_harness(gen: Path, name: str, out: Path) -> Path:
    """The C harness (tfcbf_gen/harness/Makefile, its -O2 and the folder's flags) linked
    against a checked-in folder; make wants paths relative to the harness folder."""
    hdir = c_harness.harness_dir()
    out.mkdir(parents=True, exist_ok=True)
    run(["make", "-s", "-C", hdir, f"GEN={os.path.relpath(gen, hdir)}", f"NAME={name}",
         f"BUILD={os.path.relpath(out, hdir)}"])
    return out / "harness"


class _Side:
    """One measured folder of a --spec run: the spec's or the paper example's."""

    def __init__(self, spec_path: Path, gen: Path, manifest: dict, build: Path):
        self.spec_path, self.gen, self.build = spec_path, gen, build
        self.name = manifest["spec"]["name"]
        self.design = api.build(spec_path)
        self.spec = self.design.spec
        self.delta = {a["name"]: float(a["delta"]) for a in manifest["agents"]}
        self.names = [ab.agent.name for ab in self.design.agents]
        self.rows = {}
        for ab in self.design.agents:
            r = build_rows(self.spec, ab)
            self.rows[ab.agent.name] = list(r.labels) if r is not None else []
        self.hard = [n for n in self.names if self.rows[n]]
        self.sha_ok = (hashlib.sha256(spec_path.read_bytes()).hexdigest()
                       == manifest["spec"]["sha256"])
        build.mkdir(parents=True, exist_ok=True)
        self.traj, recs = record(self.design, self.delta)
        self.idx = sample_indices(len(self.traj.t), N_SAMPLES)
        self.inputs = build / "inputs.bin"
        self.data = write_inputs(self.inputs, recs, self.idx)
        self.multirow = {c.barrier.agent.name: int(sum(c.multirow[i] for i in self.idx))
                         for c in recs}
        self.multirow_all = {c.barrier.agent.name: int(sum(c.multirow)) for c in recs}
        # the periods whose step ran the multi-row QP (up to N_SAMPLES of them per agent; an
        # agent without any keeps its samples, to keep the file's layout, and is not reported)
        self.slow = [n for n in self.names if self.multirow_all[n]]
        self.slow_inputs, self.slow_samples = None, {}
        if self.slow:
            where = {c.barrier.agent.name: np.flatnonzero(c.multirow) for c in recs}
            idx_m = {n: (where[n][sample_indices(len(where[n]), N_SAMPLES)] if len(where[n])
                         else self.idx) for n in self.names}
            self.slow_inputs = build / "inputs_multirow.bin"
            write_inputs(self.slow_inputs, recs, idx_m)
            self.slow_samples = {n: len(idx_m[n]) for n in self.slow}
        self.exe = build_folder_step_bench(gen, self.name, build / "bench_step")


def main_spec(args, prof: dict, name: str) -> int:
    """--spec NAME (not the paper example): the rows of the report that apply to any spec,
    measured on the checked-in generated/NAME, with the paper example's step measured in
    the same run for the ratios.  See benchmarks/README.md."""
    t_start = time.perf_counter()
    profile = "quick" if args.quick else "full"
    metrics: dict[str, float] = {}
    accuracy: dict[str, float] = {}
    errors: dict[str, str] = {}
    skipped: dict[str, str] = {}
    folder = spec_folder(name)  # a missing spec or folder stops here, before any work
    mach = machine()
    print(f"machine: {mach['cpu']}, {mach['logical_cores']} logical cores "
          f"({mach['usable_cores']} usable); {mach['platform']}")
    print(f"         Python {mach['python']}, numpy {mach['numpy']}, casadi {mach['casadi']}, "
          f"osqp {mach['osqp']}; {mach['cc']}")

    # --- the two folders, their designs (manifest deltas) and the recorded inputs
    S = _Side(*folder, BUILD / "spec" / name)
    P = _Side(SPEC, CHECKED_IN, json.loads((CHECKED_IN / "manifest.json").read_text()),
              BUILD / "spec" / "paper_example")
    spec, names = S.spec, S.names
    agent_steps = spec.steps * len(names)
    metrics["agent_steps"] = agent_steps
    models = {a.name: a.model.kind for a in spec.agents}
    print(f"spec:    {S.spec_path.relative_to(ROOT)}: {len(names)} "
          f"agent{'s' if len(names) > 1 else ''} ("
          + ", ".join(f"{n} {models[n]}" for n in names) + f"), {spec.steps} periods of "
          f"{spec.dt:g} s, deltas " + ", ".join(f"{k} {v:g}" for k, v in S.delta.items())
          + f" (from {S.gen.relative_to(ROOT)}/manifest.json)")
    print("rows:    " + "; ".join(f"{n}: task row" + (" + " + ", ".join(S.rows[n]) if S.rows[n]
                                                        else " only")
                                  for n in names))
    n_s = len(S.idx)
    print(f"inputs:  {n_s} samples per agent along the Python closed loop (one in "
          f"{S.idx[1] - S.idx[0] if n_s > 1 else 1} periods); "
          + ("multi-row QP run in " + " / ".join(str(S.multirow[n]) for n in names)
             + f" of {n_s} (in " + " / ".join(str(S.multirow_all[n]) for n in names)
             + f" of the {len(S.traj.t)} periods of the run)" if S.hard else
             "no hard rows: every step solves the one-row QP"))
    print(f"paper:   {P.gen.relative_to(ROOT)} ({'/'.join(P.names)}), the reference of the "
          "ratios, measured in the same run (the default run's inputs and programs, built from "
          "the checked-in folder)")
    if not S.sha_ok:
        print(f"warning: {S.spec_path.relative_to(ROOT)} is not the spec "
              f"{S.gen.relative_to(ROOT)} was generated from (sha256 differs): regenerate it")
    # is the checked-in folder what the current code generates?  (If not, the Python side
    # -- the current code -- and the C are different controllers: max |du| shows it.)
    try:
        fresh = controller_files(S.design, api.deltas(S.design))
        same = not diff_folder(fresh, S.gen)
    except Exception as exc:  # report why, keep the rest
        same = None
        errors["regenerate"] = f"{type(exc).__name__}: {exc}"
    if same is False:
        print(f"warning: the current code generates a different {S.gen.relative_to(ROOT)} "
              "(the C measured is the checked-in one; the C vs Python rows compare it with "
              f"the current Python): tfcbf-gen generate specs/{name}.toml -o "
              f"generated/{name}")
    info: dict = {"profile": profile, **prof, "spec": name, "folder": str(S.gen.relative_to(ROOT)),
                  "samples_per_agent": N_SAMPLES, "callgrind_calls": N_CALLGRIND,
                  "cflags": " ".join(CFLAGS), "c_rounds": SPEC_ROUNDS[profile],
                  "deltas": S.delta, "hard_rows": S.rows, "multirow_samples": S.multirow,
                  "multirow_periods": S.multirow_all,
                  "multirow_only_samples": S.slow_samples,
                  "spec_matches_manifest": S.sha_ok, "generated_matches_checked_in": same,
                  "reference": "paper_example",
                  "reference_deltas": P.delta}
    qp_agents = [n for n in names if not S.rows[n]]  # the one-row QP is their whole QP

    # --- 1. Python harness
    py = {}
    secs = time_python_runs(S.design, S.delta, "tiny", prof["py_runs"])
    py["tiny"] = median(secs)
    metrics["python_run_tiny_s"] = py["tiny"]
    metrics["python_agent_step_tiny_us"] = py["tiny"] / agent_steps * 1e6
    info["python_run_tiny_all_s"] = secs
    if S.hard:
        skipped["osqp"] = (f"OSQP (qp=\"osqp\", section 5): {', '.join(S.hard)} "
                           "ha" + ("s" if len(S.hard) == 1 else "ve") + " hard rows, which "
                           "the OSQP back end does not take (they use the multi-row exact QP)")
    else:
        secs = time_python_runs(S.design, S.delta, "osqp", prof["py_runs"])
        py["osqp"] = median(secs)
        metrics["python_run_osqp_s"] = py["osqp"]
        metrics["python_agent_step_osqp_us"] = py["osqp"] / agent_steps * 1e6
        info["python_run_osqp_all_s"] = secs
    for side, pre in ((S, ""), (P, "paper_")):
        steps = time_python_steps(side.design, side.delta, side.data, prof["py_passes"])
        for n, v in steps.items():
            metrics[f"{pre}python_step_{n}_us"] = v
        metrics[f"{pre}python_step_us"] = float(np.mean(list(steps.values())))
    if len(qp_agents) < len(names):
        skipped["qp_alone"] = ("the one-row QP alone (solve_tiny, tfcbf_qp_solve) for "
                               + ", ".join(S.hard) + ": with hard rows the step solves the "
                               "task row's QP and, if a hard row is violated, the multi-row QP; "
                               "the step rows include both")
    pyqp = None
    if not S.hard:
        pyqp = time_python_qp(S.data, prof["py_passes"])
        metrics["osqp_python_solve_us"] = float(np.mean(list(pyqp["osqp_us"].values())))
        metrics["osqp_python_mean_iter"] = pyqp["osqp_mean_iter"]
        metrics["osqp_python_max_iter"] = float(pyqp["osqp_max_iter"])
        accuracy["osqp_python_max_du"] = pyqp["osqp_max_du"]
        accuracy["osqp_python_max_deps"] = pyqp["osqp_max_deps"]
        info["osqp_python_not_solved"] = pyqp["osqp_failed"]
        info["osqp_python_settings"] = OSQP_PYTHON
        tiny_us = pyqp["tiny_us"]
    else:
        tiny_us = {}
        for ag in S.data["agents"]:
            if ag["name"] not in qp_agents:
                continue
            ctrl, per = ag["ctrl"], []
            for _ in range(prof["py_passes"]):
                t0 = time.perf_counter()
                for a, c, _sol in ag["qps"]:
                    solve_tiny(a, c, ctrl.q, ctrl.p, ctrl.lb, ctrl.ub)
                per.append((time.perf_counter() - t0) / max(len(ag["qps"]), 1) * 1e6)
            tiny_us[ag["name"]] = median(per)
    for n, v in tiny_us.items():
        metrics[f"python_solve_tiny_{n}_us"] = v
    if tiny_us:
        metrics["python_solve_tiny_us"] = float(np.mean(list(tiny_us.values())))

    # --- 2. C step functions: rounds alternating the spec's and the paper example's program
    c_out = {"": [], "paper_": [], "multirow_": []}
    for _ in range(SPEC_ROUNDS[profile]):
        for exe, inputs, pre in ((S.exe, S.inputs, ""), (P.exe, P.inputs, "paper_"),
                                 (S.exe, S.slow_inputs, "multirow_")):
            if inputs is None:
                continue
            out = run([exe, "time", inputs, prof["c_batches"]]).stdout
            c_out[pre].append((parse_lines(out, "step"), parse_lines(out, "qp")))
    for n in S.slow:
        metrics[f"multirow_c_step_{n}_ns"] = median([st[n]["median_ns"]
                                                     for st, _ in c_out["multirow_"]])
        accuracy[f"multirow_c_step_{n}_vs_python_max_du"] = c_out["multirow_"][0][0][n]["max_du"]
        if c_out["multirow_"][0][0][n]["errors"]:
            errors["multirow_c_step"] = "a step function returned an error status"
    for side, pre in ((S, ""), (P, "paper_")):
        first_step, first_qp = c_out[pre][0]
        for n in side.names:
            metrics[f"{pre}c_step_{n}_ns"] = median([st[n]["median_ns"] for st, _ in c_out[pre]])
        metrics[f"{pre}c_step_ns"] = float(np.mean([metrics[f"{pre}c_step_{n}_ns"]
                                                    for n in side.names]))
        metrics[f"{pre}c_step_worst_ns"] = max(metrics[f"{pre}c_step_{n}_ns"]
                                               for n in side.names)
        accuracy[f"{pre}c_step_vs_python_max_du"] = max(first_step[n]["max_du"]
                                                        for n in side.names)
        accuracy[f"{pre}c_step_vs_python_max_dH"] = max(first_step[n]["max_dH"]
                                                        for n in side.names)
        if any(first_step[n]["errors"] for n in side.names):
            errors[f"{pre}c_step"] = "a step function returned an error status"
    first_qp = c_out[""][0][1]
    for n in qp_agents:
        metrics[f"c_qp_{n}_ns"] = median([q[n]["median_ns"] for _, q in c_out[""]])
        if first_qp[n]["errors"]:
            errors["c_qp"] = "tfcbf_qp_solve returned an error status"
    if qp_agents:
        metrics["c_qp_ns"] = float(np.mean([metrics[f"c_qp_{n}_ns"] for n in qp_agents]))
        accuracy["c_qp_vs_python_max_du"] = max(first_qp[n]["max_du"] for n in qp_agents)
        info["n_qp_active_per_agent"] = {n: int(first_qp[n]["active"]) for n in qp_agents}

    # --- 4. C closed loop: the harness against the checked-in folder
    try:
        harness = build_folder_harness(S.gen, S.name, S.build / "harness")
        csv = S.build / "harness_out.csv"
        secs = []
        for _ in range(prof["c_runs"]):
            t0 = time.perf_counter()
            run([harness, csv])
            secs.append(time.perf_counter() - t0)
        metrics["c_run_s"] = median(secs)
        metrics["c_agent_step_ns"] = metrics["c_run_s"] / agent_steps * 1e9
        metrics["c_steps_in_run_ms"] = agent_steps * metrics["c_step_ns"] * 1e-6
        info["c_run_all_s"] = secs
        from tfcbf_gen.io.trajio import read_csv
        table = read_csv(csv)
        accuracy["c_run_vs_python_max_dx"] = max(
            float(np.max(np.abs(S.traj.x[n] - table.block(n, "x")))) for n in names)
    except Exception as exc:
        harness = None
        errors["c_run"] = f"{type(exc).__name__}: {exc}"

    # --- 5. OSQP embedded C (only without hard rows)
    osqp_exes = {}
    if not S.hard:
        for label, settings in OSQP_EMBEDDED.items():
            try:
                exe = build_osqp_bench(S.data, label, settings)
                out = run([exe, "time", S.inputs, prof["osqp_batches"]]).stdout
                res = parse_lines(out, "osqp")
                rows = [res[str(k)] for k in range(len(names))]
            except Exception as exc:
                errors[f"osqp_embedded_{label}"] = f"{type(exc).__name__}: {exc}"
                continue
            osqp_exes[label] = exe
            metrics[f"osqp_c_{label}_ns"] = float(np.mean([r["median_ns"] for r in rows]))
            metrics[f"osqp_c_{label}_mean_iter"] = float(np.mean([r["mean_iter"] for r in rows]))
            metrics[f"osqp_c_{label}_max_iter"] = max(r["max_iter"] for r in rows)
            accuracy[f"osqp_c_{label}_max_du"] = max(r["max_du"] for r in rows)
            info[f"osqp_c_{label}_status"] = {
                "solved": int(sum(r["solved"] for r in rows)),
                "solved_inaccurate": int(sum(r["inaccurate"] for r in rows)),
                "other": int(sum(r["other"] for r in rows))}

    # --- 3. callgrind
    if shutil.which("valgrind"):
        jobs = {}
        for side, pre in ((S, ""), (P, "paper_")):
            for k, n in enumerate(side.names):
                jobs[f"{pre}step_{n}"] = ([side.exe, "count", side.inputs, "step", k, 0],
                                          [side.exe, "count", side.inputs, "step", k,
                                           N_CALLGRIND])
        for k, n in enumerate(names):
            if n in qp_agents:
                jobs[f"qp_{n}"] = ([S.exe, "count", S.inputs, "qp", k, 0],
                                   [S.exe, "count", S.inputs, "qp", k, N_CALLGRIND])
            for label, e in osqp_exes.items():
                jobs[f"osqp_{label}_{n}"] = ([e, "count", S.inputs, k, 0],
                                             [e, "count", S.inputs, k, N_CALLGRIND])
            if n in S.slow:
                jobs[f"multirow_step_{n}"] = ([S.exe, "count", S.slow_inputs, "step", k, 0],
                                              [S.exe, "count", S.slow_inputs, "step", k,
                                               N_CALLGRIND])
        try:
            ir = callgrind_counts(jobs)
            for key, v in ir.items():  # paper_step_r1 -> paper_ir_step_r1
                pre = next((p for p in ("paper_", "multirow_") if key.startswith(p)), "")
                metrics[f"{pre}ir_{key[len(pre):]}"] = v
            for side, pre in ((S, ""), (P, "paper_")):
                metrics[f"{pre}ir_step"] = float(np.mean([ir[f"{pre}step_{n}"]
                                                          for n in side.names]))
            if qp_agents:
                metrics["ir_qp"] = float(np.mean([ir[f"qp_{n}"] for n in qp_agents]))
            for label in osqp_exes:
                metrics[f"ir_osqp_{label}"] = float(np.mean([ir[f"osqp_{label}_{n}"]
                                                             for n in names]))
        except Exception as exc:
            errors["callgrind"] = f"{type(exc).__name__}: {exc}"
        if harness is not None:
            try:
                prof_h = harness_profile(harness, S.build / "harness_out.csv", S.name, names)
                metrics["ir_c_run"] = float(prof_h["total"])
                metrics["ir_c_run_per_agent_step"] = prof_h["total"] / agent_steps
                info["ir_c_run_parts"] = prof_h
            except Exception as exc:
                errors["callgrind_harness"] = f"{type(exc).__name__}: {exc}"
    else:
        errors["callgrind"] = "valgrind not found on PATH"

    skipped["design"] = ("the design step's cost is measured on the paper example and a "
                         "synthetic team: run without --spec (or --design-only)")

    # --- ratios: against the paper example of the same run, and Python / C
    for n in names:
        metrics[f"ratio_c_step_{n}_vs_paper"] = (metrics[f"c_step_{n}_ns"]
                                                 / metrics["paper_c_step_ns"])
        metrics[f"ratio_python_step_{n}_vs_paper"] = (metrics[f"python_step_{n}_us"]
                                                      / metrics["paper_python_step_us"])
        metrics[f"ratio_python_step_c_step_{n}"] = (metrics[f"python_step_{n}_us"] * 1e3
                                                    / metrics[f"c_step_{n}_ns"])
        if f"ir_step_{n}" in metrics and "paper_ir_step" in metrics:
            metrics[f"ratio_ir_step_{n}_vs_paper"] = (metrics[f"ir_step_{n}"]
                                                      / metrics["paper_ir_step"])
    metrics["ratio_c_step_vs_paper"] = metrics["c_step_ns"] / metrics["paper_c_step_ns"]
    if "ir_step" in metrics and "paper_ir_step" in metrics:
        metrics["ratio_ir_step_vs_paper"] = metrics["ir_step"] / metrics["paper_ir_step"]
    metrics["ratio_python_step_c_step"] = metrics["python_step_us"] * 1e3 / metrics["c_step_ns"]
    if "c_run_s" in metrics:
        metrics["ratio_python_c_run"] = py["tiny"] / metrics["c_run_s"]
    for label in osqp_exes:
        metrics[f"ratio_osqp_c_{label}_vs_tiny_c"] = (metrics[f"osqp_c_{label}_ns"]
                                                      / metrics["c_qp_ns"])
        if f"ir_osqp_{label}" in metrics and "ir_qp" in metrics:
            metrics[f"ratio_ir_osqp_{label}_vs_tiny"] = (metrics[f"ir_osqp_{label}"]
                                                         / metrics["ir_qp"])
    metrics["bench_seconds"] = time.perf_counter() - t_start
    info["skipped"] = skipped

    report_spec(S, P, metrics, accuracy, info, errors, skipped, prof)
    if args.json:
        doc = {"machine": mach, "info": info, "metrics": metrics, "accuracy": accuracy,
               "errors": errors, "skipped": skipped}
        args.json.write_text(json.dumps(doc, indent=2, sort_keys=True, default=str) + "\n")
        print(f"wrote {args.json}")
    return 0


def report_spec(S, P, M, A, info, errors, skipped, prof) -> None:
    names = S.names
    qp_agents = [n for n in names if not S.rows[n]]

    def per_agent(fmt, key, agents=names, pre=""):
        return " / ".join(fmt.format(M[pre + key.format(n)]) for n in agents)

    agents, w, rows = "/".join(names), 62, []

    def row(label, value, extra=""):
        rows.append(f"  {label:<{w}} {value:>12}  {extra}".rstrip())

    def section(title):
        rows.append("")
        rows.append(title)

    def skip(what):
        rows.append(f"  skipped: {what}")

    section(f"1. Python harness, whole {S.spec.horizon:g} s run (median of {prof['py_runs']}; "
            f"per agent-step = total / {M['agent_steps']:,}, includes the plant)")
    row("exact QP (qp=\"tiny\"): whole run", f"{M['python_run_tiny_s']:.3f} s",
        f"{M['python_agent_step_tiny_us']:.1f} us per agent-step")
    if "python_run_osqp_s" in M:
        row("OSQP (qp=\"osqp\"): whole run", f"{M['python_run_osqp_s']:.3f} s",
            f"{M['python_agent_step_osqp_us']:.1f} us per agent-step")
    else:
        skip('OSQP (qp="osqp"): see section 5')
    row(f"Controller.step alone on the recorded inputs ({agents})", f"{M['python_step_us']:.1f} us",
        per_agent("{:.1f}", "python_step_{}_us") + " us")
    if qp_agents:
        row(f"solve_tiny alone (Python exact QP), per solve ({'/'.join(qp_agents)})",
            f"{M['python_solve_tiny_us']:.2f} us",
            per_agent("{:.2f}", "python_solve_tiny_{}_us", qp_agents) + " us")
    if "qp_alone" in skipped:
        skip(skipped["qp_alone"])

    section(f"2. C, -O2 (median ns per call over {prof['c_batches']} batches of "
            f"{len(S.idx)} recorded samples; median of {info['c_rounds']} rounds alternating "
            "with the paper example's)")
    row(f"step function ({agents}), mean of agents", f"{M['c_step_ns']:.0f} ns",
        per_agent("{:.0f}", "c_step_{}_ns") + " ns" + (
            " (multi-row QP in " + " / ".join(str(S.multirow[n]) for n in names)
            + f" of {len(S.idx)} samples)" if S.hard else ""))
    if qp_agents:
        row(f"exact QP tfcbf_qp_solve alone ({'/'.join(qp_agents)})", f"{M['c_qp_ns']:.1f} ns",
            per_agent("{:.1f}", "c_qp_{}_ns", qp_agents) + " ns (constraint active in "
            + " / ".join(str(info["n_qp_active_per_agent"][n]) for n in qp_agents) + ")")
    if S.slow:
        row(f"  the step on multi-row periods only ({'/'.join(S.slow)}), mean",
            f"{np.mean([M[f'multirow_c_step_{n}_ns'] for n in S.slow]):.0f} ns",
            per_agent("{:.0f}", "multirow_c_step_{}_ns", S.slow) + " ns (on "
            + " / ".join(str(S.slow_samples[n]) for n in S.slow) + " such periods)")
    elif S.hard:
        skip("the step on multi-row periods only: no step of the run ran the multi-row QP")
    row("C step vs Python step on the same inputs: max |du|, max |dH|",
        f"{A['c_step_vs_python_max_du']:.1e}", f"{A['c_step_vs_python_max_dH']:.1e}")

    section(f"3. callgrind instructions per call ((Ir(N={N_CALLGRIND}) - Ir(0)) / N)")
    if "ir_step" in M:
        row(f"step function ({agents})", f"{M['ir_step']:.0f} Ir",
            per_agent("{:.0f}", "ir_step_{}"))
        if S.slow and all(f"multirow_ir_step_{n}" in M for n in S.slow):
            row(f"  the step on multi-row periods only ({'/'.join(S.slow)}), mean",
                f"{np.mean([M[f'multirow_ir_step_{n}'] for n in S.slow]):.0f} Ir",
                per_agent("{:.0f}", "multirow_ir_step_{}", S.slow))
        if "ir_qp" in M:
            row(f"exact QP tfcbf_qp_solve ({'/'.join(qp_agents)})", f"{M['ir_qp']:.0f} Ir",
                per_agent("{:.0f}", "ir_qp_{}", qp_agents))
        for label in OSQP_EMBEDDED:
            if f"ir_osqp_{label}" in M:
                row(f"OSQP embedded C ({label}), per solve (update_data_mat/vec + solve)",
                    f"{M[f'ir_osqp_{label}']:.0f} Ir", per_agent("{:.0f}", f"ir_osqp_{label}_{{}}"))
    else:
        row("not measured", "", errors.get("callgrind", ""))

    section(f"4. C closed loop (harness against {S.gen.relative_to(ROOT)}, median of "
            f"{prof['c_runs']} runs; includes process start and the CSV output)")
    if "c_run_s" in M:
        row("whole run", f"{M['c_run_s'] * 1e3:.1f} ms",
            f"{M['c_agent_step_ns']:.0f} ns per agent-step")
        row(f"  of which the {M['agent_steps']:,} step calls (x mean C step time)",
            f"{M['c_steps_in_run_ms']:.1f} ms",
            f"{100 * M['c_steps_in_run_ms'] / (M['c_run_s'] * 1e3):.0f} % of the run")
        if "ir_c_run" in M:
            parts = info["ir_c_run_parts"]
            row("  callgrind, whole run", f"{M['ir_c_run'] / 1e6:.0f} M Ir",
                f"{M['ir_c_run_per_agent_step']:.0f} Ir per agent-step; inclusive: steps "
                f"{100 * parts['steps'] / parts['total']:.1f} %, plant "
                f"{100 * parts['plant'] / parts['total']:.1f} %, fprintf (CSV) "
                f"{100 * parts['fprintf'] / parts['total']:.1f} %")
        row("ratio Python (tiny) / C, whole run", f"{M['ratio_python_c_run']:.0f} x")
        row("C vs Python closed loop: max |dx| over the trajectory",
            f"{A['c_run_vs_python_max_dx']:.1e}")
    else:
        row("not measured", "", errors.get("c_run", ""))

    section("5. the same QP through OSQP (recorded instances, warm-started in trajectory order)")
    if "osqp" in skipped:
        skip(skipped["osqp"])
    else:
        row("OSQP from Python (OsqpQP), per solve", f"{M['osqp_python_solve_us']:.1f} us",
            f"iter mean {M['osqp_python_mean_iter']:.0f} max {M['osqp_python_max_iter']:.0f}; "
            f"max |u - u_exact| {A['osqp_python_max_du']:.1e}")
        for label in OSQP_EMBEDDED:
            key = f"osqp_c_{label}_ns"
            if key not in M:
                row(f"OSQP embedded C, {label}", "failed", errors.get(f"osqp_embedded_{label}", ""))
                continue
            row(f"OSQP embedded C, {label}, per solve", f"{M[key]:.0f} ns",
                f"iter mean {M[f'osqp_c_{label}_mean_iter']:.0f}; max |u - u_exact| "
                f"{A[f'osqp_c_{label}_max_du']:.1e}; {M[f'ratio_osqp_c_{label}_vs_tiny_c']:.0f} x "
                "the tiny QP C")

    section("6. design step")
    skip(skipped["design"])

    section(f"against the paper example ({P.gen.relative_to(ROOT)}, same run, same programs; "
            "x paper = agent / the paper's mean of agents)")
    pagents = "/".join(P.names)
    row(f"paper example C step ({pagents}), mean of agents", f"{M['paper_c_step_ns']:.0f} ns",
        per_agent("{:.0f}", "c_step_{}_ns", P.names, "paper_") + " ns")
    if "paper_ir_step" in M:
        row(f"paper example step, callgrind ({pagents})", f"{M['paper_ir_step']:.0f} Ir",
            per_agent("{:.0f}", "ir_step_{}", P.names, "paper_"))
    row(f"paper example Controller.step, Python ({pagents})",
        f"{M['paper_python_step_us']:.1f} us",
        per_agent("{:.1f}", "python_step_{}_us", P.names, "paper_") + " us")
    row("paper example C step vs Python step: max |du|, max |dH|",
        f"{A['paper_c_step_vs_python_max_du']:.1e}", f"{A['paper_c_step_vs_python_max_dH']:.1e}")
    rows.append(f"  per agent (x paper: / the paper's mean; multi-row: samples of {len(S.idx)} "
                "that ran the multi-row QP; mr ns, mr Ir: the step on multi-row periods only)")
    cols = [("agent", 8, "<"), ("model", 18, "<"), ("hard rows", 9, ">"),
            ("multi-row", 9, ">"), ("C ns/step", 9, ">"), ("x paper", 7, ">"),
            ("Ir/step", 7, ">"), ("x paper", 7, ">"), ("mr ns", 6, ">"), ("mr Ir", 6, ">"),
            ("x paper", 7, ">"), ("Py us/step", 10, ">"), ("x paper", 7, ">"),
            ("Py/C", 5, ">")]
    rows.append("  " + " ".join(f"{h:{a}{w}}" for h, w, a in cols))
    models = {a.name: a.model.kind for a in S.spec.agents}

    def cell(key, fmt):
        return format(M[key], fmt) if key in M else "-"

    for n in names:
        mr_ir = M.get(f"multirow_ir_step_{n}")
        vals = [n, models[n], str(len(S.rows[n])), str(S.multirow[n]),
                cell(f"c_step_{n}_ns", ".0f"), cell(f"ratio_c_step_{n}_vs_paper", ".2f"),
                cell(f"ir_step_{n}", ".0f"), cell(f"ratio_ir_step_{n}_vs_paper", ".2f"),
                cell(f"multirow_c_step_{n}_ns", ".0f"), cell(f"multirow_ir_step_{n}", ".0f"),
                (f"{mr_ir / M['paper_ir_step']:.2f}" if mr_ir is not None
                 and "paper_ir_step" in M else "-"),
                cell(f"python_step_{n}_us", ".1f"),
                cell(f"ratio_python_step_{n}_vs_paper", ".2f"),
                cell(f"ratio_python_step_c_step_{n}", ".0f")]
        rows.append("  " + " ".join(f"{v:{a}{w}}" for v, (_h, w, a) in zip(vals, cols)))
    row("mean of agents / paper mean: C time, callgrind Ir",
        f"{M['ratio_c_step_vs_paper']:.2f} x",
        f"{M['ratio_ir_step_vs_paper']:.2f} x" if "ratio_ir_step_vs_paper" in M else "")

    section("targets")
    skip("the < 1 us and < 10 s targets are the paper example's (run without --spec)")
    if errors:
        section("errors")
        for k, v in errors.items():
            rows.append(f"  {k}: {v}")
    rows.append("")
    sha = ("its spec specs/" + S.spec_path.name + (" matches" if S.sha_ok else " DIFFERS from")
           + " the manifest's sha256")
    regen = {True: "identical to", False: "DIFFERS from", None: "not compared with"}[
        info["generated_matches_checked_in"]]
    rows.append(f"measured: {S.gen.relative_to(ROOT)} as checked in (manifest deltas); {sha}; "
                f"{regen} what the current code generates; benchmark took "
                f"{M['bench_seconds']:.0f} s")
    print("\n".join(rows))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer repetitions (< ~1 min)")
    ap.add_argument("--json", type=Path, help="also write the results as JSON")
    ap.add_argument("--design-only", action="store_true",
                    help="only section 6 (the cost of the design step in build)")
    ap.add_argument("--build", type=Path, default=HERE / "build",
                    help="directory for build products and inputs (default benchmarks/build)")
    ap.add_argument("--spec", default="paper_example", metavar="NAME",
                    help="measure specs/NAME.toml and the checked-in generated/NAME (default "
                         "paper_example: the full report); another spec gets the rows that "
                         "apply to any spec, with the paper example measured in the same run")
    args = ap.parse_args(argv)
    global BUILD  # noqa: PLW0603 - every helper writes under it
    BUILD = args.build.resolve()
    prof = PROFILES["quick" if args.quick else "full"]
    t_start = time.perf_counter()
    BUILD.mkdir(parents=True, exist_ok=True)
    metrics: dict[str, float] = {}
    accuracy: dict[str, float] = {}
    info: dict = {"profile": "quick" if args.quick else "full", **prof,
                  "samples_per_agent": N_SAMPLES, "callgrind_calls": N_CALLGRIND,
                  "cflags": " ".join(CFLAGS), "osqp_python_settings": OSQP_PYTHON,
                  "osqp_embedded_settings": OSQP_EMBEDDED}
    errors: dict[str, str] = {}
    if args.spec != "paper_example":
        if args.design_only:
            ap.error("--design-only measures the paper example (and the team spec): drop --spec")
        return main_spec(args, prof, args.spec)
    if args.design_only:
        M = design_costs(prof["py_runs"], 10 if args.quick else 100)
        print("\n".join(design_rows(M)))
        if args.json:
            args.json.write_text(json.dumps({"metrics": M}, indent=2, sort_keys=True) + "\n")
        return 0
    mach = machine()
    print(f"machine: {mach['cpu']}, {mach['logical_cores']} logical cores "
          f"({mach['usable_cores']} usable); {mach['platform']}")
    print(f"         Python {mach['python']}, numpy {mach['numpy']}, casadi {mach['casadi']}, "
          f"osqp {mach['osqp']}; {mach['cc']}")

    # --- design, deltas (once, outside every timing) and the recorded inputs
    design = api.build(SPEC)
    spec = design.spec
    deltas_est = api.deltas(design)
    delta = {k: v.value for k, v in deltas_est.items()}
    n_agents = len(design.agents)
    agent_steps = spec.steps * n_agents  # periods x agents
    metrics["agent_steps"] = agent_steps
    names = [ab.agent.name for ab in design.agents]
    traj, recs = record(design, delta)
    idx = sample_indices(len(traj.t), N_SAMPLES)
    data = write_inputs(BUILD / "inputs.bin", recs, idx)
    n_qp = sum(len(ag["qps"]) for ag in data["agents"])
    active = {ag["name"]: int(sum(sol.lam > 0.0 for (_a, _c, sol) in ag["qps"]))
              for ag in data["agents"]}
    n_active = sum(active.values())
    print(f"spec:    {SPEC.relative_to(ROOT)}: {n_agents} agents, {spec.steps} periods of "
          f"{spec.dt:g} s, deltas " + ", ".join(f"{k} {v:g}" for k, v in delta.items()))
    print(f"inputs:  {len(idx)} samples per agent along the Python closed loop (every "
          f"{idx[1] - idx[0]}th period); {n_qp} QP instances, constraint active in "
          f"{n_active} ({100.0 * n_active / max(n_qp, 1):.1f} %)")
    info.update(n_qp=n_qp, n_qp_active=int(n_active), n_qp_active_per_agent=active,
                deltas=delta)

    # --- 1. Python harness, whole run
    py = {}
    for qp in ("tiny", "osqp"):
        secs = time_python_runs(design, delta, qp, prof["py_runs"])
        py[qp] = median(secs)
        metrics[f"python_run_{qp}_s"] = py[qp]
        metrics[f"python_agent_step_{qp}_us"] = py[qp] / agent_steps * 1e6
        info[f"python_run_{qp}_all_s"] = secs
    py_step = time_python_steps(design, delta, data, prof["py_passes"])
    for n, v in py_step.items():
        metrics[f"python_step_{n}_us"] = v
    metrics["python_step_us"] = float(np.mean(list(py_step.values())))
    pyqp = time_python_qp(data, prof["py_passes"])
    metrics["python_solve_tiny_us"] = float(np.mean(list(pyqp["tiny_us"].values())))
    metrics["osqp_python_solve_us"] = float(np.mean(list(pyqp["osqp_us"].values())))
    metrics["osqp_python_mean_iter"] = pyqp["osqp_mean_iter"]
    metrics["osqp_python_max_iter"] = float(pyqp["osqp_max_iter"])
    accuracy["osqp_python_max_du"] = pyqp["osqp_max_du"]
    accuracy["osqp_python_max_deps"] = pyqp["osqp_max_deps"]
    info["osqp_python_not_solved"] = pyqp["osqp_failed"]

    # --- 2. C step functions and the exact QP
    step_exe, gen, same = build_step_bench(design, deltas_est)
    info["generated_matches_checked_in"] = same
    out = run([step_exe, "time", BUILD / "inputs.bin", prof["c_batches"]]).stdout
    c_step, c_qp = parse_lines(out, "step"), parse_lines(out, "qp")
    for n in names:
        metrics[f"c_step_{n}_ns"] = c_step[n]["median_ns"]
        metrics[f"c_qp_{n}_ns"] = c_qp[n]["median_ns"]
    metrics["c_step_ns"] = float(np.mean([c_step[n]["median_ns"] for n in names]))
    metrics["c_step_worst_ns"] = max(c_step[n]["median_ns"] for n in names)
    metrics["c_qp_ns"] = float(np.mean([c_qp[n]["median_ns"] for n in names]))
    accuracy["c_step_vs_python_max_du"] = max(c_step[n]["max_du"] for n in names)
    accuracy["c_step_vs_python_max_dH"] = max(c_step[n]["max_dH"] for n in names)
    accuracy["c_qp_vs_python_max_du"] = max(c_qp[n]["max_du"] for n in names)
    if any(c_step[n]["errors"] or c_qp[n]["errors"] for n in names):
        errors["c_step"] = "a step function or tfcbf_qp_solve returned an error status"

    # --- 4. C closed loop (the harness)
    with env("TFCBF_CACHE", str(BUILD / "cache")):
        harness = c_harness.build_harness(design, deltas_est)
    csv = BUILD / "harness_out.csv"
    secs = []
    for _ in range(prof["c_runs"]):
        t0 = time.perf_counter()
        run([harness, csv])
        secs.append(time.perf_counter() - t0)
    metrics["c_run_s"] = median(secs)
    metrics["c_agent_step_ns"] = metrics["c_run_s"] / agent_steps * 1e9
    metrics["c_steps_in_run_ms"] = agent_steps * metrics["c_step_ns"] * 1e-6
    info["c_run_all_s"] = secs
    from tfcbf_gen.io.trajio import read_csv
    table = read_csv(csv)
    accuracy["c_run_vs_python_max_dx"] = max(
        float(np.max(np.abs(traj.x[n] - table.block(n, "x")))) for n in names)

    # --- 5b. OSQP embedded C code generation
    osqp_exes = {}
    for label, settings in OSQP_EMBEDDED.items():
        try:
            exe = build_osqp_bench(data, label, settings)
            out = run([exe, "time", BUILD / "inputs.bin", prof["osqp_batches"]]).stdout
            res = parse_lines(out, "osqp")
            rows = [res[str(k)] for k in range(n_agents)]
        except Exception as exc:  # report why, keep the rest
            errors[f"osqp_embedded_{label}"] = f"{type(exc).__name__}: {exc}"
            continue
        osqp_exes[label] = exe
        metrics[f"osqp_c_{label}_ns"] = float(np.mean([r["median_ns"] for r in rows]))
        metrics[f"osqp_c_{label}_mean_iter"] = float(np.mean([r["mean_iter"] for r in rows]))
        metrics[f"osqp_c_{label}_max_iter"] = max(r["max_iter"] for r in rows)
        accuracy[f"osqp_c_{label}_max_du"] = max(r["max_du"] for r in rows)
        accuracy[f"osqp_c_{label}_max_deps"] = max(r["max_deps"] for r in rows)
        info[f"osqp_c_{label}_status"] = {
            "solved": int(sum(r["solved"] for r in rows)),
            "solved_inaccurate": int(sum(r["inaccurate"] for r in rows)),
            "other": int(sum(r["other"] for r in rows)),
            "errors": int(sum(r["errors"] for r in rows))}
        metrics[f"ratio_osqp_c_{label}_vs_tiny_c"] = metrics[f"osqp_c_{label}_ns"] / metrics["c_qp_ns"]

    # --- 3. callgrind instruction counts
    if shutil.which("valgrind"):
        inp = BUILD / "inputs.bin"
        jobs = {}
        for k, n in enumerate(names):
            jobs[f"step_{n}"] = ([step_exe, "count", inp, "step", k, 0],
                                 [step_exe, "count", inp, "step", k, N_CALLGRIND])
            jobs[f"qp_{n}"] = ([step_exe, "count", inp, "qp", k, 0],
                               [step_exe, "count", inp, "qp", k, N_CALLGRIND])
        for label, e in osqp_exes.items():
            for k, n in enumerate(names):
                jobs[f"osqp_{label}_{n}"] = ([e, "count", inp, k, 0],
                                             [e, "count", inp, k, N_CALLGRIND])
        try:
            ir = callgrind_counts(jobs)
            for key, v in ir.items():
                metrics[f"ir_{key}"] = v
            metrics["ir_step"] = float(np.mean([ir[f"step_{n}"] for n in names]))
            metrics["ir_qp"] = float(np.mean([ir[f"qp_{n}"] for n in names]))
            for label in osqp_exes:
                metrics[f"ir_osqp_{label}"] = float(np.mean([ir[f"osqp_{label}_{n}"]
                                                             for n in names]))
                metrics[f"ratio_ir_osqp_{label}_vs_tiny"] = (metrics[f"ir_osqp_{label}"]
                                                             / metrics["ir_qp"])
            metrics["ratio_ir_qp_of_step"] = metrics["ir_qp"] / metrics["ir_step"]
        except Exception as exc:
            errors["callgrind"] = f"{type(exc).__name__}: {exc}"
        try:
            prof_h = harness_profile(harness, csv, spec.name, names)
            metrics["ir_c_run"] = float(prof_h["total"])
            metrics["ir_c_run_per_agent_step"] = prof_h["total"] / agent_steps
            info["ir_c_run_parts"] = prof_h
        except Exception as exc:
            errors["callgrind_harness"] = f"{type(exc).__name__}: {exc}"
    else:
        errors["callgrind"] = "valgrind not found on PATH"

    # --- 6. the design step
    metrics.update(design_costs(prof["py_runs"], 10 if args.quick else 100))

    # --- ratios
    metrics["ratio_python_c_run"] = py["tiny"] / metrics["c_run_s"]
    metrics["ratio_python_osqp_c_run"] = py["osqp"] / metrics["c_run_s"]
    metrics["ratio_python_step_c_step"] = metrics["python_step_us"] * 1e3 / metrics["c_step_ns"]
    metrics["ratio_osqp_python_vs_tiny_c"] = metrics["osqp_python_solve_us"] * 1e3 / metrics["c_qp_ns"]
    metrics["ratio_python_tiny_vs_tiny_c"] = metrics["python_solve_tiny_us"] * 1e3 / metrics["c_qp_ns"]
    metrics["bench_seconds"] = time.perf_counter() - t_start

    report(names, metrics, accuracy, info, errors, prof)
    if args.json:
        doc = {"machine": mach, "info": info, "metrics": metrics, "accuracy": accuracy,
               "errors": errors,
               "targets": {"c_agent_step_below_1us": metrics["c_step_worst_ns"] < 1000.0,
                           "python_run_below_10s": metrics["python_run_tiny_s"] < 10.0}}
        args.json.write_text(json.dumps(doc, indent=2, sort_keys=True, default=str) + "\n")
        print(f"wrote {args.json}")
    return 0


def report(names, M, A, info, errors, prof) -> None:
    def per_agent(fmt, key):
        return " / ".join(fmt.format(M[key.format(n)]) for n in names)

    agents = "/".join(names)
    w = 62
    rows = []

    def row(label, value, extra=""):
        rows.append(f"  {label:<{w}} {value:>12}  {extra}".rstrip())

    def section(title):
        rows.append("")
        rows.append(title)

    section(f"1. Python harness, whole 90 s run (median of {prof['py_runs']}; per agent-step "
            f"= total / {M['agent_steps']:,}, includes the RK4 plant)")
    row("exact QP (qp=\"tiny\"): whole run", f"{M['python_run_tiny_s']:.3f} s",
        f"{M['python_agent_step_tiny_us']:.1f} us per agent-step")
    row("OSQP (qp=\"osqp\"): whole run", f"{M['python_run_osqp_s']:.3f} s",
        f"{M['python_agent_step_osqp_us']:.1f} us per agent-step")
    row(f"Controller.step alone on the recorded inputs ({agents})", f"{M['python_step_us']:.1f} us",
        per_agent("{:.1f}", "python_step_{}_us") + " us")
    row("solve_tiny alone (Python exact QP), per solve", f"{M['python_solve_tiny_us']:.2f} us")

    section(f"2. C, -O2 (median ns per call over {prof['c_batches']} batches of "
            f"{N_SAMPLES} recorded samples)")
    row(f"step function ({agents}), mean of agents", f"{M['c_step_ns']:.0f} ns",
        per_agent("{:.0f}", "c_step_{}_ns") + " ns")
    row("exact QP tfcbf_qp_solve alone, mean of agents", f"{M['c_qp_ns']:.1f} ns",
        per_agent("{:.1f}", "c_qp_{}_ns") + " ns (constraint active in "
        + " / ".join(str(info["n_qp_active_per_agent"][n]) for n in names)
        + f" of {N_SAMPLES})")
    row("C step vs Python step on the same inputs: max |du|, max |dH|",
        f"{A['c_step_vs_python_max_du']:.1e}", f"{A['c_step_vs_python_max_dH']:.1e}")

    section(f"3. callgrind instructions per call ((Ir(N={N_CALLGRIND}) - Ir(0)) / N)")
    if "ir_step" in M:
        row(f"step function ({agents})", f"{M['ir_step']:.0f} Ir",
            per_agent("{:.0f}", "ir_step_{}"))
        row("exact QP tfcbf_qp_solve", f"{M['ir_qp']:.0f} Ir", per_agent("{:.0f}", "ir_qp_{}"))
        row("  share of the step spent in the QP", f"{100 * M['ratio_ir_qp_of_step']:.0f} %")
        for label in OSQP_EMBEDDED:
            if f"ir_osqp_{label}" in M:
                row(f"OSQP embedded C ({label}), per solve (update_data_mat/vec + solve)",
                    f"{M[f'ir_osqp_{label}']:.0f} Ir", per_agent("{:.0f}", f"ir_osqp_{label}_{{}}"))
    else:
        row("not measured", "", errors.get("callgrind", ""))

    section(f"4. C closed loop (harness executable, median of {prof['c_runs']} runs; "
            "includes process start and the CSV output)")
    row("whole run", f"{M['c_run_s'] * 1e3:.1f} ms",
        f"{M['c_agent_step_ns']:.0f} ns per agent-step")
    row(f"  of which the {M['agent_steps']:,} step calls (x mean C step time)",
        f"{M['c_steps_in_run_ms']:.1f} ms", f"{100 * M['c_steps_in_run_ms'] / (M['c_run_s'] * 1e3):.0f} % "
        "of the run; the rest is the RK4 plant, the CSV output and process start")
    if "ir_c_run" in M:
        parts = info["ir_c_run_parts"]
        row("  callgrind, whole run", f"{M['ir_c_run'] / 1e6:.0f} M Ir",
            f"{M['ir_c_run_per_agent_step']:.0f} Ir per agent-step; inclusive: steps "
            f"{100 * parts['steps'] / parts['total']:.1f} %, plant "
            f"{100 * parts['plant'] / parts['total']:.1f} %, fprintf (CSV) "
            f"{100 * parts['fprintf'] / parts['total']:.1f} %")
    row("ratio Python (tiny) / C, whole run", f"{M['ratio_python_c_run']:.0f} x",
        f"(Python with OSQP / C: {M['ratio_python_osqp_c_run']:.0f} x)")
    row("C vs Python closed loop: max |dx| over the trajectory",
        f"{A['c_run_vs_python_max_dx']:.1e}")

    section("5. the same QP through OSQP (recorded instances, warm-started in trajectory order)")
    s = info["osqp_python_settings"]
    row(f"OSQP from Python (OsqpQP: eps {s['eps_abs']:g}, polishing), per solve",
        f"{M['osqp_python_solve_us']:.1f} us",
        f"iter mean {M['osqp_python_mean_iter']:.0f} max {M['osqp_python_max_iter']:.0f}; "
        f"max |u - u_exact| {A['osqp_python_max_du']:.1e}")
    for label, st in OSQP_EMBEDDED.items():
        key = f"osqp_c_{label}_ns"
        title = (f"OSQP embedded C, {label} (eps {st['eps_abs']:g}, max_iter "
                 f"{st['max_iter']}), per solve")
        if key not in M:
            row(title, "failed", errors.get(f"osqp_embedded_{label}", ""))
            continue
        stat = info[f"osqp_c_{label}_status"]
        row(title, f"{M[key]:.0f} ns",
            f"iter mean {M[f'osqp_c_{label}_mean_iter']:.0f} max "
            f"{M[f'osqp_c_{label}_max_iter']:.0f}; max |u - u_exact| "
            f"{A[f'osqp_c_{label}_max_du']:.1e}; solved {stat['solved']}, inaccurate "
            f"{stat['solved_inaccurate']}, other {stat['other']}")

    section("ratios (same run)")
    for label in OSQP_EMBEDDED:
        key = f"ratio_osqp_c_{label}_vs_tiny_c"
        if key in M:
            row(f"OSQP embedded C ({label}) / tiny QP C, time", f"{M[key]:.0f} x")
        key = f"ratio_ir_osqp_{label}_vs_tiny"
        if key in M:
            row(f"OSQP embedded C ({label}) / tiny QP C, callgrind Ir", f"{M[key]:.0f} x")
    row("OSQP Python / tiny QP C", f"{M['ratio_osqp_python_vs_tiny_c']:.0f} x")
    row("solve_tiny Python / tiny QP C", f"{M['ratio_python_tiny_vs_tiny_c']:.0f} x")
    row("Python Controller.step / C step", f"{M['ratio_python_step_c_step']:.0f} x")
    row("Python whole run / C whole run", f"{M['ratio_python_c_run']:.0f} x")

    rows.extend(design_rows(M))

    section("targets (not asserted)")
    ok = M["c_step_worst_ns"] < 1000.0
    rows.append(f"  one agent step of the paper example < 1 us on this machine: "
                f"{'met' if ok else 'NOT met'} (slowest agent {M['c_step_worst_ns']:.0f} ns, "
                f"{M['ir_step']:.0f} Ir)" if "ir_step" in M else
                f"  one agent step of the paper example < 1 us on this machine: "
                f"{'met' if ok else 'NOT met'} (slowest agent {M['c_step_worst_ns']:.0f} ns)")
    ok = M["python_run_tiny_s"] < 10.0
    rows.append(f"  whole Python run < 10 s: {'met' if ok else 'NOT met'} "
                f"({M['python_run_tiny_s']:.2f} s with the exact QP, "
                f"{M['python_run_osqp_s']:.2f} s with OSQP)")
    if errors:
        section("errors")
        for k, v in errors.items():
            rows.append(f"  {k}: {v}")
    rows.append("")
    rows.append(f"generated C: {'identical to' if info['generated_matches_checked_in'] else 'DIFFERS from'} "
                f"generated/paper_example; benchmark took {M['bench_seconds']:.0f} s")
    print("\n".join(rows))


if __name__ == "__main__":
    sys.exit(main())
