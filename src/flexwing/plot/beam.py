"""Drawing a beam structure: element segments, chord ticks, 3-D and plan-view axes helpers."""

from __future__ import annotations

import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection
from matplotlib.ticker import MaxNLocator
from mpl_toolkits.mplot3d import Axes3D
from mpl_toolkits.mplot3d.art3d import Line3DCollection
from numpy.typing import NDArray

from flexwing.model.parts import Structure
from flexwing.plot.style import CHORD, DEFORMED, UNDEFORMED, label
from flexwing.structure.rotations import crv_to_rot

TICK_FRACTION = 0.06  # chord tick length, fraction of the structure's largest extent


def segments(structure: Structure, pos: NDArray) -> NDArray:
    """Element end points (E, 2, 3) at nodal positions ``pos`` (N, 3)."""
    return pos[structure.elements]


def nodal_axis(structure: Structure, k: int) -> NDArray:
    """Unit material axis e_{k+1} at each node (e1 along the beam, e2 chordwise for a wing),
    averaged over the node's elements."""
    e = np.zeros((structure.n_nodes, 3))
    for side in (0, 1):
        np.add.at(e, structure.elements[:, side], structure.frame_B[:, :, k])
    n = np.linalg.norm(e, axis=1, keepdims=True)
    return e / np.where(n > 0, n, 1.0)


def element_twist(structure: Structure, psi: NDArray) -> NDArray:
    """Rotation about the beam axis (rad) at element mid-points, from nodal rotation vectors."""
    twist = np.einsum("ni,ni->n", psi, nodal_axis(structure, 0))
    return twist[structure.elements].mean(axis=1)


def chord_ticks(structure: Structure, pos: NDArray, psi: NDArray) -> NDArray:
    """Short segments (N, 2, 3) along each node's rotated e2 axis, centred on the node, so that
    torsion is visible where the beam axis barely moves."""
    half = 0.5 * TICK_FRACTION * structure.extent_m
    d = np.einsum("nij,nj->ni", crv_to_rot(psi), nodal_axis(structure, 1)) * half
    return np.stack([pos - d, pos + d], axis=1)


def beam_paths(structure: Structure) -> list[tuple[str, NDArray, NDArray]]:
    """(name, node ids root to tip, element ids) of each beam; the whole structure as one path
    when the beam maps are missing."""
    if structure.beam_nodes:
        return [
            (name, np.asarray(nodes), np.asarray(structure.beam_elements.get(name, [])))
            for name, nodes in structure.beam_nodes.items()
        ]
    return [("beam", np.arange(structure.n_nodes), np.arange(structure.n_elements))]


def arc_length(pos: NDArray) -> NDArray:
    """Cumulative length along an ordered polyline (n, 3), starting at 0."""
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pos, axis=0), axis=1))])


def draw_3d(
    ax: Axes3D,
    structure: Structure,
    pos: NDArray,
    psi: NDArray,
    extra: NDArray | None = None,
) -> None:
    """The undeformed beam in grey and the deformed one (``pos``, ``psi``) in colour; the
    limits also hold the points ``extra`` (n, 3) (a lattice drawn with it)."""
    ref = structure.node_pos_A
    zero = np.zeros_like(ref)
    ax.add_collection3d(Line3DCollection(segments(structure, ref), colors=UNDEFORMED, lw=1.0))
    ax.add_collection3d(Line3DCollection(segments(structure, pos), colors=DEFORMED, lw=1.8))
    t0, t1 = chord_ticks(structure, ref, zero), chord_ticks(structure, pos, psi)
    ax.add_collection3d(Line3DCollection(t0, colors=UNDEFORMED, lw=0.6))
    ax.add_collection3d(Line3DCollection(t1, colors=CHORD, lw=0.8))
    pts = [ref, pos, t0.reshape(-1, 3), t1.reshape(-1, 3)]
    if extra is not None:
        pts.append(np.asarray(extra).reshape(-1, 3))
    set_3d_limits(ax, np.concatenate(pts))
    ax.set_xlabel(label("x"))
    ax.set_ylabel(label("y"))
    ax.set_zlabel(label("z"))
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_locator(MaxNLocator(3))


def _equal_limits(ax: Axes | Axes3D, pts: NDArray, min_fraction: float) -> NDArray:
    """Limits of equal scale on the axes of ``pts`` (n, 2 or 3), each span at least
    ``min_fraction`` of the widest (so a flat wing does not collapse into a line); returns the
    spans over the widest."""
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    span = hi - lo
    big = float(span.max()) if span.max() > 0 else 1.0
    span = np.maximum(span, min_fraction * big) * 1.08
    mid = 0.5 * (lo + hi)
    setters = (ax.set_xlim, ax.set_ylim, getattr(ax, "set_zlim", None))[: len(mid)]
    for set_lim, m, s in zip(setters, mid, span, strict=True):
        set_lim(m - s / 2, m + s / 2)
    return span / big


def set_3d_limits(ax: Axes3D, pts: NDArray, min_fraction: float = 0.3) -> None:
    """Equal scale on the three axes, with a floor on the thinnest one."""
    ax.set_box_aspect(tuple(_equal_limits(ax, pts, min_fraction)))


def set_2d_limits(ax: Axes, pts: NDArray, min_fraction: float = 0.3) -> None:
    """Equal scale on both axes, the thinner direction at least ``min_fraction`` of the wider."""
    _equal_limits(ax, pts, min_fraction)
    ax.set_aspect("equal", adjustable="box")


def draw_plan(
    ax: Axes,
    structure: Structure,
    pos: NDArray,
    psi: NDArray,
    colour_by: NDArray | None = None,
    extra: NDArray | None = None,
):
    """Plan view (span y across, x aft downwards): undeformed grey, deformed coloured by
    ``colour_by`` (per element) when given, the limits holding ``extra`` (n, 3) too. Returns
    the coloured collection (for a colorbar)."""
    ref = structure.node_pos_A
    yx = [1, 0]
    ax.add_collection(LineCollection(segments(structure, ref)[:, :, yx], colors=UNDEFORMED, lw=1))
    deformed = LineCollection(segments(structure, pos)[:, :, yx], lw=2.2)
    if colour_by is None:
        deformed.set_color(DEFORMED)
    else:
        deformed.set_array(np.asarray(colour_by))
    ax.add_collection(deformed)
    t0 = chord_ticks(structure, ref, np.zeros_like(ref))[:, :, yx]
    t1 = chord_ticks(structure, pos, psi)[:, :, yx]
    ax.add_collection(LineCollection(t0, colors=UNDEFORMED, lw=0.6))
    ax.add_collection(LineCollection(t1, colors=CHORD, lw=0.8))
    pts = np.concatenate([ref, pos] + ([np.asarray(extra).reshape(-1, 3)] if extra is not None
                                        else []))[:, yx]  # fmt: skip
    set_2d_limits(ax, pts)
    ax.invert_yaxis()
    ax.set_xlabel(label("y"))
    ax.set_ylabel(label("x") + ", aft down")
    return deformed if colour_by is not None else None
