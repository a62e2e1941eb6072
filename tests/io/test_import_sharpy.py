"""SHARPy import: the three SHARPy models against what SHARPy computed (docs/import.md)."""

from __future__ import annotations

import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest

import flexwing
from flexwing.errors import CaseError
from flexwing.io.case_writer import write_case
from flexwing.io.sharpy import import_case, read_case
from flexwing.model.casefile import load_case
from flexwing.model.parts import station_fractions
from flexwing.structure.mass import mass_properties

FIXTURES = Path(__file__).parents[1] / "fixtures" / "sharpy"

# SHARPy 2.4 results (tests/fixtures/sharpy/README.md, docs/import.md); each clamped frequency
# appears twice (one per half wing), so every other elastic mode is compared.
SHARPY_HZ = {
    "smith": [0.355885, 2.191887, 4.050439, 4.941064],
    "pazy": [4.770581, 30.064321, 42.051130, 83.826717],
    "horten": [3.1842, 3.2937, 6.1662, 6.6382],
}


def _elastic(case: str, f: np.ndarray) -> np.ndarray:
    f = f[f > 1e-3]  # the free-flying horten: its 6 rigid-body modes first
    return f[:4] if case == "horten" else f[::2][:4]


@pytest.mark.parametrize("case", ["smith", "pazy", "horten"])
def test_frequencies_match_sharpy(case):
    # 0.5 %: the tolerance; with refine=2 (two linear elements per SHARPy half
    # element) the linear elements reach SHARPy's quadratic ones to 0.2 %
    f = flexwing.modal(read_case(FIXTURES / case), n_modes=8).frequencies_hz
    np.testing.assert_allclose(_elastic(case, f), SHARPY_HZ[case], rtol=5e-3)


def test_horten_mass_and_cog_match_sharpy():
    # SHARPy: 187.125 kg, CoG (1.1885, 0, 0) m; 0.1 % as the issue asks (the figures
    # agree to the 4-5 digits SHARPy printed: the 6x6 mass carries over unchanged)
    mp = mass_properties(read_case(FIXTURES / "horten"))
    assert mp.mass_kg == pytest.approx(187.125, rel=1e-3)
    np.testing.assert_allclose(mp.cg_A, [1.1885, 0.0, 0.0], atol=1e-3 * 1.1885)


@pytest.mark.parametrize(
    ("case", "mass_kg"), [("smith", 0.75 * 32), ("pazy", 0.55 * 1.1 + 2 * 0.01995)]
)
def test_clamped_wing_mass(case, mass_kg):
    # distributed 0.75 kg/m over 32 m (smith); 0.55 kg/m over 1.1 m plus two 19.95 g rods
    assert mass_properties(read_case(FIXTURES / case)).mass_kg == pytest.approx(mass_kg, 1e-12)


def test_smith_static_coupled_tip_within_one_percent():
    # SHARPy: tip (A frame) (-0.00293, 15.8652, 1.9415) m at 25 m/s, alpha 2 deg, rho 0.08891
    from flexwing.coupling.static import static_aeroelastic

    imported = import_case(FIXTURES / "smith")
    f = imported.flight
    assert (f.speed_ms, f.rho, round(f.alpha_deg, 6), f.gravity) == (25.0, 0.08891, 2.0, 0.0)
    aircraft = imported.aircraft()
    r = static_aeroelastic(aircraft, f.speed_ms, f.alpha_deg, f.rho)
    tip = aircraft.structure.node_pos_A[r.tip_node] + r.tip_displacement_A
    assert tip[1:] == pytest.approx([15.8652, 1.9415], rel=1e-2)


@pytest.mark.slow
def test_pazy_tip_displacement_within_two_percent():
    # SHARPy: tip z 0.2034 m at 50 m/s, alpha 7 deg, gravity on (horseshoe wake)
    from flexwing.coupling.static import static_aeroelastic

    imported = import_case(FIXTURES / "pazy")
    f = imported.flight
    r = static_aeroelastic(
        imported.aircraft(), f.speed_ms, f.alpha_deg, f.rho, gravity_A=(0, 0, -f.gravity)
    )
    assert r.tip_displacement_A[2] == pytest.approx(0.20343, rel=2e-2)


@pytest.mark.parametrize("case", ["smith", "pazy", "horten"])
def test_written_toml_gives_the_same_aircraft(case, tmp_path):
    imported = import_case(FIXTURES / case)
    direct = imported.aircraft()
    again = load_case(write_case(imported, tmp_path / "case.toml"))
    s, t = direct.structure, again.structure
    for name in ("node_pos_A", "elements", "stiffness", "mass", "frame_B"):
        np.testing.assert_array_equal(getattr(s, name), getattr(t, name), err_msg=name)
    assert s.lumped_masses.__repr__() == t.lumped_masses.__repr__()
    assert s.clamped_nodes == t.clamped_nodes
    assert repr(direct.surfaces) == repr(again.surfaces)


def test_mesh_keeps_sharpy_node_positions():
    # every SHARPy node is a node of the imported beam, to round-off of root + s (tip - root)
    with h5py.File(FIXTURES / "smith" / "case.fem.h5") as fem:
        coords = fem["coordinates"][()]
    pos = read_case(FIXTURES / "smith", refine=1).structure.node_pos_A
    d = np.linalg.norm(coords[:, None] - pos[None], axis=2).min(axis=1)
    assert d.max() < 1e-12 and len(pos) == len(coords)


def _tip_clustered_smith(tmp_path: Path) -> tuple[Path, np.ndarray]:
    """The Smith case with its nodes moved to a tip-clustered law (SHARPy's file is uniform)."""
    dst = tmp_path / "smith"
    shutil.copytree(FIXTURES / "smith", dst)
    with h5py.File(dst / "case.fem.h5", "r+") as fem:
        y = fem["coordinates"][:, 1]
        y_new = np.sign(y) * 16.0 * station_fractions(16, "tip")[np.abs(y).round().astype(int)]
        fem["coordinates"][:, 1] = y_new
        return dst, fem["coordinates"][()]


def test_tip_clustered_smith_reproduces_node_positions(tmp_path):
    path, coords = _tip_clustered_smith(tmp_path)
    imported = import_case(path, refine=1)
    pos = imported.aircraft().structure.node_pos_A
    d = np.linalg.norm(coords[:, None] - pos[None], axis=2).min(axis=1)
    assert d.max() < 1e-12
    # the written case keeps them too
    again = load_case(write_case(imported, tmp_path / "c.toml")).structure.node_pos_A
    assert np.abs(again - pos).max() < 1e-12


def test_tip_law_reproduces_the_imported_tip_clustered_nodes(tmp_path):
    # a beam written with spacing = "tip" has the nodes of the tip-clustered file
    path, coords = _tip_clustered_smith(tmp_path)
    s = station_fractions(16, "tip")
    assert np.all(np.diff(np.diff(s)) < 0)  # elements shrink toward the tip
    beam = import_case(path, refine=1).document["beams"][0]
    by_law = np.asarray(beam["root"]) + np.outer(s, np.subtract(beam["tip"], beam["root"]))
    assert np.abs(by_law - coords[:17]).max() < 1e-12


# ---------------------------------------------------------------------------------------------
# bad input: one-line CaseError naming the dataset and the value


def _copy(tmp_path: Path, case: str = "smith") -> Path:
    dst = tmp_path / case
    shutil.copytree(FIXTURES / case, dst)
    return dst


def _one_line(exc: pytest.ExceptionInfo) -> str:
    text = str(exc.value)
    assert "\n" not in text
    return text


def test_missing_dataset_is_named(tmp_path):
    path = _copy(tmp_path)
    with h5py.File(path / "case.fem.h5", "r+") as fem:
        del fem["stiffness_db"]
    with pytest.raises(CaseError, match=r"case\.fem\.h5:stiffness_db: got 'missing'") as exc:
        read_case(path)
    _one_line(exc)


def test_missing_file_is_named(tmp_path):
    path = _copy(tmp_path)
    (path / "case.aero.h5").unlink()
    with pytest.raises(CaseError, match="case.aero.h5"):
        read_case(path)


def test_inconsistent_connectivity_is_named(tmp_path):
    path = _copy(tmp_path)
    with h5py.File(path / "case.fem.h5", "r+") as fem:
        conn = fem["connectivities"][()]
        conn[3, 0] = 5  # element 3 no longer starts where element 2 ends (node 6)
        fem["connectivities"][...] = conn
    with pytest.raises(CaseError, match=r"connectivities\[3\]: got \[5, 8, 7\]") as exc:
        read_case(path)
    _one_line(exc)


def test_unsupported_element_kind_is_named(tmp_path):
    path = _copy(tmp_path)
    with h5py.File(path / "case.fem.h5", "r+") as fem:
        fem["num_node_elem"][...] = 2
    with pytest.raises(CaseError, match="num_node_elem: got 2; expected 3"):
        read_case(path)


def test_structural_twist_is_refused(tmp_path):
    path = _copy(tmp_path)
    with h5py.File(path / "case.fem.h5", "r+") as fem:
        tw = fem["structural_twist"][()]
        tw[4] = 0.1
        fem["structural_twist"][...] = tw
    with pytest.raises(CaseError, match=r"structural_twist\[4\]"):
        read_case(path)
