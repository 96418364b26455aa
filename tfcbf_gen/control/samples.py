"""The step inputs of the generated folder's example (``example/main.c``): a few periods of
the Python closed loop, recorded here and handed to the generator as data
(:func:`tfcbf_gen.codegen.generate.generate_files`)."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..synthesis.barrier import Design
from ..synthesis.prepare import xbar_map
from ..synthesis.fastfn import Evaluator
from ..synthesis.plant import plant_function
from ..synthesis.safety import build_rows
from .controller import Controller
from .sim import euler, rk4

# Periods recorded for the example: t = 0 and every EXAMPLE_SPACING seconds after it.
EXAMPLE_SAMPLES = 4
EXAMPLE_SPACING = 0.5



class Sample(NamedTuple):
    """One recorded call: the time and the agent's stacked neighbourhood state."""
    t: float
    xbar: tuple[float, ...]


def record_samples(design: Design, deltas: dict[str, float]) -> dict[str, list[Sample]]:
    """Per agent, the step inputs ``(t, xbar)`` of the Python closed loop (the same scheme as
    :func:`tfcbf_gen.control.sim.simulate`: ZOH over each period, the team plant integrated with the
    spec's integrator) at ``t = 0, 0.5, 1.0, 1.5`` s (clipped to the horizon), plus one call
    one second after the agent's last deactivation (the inactive step), if that is finite."""
    spec = design.spec
    every = max(1, round(EXAMPLE_SPACING / spec.dt))
    picks = sorted({min(k * every, spec.steps) for k in range(EXAMPLE_SAMPLES)})
    ctrls = [Controller(b, deltas[b.agent.name], safety=build_rows(spec, b))
             for b in design.agents]
    maps = [np.array(xbar_map(spec, b.neighbours)) for b in design.agents]
    F = Evaluator(plant_function(spec))
    step = rk4 if spec.integrator == "rk4" else euler
    x = np.concatenate([np.asarray(a.x0, dtype=float) for a in spec.agents])
    out: dict[str, list[Sample]] = {b.agent.name: [] for b in design.agents}
    for i in range(picks[-1] + 1):
        t = i * spec.dt
        us = []
        for ctrl, idx, b in zip(ctrls, maps, design.agents):
            if i in picks:
                out[b.agent.name].append(Sample(t, tuple(float(v) for v in x[idx])))
            us.append(ctrl.step(x[idx], t).u)
        if i < picks[-1]:
            x = step(F, x, np.concatenate(us), spec.dt)
    for b in design.agents:
        last = max(d.term.deactivation for d in b.terms)
        if math.isfinite(last):
            out[b.agent.name].append(Sample(last + 1.0, out[b.agent.name][-1].xbar))
    return out
