"""``write_outputs``: what ``--out DIR`` writes for ``modes`` and ``static``."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("meshio")
pytest.importorskip("matplotlib")

from meshio import read as read_vtu  # noqa: E402

from flexwing.cases import get_case  # noqa: E402
from flexwing.io import load_aircraft, load_parameters, load_result, write_outputs  # noqa: E402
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
    series = [f"{kind}mode_0{j}.pvd" for j in (1, 2, 3) for kind in ("", "lattice_")]
    assert names == ["modes.h5", "modes.png", *series]
    assert all(p.exists() for p in paths)
    assert isinstance(load_result(paths[0]), ModalResult)
    assert load_parameters(paths[0]) == {"n_modes": 3}
    assert paths[1].stat().st_size > 10_000
    frames = sorted((tmp_path / "out" / "modes_vtk").glob("mode_01_*.vtu"))
    assert len(frames) == 24
    assert len(read_vtu(frames[3]).points) == aircraft.structure.n_nodes
    lattice = sorted((tmp_path / "out" / "modes_vtk").glob("lattice_mode_01_*.vtu"))
    assert len(lattice) == 24
    mesh = read_vtu(lattice[6])
    assert len(mesh.points) == 9 * 9 and len(mesh.cells[0].data) == 8 * 8  # 8 x 8 rings


def test_modes_outputs_without_lifting_surfaces(tmp_path, aircraft):
    bare = replace(aircraft, surfaces=())
    res = modal_analysis(bare.structure, n_modes=2)
    names = [p.name for p in write_outputs(tmp_path, "modes", bare, res)]
    assert names == ["modes.h5", "modes.png", "mode_01.pvd", "mode_02.pvd"]
    assert not list((tmp_path / "modes_vtk").glob("lattice_*"))


def test_static_outputs_keep_the_loaded_case(tmp_path, aircraft):
    s = replace(aircraft.structure, loads=(NodalLoad(8, np.array([0.0, 0.0, 1.0])),))
    loaded = replace(aircraft, structure=s)
    res = solve_static(s)
    paths = write_outputs(tmp_path, "static", loaded, res)
    assert [p.name for p in paths] == ["static.h5", "static.png", "static.vtu", "lattice.vtu"]
    assert isinstance(load_result(paths[0]), StaticResult)
    assert len(load_aircraft(paths[0]).structure.loads) == 1
    mesh = read_vtu(paths[2])
    assert len(mesh.cells[0].data) == s.n_elements
    assert "sectional_moment_B" in mesh.cell_data
    lattice = read_vtu(paths[3])
    assert len(lattice.points) == 9 * 9 and len(lattice.cells[0].data) == 64
    assert "gamma" not in lattice.cell_data  # no flow: the deformed geometry only


def test_static_aeroelastic_cli_writes_beam_lattice_and_wake(tmp_path):
    from click.testing import CliRunner

    from flexwing.cli import main
    from flexwing.coupling.static import StaticAeroelasticResult

    args = ["static", "ricketts-doggett", "--set", "n_elements=8", "--set", "m_chordwise=4"]
    args += ["--speed", "50", "--alpha", "2", "--out", str(tmp_path), "--json"]
    r = CliRunner().invoke(main, args)
    assert r.exit_code == 0, r.output
    data = json.loads(r.output)
    names = ["static_aeroelastic.h5", "static.png", "static.vtu", "lattice.vtu", "wake.vtu"]
    assert [Path(f).name for f in data["files"]] == names
    result = load_result(tmp_path / "static_aeroelastic.h5")
    assert isinstance(result, StaticAeroelasticResult) and result.CL == data["CL"]
    assert load_parameters(tmp_path / "static_aeroelastic.h5")["speed"] == 50.0
    beam = read_vtu(tmp_path / "static.vtu")
    assert len(beam.points) == 9 and len(beam.cells[0].data) == 8
    np.testing.assert_allclose(beam.points, result.state.pos_A)
    lattice = read_vtu(tmp_path / "lattice.vtu")
    assert len(lattice.points) == 5 * 9 and len(lattice.cells[0].data) == 32
    assert {"gamma", "pressure_jump", "surface_id"} <= set(lattice.cell_data)
    wake = read_vtu(tmp_path / "wake.vtu")
    assert len(wake.points) == 2 * 9 and len(wake.cells[0].data) == 8
    assert (tmp_path / "static.png").stat().st_size > 10_000


def test_unknown_kind(tmp_path, aircraft):
    with pytest.raises(ValueError, match="unknown output kind"):
        write_outputs(tmp_path, "flutter", aircraft, None)
