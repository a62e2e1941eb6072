"""One look for every flexwing figure: rc parameters, colours, axis labels with units.

Figures are built on :class:`matplotlib.figure.Figure` with the Agg canvas, never through
pyplot, so plotting works headless, in threads and in worker processes, and leaves no global
figure state behind.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import matplotlib as mpl
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from flexwing.written import note_written

UNDEFORMED = "0.65"  # grey of the reference configuration
DEFORMED = "#1f5fa8"  # the deformed shape
CHORD = "#d1495b"  # chord ticks showing the section rotation
LATTICE = "#00798c"  # the aerodynamic lattice's panel grid
CMAP = "viridis"  # continuous colour scale (displacement magnitude, speed)
CYCLE = ["#1f5fa8", "#d1495b", "#edae49", "#00798c", "#66a182", "#8d5b9a"]
DPI = 150

RC = {
    "font.size": 9,
    "axes.titlesize": 9,
    "axes.labelsize": 9,
    "legend.fontsize": 8,
    "xtick.labelsize": 8,
    "ytick.labelsize": 8,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "grid.linewidth": 0.6,
    "lines.linewidth": 1.6,
    "axes.prop_cycle": mpl.cycler(color=CYCLE),
    "figure.dpi": DPI,
    "savefig.dpi": DPI,
    "savefig.bbox": "tight",
}

# axis labels, SI units (degrees only where a figure is meant for people reading angles)
LABELS = {
    "x": "x (m)",
    "y": "y (m)",
    "z": "z (m)",
    "s": "arc length along the beam s (m)",
    "u": "displacement (m)",
    "rot": "rotation (rad)",
    "force": "sectional force (N)",
    "moment": "sectional moment (N m)",
    "frequency": "frequency (Hz)",
    "speed": "flow speed (m/s)",
    "damping": "damping ratio (-)",
    "time": "time (s)",
}


def label(key: str) -> str:
    """The axis label of a quantity, with its unit."""
    return LABELS[key]


@contextmanager
def style() -> Iterator[None]:
    """Apply flexwing's rc parameters for the duration of a block."""
    with mpl.rc_context(RC):
        yield


def new_figure(width: float, height: float) -> Figure:
    """A figure (inches) attached to an Agg canvas."""
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def save(fig: Figure, path: str | os.PathLike, **savefig: Any) -> Path:
    """Save a figure (format from the suffix, PNG or PDF; ``savefig``: dpi, bbox_inches) and
    return its path."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(target, **savefig)
    note_written(target)
    return target


def saved(fig: Figure, path: str | os.PathLike | None, **savefig: Any) -> Figure:
    """The figure, saved first to ``path`` when one is given (:func:`save`)."""
    if path is not None:
        save(fig, path, **savefig)
    return fig
