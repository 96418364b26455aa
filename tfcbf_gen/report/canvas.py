"""The canvas the figures of :mod:`.plots` and :mod:`.plot_paths` are drawn on.

Matplotlib through its object API with the Agg canvas (no pyplot, no global backend switch,
never a window); a PNG is written to a temporary name and moved into place, so a reader
never sees a partial file.

The limits of what a figure draws (README "Failure behaviour"): at most
:data:`MAX_AGENTS_DRAWN` agents, at most :data:`MAX_POINTS_DRAWN` points a line over time
(:func:`drawn_samples`) and :data:`MAX_PATH_POINTS` a planar path (:func:`drawn_path`), so
that a figure's memory does not grow with its data (matplotlib keeps several copies of every
point it draws).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..io.fsio import atomic_file

DPI = 120
MAX_AGENTS_DRAWN = 16  # agents in the figures; the others are left out, and the figures say so
MAX_POINTS_DRAWN = 4_000  # points of a line over time (the figures are 960 pixels wide)
MAX_PATH_POINTS = 50_000  # points of a planar path (paths.png)
PATH_CELLS = 2_000  # a path keeps the samples where it enters another cell of this grid


def new_figure(width: float, height: float) -> Figure:
    fig = Figure(figsize=(width, height), dpi=DPI)
    FigureCanvasAgg(fig)
    return fig


def no_data(ax, what: str) -> None:
    ax.text(0.5, 0.5, what, ha="center", va="center", transform=ax.transAxes, color="0.4")
    ax.set_xticks([])
    ax.set_yticks([])


def save_png(fig: Figure, path: Path) -> Path:
    with atomic_file(path, "figure") as fh:
        fig.savefig(fh, format="png", dpi=DPI)
    return path


def drawn_samples(*values: np.ndarray) -> np.ndarray | slice:
    """Which samples of series over time (of equal length) to draw: all of them up to
    :data:`MAX_POINTS_DRAWN`; otherwise the first and the last, and in each of equal buckets
    (as many as the limit allows, more than the figure's pixel columns) the samples where
    each series is smallest and largest and its first NaN, so that the drawn envelope,
    spikes and gaps are those of all samples."""
    n = len(values[0])
    if n <= MAX_POINTS_DRAWN:
        return slice(None)
    buckets = max(MAX_POINTS_DRAWN // (3 * len(values)), 1)
    size = -(-n // buckets)
    keep = [np.array([0, n - 1])]
    rows = np.arange(buckets) * size
    for v in values:
        v = np.asarray(v, dtype=float)
        padded = np.concatenate([v, np.full(buckets * size - n, np.nan)]).reshape(buckets, size)
        nan = np.isnan(padded)
        keep.append(rows + np.where(nan, np.inf, padded).argmin(axis=1))
        keep.append(rows + np.where(nan, -np.inf, padded).argmax(axis=1))
        keep.append((rows + nan.argmax(axis=1))[nan.any(axis=1)])
    idx = np.unique(np.concatenate(keep))
    return idx[idx < n]


def drawn_path(x: np.ndarray, y: np.ndarray) -> np.ndarray | slice:
    """Which samples of the planar path ``(x, y)`` to draw: all of them up to
    :data:`MAX_PATH_POINTS`; otherwise those where the path enters another cell of a
    :data:`PATH_CELLS`-square grid over its extent (a fraction of a pixel; NaN is a cell of
    its own) and the last one, and, if more than the limit remain, that many of them evenly
    spread."""
    n = len(x)
    if n <= MAX_PATH_POINTS:
        return slice(None)
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    finite = np.isfinite(x) & np.isfinite(y)
    if not finite.any():
        return np.array([0, n - 1])
    x0, y0 = float(x[finite].min()), float(y[finite].min())
    span = max(float(x[finite].max()) - x0, float(y[finite].max()) - y0)
    cell = span / PATH_CELLS if span > 0 else 1.0
    with np.errstate(invalid="ignore", over="ignore"):
        qx = np.where(finite, np.floor((x - x0) / cell), -1.0)
        qy = np.where(finite, np.floor((y - y0) / cell), -1.0)
    enters = np.ones(n, dtype=bool)
    enters[1:] = (qx[1:] != qx[:-1]) | (qy[1:] != qy[:-1])
    enters[-1] = True
    idx = np.flatnonzero(enters)
    if len(idx) > MAX_PATH_POINTS:
        idx = idx[np.unique(np.linspace(0, len(idx) - 1, MAX_PATH_POINTS).round().astype(int))]
    return idx
