"""The controller period and the oscillation of the sampled loop (README, "Sampling").

    python3 experiments/sampling.py        # about a minute

For both paper specs and dt in {0.01, 0.005, 0.002}: the trajectory delta, the largest
change of an input between two periods after t = 20 s (an oscillating loop flips sign every
period), the min H after t = 5 s, and how far the OSQP closed loop ends from the exact one.
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from tfcbf_gen.api import build  # noqa: E402
from tfcbf_gen.control.sim import simulate  # noqa: E402
from tfcbf_gen.spec.load import load_spec  # noqa: E402
from tfcbf_gen.control import closed_loop

print("| spec | dt | max input jump after 20 s (r1 / r2 / r3) | min H after 5 s | "
      "OSQP vs exact, max dx |")
print("|---|---|---|---|---|")
for name in ("paper_example", "paper_example_04"):
    for dt in (0.01, 0.005, 0.002):
        spec = dataclasses.replace(load_spec(ROOT / "specs" / f"{name}.toml"), dt=dt)
        design = build(spec, policy="fixed")
        est, exact, _ = closed_loop.delta_trajectory(design)
        delta = {k: v.value for k, v in est.items()}
        osqp = simulate(design, delta, "osqp")
        late = exact.t > 20
        jumps = " / ".join(f"{np.max(np.abs(np.diff(exact.u[n][late], axis=0))):.3g}"
                           for n in exact.u)
        minh = " / ".join(f"{exact.H[n][exact.t > 5].min():.3g}" for n in exact.H)
        dev = max(float(np.max(np.abs(exact.x[n] - osqp.x[n]))) for n in exact.x)
        print(f"| {name} | {dt:g} | {jumps} rad/s | {minh} | {dev:.2g} m |", flush=True)
