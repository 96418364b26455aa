"""The README's results table for the paper example (both specs), and the slack-weight run.

    python3 experiments/paper_table.py            # markdown tables on stdout

Per agent: delta_k (the spec's method, trajectory), the paper's eps_max and T (Prop. 1,
eq. (T)), the exact V*, level and T (docs/method.md §5.3), the observed min H after T_k, the
maximum slack, and the STL robustness of the task on the closed loop.  Then the same closed
loop with the paper's literal slack weight p = 1 (docs/method.md §6.3).
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from tfcbf_gen.design import analysis
from tfcbf_gen import api  # noqa: E402
from tfcbf_gen.report.robustness import robustness  # noqa: E402
from tfcbf_gen.spec.load import load_spec  # noqa: E402
from tfcbf_gen.control.sim import simulate  # noqa: E402


def table(spec_path: Path) -> str:
    spec = load_spec(spec_path)
    design = api.build(spec)
    d = api.deltas(design)
    traj = simulate(design, {k: v.value for k, v in d.items()})
    rob = robustness(spec, traj)
    rows = [f"**{spec.name}** ({spec.description})", "",
            "| agent | delta (method) | paper: branch, eps_max, T | exact: V*, level, T "
            "| min H for t >= T | max slack | robustness |",
            "|---|---|---|---|---|---|---|"]
    for ab in design.agents:
        n = ab.agent.name
        b = analysis.fixed_time_bounds(design, ab, d[n].value)
        p, x = b["paper"], b["exact"]
        after = traj.t >= x["T"]
        rows.append(f"| {n} | {d[n].value:.4g} ({d[n].method}) | {p['branch']}, "
                    f"{p['eps_max']:.4g}, {p['T']:.3g} s | {x['V_star']:.4g}, "
                    f"{x['target']:.4g}, {x['T']:.3g} s | {traj.H[n][after].min():.4g} | "
                    f"{traj.eps[n].max():.3g} | {rob[n].robustness:.4g} |")
    return "\n".join(rows) + "\n"


def slack_weight_one(spec_path: Path) -> str:
    spec = load_spec(spec_path)
    agents = tuple(dataclasses.replace(a, tuning=dataclasses.replace(a.tuning, slack_weight=1.0))
                   for a in spec.agents)
    literal = dataclasses.replace(spec, agents=agents)
    design = api.build(literal)
    d = api.deltas(api.build(spec))  # same delta as the p = 1e6 run, for a like-for-like loop
    delta = {k: v.value for k, v in d.items()}
    ref = simulate(api.build(spec), delta)
    traj = simulate(design, delta)
    rob = robustness(literal, traj)
    rows = ["| agent | p | min H (t > 20 s) | max slack | distance travelled | robustness |",
            "|---|---|---|---|---|---|"]
    rob_ref = robustness(spec, ref)
    for a in spec.agents:
        n = a.name
        for label, tr, r in (("1e6", ref, rob_ref), ("1", traj, rob)):
            path = np.sum(np.linalg.norm(np.diff(tr.x[n][:, :2], axis=0), axis=1))
            rows.append(f"| {n} | {label} | {tr.H[n][tr.t > 20].min():.3g} | "
                        f"{tr.eps[n].max():.3g} | {path:.3g} m | {r[n].robustness:.3g} |")
    return "\n".join(rows) + "\n"


if __name__ == "__main__":
    for name in ("paper_example", "paper_example_04"):
        print(table(ROOT / "specs" / f"{name}.toml"))
    print("**The paper's slack weight p = 1** (paper_example, same delta)\n")
    print(slack_weight_one(ROOT / "specs" / "paper_example.toml"))
