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
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path

import meshio
import numpy as np
from numpy.typing import ArrayLike, NDArray

from flexwing.model.parts import Structure
from flexwing.structure.assembly import BeamState

MODE_AMPLITUDE = 0.1  # default peak mode displacement, fraction of the structure's largest extent


def characteristic_length(structure: Structure) -> float:
    """Largest extent of the reference node cloud (m), or the longest element if flat."""
    extent = np.ptp(structure.node_pos_A, axis=0).max()
    return float(extent if extent > 0 else structure.element_length.max())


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
    return target


def write_pvd(path: str | os.PathLike, entries: list[tuple[float, str]]) -> Path:
    """A ParaView collection: ``entries`` of (time, file name relative to the .pvd)."""
    root = ET.Element("VTKFile", type="Collection", version="0.1", byte_order="LittleEndian")
    coll = ET.SubElement(root, "Collection")
    for t, name in entries:
        ET.SubElement(coll, "DataSet", timestep=repr(float(t)), group="", part="0", file=name)
    ET.indent(root)
    target = Path(path)
    ET.ElementTree(root).write(target, encoding="utf-8", xml_declaration=True)
    return target


def mode_scale(structure: Structure, shape: NDArray, amplitude: float = MODE_AMPLITUDE) -> float:
    """Factor that makes the peak nodal displacement of ``shape`` (6N,) equal to ``amplitude``
    times the structure's largest extent (rotation-only shapes: peak rotation ``amplitude``)."""
    d = np.asarray(shape).reshape(structure.n_nodes, 6)
    peak_u = np.abs(d[:, :3]).max()
    if peak_u > 0:
        return amplitude * characteristic_length(structure) / peak_u
    peak_r = np.abs(d[:, 3:]).max()
    return amplitude / peak_r if peak_r > 0 else 1.0


def mode_frame_state(structure: Structure, shape: NDArray, factor: float) -> BeamState:
    """The linearised state ``reference + factor * shape`` of a mode shape (6N,)."""
    d = np.asarray(shape).reshape(structure.n_nodes, 6)
    return BeamState(structure.node_pos_A + factor * d[:, :3], factor * d[:, 3:])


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
    if n_frames < 1:
        raise ValueError(f"n_frames must be >= 1, got {n_frames}")
    shapes = np.asarray(modal_result.shapes)
    if not -shapes.shape[1] <= mode_index < shapes.shape[1]:
        raise IndexError(f"mode_index {mode_index} out of range for {shapes.shape[1]} modes")
    shape = shapes[:, mode_index]
    factor = mode_scale(structure, shape) if scale is None else float(scale)
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    stem = f"mode_{mode_index + 1:02d}"
    unscaled = shape.reshape(structure.n_nodes, 6)[:, :3]
    entries: list[tuple[float, str]] = []
    for k in range(n_frames):
        phase = k / n_frames
        state = mode_frame_state(structure, shape, factor * np.sin(2 * np.pi * phase))
        name = f"{stem}_{k:03d}.vtu"
        write_structure_vtu(out / name, structure, state, mode_shape=unscaled)
        entries.append((phase, name))
    return write_pvd(out / f"{stem}.pvd", entries)


def read_vtu(path: str | os.PathLike) -> meshio.Mesh:
    """Read a ``.vtu`` back with meshio."""
    return meshio.read(path)
