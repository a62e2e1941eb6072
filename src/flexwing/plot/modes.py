"""Mode shapes in 3-D and in plan view: one row per mode, undeformed grey, deformed coloured,
the aerodynamic lattice (when the case has lifting surfaces) moved with the mode through the
beam-to-lattice attachment (flexwing.aero.mapping, Eq. 1)."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from numpy.typing import NDArray

from flexwing.model.parts import LiftingSurface, Structure
from flexwing.plot.beam import draw_3d, draw_plan, element_twist
from flexwing.plot.style import (
    CHORD,
    CMAP,
    DEFORMED,
    LATTICE,
    UNDEFORMED,
    new_figure,
    save,
    style,
)

MODE_AMPLITUDE = 0.15  # peak drawn displacement, fraction of the structure's largest extent
ROTATION_WEIGHT = 0.3  # how much the peak rotation (times the extent) counts in the scaling


def mode_amplitude(structure: Structure, shape: NDArray) -> float:
    """Drawing factor of a mode shape (6N,): the peak displacement is 15 % of the structure's
    extent, unless rotations dominate (torsion), then the peak rotation is 0.5 rad."""
    d = np.asarray(shape).reshape(structure.n_nodes, 6)
    L = structure.extent_m
    peak = max(np.abs(d[:, :3]).max(), ROTATION_WEIGHT * L * np.abs(d[:, 3:]).max())
    return MODE_AMPLITUDE * L / peak if peak > 0 else 1.0


def mode_title(modal_result, index: int, name: str = "") -> str:
    """'elastic mode 3 of 10: 2sfb, 12.35 Hz, 2nd flapwise bending (97%)' (counted without the
    rigid-body modes; a rigid-body mode is 'rigid-body mode k of 6')."""
    f = float(modal_result.frequencies_hz[index])
    desc = modal_result.descriptions[index] if index < len(modal_result.descriptions) else ""
    n_rigid = int(getattr(modal_result, "n_rigid", 0))
    n_elastic = len(modal_result.frequencies_hz) - n_rigid
    if index < n_rigid:
        head = f"rigid-body mode {index + 1} of {n_rigid}"
    else:
        head = f"elastic mode {index - n_rigid + 1} of {n_elastic}"
    head += f": {name}, " if name and name != "rigid" else ": "
    return head + f"{f:.3g} Hz" + (f", {desc}" if desc else "")


RIGID_UNITS = {"x": "m", "y": "m", "z": "m", "roll": "rad", "pitch": "rad", "yaw": "rad"}


def rigid_line(content: dict[str, float], floor: float = 0.005) -> str:
    """The rigid-body content of a free-free mode as in the paper's Figure 6: the body-axis
    motions above ``floor`` (per unit peak motion), 'x -0.02 m, pitch 0.11 rad'."""
    parts = [f"{k} {v:+.2f} {RIGID_UNITS[k]}" for k, v in content.items() if abs(v) >= floor]
    return "rigid-body content (FD axes, per unit peak): " + (", ".join(parts) or "none")


def mode_labels(structure: Structure, modal_result) -> tuple[list[str], list[str]]:
    """Paper-style names (1sfb, 2asfb/1asT, ...; empty for an asymmetric structure) and, for a
    free structure, the rigid-body content line of every mode (empty for rigid/clamped)."""
    from flexwing.analysis.modes import name_modes, rigid_body_content, rigid_body_content_dicts
    from flexwing.errors import CaseError

    n = len(modal_result.frequencies_hz)
    n_rigid = int(getattr(modal_result, "n_rigid", 0))
    try:
        names = name_modes(structure, modal_result)
    except (CaseError, AttributeError, KeyError):
        names = [""] * n
    rigid = [""] * n
    if n_rigid:
        rows = rigid_body_content_dicts(rigid_body_content(structure, modal_result))
        rigid[n_rigid:] = [rigid_line(r) for r in rows]
    return names, rigid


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


def lattice_grids(
    structure: Structure, surfaces: Sequence[LiftingSurface], shape: NDArray, factor: float
) -> tuple[list[NDArray], list[NDArray]]:
    """Grid points (M+1, N+1, 3) of every surface, undeformed and on the beam moved by
    ``factor`` x ``shape`` (6N,), Eq. (1) of flexwing.aero.mapping."""
    from flexwing.aero.mapping import grid_points, surface_map
    from flexwing.structure.assembly import BeamState, reference_state

    d = factor * np.asarray(shape).reshape(structure.n_nodes, 6)
    moved = BeamState(structure.node_pos_A + d[:, :3], d[:, 3:])
    maps = [surface_map(s, structure.node_pos_A) for s in surfaces]
    ref = reference_state(structure)
    return [grid_points(m, ref) for m in maps], [grid_points(m, moved) for m in maps]


def lattice_amplitude(structure: Structure, surfaces, shape: NDArray) -> float:
    """Drawing factor of a mode with its lattice: :func:`mode_amplitude`, smaller when the
    lattice's grid points would move more than MODE_AMPLITUDE x the extent (a torsion mode
    turns the chords, barely moving the beam)."""
    from flexwing.aero.mapping import lattice_limited_scale, surface_map
    from flexwing.structure.assembly import reference_state

    maps = tuple(surface_map(s, structure.node_pos_A) for s in surfaces)
    beam = mode_amplitude(structure, shape)
    peak_m = MODE_AMPLITUDE * structure.extent_m
    return lattice_limited_scale(maps, reference_state(structure), shape, beam, peak_m)


def grid_lines(zeta: NDArray, outline: bool = False) -> NDArray:
    """Segments (n, 2, 3) of a lattice grid (M+1, N+1, 3): every panel edge, or only the
    surface's outline (leading and trailing edges, root and tip chords)."""
    rows = [zeta[0], zeta[-1]] if outline else list(zeta)
    cols = [zeta[:, 0], zeta[:, -1]] if outline else list(zeta.transpose(1, 0, 2))
    return np.concatenate([np.stack([c[:-1], c[1:]], axis=1) for c in rows + cols])


def _draw_lattice(ax3, axp, ref: list[NDArray], moved: list[NDArray]) -> None:
    """The undeformed outline (grey) and the moved panel grid of every surface, 3-D and plan."""
    from matplotlib.collections import LineCollection
    from mpl_toolkits.mplot3d.art3d import Line3DCollection

    outline = np.concatenate([grid_lines(z, outline=True) for z in ref])
    panels = np.concatenate([grid_lines(z) for z in moved])
    ax3.add_collection3d(Line3DCollection(outline, colors=UNDEFORMED, lw=0.6, linestyles="--",
                                          gid="lattice-undeformed"))  # fmt: skip
    ax3.add_collection3d(Line3DCollection(panels, colors=LATTICE, lw=0.4, alpha=0.8,
                                          gid="lattice"))  # fmt: skip
    yx = [1, 0]
    axp.add_collection(LineCollection(outline[:, :, yx], colors=UNDEFORMED, lw=0.6,
                                      linestyles="--", gid="lattice-undeformed"))  # fmt: skip
    axp.add_collection(LineCollection(panels[:, :, yx], colors=LATTICE, lw=0.35, alpha=0.7,
                                      gid="lattice"))  # fmt: skip


def _draw_mode(
    fig, gs_row, structure: Structure, modal_result, index: int, name: str, rigid: str,
    surfaces: Sequence[LiftingSurface] = (),
) -> None:  # fmt: skip
    shape = np.asarray(modal_result.shapes)[:, index]
    a = lattice_amplitude(structure, surfaces, shape) if surfaces else mode_amplitude(
        structure, shape)  # fmt: skip
    d = shape.reshape(structure.n_nodes, 6) * a
    pos, psi = structure.node_pos_A + d[:, :3], d[:, 3:]
    grids = lattice_grids(structure, surfaces, shape, a) if surfaces else None
    extra = np.concatenate([z.reshape(-1, 3) for z in grids[0] + grids[1]]) if grids else None
    ax3 = fig.add_subplot(gs_row[0], projection="3d")
    draw_3d(ax3, structure, pos, psi, extra=extra)
    title = mode_title(modal_result, index, name) + (f"\n{rigid}" if rigid else "")
    ax3.set_title(title, loc="left")
    ax3.view_init(elev=25, azim=-60)
    axp = fig.add_subplot(gs_row[1])
    values, what = _plan_colour(structure, modal_result, index, d)
    coloured = draw_plan(axp, structure, pos, psi, colour_by=values, extra=extra)
    coloured.set_cmap(CMAP)
    lim = float(np.abs(values).max()) or 1.0
    coloured.set_clim(-lim, lim)
    fig.colorbar(coloured, ax=axp, label=what, shrink=0.85)
    axp.set_title("plan view", loc="left")
    if grids:
        _draw_lattice(ax3, axp, *grids)


def plot_mode_shapes(
    structure: Structure,
    modal_result,
    n: int = 4,
    path: str | os.PathLike = "modes.png",
    modes: Sequence[int] | None = None,
    surfaces: Sequence[LiftingSurface] = (),
) -> Path:
    """A grid of the first ``n`` elastic mode shapes (or the column indices ``modes``): a 3-D
    view and a plan view per mode, the undeformed beam in grey, the deformed one coloured, red
    chord ticks showing the section rotation, the ``surfaces``' lattices (undeformed outline
    dashed, panel grid moved with the mode); titles give the paper-style name, the frequency,
    the description and (free structure) the rigid-body content. Shapes are scaled for drawing.
    Returns the path written (PNG or PDF from the suffix)."""
    with style():
        return save(mode_figure(structure, modal_result, n, modes, surfaces), path)


def mode_figure(
    structure: Structure,
    modal_result,
    n: int = 4,
    modes: Sequence[int] | None = None,
    surfaces: Sequence[LiftingSurface] = (),
) -> Figure:
    """The figure of :func:`plot_mode_shapes`."""
    indices = list(modes) if modes is not None else default_modes(modal_result, n)
    if not indices:
        raise ValueError("no mode to plot")
    with style():
        fig = new_figure(10.0, 3.4 * len(indices))
        gs = fig.add_gridspec(len(indices), 2, width_ratios=[1.15, 1.0])
        names, rigid = mode_labels(structure, modal_result)
        for row, index in enumerate(indices):
            cells = [gs[row, 0], gs[row, 1]]
            _draw_mode(fig, cells, structure, modal_result, index, names[index], rigid[index],
                       tuple(surfaces))  # fmt: skip
        n_rigid = int(getattr(modal_result, "n_rigid", 0))
        n_elastic = len(modal_result.frequencies_hz) - n_rigid
        extra = f" (and {n_rigid} rigid-body modes at 0 Hz)" if n_rigid else ""
        fig.suptitle(f"Mode shapes: {len(indices)} of {n_elastic} elastic modes{extra}")
        key = _key(lattice=bool(surfaces))
        fig.legend(handles=key, loc="outside lower center", ncol=len(key), frameon=False)
        return fig


def _key(lattice: bool) -> list:
    """Proxy lines naming what is drawn: the undeformed beam, the deformed one, the section
    chords and, with lifting surfaces, the undeformed lattice outline and the moved lattice."""
    from matplotlib.lines import Line2D

    key = [
        Line2D([], [], color=UNDEFORMED, lw=1.0, label="undeformed beam and chords"),
        Line2D([], [], color=DEFORMED, lw=1.8, label="mode shape (scaled for drawing)"),
        Line2D([], [], color=CHORD, lw=0.8, label="section chord, rotated by the mode"),
    ]
    if lattice:
        key += [
            Line2D([], [], color=UNDEFORMED, lw=0.6, ls="--", label="undeformed lattice outline"),
            Line2D([], [], color=LATTICE, lw=0.6, label="aerodynamic lattice, moved by the mode"),
        ]
    return key
