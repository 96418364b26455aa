r"""Chattering of a sampled input sequence (the metric ``simulate`` reports per agent).

For agent ``k`` with inputs ``u_i`` (one row per controller period) let
``du_i = u_i(t_{i+1}) - u_i(t_i)`` and the threshold ``tau = 1e-3 max(1, max_i |u_i|)``
(the max over the whole run and every component).  Period ``i`` *alternates* when, for some
input component ``r``, the change reverses direction with both changes above the threshold:

    du_{i-1,r} du_{i,r} < 0,   |du_{i-1,r}| > tau,   |du_{i,r}| > tau.

Only periods after the first 10 % of the horizon count (the transient from ``x0`` may move
fast).  The metric is the fraction of counted periods that alternate, and the longest run of
consecutive alternating periods.  A loop whose input flips every period has fraction 1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..io import columns as schema

SKIP_FRACTION = 0.1  # the first 10 % of the horizon is not counted
THRESHOLD = 1e-3  # relative size of a counted change: THRESHOLD * max(1, max |u|)
LIMIT_FRACTION = 0.01  # above this alternating fraction, or
LIMIT_RUN = 10  # a longer run, reports warn about an oscillating sampled loop


@dataclass(frozen=True)
class Chatter:
    fraction: float  # alternating periods / counted periods
    longest_run: int  # longest run of consecutive alternating periods
    periods: int  # counted periods
    max_jump: float  # max |du| over the counted periods (every component)


def alternations(u: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Boolean per sample ``i`` (1 <= i < N-1): period ``i`` alternates; the first and last
    samples never do (no change on one side)."""
    u = np.asarray(u, dtype=float).reshape(len(t), -1)
    fin = np.isfinite(u)
    scale = float(np.max(np.abs(u[fin]), initial=0.0))
    tau = THRESHOLD * max(1.0, scale)
    du = np.diff(u, axis=0)
    prev, nxt = du[:-1], du[1:]
    flips = (prev * nxt < 0) & (np.abs(prev) > tau) & (np.abs(nxt) > tau)
    out = np.zeros(len(t), dtype=bool)
    out[1:-1] = flips.any(axis=1)
    return out


def chatter(u: np.ndarray, t: np.ndarray) -> Chatter:
    """The metric of the module docstring for one agent's inputs ``u`` (N x m) at ``t``."""
    t = np.asarray(t, dtype=float)
    if len(t) < 3:
        return Chatter(0.0, 0, 0, 0.0)
    flags = alternations(u, t)
    start = t[0] + SKIP_FRACTION * (t[-1] - t[0])
    counted = (t > start) & (np.arange(len(t)) < len(t) - 1)
    f = flags[counted]
    longest = run = 0
    for v in f:
        run = run + 1 if v else 0
        longest = max(longest, run)
    du = np.abs(np.diff(np.asarray(u, dtype=float).reshape(len(t), -1), axis=0))
    jumps = du[counted[1:]]
    jump = float(np.max(jumps[np.isfinite(jumps)], initial=0.0)) if jumps.size else 0.0
    n = int(counted.sum())
    return Chatter(float(f.sum()) / n if n else 0.0, longest, n, jump)


def team_chatter(trajectory) -> dict[str, Chatter]:
    """:func:`chatter` of every agent of a trajectory (``.t`` and ``.u[name]``)."""
    return {name: chatter(u, trajectory.t) for name, u in trajectory.u.items()}


def table_chatter(spec, source) -> dict[str, Chatter]:
    """:func:`chatter` per agent of a Python :class:`~tfcbf_gen.control.sim.Trajectory` or of a CSV
    table read back (the C harness's output)."""
    if hasattr(source, "u") and isinstance(source.u, dict):
        return team_chatter(source)
    t = source.column(schema.TIME)
    return {a.name: chatter(source.block(a.name, "u"), t) for a in spec.agents}


def summary_text(result: dict[str, Chatter]) -> str:
    """One line per agent: what ``simulate`` prints."""
    lines = []
    for name, c in result.items():
        flag = ("" if c.fraction <= LIMIT_FRACTION and c.longest_run <= LIMIT_RUN
                else "  <- the input alternates")
        lines.append(f"agent {name}: alternating periods {100 * c.fraction:.2f} % of "
                     f"{c.periods}, longest run {c.longest_run}, max |du| {c.max_jump:.4g}"
                     + flag)
    return "\n".join(lines)


def summary_json(result: dict[str, Chatter], trajectory) -> dict:
    """``simulate --json``: the trajectory file and the chatter metric per agent."""
    return {"trajectory": str(trajectory),
            "agents": {name: {"alternating_fraction": c.fraction, "longest_run": c.longest_run,
                              "periods": c.periods, "max_jump": c.max_jump}
                       for name, c in result.items()}}
