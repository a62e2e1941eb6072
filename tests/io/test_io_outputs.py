"""``write_outputs``: what ``--out DIR`` writes for ``modes`` and ``static``."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

pytest.importorskip("meshio")
pytest.importorskip("matplotlib")

from flexwing.cases import get_case  # noqa: E402
from flexwing.io import load_aircraft, load_parameters, load_result, write_outputs  # noqa: E402
from flexwing.io.vtk import read_vtu  # noqa: E402
from flexwing.model.parts import NodalLoad  # noqa: E402
from flexwing.structure.modal import ModalResult, modal_analysis  # noqa: E402
from flexwing.structure.static import StaticResult, solve_static  # noqa: E402


@pytest.fixture(scope="module")
def aircraft():
    return get_case("ricketts-doggett", {"n_elements": 8})


def test_modes_outputs(tmp_path, aircraft):
    res = modal_analysis(aircraft.structure, n_modes=3)
    paths = write_outputs(tmp_path / "out", "modes", aircraft, res, parameters={"n_modes": 3})
    names = [p.name for p in paths]
    assert names == ["modes.h5", "modes.png", "mode_01.pvd", "mode_02.pvd", "mode_03.pvd"]
    assert all(p.exists() for p in paths)
    assert isinstance(load_result(paths[0]), ModalResult)
    assert load_parameters(paths[0]) == {"n_modes": 3}
    assert paths[1].stat().st_size > 10_000
    frames = sorted((tmp_path / "out" / "modes_vtk").glob("mode_01_*.vtu"))
    assert len(frames) == 24
    assert len(read_vtu(frames[3]).points) == aircraft.structure.n_nodes


def test_static_outputs_keep_the_loaded_case(tmp_path, aircraft):
    s = replace(aircraft.structure, loads=(NodalLoad(8, np.array([0.0, 0.0, 1.0])),))
    loaded = replace(aircraft, structure=s)
    res = solve_static(s)
    paths = write_outputs(tmp_path, "static", loaded, res)
    assert [p.name for p in paths] == ["static.h5", "static.png", "static.vtu"]
    assert isinstance(load_result(paths[0]), StaticResult)
    assert len(load_aircraft(paths[0]).structure.loads) == 1
    mesh = read_vtu(paths[2])
    assert len(mesh.cells[0].data) == s.n_elements
    assert "sectional_moment_B" in mesh.cell_data


def test_unknown_kind(tmp_path, aircraft):
    with pytest.raises(ValueError, match="unknown output kind"):
        write_outputs(tmp_path, "flutter", aircraft, None)
