"""ParaView files through meshio: read back with meshio's reader, counts and data checked."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import replace

import numpy as np
import pytest

meshio = pytest.importorskip("meshio")
read_vtu = meshio.read

from flexwing.cases import get_case  # noqa: E402
from flexwing.io.vtk import (  # noqa: E402
    lattice_mode_scale,
    lattice_points,
    mode_scale,
    pressure_jump,
    write_lattice_mode_series,
    write_lattice_vtu,
    write_mode_series,
    write_static_lattice,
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


@pytest.fixture(scope="module")
def wing():
    return get_case("ricketts-doggett", {"n_elements": 8, "m_chordwise": 4})


def _reference(wing):
    from flexwing.structure.assembly import reference_state

    return reference_state(wing.structure)


def test_lattice_of_a_static_state_follows_the_beam(tmp_path, wing):
    loaded = replace(wing.structure, loads=(NodalLoad(8, np.array([0.0, 0.0, 5.0])),))
    res = solve_static(loaded)
    (path,) = write_static_lattice(tmp_path, replace(wing, structure=loaded), res.state)
    mesh = read_vtu(path)
    zeta = lattice_points(wing, res.state)[0]
    m1, n1 = zeta.shape[:2]
    assert (m1 - 1, n1 - 1) == (4, 8)
    assert len(mesh.points) == m1 * n1
    assert [c.type for c in mesh.cells] == ["quad"] and len(mesh.cells[0].data) == 32
    np.testing.assert_allclose(mesh.points, zeta.reshape(-1, 3))
    assert np.all(mesh.cell_data["surface_id"][0] == 0)
    # the tip of the trailing edge rises with the loaded beam, the root does not move
    ref = lattice_points(wing, _reference(wing))[0]
    assert zeta[-1, -1, 2] - ref[-1, -1, 2] > 0.5 * res.displacement_A[8, 2]
    np.testing.assert_allclose(zeta[:, 0], ref[:, 0], atol=1e-12)


def test_aeroelastic_lattice_has_circulation_pressure_and_a_wake(tmp_path, wing):
    from flexwing.coupling.static import static_aeroelastic

    r = static_aeroelastic(wing, 40.0, 2.0, 1.0)
    lattice, wake = write_static_lattice(tmp_path, wing, r.state, r.aero, r.flow)
    mesh, w = read_vtu(lattice), read_vtu(wake)
    assert len(mesh.points) == 5 * 9 and len(mesh.cells[0].data) == 32
    np.testing.assert_allclose(mesh.cell_data["gamma"][0], r.aero.gamma[0].ravel())
    dp = mesh.cell_data["pressure_jump"][0]
    assert np.all(dp > 0)  # positive lift everywhere at 2 deg
    # the pressure jumps integrate to the lift (free-stream Joukowski on the bound lines)
    from flexwing.aero.lattice import ring_geometry

    zeta = lattice_points(wing, r.state)[0]
    _, normal, area = ring_geometry(zeta)
    lift = (dp.reshape(4, 8)[..., None] * area[..., None] * normal).sum((0, 1))
    assert lift[2] == pytest.approx(r.aero.force_A[2], rel=0.02)
    assert len(w.points) == 2 * 9 and len(w.cells[0].data) == 8
    np.testing.assert_allclose(w.cell_data["gamma"][0], r.aero.gamma[0][-1])
    np.testing.assert_allclose(w.points[:9], zeta[-1])  # the wake leaves the trailing edge


def test_pressure_jump_of_a_flat_plate_row():
    zeta = np.zeros((3, 2, 3))
    zeta[:, :, 0] = np.array([0.0, 1.0, 2.0])[:, None]
    zeta[:, :, 1] = np.array([0.0, 0.5])[None, :]
    dp = pressure_jump(zeta, [[2.0], [3.0]], (10.0, 0.0, 0.0), 1.2)
    # rho V dGamma / dx on each ring: 1.2 * 10 * 2 / 1 and 1.2 * 10 * 1 / 1
    np.testing.assert_allclose(dp.ravel(), [24.0, 12.0])


def test_lattice_vtu_of_two_surfaces_and_bad_data(tmp_path):
    a, b = np.zeros((2, 3, 3)), np.ones((3, 2, 3))
    a[..., 1] = np.arange(3)
    b[..., 0] = np.arange(3)[:, None]
    mesh = read_vtu(write_lattice_vtu(tmp_path / "l.vtu", [a, b], gamma=[[1, 2], [[3], [4]]]))
    assert len(mesh.points) == 6 + 6 and len(mesh.cells[0].data) == 2 + 2
    np.testing.assert_array_equal(mesh.cell_data["surface_id"][0], [0, 0, 1, 1])
    np.testing.assert_array_equal(mesh.cell_data["gamma"][0], [1, 2, 3, 4])
    assert mesh.cells[0].data.max() == 11
    with pytest.raises(ValueError, match="surfaces"):
        write_lattice_vtu(tmp_path / "x.vtu", [a, b], gamma=[[1, 2]])
    with pytest.raises(ValueError, match="cells or points"):
        write_lattice_vtu(tmp_path / "x.vtu", [a], gamma=[[1, 2, 3]])


def test_lattice_mode_series_moves_with_the_beam(tmp_path, wing):
    res = modal_analysis(wing.structure, n_modes=3)
    shape = res.shapes[:, 2]  # torsion: the chord turns, the beam nodes barely move
    scale = 1e-4 * lattice_mode_scale(wing, shape)  # small: the linearised motion
    pvd = write_lattice_mode_series(tmp_path, wing, res, 2, n_frames=4, scale=scale)
    beam = write_mode_series(tmp_path, wing.structure, res, 2, n_frames=4, scale=scale)
    assert pvd.name == "lattice_mode_03.pvd"
    datasets = ET.parse(pvd).getroot().find("Collection").findall("DataSet")
    beam_sets = ET.parse(beam).getroot().find("Collection").findall("DataSet")
    assert [d.get("timestep") for d in datasets] == [d.get("timestep") for d in beam_sets]
    ref = lattice_points(wing, _reference(wing))[0].reshape(-1, 3)
    quarter = read_vtu(tmp_path / datasets[1].get("file"))
    assert len(quarter.points) == 45 and len(quarter.cells[0].data) == 32
    motion = quarter.point_data["mode_shape"]
    peak = scale * np.abs(motion).max()
    np.testing.assert_allclose(quarter.points - ref, scale * motion, atol=1e-3 * peak)
    np.testing.assert_allclose(read_vtu(tmp_path / datasets[0].get("file")).points, ref)


def test_lattice_mode_scale_bounds_the_lattice_motion(tmp_path, wing):
    res = modal_analysis(wing.structure, n_modes=3)
    extent = np.ptp(wing.structure.node_pos_A, axis=0).max()
    for j in range(3):
        factor = lattice_mode_scale(wing, res.shapes[:, j])
        assert factor <= mode_scale(wing.structure, res.shapes[:, j])
        pvd = write_lattice_mode_series(tmp_path, wing, res, j, n_frames=4)
        quarter = read_vtu(tmp_path / f"lattice_mode_{j + 1:02d}_001.vtu")
        assert np.abs(factor * quarter.point_data["mode_shape"]).max() <= 0.1 * extent * 1.000001
        assert pvd.exists()
