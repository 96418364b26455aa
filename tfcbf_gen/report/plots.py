"""Figures of a closed-loop run (PNG): barriers, paths, inputs, slack.

    plot_all(trajectory_or_table, spec, design, eps_max, out_dir=DIR) -> [Path, ...]

writes into ``DIR``

* ``barriers.png``: ``H^k(t)`` per agent (one panel each, as the paper's Figs. 1 and 3), the
  zero level, ``-eps_max^k`` dashed and the fixed-time bound ``T_k`` dash-dotted when given,
  the switching instants dotted when a design is given.  Values that are not finite or above ``1e6`` (no term active: ``H ~ 1e20``) are
  left out so that the y-range stays readable.
* ``paths.png``: the planar paths of the agents with a two-component position ``p`` (without
  a spec: the columns ``A.x0``, ``A.x1``), start (circle) and end (square) markers, heading
  triangles every ``heading_every`` seconds for robots with an orientation state (the
  omnidirectional model's ``theta``), equal axes (the paper's Fig. 2); with a design, the
  task regions of :mod:`tfcbf_gen.report.plot_tasks` (goal discs, and relative discs at t*);
  drawn by :mod:`tfcbf_gen.report.plot_paths`.
* ``inputs.png``: the inputs of each agent over time; the y-range leaves out the extreme
  0.5 % at each end (early spikes would squash the rest), and says so with the peak.
* ``slack.png``: the slack ``eps_k`` of each agent over time.

Without a spec (a CSV alone) the agents are found from the column names and every figure
shows what the columns allow.

Limits (README "Failure behaviour"), so that memory does not grow with what is drawn: at
most :data:`~.canvas.MAX_AGENTS_DRAWN` agents, the first in spec or column order (a panel is
264 pixels high; thousands of panels made a canvas of gigabytes); the others are left out,
each figure says so and ``warn`` is told.  A line over time has at most
:data:`~.canvas.MAX_POINTS_DRAWN` points: a longer series is drawn through the smallest and
the largest sample of each of equal buckets (:func:`.canvas.drawn_samples`; spikes and NaN
gaps survive); a path at most :data:`~.canvas.MAX_PATH_POINTS`
(:func:`.canvas.drawn_path`); y-ranges and markers are computed from every sample.

Matplotlib is used through its object API with the Agg canvas (:mod:`.canvas`; no pyplot, no
global backend switch, never a window); every file is written to a
temporary name in ``DIR`` and moved into place, so a reader never sees a partial PNG.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Mapping

import numpy as np
from matplotlib.figure import Figure

from ..io import columns as schema
from ..errors import output_error
from ..io.trajio import Table
from .canvas import MAX_AGENTS_DRAWN, drawn_samples, new_figure, no_data, save_png
from .plot_paths import design_regions, paths_figure

if TYPE_CHECKING:  # pragma: no cover
    from ..synthesis.barrier import Design
    from ..control.sim import Trajectory
    from ..spec.types import Spec

H_CLIP = 1e6  # H above this (or not finite) is not drawn
_INPUT_UNITS = {"omnidirectional": "wheel rate [rad/s]", "single_integrator": "velocity [m/s]",
                "unicycle": "v [m/s], omega [rad/s]", "double_integrator": "acceleration [m/s^2]"}


@dataclass(frozen=True)
class _Series:
    """One agent's samples; arrays are (N, k), or None when the data lack them."""

    name: str
    x: np.ndarray
    u: np.ndarray
    H: np.ndarray | None
    eps: np.ndarray | None
    input_names: tuple[str, ...]
    input_unit: str
    position: tuple[int, int] | None  # state indices of a planar position
    heading: int | None  # state index of an orientation angle


# ------------------------------------------------------------------------------- public


def plot_all(data: "Table | Trajectory", spec: "Spec | None" = None,
             design: "Design | None" = None, eps_max: Mapping[str, float] | None = None, *,
             out_dir: str | os.PathLike, heading_every: float | None = None,
             fixed_time: Mapping[str, float] | None = None,
             warn: Callable[[str], None] | None = None) -> list[Path]:
    """Write ``barriers.png``, ``paths.png``, ``inputs.png``, ``slack.png`` into ``out_dir``
    (created if needed); return their paths in that order.

    ``eps_max`` maps agent names to the residual bound drawn at ``-eps_max``; ``fixed_time``
    maps them to the fixed-time bound T_k (s), drawn as a vertical line: by t = T_k,
    H^k >= -eps_max^k (Proposition 1);
    ``heading_every`` (s) spaces the heading triangles (default: a round step giving about
    ten triangles over the run, 10 s for the paper's 90 s); ``warn`` receives a note when
    agents are left out (more than :data:`MAX_AGENTS_DRAWN`)."""
    if spec is None and design is not None:
        spec = design.spec
    if spec is None and not isinstance(data, Table):
        spec = getattr(data, "spec", None)
    names = _names(data, spec)
    note = ""
    if len(names) > MAX_AGENTS_DRAWN:
        note = (f"the first {MAX_AGENTS_DRAWN} of {len(names)} agents are drawn (the limit "
                "of the figures)")
        if warn is not None:
            warn(note)
    t, series = _read(data, spec, names[:MAX_AGENTS_DRAWN])
    if heading_every is None:
        heading_every = _round_step((t[-1] - t[0]) / 9.0)
    switching = {b.agent.name: tuple(b.switching) for b in design.agents} if design else {}
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:  # e.g. a file of that name
        raise output_error(exc, out, "the figure folder") from None
    drawn = {s.name for s in series}
    regions = [r for r in design_regions(design, t, series) if r.agent in drawn]
    makers = [("barriers.png", lambda: _barriers(t, series, eps_max or {}, switching,
                                                 fixed_time or {})),
              ("paths.png", lambda: paths_figure(t, series, heading_every, regions,
                                                 getattr(spec, "safety", None))),
              ("inputs.png", lambda: _inputs(t, series)),
              ("slack.png", lambda: _slack(t, series))]
    paths = []
    for name, make in makers:  # one figure alive at a time
        fig = make()
        if note:
            _say(fig, note)
        paths.append(save_png(fig, out / name))
    return paths


def _say(fig: Figure, note: str) -> None:
    """A line at the top of the figure (agents left out), above the laid-out axes."""
    height = fig.get_figheight()
    fig.subplots_adjust(top=fig.subplotpars.top - 0.25 / height)
    fig.text(0.5, 1.0 - 0.05 / height, note, ha="center", va="top", fontsize=8, color="C3")


# ------------------------------------------------------------------------------ reading


def _names(data, spec) -> list[str]:
    """The agents of the data: the spec's, or those the columns (a Trajectory's keys) name."""
    if spec is not None:
        return [a.name for a in spec.agents]
    if isinstance(data, Table):
        return _agent_names(data)
    if hasattr(data, "t") and hasattr(data, "x"):
        return list(data.x)
    raise TypeError(f"expected a trajio.Table or a sim.Trajectory, got {type(data).__name__}")


def _read(data, spec, names: list[str] | None = None) -> tuple[np.ndarray, list[_Series]]:
    """The time column and the series of ``names`` (default: every agent)."""
    names = _names(data, spec) if names is None else names
    if isinstance(data, Table):
        return (np.asarray(data.column(schema.TIME), dtype=float),
                _table_series(data, spec, names))
    if hasattr(data, "t") and hasattr(data, "x"):
        return np.asarray(data.t, dtype=float), _trajectory_series(data, spec, names)
    raise TypeError(f"expected a trajio.Table or a sim.Trajectory, got {type(data).__name__}")


def _agent_names(table: Table) -> list[str]:
    names: list[str] = []
    for c in table.columns:
        m = schema.COLUMN.fullmatch(c)
        if m and m.group(1) not in names:
            names.append(m.group(1))
    return names


def _table_series(table: Table, spec, names: list[str]) -> list[_Series]:
    out = []
    for name in names:
        opt = {k: table.column(col) if col in table.columns else None
               for k, col in (("H", schema.barrier(name)), ("eps", schema.slack(name)))}
        out.append(_series(name, table.block(name, "x"), table.block(name, "u"),
                           opt["H"], opt["eps"], spec))
    return out


def _trajectory_series(traj, spec, names: list[str]) -> list[_Series]:
    n = len(traj.t)
    return [_series(name, np.asarray(traj.x[name]).reshape(n, -1),
                    np.asarray(traj.u.get(name, np.zeros((n, 0)))).reshape(n, -1),
                    traj.H.get(name), traj.eps.get(name), spec) for name in names]


def _series(name, x, u, H, eps, spec) -> _Series:
    agent = None
    if spec is not None:
        agent = next((a for a in spec.agents if a.name == name), None)
    if agent is None:  # columns alone: x0, x1 as the position when there are two
        return _Series(name, x, u, H, eps, tuple(f"u{i}" for i in range(u.shape[1])), "",
                       (0, 1) if x.shape[1] >= 2 else None, None)
    model = agent.model
    outputs = dict(model.outputs)
    p = outputs.get("p")
    position = (p[0], p[1]) if p is not None and len(p) == 2 else None
    heading = 2 if model.kind in ("omnidirectional", "unicycle") else None
    return _Series(name, x, u, H, eps, model.inputs, _INPUT_UNITS.get(model.kind, ""),
                   position, heading)


# ------------------------------------------------------------------------------ figures


def _panels(fig: Figure, n: int):
    axes = fig.subplots(max(n, 1), 1, sharex=True, squeeze=False)[:, 0]
    return list(axes)


def _barriers(t, series, eps_max: Mapping[str, float], switching,
              fixed_time: Mapping[str, float]) -> Figure:
    fig = new_figure(8.0, 0.6 + 2.2 * max(len(series), 1))
    axes = _panels(fig, len(series))
    for ax, s in zip(axes, series):
        ax.set_title(f"barrier $H^{{{s.name}}}(t)$")
        ax.set_ylabel("H")
        if s.H is None:
            no_data(ax, f"no column {schema.barrier(s.name)}")
            continue
        H = np.asarray(s.H, dtype=float)
        shown = np.where(np.isfinite(H) & (H <= H_CLIP), H, np.nan)
        keep = drawn_samples(shown)
        ax.plot(t[keep], shown[keep], color="C0", lw=1.4, label=f"$H^{{{s.name}}}$")
        ax.axhline(0.0, color="0.3", lw=0.8)
        levels = [0.0]
        if s.name in eps_max and math.isfinite(eps_max[s.name]):
            e = float(eps_max[s.name])
            ax.axhline(-e, color="C3", ls="--", lw=1.0, label=r"$-\epsilon_{max}$" + f" = {-e:.4g}")
            levels.append(-e)
        for k, sw in enumerate(v for v in switching.get(s.name, ()) if t[0] <= v <= t[-1]):
            ax.axvline(sw, color="0.5", ls=":", lw=1.0, label="switching" if k == 0 else None)
        T = fixed_time.get(s.name)
        if T is not None and math.isfinite(T) and t[0] <= T <= t[-1]:
            ax.axvline(T, color="C2", ls="-.", lw=1.0, label=f"$T_{{{s.name}}}$ = {T:.3g} s")
        _clip(ax, shown, levels)
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    return _finish_time_axes(fig, axes, t, bool(series))


def _finish_time_axes(fig: Figure, axes, t, any_data: bool) -> Figure:
    """Shared x-axis of the per-agent time plots."""
    axes[-1].set_xlabel("t [s]")
    if any_data:
        axes[-1].set_xlim(t[0], t[-1])
    else:
        no_data(axes[0], "no agents in the data")
    fig.tight_layout()
    return fig


def _clip(ax, values: np.ndarray, levels: list[float]) -> None:
    """y-range over the drawn values and the reference levels, padded by 5 %."""
    finite = values[np.isfinite(values)]
    span = list(levels) + ([float(finite.min()), float(finite.max())] if finite.size else [])
    lo, hi = min(span), max(span)
    pad = 0.05 * (hi - lo) if hi > lo else 1.0
    ax.set_ylim(lo - pad, hi + pad)


def _round_step(x: float) -> float:
    """The number of the form {1, 2, 5} * 10^k nearest to ``x`` (> 0) on a log scale."""
    if not (x > 0 and math.isfinite(x)):
        return 1.0
    k = math.floor(math.log10(x))
    return min((m * 10.0 ** e for e in (k, k + 1) for m in (1, 2, 5)),
               key=lambda c: abs(math.log(c / x)))


def _inputs(t, series) -> Figure:
    fig = new_figure(8.0, 0.6 + 2.2 * max(len(series), 1))
    axes = _panels(fig, len(series))
    for ax, s in zip(axes, series):
        ax.set_title(f"inputs of {s.name}")
        ax.set_ylabel(s.input_unit or "u")
        if s.u.shape[1] == 0:
            no_data(ax, f"no input columns {s.name}.u*")
            continue
        for i in range(s.u.shape[1]):
            label = s.input_names[i] if i < len(s.input_names) else f"u{i}"
            keep = drawn_samples(s.u[:, i])
            ax.plot(t[keep], s.u[keep, i], lw=1.2, label=label)
        _input_scale(ax, t, s.u)
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8, ncol=min(s.u.shape[1], 4))
    return _finish_time_axes(fig, axes, t, bool(series))


INPUT_QUANTILE = 0.005  # the inputs' y-range covers all but this fraction at each end


def _input_scale(ax, t, u: np.ndarray) -> None:
    """A y-range that short spikes (the first periods, where the slack and the input bound
    act) do not squash: the [0.5 %, 99.5 %] quantiles of the samples, padded by 10 %.  When
    that clips samples, the panel says so, with the peak and when it happens."""
    finite = u[np.isfinite(u)]
    if finite.size == 0:
        return
    lo, hi = np.quantile(finite, [INPUT_QUANTILE, 1.0 - INPUT_QUANTILE])
    full_lo, full_hi = float(finite.min()), float(finite.max())
    pad = 0.1 * (hi - lo) if hi > lo else max(abs(hi), 1.0) * 0.1
    lo, hi = lo - pad, hi + pad
    if full_lo >= lo and full_hi <= hi:
        return  # nothing clipped: matplotlib's own range
    ax.set_ylim(lo, hi)
    peak = full_hi if abs(full_hi) >= abs(full_lo) else full_lo
    row = int(np.argmax(np.any(u == peak, axis=1)))
    ax.text(0.01, 0.97, f"y-range clipped; peak {peak:.4g} at t = {t[row]:.4g} s",
            transform=ax.transAxes, ha="left", va="top", fontsize=7, color="0.35")


def _slack(t, series) -> Figure:
    fig = new_figure(8.0, 3.6)
    ax = fig.subplots()
    ax.set_title(r"QP slack $\epsilon_k(t)$")
    drawn = 0
    for k, s in enumerate(series):
        if s.eps is not None:
            keep = drawn_samples(s.eps)
            ax.plot(t[keep], np.asarray(s.eps)[keep], color=f"C{k % 10}", lw=1.2, label=s.name)
            drawn += 1
    if not drawn:
        no_data(ax, "no slack columns (A.eps) in the data")
        return fig
    ax.set_xlabel("t [s]")
    ax.set_ylabel(r"$\epsilon$ [H/s]")
    ax.set_xlim(t[0], t[-1])
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    return fig
