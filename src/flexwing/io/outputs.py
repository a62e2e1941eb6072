"""``--out DIR`` of the CLI: the HDF5 result, the figures and the ParaView files of one run."""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from flexwing.io.results import save_result

N_MODE_FIGURES = 4  # mode shapes drawn in the figure (all elastic modes go to ParaView)


def _modes_files(out: Path, aircraft: Any, result: Any) -> list[Path]:
    """Figure, a beam mode series per elastic mode and, with lifting surfaces, a lattice one
    moving with it (both scaled by :func:`flexwing.io.vtk.lattice_mode_scale`)."""
    from flexwing.io.vtk import lattice_mode_scale, write_lattice_mode_series, write_mode_series
    from flexwing.plot.modes import plot_mode_shapes

    structure = aircraft.structure
    paths = [plot_mode_shapes(structure, result, n=N_MODE_FIGURES, path=out / "modes.png",
                              surfaces=aircraft.surfaces)]  # fmt: skip
    vtk = out / "modes_vtk"
    for j in range(result.n_rigid, len(result.frequencies_hz)):
        if not aircraft.surfaces:
            paths.append(write_mode_series(vtk, structure, result, j))
            continue
        scale = lattice_mode_scale(aircraft, np.asarray(result.shapes)[:, j])
        paths.append(write_mode_series(vtk, structure, result, j, scale=scale))
        paths.append(write_lattice_mode_series(vtk, aircraft, result, j, scale=scale))
    return paths


def _beam_files(out: Path, structure: Any, result: Any) -> list[Path]:
    """The static figure and ``static.vtu`` (beam with sectional loads) of an equilibrium."""
    from flexwing.io.vtk import write_structure_vtu
    from flexwing.plot.static import plot_static

    return [
        plot_static(structure, result, path=out / "static.png"),
        write_structure_vtu(
            out / "static.vtu", structure, result.state, sectional_loads=result.sectional_loads
        ),
    ]


def _static_files(out: Path, aircraft: Any, result: Any) -> list[Path]:
    """Figure, the beam and (with lifting surfaces) the deformed lattice of a static solve."""
    from flexwing.io.vtk import write_static_lattice

    paths = _beam_files(out, aircraft.structure, result)
    if aircraft.surfaces:
        paths += write_static_lattice(out, aircraft, result.state)
    return paths


@dataclass(frozen=True)
class _BeamView:
    """What the static figure reads of a result: state, displacements, loads, message."""

    state: Any
    displacement_A: Any
    sectional_loads: Any
    message: str


def _static_aeroelastic_files(out: Path, aircraft: Any, result: Any) -> list[Path]:
    """Figure and beam as for ``static``, the lattice with circulation and pressure jump, the
    steady wake."""
    from flexwing.io.vtk import write_static_lattice
    from flexwing.structure.assembly import sectional_loads

    structure = aircraft.structure
    state = result.state
    view = _BeamView(
        state, state.displacement(structure), sectional_loads(structure, state), result.message
    )
    paths = _beam_files(out, structure, view)
    return paths + write_static_lattice(out, aircraft, state, result.aero, result.flow)


WRITERS: dict[str, Callable[[Path, Any, Any], list[Path]]] = {
    "modes": _modes_files,
    "static": _static_files,
    "static_aeroelastic": _static_aeroelastic_files,
}


def write_outputs(
    out_dir: str | os.PathLike,
    kind: str,
    aircraft: Any,
    result: Any,
    parameters: dict | None = None,
) -> list[Path]:
    """Write ``<kind>.h5`` (result, aircraft, parameters), the figures and the VTK files of an
    analysis of ``kind`` ("modes", "static" or "static_aeroelastic") into ``out_dir``; returns
    the paths written (a mode series is represented by its ``.pvd`` index; its frames sit next
    to it). With lifting surfaces: ``lattice.vtu`` (static; with circulation and pressure jump
    and the steady ``wake.vtu`` for static_aeroelastic) and ``lattice_mode_XX.pvd`` (modes).

    ``aircraft`` must be the case the result was computed for (for ``static`` with an extra
    tip load, the aircraft whose structure carries that load).
    """
    if kind not in WRITERS:
        raise ValueError(f"unknown output kind {kind!r}; expected one of {sorted(WRITERS)}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = [save_result(out / f"{kind}.h5", result, aircraft=aircraft, parameters=parameters)]
    paths += WRITERS[kind](out, aircraft, result)
    return paths
