"""ParaView output of the beam through meshio: one ``.vtu`` per state, ``.pvd`` series index.

The beam is an unstructured grid: nodes are points (at their deformed positions when a state is
given), elements are ``line`` cells. Point data: ``displacement`` (m, frame A), ``rotation``
(Cartesian rotation vector, rad, frame A), ``node_id``; cell data: ``element_id`` and, when
sectional loads are given, ``sectional_force_B`` (N) and ``sectional_moment_B`` (N m) in the
element's material frame B. Because the points are already deformed, "Warp By Vector" with
``displacement`` scaled by -1 shows the reference configuration.

A mode shape is written as a series of frames over one period, ``mode_XX_NNN.vtu``, with a
``.pvd`` index (a small XML collection written with xml.etree: meshio has no pvd writer) whose
time values are fractions of the period, so ParaView's play button animates the mode.

The lattice of the lifting surfaces is an unstructured grid of ``quad`` cells, one per vortex
ring (the rings of every surface one after the other, ring (i, j) of a surface its i N + j-th
cell), placed on the beam through the structure-to-lattice map (flexwing.aero.mapping).
Cell data: ``surface_id`` and, for an aerodynamic solution, ``gamma`` (ring circulation, m2/s)
and ``pressure_jump`` (Pa, positive pushing the ring along its normal: lower minus upper
surface pressure when the normal points up). A steady wake is
one row of rings from the trailing edge along the free stream carrying the trailing-edge
circulation (its first span; the VLM's is 1000 spans long). A lattice mode shape is a series
``lattice_mode_XX_NNN.vtu`` / ``lattice_mode_XX.pvd`` with the same frames as the beam's.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from collections.abc import Callable, Sequence
from pathlib import Path

import meshio
import numpy as np
from numpy.typing import ArrayLike, NDArray

from flexwing.model.parts import Structure
from flexwing.structure.assembly import BeamState
from flexwing.written import note_written

MODE_AMPLITUDE = 0.1  # default peak mode displacement, fraction of the structure's largest extent


def _route_fields(
    structure: Structure, fields: dict[str, ArrayLike]
) -> tuple[dict[str, NDArray], dict[str, NDArray]]:
    """Split extra fields into point data (leading dimension N) and cell data (E)."""
    points: dict[str, NDArray] = {}
    cells: dict[str, NDArray] = {}
    for name, value in fields.items():
        a = np.asarray(value)
        if a.ndim >= 1 and len(a) == structure.n_nodes:
            points[name] = a
        elif a.ndim >= 1 and len(a) == structure.n_elements:
            cells[name] = a
        else:
            raise ValueError(
                f"field {name!r} has shape {a.shape}; expected a leading dimension of "
                f"{structure.n_nodes} (nodes) or {structure.n_elements} (elements)"
            )
    return points, cells


def _flat(a: NDArray) -> NDArray:
    """VTK data arrays are scalars or vectors: (n, a, b) tensors become (n, a*b)."""
    return a.reshape(len(a), -1) if a.ndim > 2 else a


def structure_mesh(
    structure: Structure,
    state: BeamState | None = None,
    sectional_loads: ArrayLike | None = None,
    **fields: ArrayLike,
) -> meshio.Mesh:
    """The beam as a meshio Mesh (see the module docstring for the data arrays)."""
    pos = structure.node_pos_A if state is None else np.asarray(state.pos_A)
    psi = np.zeros_like(pos) if state is None else np.asarray(state.psi)
    point_data: dict[str, NDArray] = {
        "displacement": pos - structure.node_pos_A,
        "rotation": psi,
        "node_id": np.arange(structure.n_nodes, dtype=np.int64),
    }
    cell_data: dict[str, NDArray] = {"element_id": np.arange(structure.n_elements, dtype=np.int64)}
    if sectional_loads is not None:
        loads = np.asarray(sectional_loads, dtype=float)
        if loads.shape != (structure.n_elements, 6):
            raise ValueError(f"sectional_loads has shape {loads.shape}; expected (E, 6)")
        cell_data["sectional_force_B"] = loads[:, :3]
        cell_data["sectional_moment_B"] = loads[:, 3:]
    extra_points, extra_cells = _route_fields(structure, fields)
    point_data.update(extra_points)
    cell_data.update(extra_cells)
    return meshio.Mesh(
        points=np.ascontiguousarray(pos, dtype=float),
        cells=[("line", np.asarray(structure.elements, dtype=np.int64))],
        point_data={k: _flat(v) for k, v in point_data.items()},
        cell_data={k: [_flat(v)] for k, v in cell_data.items()},
    )


def write_structure_vtu(
    path: str | os.PathLike,
    structure: Structure,
    state: BeamState | None = None,
    sectional_loads: ArrayLike | None = None,
    **fields: ArrayLike,
) -> Path:
    """Write the beam (at ``state``, default the reference) to a ``.vtu`` file.

    ``sectional_loads`` (E, 6) [N; M] in frame B become cell data; any other keyword array with
    a leading dimension of N nodes becomes point data, of E elements cell data.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    mesh = structure_mesh(structure, state, sectional_loads, **fields)
    meshio.write(target, mesh, file_format="vtu")
    note_written(target)
    return target


def write_pvd(path: str | os.PathLike, entries: Sequence[tuple]) -> Path:
    """A ParaView collection: ``entries`` of (time, file name relative to the .pvd[, part])."""
    root = ET.Element("VTKFile", type="Collection", version="0.1", byte_order="LittleEndian")
    coll = ET.SubElement(root, "Collection")
    for t, name, *part in entries:
        part_id = str(part[0] if part else 0)
        ET.SubElement(coll, "DataSet", timestep=repr(float(t)), group="", part=part_id, file=name)
    ET.indent(root)
    target = Path(path)
    ET.ElementTree(root).write(target, encoding="utf-8", xml_declaration=True)
    note_written(target)
    return target


def retime_pvd(path: str | os.PathLike, time_s: ArrayLike) -> Path:
    """Set the time of every frame ``<kind>_<k>.vtu`` of the ParaView series ``path`` to
    ``time_s[k]``, the simulation's own time of step k (a series indexed by k dt with a dt that
    is not the run's drifts from it); frames beyond ``time_s`` keep theirs."""
    times = np.asarray(time_s, dtype=float)
    target = Path(path)
    tree = ET.parse(target)
    for ds in tree.getroot().iter("DataSet"):
        k = int(Path(ds.get("file", "")).stem.rsplit("_", 1)[-1])
        if 0 <= k < times.size:
            ds.set("timestep", repr(float(times[k])))
    ET.indent(tree.getroot())
    tree.write(target, encoding="utf-8", xml_declaration=True)
    note_written(target)
    return target


def mode_scale(structure: Structure, shape: NDArray, amplitude: float = MODE_AMPLITUDE) -> float:
    """Factor that makes the peak nodal displacement of ``shape`` (6N,) equal to ``amplitude``
    times the structure's largest extent (rotation-only shapes: peak rotation ``amplitude``)."""
    d = np.asarray(shape).reshape(structure.n_nodes, 6)
    peak_u = np.abs(d[:, :3]).max()
    if peak_u > 0:
        return amplitude * structure.extent_m / peak_u
    peak_r = np.abs(d[:, 3:]).max()
    return amplitude / peak_r if peak_r > 0 else 1.0


def mode_frame_state(structure: Structure, shape: NDArray, factor: float) -> BeamState:
    """The linearised state ``reference + factor * shape`` of a mode shape (6N,)."""
    d = np.asarray(shape).reshape(structure.n_nodes, 6)
    return BeamState(structure.node_pos_A + factor * d[:, :3], factor * d[:, 3:])


def _mode_shape(modal_result, mode_index: int, n_frames: int) -> NDArray:
    """Column ``mode_index`` of the mode shapes (6N,), after checking the index and frames."""
    if n_frames < 1:
        raise ValueError(f"n_frames must be >= 1, got {n_frames}")
    shapes = np.asarray(modal_result.shapes)
    if not -shapes.shape[1] <= mode_index < shapes.shape[1]:
        raise IndexError(f"mode_index {mode_index} out of range for {shapes.shape[1]} modes")
    return shapes[:, mode_index]


def _mode_series(directory, stem: str, structure: Structure, shape: NDArray, factor: float,
                 n_frames: int, write: Callable[[Path, BeamState], object]) -> Path:  # fmt: skip
    """One period of a mode: frame k at phase k / n_frames, the state reference + factor
    sin(2 pi phase) shape, written by ``write(path, state)`` to ``<stem>_kkk.vtu``; and the
    ``<stem>.pvd`` index."""
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    entries: list[tuple[float, str]] = []
    for k in range(n_frames):
        phase, name = k / n_frames, f"{stem}_{k:03d}.vtu"
        write(out / name, mode_frame_state(structure, shape, factor * np.sin(2 * np.pi * phase)))
        entries.append((phase, name))
    return write_pvd(out / f"{stem}.pvd", entries)


def write_mode_series(
    directory: str | os.PathLike,
    structure: Structure,
    modal_result,
    mode_index: int,
    n_frames: int = 24,
    scale: float | None = None,
) -> Path:
    """Write mode ``mode_index`` (index into ``modal_result.shapes`` columns, rigid modes
    included) as ``n_frames`` frames of one period, ``mode_XX_NNN.vtu``, and ``mode_XX.pvd``.

    ``scale`` multiplies the stored shape; default: a peak displacement of 10 % of the
    structure's largest extent. Point data ``mode_shape`` holds the unscaled translations.
    Returns the path of the ``.pvd`` index.
    """
    shape = _mode_shape(modal_result, mode_index, n_frames)
    factor = mode_scale(structure, shape) if scale is None else float(scale)
    unscaled = shape.reshape(structure.n_nodes, 6)[:, :3]

    def write(path: Path, state: BeamState) -> None:
        write_structure_vtu(path, structure, state, mode_shape=unscaled)

    stem = f"mode_{mode_index + 1:02d}"
    return _mode_series(directory, stem, structure, shape, factor, n_frames, write)


# --------------------------------------------------------------------------------------------
# the lattice and the wake


def quad_mesh(zeta: NDArray):
    """The ring grid (M+1, N+1, 3) as quads, ring (i, j) the cell i N + j."""
    m1, n1 = zeta.shape[:2]
    idx = np.arange(m1 * n1).reshape(m1, n1)
    quads = np.stack([idx[:-1, :-1], idx[:-1, 1:], idx[1:, 1:], idx[1:, :-1]], -1).reshape(-1, 4)
    return meshio.Mesh(np.asarray(zeta, float).reshape(-1, 3), [("quad", quads)])


def lattice_mesh(
    zetas: Sequence[ArrayLike],
    point_data: dict[str, Sequence[ArrayLike]] | None = None,
    **cell_data: Sequence[ArrayLike],
) -> meshio.Mesh:
    """Ring grids (M+1, N+1, 3) of several surfaces as one quad mesh with ``surface_id``.

    ``cell_data`` (and ``point_data``): name -> one array per surface, (M, N, ...) or flat
    (M N, ...) per ring (per grid point: (M+1, N+1, ...)), concatenated surface after surface.
    """
    grids = [np.asarray(z, float) for z in zetas]
    meshes = [quad_mesh(z) for z in grids]
    offsets = np.cumsum([0] + [len(m.points) for m in meshes])
    quads = [m.cells[0].data + off for m, off in zip(meshes, offsets[:-1], strict=True)]
    ids = [np.full(len(m.cells[0].data), k, np.int64) for k, m in enumerate(meshes)]
    rings = [(z.shape[0] - 1, z.shape[1] - 1) for z in grids]
    nodes = [z.shape[:2] for z in grids]
    cells = {"surface_id": np.concatenate(ids)}
    cells |= {name: _joined(parts, rings) for name, parts in cell_data.items()}
    points = {name: _joined(parts, nodes) for name, parts in (point_data or {}).items()}
    return meshio.Mesh(
        np.concatenate([m.points for m in meshes]),
        [("quad", np.concatenate(quads))],
        point_data={k: _flat(v) for k, v in points.items()},
        cell_data={k: [_flat(v)] for k, v in cells.items()},
    )


def _joined(parts: Sequence[ArrayLike], shapes: Sequence[tuple[int, int]]) -> NDArray:
    """Per-surface arrays shaped (a, b, ...) like the surface's rings or grid points, or flat
    (a b, ...), as one (sum a b, ...) array."""
    if len(parts) != len(shapes):
        raise ValueError(f"{len(parts)} arrays for {len(shapes)} surfaces")
    flat = []
    for a, (rows, cols) in zip(parts, shapes, strict=True):
        a = np.asarray(a, float)
        if a.shape[:2] == (rows, cols):
            a = a.reshape(rows * cols, *a.shape[2:])
        elif a.ndim == 0 or len(a) != rows * cols:
            raise ValueError(f"an array of shape {a.shape} for {rows} x {cols} cells or points")
        flat.append(a)
    return np.concatenate(flat)


def write_lattice_vtu(
    path: str | os.PathLike,
    zetas: Sequence[ArrayLike],
    point_data: dict[str, Sequence[ArrayLike]] | None = None,
    **cell_data: Sequence[ArrayLike],
) -> Path:
    """Write the ring grids ``zetas`` (one (M+1, N+1, 3) per surface) as a ``.vtu``."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    meshio.write(target, lattice_mesh(zetas, point_data, **cell_data), file_format="vtu")
    note_written(target)
    return target


def pressure_jump(zeta: ArrayLike, gamma: ArrayLike, V_inf_A: ArrayLike, rho: float) -> NDArray:
    """Pressure jump (M, N) of each ring, Pa: the Joukowski force rho (Gamma_ij - Gamma_i-1,j)
    V_inf x l_ij on the ring's leading segment l_ij, along the ring normal, per ring area."""
    from flexwing.aero.lattice import ring_geometry

    z = np.asarray(zeta, float)
    g = np.asarray(gamma, float).reshape(z.shape[0] - 1, z.shape[1] - 1)
    dg = np.diff(g, axis=0, prepend=0.0)
    lead = z[:-1, 1:] - z[:-1, :-1]
    force = rho * dg[..., None] * np.cross(np.asarray(V_inf_A, float), lead)
    _, normal, area = ring_geometry(z)
    return np.einsum("ijk,ijk->ij", force, normal) / area


def lattice_points(aircraft, state: BeamState, deflections: dict | None = None) -> list[NDArray]:
    """Grid points (M+1, N+1, 3) of every lifting surface on the beam ``state`` (Eq. 1 of
    flexwing.aero.mapping)."""
    from flexwing.aero.mapping import aircraft_maps, grid_points

    return [grid_points(m, state) for m in aircraft_maps(aircraft, deflections)]


def steady_wake_points(zetas: Sequence[NDArray], V_inf_A: ArrayLike, length: float) -> list:
    """One ring row per surface from the trailing edge to ``length`` (m) along V_inf_A."""
    d = np.asarray(V_inf_A, float) / np.linalg.norm(V_inf_A)
    return [np.stack([z[-1], z[-1] + length * d]) for z in zetas]


def write_static_lattice(
    directory: str | os.PathLike, aircraft, state: BeamState, aero=None, flow=None
) -> list[Path]:
    """``lattice.vtu`` of the surfaces on ``state``; with a steady VLM result ``aero`` and its
    ``flow`` (speed, alpha rad, rho, deflection_map) also ``gamma``, ``pressure_jump`` and the
    steady wake ``wake.vtu`` (one span long, the trailing-edge circulation)."""
    out = Path(directory)
    deflections = None if flow is None else flow.deflection_map
    zetas = lattice_points(aircraft, state, deflections)
    if aero is None:
        return [write_lattice_vtu(out / "lattice.vtu", zetas)]
    V = flow.speed * np.array([np.cos(flow.alpha), 0.0, np.sin(flow.alpha)])
    dp = [pressure_jump(z, g, V, flow.rho) for z, g in zip(zetas, aero.gamma, strict=True)]
    lattice = write_lattice_vtu(out / "lattice.vtu", zetas, gamma=aero.gamma, pressure_jump=dp)
    te_gamma = [np.asarray(g)[-1:] for g in aero.gamma]
    wakes = steady_wake_points(zetas, V, aero.b_ref)
    return [lattice, write_lattice_vtu(out / "wake.vtu", wakes, gamma=te_gamma)]


def lattice_motion(aircraft, shape: NDArray) -> list[NDArray]:
    """Linearised motion (M+1, N+1, 3) of every surface's grid points under the nodal
    displacements and rotations ``shape`` (6N,) about the reference state."""
    from flexwing.aero.mapping import aircraft_maps, grid_velocities
    from flexwing.structure.assembly import reference_state

    ref = reference_state(aircraft.structure)
    return [grid_velocities(m, ref, shape) for m in aircraft_maps(aircraft)]


def lattice_mode_scale(aircraft, shape: NDArray, amplitude: float = MODE_AMPLITUDE) -> float:
    """Factor that makes the peak motion of the lattice grid points under ``shape`` (6N,)
    ``amplitude`` times the structure's largest extent, and never larger than
    :func:`mode_scale` (a torsion mode turns the chord, barely moving the beam nodes)."""
    from flexwing.aero.mapping import aircraft_maps, lattice_limited_scale
    from flexwing.structure.assembly import reference_state

    structure = aircraft.structure
    beam = mode_scale(structure, shape, amplitude)
    peak_m = amplitude * structure.extent_m
    return lattice_limited_scale(
        aircraft_maps(aircraft), reference_state(structure), shape, beam, peak_m
    )


def write_lattice_mode_series(
    directory: str | os.PathLike,
    aircraft,
    modal_result,
    mode_index: int,
    n_frames: int = 24,
    scale: float | None = None,
) -> Path:
    """The lattice following mode ``mode_index`` over one period, the frames of
    :func:`write_mode_series` for the same ``scale`` (default :func:`lattice_mode_scale`):
    ``lattice_mode_XX_NNN.vtu`` and ``lattice_mode_XX.pvd``. Point data ``mode_shape``: the
    unscaled linearised motion of the grid points. Returns the path of the ``.pvd`` index."""
    structure = aircraft.structure
    shape = _mode_shape(modal_result, mode_index, n_frames)
    factor = lattice_mode_scale(aircraft, shape) if scale is None else float(scale)
    motion = lattice_motion(aircraft, shape)

    def write(path: Path, state: BeamState) -> None:
        write_lattice_vtu(path, lattice_points(aircraft, state), point_data={"mode_shape": motion})

    stem = f"lattice_mode_{mode_index + 1:02d}"
    return _mode_series(directory, stem, structure, shape, factor, n_frames, write)
