"""The canvas the figures of :mod:`.plots` and :mod:`.plot_paths` are drawn on.

Matplotlib through its object API with the Agg canvas (no pyplot, no global backend switch,
never a window); a PNG is written to a temporary name and moved into place, so a reader
never sees a partial file.
"""

from __future__ import annotations

from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..io.fsio import atomic_file

DPI = 120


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
