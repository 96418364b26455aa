"""The paths figure (``paths.png`` of :func:`tfcbf_gen.report.plots.plot_all`).

The planar paths of the agents with a two-component position, start (circle) and end
(square) markers, heading triangles for robots with an orientation state, equal axes (the
paper's Fig. 2); with a design, the task regions of :mod:`tfcbf_gen.report.plot_tasks`;
with ``[safety]``, the obstacles and the samples that violate it.  A path and its crosses
are thinned to :data:`~tfcbf_gen.report.canvas.MAX_PATH_POINTS` points
(:func:`~tfcbf_gen.report.canvas.drawn_path`); the start, end and heading markers and the
view come from every sample.
"""

from __future__ import annotations

import math

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.markers import MarkerStyle
from matplotlib.path import Path as MplPath

from .canvas import MAX_PATH_POINTS, drawn_path, new_figure, no_data

_ARROW = np.array([[1.0, 0.0], [-0.6, 0.55], [-0.6, -0.55], [1.0, 0.0]])


def _heading_marker(theta: float) -> MarkerStyle:
    c, s = math.cos(theta), math.sin(theta)
    verts = _ARROW @ np.array([[c, s], [-s, c]])
    codes = [MplPath.MOVETO, MplPath.LINETO, MplPath.LINETO, MplPath.CLOSEPOLY]
    return MarkerStyle(MplPath(verts, codes))


def design_regions(design, t, series) -> list:
    """The task discs (:mod:`tfcbf_gen.report.plot_tasks`) when a design is given."""
    if design is None:
        return []
    from .plot_tasks import task_regions
    return task_regions(design, t, {s.name: s.x for s in series})


def _safety_overlay(ax, series, safety) -> list:
    """[safety]: obstacles as grey discs; samples where a pair is closer than min_distance
    or an agent is inside an obstacle as red crosses. Returns legend proxies."""
    from matplotlib.patches import Circle
    for o in safety.obstacles:
        if len(o.center) == 2:
            ax.add_patch(Circle(o.center, o.radius, color="0.6", alpha=0.5, zorder=1))
    pos = [(s.x[:, s.position[0]], s.x[:, s.position[1]]) for s in series if s.position]
    bad = np.zeros(len(pos[0][0]), dtype=bool) if pos else np.zeros(0, dtype=bool)
    marks = []
    for i, (xi, yi) in enumerate(pos):
        hit = np.zeros(len(xi), dtype=bool)
        for j, (xj, yj) in enumerate(pos):
            if j != i:
                hit |= np.hypot(xi - xj, yi - yj) < safety.min_distance
        for o in safety.obstacles:
            if len(o.center) == 2:
                hit |= np.hypot(xi - o.center[0], yi - o.center[1]) < o.radius
        marks.append((xi[hit], yi[hit]))
        bad |= hit
    for xs, ys in marks:  # at most MAX_PATH_POINTS crosses an agent, evenly chosen
        if len(xs) > MAX_PATH_POINTS:
            pick = np.linspace(0, len(xs) - 1, MAX_PATH_POINTS).round().astype(int)
            xs, ys = xs[pick], ys[pick]
        ax.plot(xs, ys, "x", color="red", ms=6, zorder=5)
    proxies = [Line2D([], [], color="0.6", marker="o", ms=10, alpha=0.5, ls="none",
                      label="obstacle")]
    if bad.any():
        proxies.append(Line2D([], [], color="red", marker="x", ls="none",
                              label=f"safety violated ({int(bad.sum())} samples)"))
    return proxies


def paths_figure(t, series, heading_every: float, regions=(), safety=None) -> Figure:
    """``paths.png``: ``series`` as :func:`tfcbf_gen.report.plots.plot_all` reads them,
    ``regions`` from :func:`design_regions`, ``safety`` the spec's ``[safety]`` or None."""
    fig = new_figure(7.0, 6.5)
    ax = fig.subplots()
    ax.set_title("paths and task regions" if regions else "paths")
    drawn = 0
    for k, s in enumerate(series):
        if s.position is None:
            continue
        color = f"C{k % 10}"
        px, py = s.x[:, s.position[0]], s.x[:, s.position[1]]
        keep = drawn_path(px, py)
        ax.plot(px[keep], py[keep], color=color, lw=1.5, label=s.name)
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
        no_data(ax, "no planar positions in the data")
        return fig
    colours = {s.name: f"C{k % 10}" for k, s in enumerate(series)}
    from .plot_tasks import draw_regions
    region_entries = draw_regions(ax, regions, colours) if regions else []
    _path_limits(ax, series, regions)
    proxies = region_entries + [Line2D([], [], color="0.3", marker="o", mfc="white", ls="none", label="start"),
               Line2D([], [], color="0.3", marker="s", ls="none", label="end")]
    if safety is not None:
        proxies += _safety_overlay(ax, series, safety)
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


def _path_limits(ax, series, regions) -> None:
    """The view: every path and every goal disc, padded by 8 %; relative discs (which can be
    large, e.g. 7.7 m) are clipped rather than allowed to shrink the paths."""
    xs, ys = [], []
    for s in series:
        if s.position is not None:
            xs.append(s.x[:, s.position[0]])
            ys.append(s.x[:, s.position[1]])
    for r in regions:
        if not r.relative:
            xs.append(np.array([r.centre[0] - r.radius, r.centre[0] + r.radius]))
            ys.append(np.array([r.centre[1] - r.radius, r.centre[1] + r.radius]))
    x, y = np.concatenate(xs), np.concatenate(ys)
    x, y = x[np.isfinite(x)], y[np.isfinite(y)]
    if x.size == 0 or y.size == 0:
        return
    pad = 0.08 * max(float(np.ptp(x)), float(np.ptp(y)), 1.0)
    ax.set_xlim(float(x.min()) - pad, float(x.max()) + pad)
    ax.set_ylim(float(y.min()) - pad, float(y.max()) + pad)
