r"""What the design and the reports learn by running the Python closed loop.

* The ``trajectory`` estimate of ``delta_k`` (docs/method.md §3.3): simulate, take
  ``C~ max_t ||dH/dxbar||`` along the closed loop, simulate again with it, until it repeats;
  memoised on disk (:mod:`tfcbf_gen.io.cache`), since every command needs it.
* :func:`resolve_deltas`: the delta each controller uses (the spec's number, or
  ``[analysis].delta_method``).
* :func:`team_sampled`: the a-posteriori sampled-loop statement of one run
  (:func:`tfcbf_gen.design.sampled.sampled_guarantee` on its H) and the chatter metric.

The design step's rule 8 iterates on :func:`trajectory_delta`, which the build pipeline
passes to it (:func:`tfcbf_gen.design.pipeline.build`).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..design.analysis import DeltaEstimate, delta_analytic, delta_sampled, round_up
from ..design import pipeline
from ..design.sampled import sampled_guarantee
from ..errors import SpecError, TfcbfError
from ..io import cache
from ..spec.types import Spec
from ..synthesis.barrier import Design
from .chatter import LIMIT_FRACTION, LIMIT_RUN, team_chatter
from .sim import simulate

TRAJECTORY_ITERATIONS = 8


def delta_trajectory(design: Design, qp: str = "tiny", start: dict[str, float] | None = None):
    """Iterate simulate -> C~ max_t |dH/dxbar| -> simulate to a fixed point.

    Returns ``(estimates, trajectory, iterations)``; agents whose delta is fixed in the
    spec keep it."""
    spec = design.spec
    deltas = dict(start or {})
    for ab in design.agents:
        if ab.agent.tuning.delta is not None:
            deltas[ab.agent.name] = ab.agent.tuning.delta
        elif ab.agent.name not in deltas:
            first = delta_analytic(design, ab).value
            deltas[ab.agent.name] = first if first is not None else ab.agent.tuning.c_tilde
    history = [dict(deltas)]
    for it in range(1, TRAJECTORY_ITERATIONS + 1):
        traj = simulate(design, deltas, qp, progress=f"delta estimate, run {it}")
        new = {}
        for ab in design.agents:
            a = ab.agent
            if a.tuning.delta is not None:
                new[a.name] = a.tuning.delta
                continue
            g = (traj.grad_norm if spec.analysis.delta_gradient == "full"
                 else traj.grad_norm_neighbours)[a.name]
            finite = g[np.isfinite(traj.H[a.name])]
            new[a.name] = round_up(a.tuning.c_tilde * float(np.max(finite, initial=0.0)))
        if new == deltas:
            est = {n: DeltaEstimate("trajectory", v, f"fixed point after {it} simulations")
                   for n, v in new.items()}
            return est, traj, it
        if new in history:
            worst = {n: max(h[n] for h in history + [new]) for n in new}
            est = {n: DeltaEstimate("trajectory", v, "the iteration cycles; the largest value "
                                                     "of the cycle is reported")
                   for n, v in worst.items()}
            return est, simulate(design, worst, qp), it
        history.append(new)
        deltas = new
    # No fixed point: report the largest value seen, which bounds the gradient on its own
    # trajectory at least as well as any iterate (the last input alone may not).
    worst = {n: max(h[n] for h in history) for n in deltas}
    est = {n: DeltaEstimate("trajectory", v, f"no fixed point after {TRAJECTORY_ITERATIONS} "
                                             "simulations; the largest iterate is reported")
           for n, v in worst.items()}
    return est, simulate(design, worst, qp), TRAJECTORY_ITERATIONS


def resolve_deltas(design: Design, qp: str = "tiny") -> dict[str, DeltaEstimate]:
    """The delta_k each controller uses: the spec's number, else [analysis].delta_method."""
    spec = design.spec
    method = spec.analysis.delta_method
    out: dict[str, DeltaEstimate] = {}
    for ab in design.agents:
        a = ab.agent
        if a.tuning.delta is not None:
            out[a.name] = DeltaEstimate("fixed", a.tuning.delta, "given in the spec")
        elif method == "fixed":
            raise SpecError(f"agents[{a.index}].delta", "delta is 'auto' but "
                                                        "analysis.delta_method is 'fixed'; give a number")
        elif method == "analytic":
            est = delta_analytic(design, ab)
            if est.value is None:
                raise SpecError("analysis.delta_method", f"agent {a.name}: {est.note}; use "
                                                         "'sampled' or 'trajectory'")
            out[a.name] = est
        elif method == "sampled":
            out[a.name] = delta_sampled(design, ab)
    if method == "trajectory" and len(out) < len(design.agents):
        est = _cached_trajectory_deltas(design, qp)
        for name, e in est.items():
            out.setdefault(name, e)
    return out


def _cache_key(design: Design, qp: str) -> str:
    """Spec text + the design's values + the package's own source: any change recomputes."""
    import hashlib
    from dataclasses import fields

    def values(obj) -> list:  # a dataclass's fields but the (unordered) set of given keys
        return [(f.name, getattr(obj, f.name)) for f in fields(obj) if f.name != "given"]

    spec = design.spec
    h = hashlib.sha256(spec.source.encode() + qp.encode())
    # a Spec changed in code (dataclasses.replace) has the same source text
    h.update(repr((spec.dt, spec.horizon, spec.integrator, spec.coupling)).encode())
    for ab in design.agents:  # the chosen values (the "auto" and "fixed" policies differ)
        a = ab.agent
        h.update(repr((values(a.tuning), values(a.barrier), a.x0, a.u_min, a.u_max,
                       [(d.gamma_0, d.gamma_inf, d.decay) for d in ab.terms])).encode())
    for rel, src in package_sources():
        h.update(rel.encode() + src.read_bytes())
    return h.hexdigest()[:32]


def package_sources() -> list[tuple[str, Path]]:
    """Every Python source of the package, (path relative to it, path), sorted: what the
    delta cache key hashes, so that a change anywhere in the package recomputes."""
    import tfcbf_gen
    package = Path(tfcbf_gen.__file__).resolve().parent
    return sorted((src.relative_to(package).as_posix(), src) for src in package.rglob("*.py"))


def _valid_deltas(design: Design):
    """A cached payload holds every agent's finite delta >= 0 and nothing else."""
    names = {ab.agent.name for ab in design.agents}

    def valid(payload) -> bool:
        if not isinstance(payload, dict) or set(payload) != names:
            return False
        for e in payload.values():
            if not (isinstance(e, dict) and set(e) == {"method", "value", "note"}
                    and isinstance(e["method"], str) and isinstance(e["note"], str)
                    and isinstance(e["value"], (int, float)) and not isinstance(e["value"], bool)
                    and math.isfinite(e["value"]) and e["value"] >= 0.0):
                return False
        return True
    return valid


def _cached_trajectory_deltas(design: Design, qp: str) -> dict[str, DeltaEstimate]:
    """delta_trajectory, memoised on disk (:mod:`tfcbf_gen.io.cache`: keyed by the spec and the
    package source, checksummed, every agent's value finite): the fixed point costs a few
    closed-loop runs and every command needs it.  An invalid entry is recomputed."""
    key = _cache_key(design, qp)
    path = cache.entry_path("deltas", f"{design.spec.name}-{key}.json")
    data = cache.load(path, key, _valid_deltas(design))
    if data is not None:
        return {n: DeltaEstimate(**e) for n, e in data.items()}
    est, _, _ = delta_trajectory(design, qp)
    bad = [n for n, e in est.items() if e.value is None or not math.isfinite(e.value)]
    if bad:
        raise TfcbfError(f"the trajectory estimate of delta is not finite for agent {bad[0]} "
                         "(the closed loop diverges); give delta in the spec or use "
                         "analysis.delta_method = 'sampled'")
    cache.store(path, key, {n: vars(e) for n, e in est.items()})
    return est


def chatter_json(c) -> dict:
    return {"alternating_fraction": c.fraction, "longest_run": c.longest_run,
            "periods": c.periods, "max_jump": c.max_jump}


def team_sampled(design, deltas: dict[str, float], qp: str = "tiny") -> dict[str, dict]:
    """Simulate the sampled loop once; per agent the sampled guarantee, the chatter metric
    (:mod:`tfcbf_gen.control.chatter`) and warnings."""
    traj = simulate(design, deltas, qp)
    ch = team_chatter(traj)
    out = {}
    for ab in design.agents:
        name = ab.agent.name
        g = sampled_guarantee(ab, deltas[name], traj.t, traj.H[name], design.spec.dt)
        c = ch[name]
        g["chatter"] = chatter_json(c)
        warn = []
        if c.fraction > LIMIT_FRACTION or c.longest_run > LIMIT_RUN:
            warn.append(f"{name}: the sampled loop alternates in {100 * c.fraction:.1f} % of "
                        f"the periods (runs of up to {c.longest_run}) at dt = "
                        f"{design.spec.dt:g} s" + (" with the continuous constraint; the "
                        "default constraint = \"sampled\" avoids it"
                        if ab.agent.tuning.constraint == "continuous" else ""))
        if not g["guaranteed"]:
            warn.append(f"{name}: sampled loop {g['note']}")
        g["warnings"] = warn
        out[name] = g
    return out


def build(spec: Spec, policy: str | None = None) -> Design:
    """The designed controller of ``spec`` with the closed-loop measurement of rule 8 wired
    in: :func:`tfcbf_gen.design.pipeline.build` given :func:`trajectory_delta`.  What
    ``tfcbf_gen.build`` and the reports build."""
    return pipeline.build(spec, policy, trajectory_delta)


def trajectory_delta(design: Design) -> dict[str, float]:
    """The design step's measurement (rule 8): each agent's trajectory delta of ``design``."""
    est, _, _ = delta_trajectory(design)
    return {n: e.value for n, e in est.items()}
