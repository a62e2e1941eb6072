"""ParaView files through meshio: read back with meshio's reader, counts and data checked."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest

meshio = pytest.importorskip("meshio")

from flexwing.cases import get_case  # noqa: E402
from flexwing.io.vtk import (  # noqa: E402
    mode_scale,
    read_vtu,
    write_mode_series,
    write_structure_vtu,
)
from flexwing.model.parts import NodalLoad  # noqa: E402
from flexwing.structure.modal import modal_analysis  # noqa: E402
from flexwing.structure.static import solve_static  # noqa: E402


@pytest.fixture(scope="module")
def structure():
    return get_case("ricketts-doggett", {"n_elements": 8}).structure


def test_reference_structure_vtu_has_nodes_as_points_and_elements_as_lines(tmp_path, structure):
    mesh = read_vtu(write_structure_vtu(tmp_path / "beam.vtu", structure))
    assert len(mesh.points) == structure.n_nodes
    assert [c.type for c in mesh.cells] == ["line"]
    assert np.array_equal(mesh.cells[0].data, structure.elements)
    np.testing.assert_allclose(mesh.points, structure.node_pos_A)
    assert np.all(mesh.point_data["displacement"] == 0)
    assert mesh.point_data["rotation"].shape == (structure.n_nodes, 3)
    assert np.array_equal(mesh.cell_data["element_id"][0], np.arange(structure.n_elements))


def test_static_state_with_sectional_loads_and_extra_fields(tmp_path, structure):
    from dataclasses import replace

    loaded = replace(structure, loads=(NodalLoad(8, np.array([0.0, 0.0, 2.0])),))
    res = solve_static(loaded)
    strain = np.arange(structure.n_elements * 6.0).reshape(-1, 6)
    path = write_structure_vtu(
        tmp_path / "static.vtu",
        loaded,
        res.state,
        sectional_loads=res.sectional_loads,
        temperature=np.linspace(0, 1, structure.n_nodes),
        strain=strain,
        frame=loaded.frame_B,
    )
    mesh = read_vtu(path)
    assert len(mesh.points) == structure.n_nodes
    assert sum(len(c.data) for c in mesh.cells) == structure.n_elements
    np.testing.assert_allclose(mesh.points, res.state.pos_A)
    np.testing.assert_allclose(mesh.point_data["displacement"], res.displacement_A)
    np.testing.assert_allclose(mesh.point_data["rotation"], res.rotation_crv)
    np.testing.assert_allclose(mesh.cell_data["sectional_force_B"][0], res.sectional_loads[:, :3])
    np.testing.assert_allclose(mesh.cell_data["sectional_moment_B"][0], res.sectional_loads[:, 3:])
    np.testing.assert_allclose(mesh.point_data["temperature"], np.linspace(0, 1, 9))
    np.testing.assert_allclose(mesh.cell_data["strain"][0], strain)
    assert mesh.cell_data["frame"][0].shape == (structure.n_elements, 9)


def test_fields_of_the_wrong_length_are_refused(tmp_path, structure):
    with pytest.raises(ValueError, match="leading dimension"):
        write_structure_vtu(tmp_path / "x.vtu", structure, bad=np.zeros(3))
    with pytest.raises(ValueError, match="sectional_loads"):
        write_structure_vtu(tmp_path / "x.vtu", structure, sectional_loads=np.zeros((2, 6)))


def test_mode_series_writes_one_vtu_per_frame_and_a_pvd_index(tmp_path, structure):
    res = modal_analysis(structure, n_modes=3)
    pvd = write_mode_series(tmp_path / "m", structure, res, 1, n_frames=8)
    assert pvd.name == "mode_02.pvd"
    datasets = ET.parse(pvd).getroot().find("Collection").findall("DataSet")
    assert len(datasets) == 8
    times = [float(d.get("timestep")) for d in datasets]
    assert times == sorted(times) and times[0] == 0.0 and times[-1] < 1.0
    shape = res.shapes[:, 1].reshape(-1, 6)
    factor = mode_scale(structure, res.shapes[:, 1])
    peak = 0.0
    for k, d in enumerate(datasets):
        mesh = read_vtu(pvd.parent / d.get("file"))
        assert len(mesh.points) == structure.n_nodes
        assert len(mesh.cells[0].data) == structure.n_elements
        expected = factor * np.sin(2 * np.pi * k / 8) * shape[:, :3]
        np.testing.assert_allclose(mesh.point_data["displacement"], expected, atol=1e-12)
        np.testing.assert_allclose(mesh.point_data["mode_shape"], shape[:, :3])
        peak = max(peak, np.abs(mesh.point_data["displacement"]).max())
    extent = np.ptp(structure.node_pos_A, axis=0).max()
    np.testing.assert_allclose(peak, 0.1 * extent, rtol=1e-9)  # default: 10 % of the extent


def test_mode_series_explicit_scale_and_bad_index(tmp_path, structure):
    res = modal_analysis(structure, n_modes=2)
    pvd = write_mode_series(tmp_path, structure, res, 0, n_frames=4, scale=2.0)
    quarter = read_vtu(tmp_path / "mode_01_001.vtu")
    np.testing.assert_allclose(
        quarter.point_data["displacement"],
        2.0 * res.shapes[:, 0].reshape(-1, 6)[:, :3],
        atol=1e-12,
    )
    assert len(list(tmp_path.glob("mode_01_*.vtu"))) == 4 and pvd.exists()
    with pytest.raises(IndexError):
        write_mode_series(tmp_path, structure, res, 5)
