"""Figures of a closed-loop run (PNG): barriers, paths, inputs, slack.

    plot_all(trajectory_or_table, spec, design, eps_max, out_dir=DIR) -> [Path, ...]

writes into ``DIR``

* ``barriers.png``: ``H^k(t)`` per agent (one panel each, as the paper's Figs. 1 and 3), the
  zero level, ``-eps_max^k`` dashed when given, the switching instants dotted when a design
  is given.  Values that are not finite or above ``1e6`` (no term active: ``H ~ 1e20``) are
  left out so that the y-range stays readable.
* ``paths.png``: the planar paths of the agents with a two-component position ``p`` (without
  a spec: the columns ``A.x0``, ``A.x1``), start (circle) and end (square) markers, heading
  triangles every ``heading_every`` seconds for robots with an orientation state (the
  omnidirectional model's ``theta``), equal axes (the paper's Fig. 2).
* ``inputs.png``: the inputs of each agent over time.
* ``slack.png``: the slack ``eps_k`` of each agent over time.

Without a spec (a CSV alone) the agents are found from the column names and every figure
shows what the columns allow.  Matplotlib is used through its object API with the Agg
canvas (no pyplot, no global backend switch, never a window); every file is written to a
temporary name in ``DIR`` and moved into place, so a reader never sees a partial PNG.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Mapping

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.markers import MarkerStyle
from matplotlib.path import Path as MplPath

from .errors import TfcbfError
from .fsio import atomic_file
from .trajio import Table

if TYPE_CHECKING:  # pragma: no cover
    from .barrier import Design
    from .sim import Trajectory
    from .spec import Spec

DPI = 120
H_CLIP = 1e6  # H above this (or not finite) is not drawn
_COLUMN = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)\.(x\d+|u\d+|H|eps)")
_INPUT_UNITS = {"omnidirectional": "wheel rate [rad/s]", "single_integrator": "velocity [m/s]"}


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
             out_dir: str | os.PathLike, heading_every: float | None = None) -> list[Path]:
    """Write ``barriers.png``, ``paths.png``, ``inputs.png``, ``slack.png`` into ``out_dir``
    (created if needed); return their paths in that order.

    ``eps_max`` maps agent names to the residual bound drawn at ``-eps_max``;
    ``heading_every`` (s) spaces the heading triangles (default: a round step giving about
    ten triangles over the run, 10 s for the paper's 90 s)."""
    if spec is None and design is not None:
        spec = design.spec
    if spec is None and not isinstance(data, Table):
        spec = getattr(data, "spec", None)
    t, series = _read(data, spec)
    if heading_every is None:
        heading_every = _round_step((t[-1] - t[0]) / 9.0)
    switching = {b.agent.name: tuple(b.switching) for b in design.agents} if design else {}
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:  # e.g. a file of that name
        raise TfcbfError(f"cannot create the figure folder {out}: "
                         f"{exc.strerror or exc}") from None
    figures = [("barriers.png", _barriers(t, series, eps_max or {}, switching)),
               ("paths.png", _paths(t, series, heading_every)),
               ("inputs.png", _inputs(t, series)),
               ("slack.png", _slack(t, series))]
    paths = []
    for name, fig in figures:
        paths.append(_save(fig, out / name))
    return paths


# ------------------------------------------------------------------------------ reading


def _read(data, spec) -> tuple[np.ndarray, list[_Series]]:
    if isinstance(data, Table):
        return np.asarray(data.column("t"), dtype=float), _table_series(data, spec)
    if hasattr(data, "t") and hasattr(data, "x"):
        return np.asarray(data.t, dtype=float), _trajectory_series(data, spec)
    raise TypeError(f"expected a trajio.Table or a sim.Trajectory, got {type(data).__name__}")


def _agent_names(table: Table) -> list[str]:
    names: list[str] = []
    for c in table.columns:
        m = _COLUMN.fullmatch(c)
        if m and m.group(1) not in names:
            names.append(m.group(1))
    return names


def _table_series(table: Table, spec) -> list[_Series]:
    names = [a.name for a in spec.agents] if spec is not None else _agent_names(table)
    out = []
    for name in names:
        opt = {k: table.column(f"{name}.{k}") if f"{name}.{k}" in table.columns else None
               for k in ("H", "eps")}
        out.append(_series(name, table.block(name, "x"), table.block(name, "u"),
                           opt["H"], opt["eps"], spec))
    return out


def _trajectory_series(traj, spec) -> list[_Series]:
    names = [a.name for a in spec.agents] if spec is not None else list(traj.x)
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
    heading = 2 if model.kind == "omnidirectional" else None
    return _Series(name, x, u, H, eps, model.inputs, _INPUT_UNITS.get(model.kind, ""),
                   position, heading)


# ------------------------------------------------------------------------------ figures


def _figure(width: float, height: float) -> Figure:
    fig = Figure(figsize=(width, height), dpi=DPI)
    FigureCanvasAgg(fig)
    return fig


def _panels(fig: Figure, n: int):
    axes = fig.subplots(max(n, 1), 1, sharex=True, squeeze=False)[:, 0]
    return list(axes)


def _no_data(ax, what: str) -> None:
    ax.text(0.5, 0.5, what, ha="center", va="center", transform=ax.transAxes, color="0.4")
    ax.set_xticks([])
    ax.set_yticks([])


def _barriers(t, series, eps_max: Mapping[str, float], switching) -> Figure:
    fig = _figure(8.0, 0.6 + 2.2 * max(len(series), 1))
    axes = _panels(fig, len(series))
    for ax, s in zip(axes, series):
        ax.set_title(f"barrier $H^{{{s.name}}}(t)$")
        ax.set_ylabel("H")
        if s.H is None:
            _no_data(ax, f"no column {s.name}.H")
            continue
        H = np.asarray(s.H, dtype=float)
        shown = np.where(np.isfinite(H) & (H <= H_CLIP), H, np.nan)
        ax.plot(t, shown, color="C0", lw=1.4, label=f"$H^{{{s.name}}}$")
        ax.axhline(0.0, color="0.3", lw=0.8)
        levels = [0.0]
        if s.name in eps_max and math.isfinite(eps_max[s.name]):
            e = float(eps_max[s.name])
            ax.axhline(-e, color="C3", ls="--", lw=1.0, label=r"$-\epsilon_{max}$" + f" = {-e:.4g}")
            levels.append(-e)
        for k, sw in enumerate(v for v in switching.get(s.name, ()) if t[0] <= v <= t[-1]):
            ax.axvline(sw, color="0.5", ls=":", lw=1.0, label="switching" if k == 0 else None)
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
        _no_data(axes[0], "no agents in the data")
    fig.tight_layout()
    return fig


def _clip(ax, values: np.ndarray, levels: list[float]) -> None:
    """y-range over the drawn values and the reference levels, padded by 5 %."""
    finite = values[np.isfinite(values)]
    span = list(levels) + ([float(finite.min()), float(finite.max())] if finite.size else [])
    lo, hi = min(span), max(span)
    pad = 0.05 * (hi - lo) if hi > lo else 1.0
    ax.set_ylim(lo - pad, hi + pad)


_ARROW = np.array([[1.0, 0.0], [-0.6, 0.55], [-0.6, -0.55], [1.0, 0.0]])


def _round_step(x: float) -> float:
    """The number of the form {1, 2, 5} * 10^k nearest to ``x`` (> 0) on a log scale."""
    if not (x > 0 and math.isfinite(x)):
        return 1.0
    k = math.floor(math.log10(x))
    return min((m * 10.0 ** e for e in (k, k + 1) for m in (1, 2, 5)),
               key=lambda c: abs(math.log(c / x)))


def _heading_marker(theta: float) -> MarkerStyle:
    c, s = math.cos(theta), math.sin(theta)
    verts = _ARROW @ np.array([[c, s], [-s, c]])
    codes = [MplPath.MOVETO, MplPath.LINETO, MplPath.LINETO, MplPath.CLOSEPOLY]
    return MarkerStyle(MplPath(verts, codes))


def _paths(t, series, heading_every: float) -> Figure:
    fig = _figure(7.0, 6.5)
    ax = fig.subplots()
    ax.set_title("paths")
    drawn = 0
    for k, s in enumerate(series):
        if s.position is None:
            continue
        color = f"C{k % 10}"
        px, py = s.x[:, s.position[0]], s.x[:, s.position[1]]
        ax.plot(px, py, color=color, lw=1.5, label=s.name)
        ax.plot(px[0], py[0], "o", color=color, ms=7, mfc="white", mew=1.8)
        ax.plot(px[-1], py[-1], "s", color=color, ms=7)
        if s.heading is not None and heading_every > 0:
            marks = np.arange(t[0], t[-1] + 0.5 * heading_every, heading_every)
            for tm in marks:
                i = min(int(np.searchsorted(t, tm - 1e-9 * heading_every)), len(t) - 1)
                th = float(s.x[i, s.heading])
                if math.isfinite(th) and math.isfinite(px[i]) and math.isfinite(py[i]):
                    ax.plot(px[i], py[i], marker=_heading_marker(th), color=color, ms=10,
                            ls="none", alpha=0.85, zorder=4)
        drawn += 1
    if not drawn:
        _no_data(ax, "no planar positions in the data")
        return fig
    proxies = [Line2D([], [], color="0.3", marker="o", mfc="white", ls="none", label="start"),
               Line2D([], [], color="0.3", marker="s", ls="none", label="end")]
    if any(s.heading is not None and s.position is not None for s in series):
        proxies.append(Line2D([], [], color="0.3", marker=_heading_marker(0.0), ms=11, ls="none",
                              label=f"heading every {heading_every:g} s"))
    handles, _ = ax.get_legend_handles_labels()
    ax.legend(handles=handles + proxies, fontsize=8, loc="best")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def _inputs(t, series) -> Figure:
    fig = _figure(8.0, 0.6 + 2.2 * max(len(series), 1))
    axes = _panels(fig, len(series))
    for ax, s in zip(axes, series):
        ax.set_title(f"inputs of {s.name}")
        ax.set_ylabel(s.input_unit or "u")
        if s.u.shape[1] == 0:
            _no_data(ax, f"no input columns {s.name}.u*")
            continue
        for i in range(s.u.shape[1]):
            label = s.input_names[i] if i < len(s.input_names) else f"u{i}"
            ax.plot(t, s.u[:, i], lw=1.2, label=label)
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8, ncol=min(s.u.shape[1], 4))
    return _finish_time_axes(fig, axes, t, bool(series))


def _slack(t, series) -> Figure:
    fig = _figure(8.0, 3.6)
    ax = fig.subplots()
    ax.set_title(r"QP slack $\epsilon_k(t)$")
    drawn = 0
    for k, s in enumerate(series):
        if s.eps is not None:
            ax.plot(t, s.eps, color=f"C{k % 10}", lw=1.2, label=s.name)
            drawn += 1
    if not drawn:
        _no_data(ax, "no slack columns (A.eps) in the data")
        return fig
    ax.set_xlabel("t [s]")
    ax.set_ylabel(r"$\epsilon$ [H/s]")
    ax.set_xlim(t[0], t[-1])
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    return fig


# ------------------------------------------------------------------------------ writing


def _save(fig: Figure, path: Path) -> Path:
    with atomic_file(path, "figure") as fh:
        fig.savefig(fh, format="png", dpi=DPI)
    return path
