"""Mode shapes in 3-D and in plan view: one row per mode, undeformed grey, deformed coloured."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from flexwing.model.parts import Structure
from flexwing.plot.beam import draw_3d, draw_plan, element_twist, extent
from flexwing.plot.style import CMAP, new_figure, save, style

MODE_AMPLITUDE = 0.15  # peak drawn displacement, fraction of the structure's largest extent
ROTATION_WEIGHT = 0.3  # how much the peak rotation (times the extent) counts in the scaling


def mode_amplitude(structure: Structure, shape: NDArray) -> float:
    """Drawing factor of a mode shape (6N,): the peak displacement is 15 % of the structure's
    extent, unless rotations dominate (torsion), then the peak rotation is 0.5 rad."""
    d = np.asarray(shape).reshape(structure.n_nodes, 6)
    L = extent(structure)
    peak = max(np.abs(d[:, :3]).max(), ROTATION_WEIGHT * L * np.abs(d[:, 3:]).max())
    return MODE_AMPLITUDE * L / peak if peak > 0 else 1.0


def mode_title(modal_result, index: int) -> str:
    """'Mode 3: 12.35 Hz, 1st torsion (97%)'."""
    f = float(modal_result.frequencies_hz[index])
    desc = modal_result.descriptions[index] if index < len(modal_result.descriptions) else ""
    return f"Mode {index + 1}: {f:.3g} Hz" + (f", {desc}" if desc else "")


def default_modes(modal_result, n: int) -> list[int]:
    """The first ``n`` elastic modes (rigid-body modes are skipped)."""
    first = int(modal_result.n_rigid)
    return list(range(first, min(first + n, len(modal_result.frequencies_hz))))


def _plan_colour(structure: Structure, modal_result, index: int, d: NDArray) -> tuple[NDArray, str]:
    """Per-element colour of the plan view: the twist for a torsion mode, else the out-of-plane
    displacement (both of the drawn, scaled shape)."""
    kinds = list(getattr(modal_result, "kinds", []))
    if index < len(kinds) and kinds[index] == "torsion":
        return element_twist(structure, d[:, 3:]), "twist (rad, shape scaled)"
    return d[:, 2][structure.elements].mean(axis=1), "z displacement (m, shape scaled)"


def _draw_mode(fig, gs_row, structure: Structure, modal_result, index: int) -> None:
    shape = np.asarray(modal_result.shapes)[:, index]
    a = mode_amplitude(structure, shape)
    d = shape.reshape(structure.n_nodes, 6) * a
    pos, psi = structure.node_pos_A + d[:, :3], d[:, 3:]
    ax3 = fig.add_subplot(gs_row[0], projection="3d")
    draw_3d(ax3, structure, pos, psi)
    ax3.set_title(mode_title(modal_result, index), loc="left")
    ax3.view_init(elev=25, azim=-60)
    axp = fig.add_subplot(gs_row[1])
    values, what = _plan_colour(structure, modal_result, index, d)
    coloured = draw_plan(axp, structure, pos, psi, colour_by=values)
    coloured.set_cmap(CMAP)
    lim = float(np.abs(values).max()) or 1.0
    coloured.set_clim(-lim, lim)
    fig.colorbar(coloured, ax=axp, label=what, shrink=0.85)
    axp.set_title("plan view", loc="left")


def plot_mode_shapes(
    structure: Structure,
    modal_result,
    n: int = 4,
    path: str | os.PathLike = "modes.png",
    modes: Sequence[int] | None = None,
) -> Path:
    """A grid of the first ``n`` elastic mode shapes (or the column indices ``modes``): a 3-D
    view and a plan view per mode, the undeformed beam in grey, the deformed one coloured, red
    chord ticks showing the section rotation; titles give the frequency and the description.
    Shapes are scaled for drawing. Returns the path written (PNG or PDF from the suffix)."""
    indices = list(modes) if modes is not None else default_modes(modal_result, n)
    if not indices:
        raise ValueError("no mode to plot")
    with style():
        fig = new_figure(10.0, 3.4 * len(indices))
        gs = fig.add_gridspec(len(indices), 2, width_ratios=[1.15, 1.0])
        for row, index in enumerate(indices):
            _draw_mode(fig, [gs[row, 0], gs[row, 1]], structure, modal_result, index)
        fig.suptitle(f"Mode shapes ({len(indices)} of {len(modal_result.frequencies_hz)})")
        return save(fig, path)
