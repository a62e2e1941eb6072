"""``--out DIR`` of the CLI: the HDF5 result, the figures and the ParaView files of one run."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from flexwing.io.results import save_result

N_MODE_FIGURES = 4  # mode shapes drawn in the figure (all elastic modes go to ParaView)


def _modes_files(out: Path, aircraft: Any, result: Any) -> list[Path]:
    from flexwing.io.vtk import write_mode_series
    from flexwing.plot.modes import plot_mode_shapes

    structure = aircraft.structure
    paths = [plot_mode_shapes(structure, result, n=N_MODE_FIGURES, path=out / "modes.png")]
    for j in range(result.n_rigid, len(result.frequencies_hz)):
        paths.append(write_mode_series(out / "modes_vtk", structure, result, j))
    return paths


def _static_files(out: Path, aircraft: Any, result: Any) -> list[Path]:
    from flexwing.io.vtk import write_structure_vtu
    from flexwing.plot.static import plot_static

    structure = aircraft.structure
    return [
        plot_static(structure, result, path=out / "static.png"),
        write_structure_vtu(
            out / "static.vtu", structure, result.state, sectional_loads=result.sectional_loads
        ),
    ]


WRITERS: dict[str, Callable[[Path, Any, Any], list[Path]]] = {
    "modes": _modes_files,
    "static": _static_files,
}


def write_outputs(
    out_dir: str | os.PathLike,
    kind: str,
    aircraft: Any,
    result: Any,
    parameters: dict | None = None,
) -> list[Path]:
    """Write ``<kind>.h5`` (result, aircraft, parameters), the figures and the VTK files of an
    analysis of ``kind`` ("modes" or "static") into ``out_dir``; returns the paths written
    (a mode series is represented by its ``.pvd`` index; its frames sit next to it).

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
