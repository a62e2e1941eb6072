"""Nastran import of the BAH wing deck (pyNastran), against an independent beam calculation."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sla

pytest.importorskip("pyNastran", reason="the Nastran importer needs pyNastran (docs/import.md)")

import flexwing  # noqa: E402
from flexwing.errors import CaseError  # noqa: E402
from flexwing.io.case_writer import write_case  # noqa: E402
from flexwing.io.nastran import import_deck, read_deck, read_model  # noqa: E402
from flexwing.model.casefile import load_case  # noqa: E402
from flexwing.structure.mass import mass_properties  # noqa: E402

DECK_DIR = Path(__file__).parents[1] / "fixtures" / "nastran" / "bah-wing"
DECK = DECK_DIR / "bah_plane.bdf"
DECK_MASS_KG = 7864.8 + 2 * (1364.8 + 2305.2 + 949.2 + 768.4 + 153.68)


def _skew(r):
    return np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]])


def euler_bernoulli_free_free_hz(deck: Path) -> np.ndarray:
    """Free-free frequencies of the deck by an independent calculation: cubic Euler-Bernoulli
    frame elements (12 DOF, Przemieniecki) on the CBAR grids with the PBAR/MAT1 values, the
    CONM2 masses carried rigidly (RBE2) to their grid, massless DOFs condensed out exactly
    (the deck's only mass is the CONM2s, so the cubic element is exact between them)."""
    m = read_model(deck)
    bars = sorted((e for e in m.elements.values() if e.type == "CBAR"), key=lambda e: e.eid)
    grids = [bars[0].node_ids[0]] + [e.node_ids[1] for e in bars]
    idx = {g: k for k, g in enumerate(grids)}
    n = 6 * len(grids)
    K, M = np.zeros((n, n)), np.zeros((n, n))
    for e in bars:
        a, b = (np.asarray(m.nodes[g].get_position()) for g in e.node_ids)
        L = np.linalg.norm(b - a)
        x = (b - a) / L
        v = np.asarray(e.x, float)
        y = v - (v @ x) * x
        y /= np.linalg.norm(y)
        z = np.cross(x, y)
        p, mat = e.pid_ref, e.pid_ref.mid_ref
        E, G = mat.e, mat.g
        EA, GJ, EIz, EIy = E * p.A, G * p.j, E * p.i1, E * p.i2  # I1: plane 1 (about z)
        k = np.zeros((12, 12))
        for i, j, val in ((0, 6, EA / L), (3, 9, GJ / L)):
            k[np.ix_([i, j], [i, j])] += val * np.array([[1, -1], [-1, 1]])
        for (w, t, s), EI in (((1, 5, 1), EIz), ((2, 4, -1), EIy)):
            d = [w, t, w + 6, t + 6]
            c = (
                EI
                / L**3
                * np.array(
                    [
                        [12, 6 * L, -12, 6 * L],
                        [6 * L, 4 * L**2, -6 * L, 2 * L**2],
                        [-12, -6 * L, 12, -6 * L],
                        [6 * L, 2 * L**2, -6 * L, 4 * L**2],
                    ]
                )
            )
            sign = np.diag([1, s, 1, s])
            k[np.ix_(d, d)] += sign @ c @ sign
        lam = np.array([x, y, z])
        T = sla.block_diag(lam, lam, lam, lam)
        dofs = np.r_[
            6 * idx[e.node_ids[0]] : 6 * idx[e.node_ids[0]] + 6,
            6 * idx[e.node_ids[1]] : 6 * idx[e.node_ids[1]] + 6,
        ]
        K[np.ix_(dofs, dofs)] += T.T @ k @ T
    parent = {
        g: r.gn for r in m.rigid_elements.values() if r.type == "RBE2" for g in r.Gmi_node_ids
    }
    for c in m.masses.values():
        g = parent.get(c.nid, c.nid)
        r = np.asarray(m.nodes[c.nid].get_position()) - np.asarray(m.nodes[g].get_position())
        Tr = np.hstack([np.eye(3), -_skew(r)])
        block = c.mass * Tr.T @ Tr
        block[3:, 3:] += np.asarray(c.Inertia(), float)
        M[6 * idx[g] : 6 * idx[g] + 6, 6 * idx[g] : 6 * idx[g] + 6] += block
    massless = np.all(np.abs(M) < 1e-12, axis=1)
    keep = ~massless
    Kc = K[np.ix_(keep, keep)] - K[np.ix_(keep, massless)] @ np.linalg.solve(
        K[np.ix_(massless, massless)], K[np.ix_(massless, keep)]
    )
    w2 = sla.eigh(Kc, M[np.ix_(keep, keep)], eigvals_only=True)
    return np.sqrt(np.clip(w2, 0, None)) / (2 * np.pi)


def test_bah_deck_imports_without_edits():
    imported = import_deck(DECK)
    aircraft = imported.aircraft()
    # the CONM2s plus the importer's floor of 1e-4 of the deck's mass on the massless bars
    assert mass_properties(aircraft).mass_kg == pytest.approx(DECK_MASS_KG * (1 + 1e-4), rel=1e-9)
    assert aircraft.structure.is_free  # SPC1 1246 leaves plunge and pitch free: noted, free-free
    notes = " | ".join(imported.notes)
    for card in (
        "PAERO1",
        "SPLINE2",
        "MKAERO1",
        "FLFACT",
        "EIGR",
        "TABDMP1",
        "SPC1 101",
        "CAERO1 901",
    ):
        assert card in notes, card
    assert imported.flight.rho == pytest.approx(1.225)


def test_bah_free_free_frequencies_match_an_independent_beam():
    f_ref = euler_bernoulli_free_free_hz(DECK)
    assert np.all(f_ref[:6] < 1e-3 * f_ref[6])  # six rigid-body modes
    f = flexwing.modal(read_deck(DECK), n_modes=4).frequencies_hz
    # 1 %: flexwing's two-noded elements (4 per bar) against cubic ones that are exact here;
    # the importer's 1e-4 floor of section mass and GA = 100 EA change them far less
    np.testing.assert_allclose(f[6:10], f_ref[6:10], rtol=1e-2)


def test_bah_written_toml_gives_the_same_aircraft(tmp_path):
    imported = import_deck(DECK)
    a, b = (
        imported.aircraft().structure,
        load_case(write_case(imported, tmp_path / "bah.toml")).structure,
    )
    for name in ("node_pos_A", "stiffness", "mass", "frame_B"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert repr(a.lumped_masses) == repr(b.lumped_masses)


def test_bah_flutter_run_completes():
    from flexwing.analysis.flutter import flutter_analysis

    aircraft = read_deck(DECK, refine=2, partial_spc="clamp")
    result = flutter_analysis(aircraft, np.arange(30.0, 451.0, 30.0), rho=1.225, n_modes=8)
    # measured: flutter at 296.0 m/s, 3.05 Hz, 1st flapwise bending / 1st torsion (root clamped,
    # the wing's CAERO1 only; docs/import.md); the run completes with one flutter crossing
    assert 240.0 < result.flutter_speed_ms < 360.0
    assert "torsion" in result.flutter_mechanism


# ---------------------------------------------------------------------------------------------
# bad input


def _deck_copy(tmp_path: Path) -> Path:
    for f in DECK_DIR.iterdir():
        shutil.copy(f, tmp_path / f.name)
    return tmp_path / "bah_plane.bdf"


def _edit(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new))


def test_unsupported_card_is_named(tmp_path):
    deck = _deck_copy(tmp_path)
    _edit(
        deck.parent / "structure_bah.inc",
        "$ CONCENTRATED MASSES\n",
        "$ CONCENTRATED MASSES\nCELAS2,900,1.e6,2,3\n",
    )
    with pytest.raises(CaseError, match="card CELAS2: got 1; expected a supported card") as exc:
        import_deck(deck)
    assert "\n" not in str(exc.value)


def test_inconsistent_connectivity_is_named(tmp_path):
    deck = _deck_copy(tmp_path)
    _edit(
        deck.parent / "structure_bah.inc",
        "CBAR,103,203,3,4,0.,1.,-1.",
        "CBAR,103,203,7,4,0.,1.,-1.",
    )
    with pytest.raises(CaseError, match="CBAR connectivity") as exc:
        import_deck(deck)
    assert "\n" not in str(exc.value)


def test_missing_include_is_named(tmp_path, monkeypatch):
    """One line naming the deck, and pyNastran's crash dump is not left in the user's folder."""
    deck = _deck_copy(tmp_path)
    (tmp_path / "aero_bah.inc").unlink()
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    with pytest.raises(CaseError, match="nastran deck") as exc:
        import_deck(deck)
    assert "\n" not in str(exc.value)
    assert list(work.iterdir()) == []


# ---------------------------------------------------------------------------------------------
# AESURF control surfaces: the BAH deck with an aileron on the outboard boxes of CAERO1 601
# (bah_aileron.bdf = bah_plane.bdf + aileron_bah.inc: strips 12..17 of 20, boxes 7..9 of 10,
# hinge CORD2R 10 on the 70 % chord line)

AILERON_DECK = DECK_DIR / "bah_aileron.bdf"
WING_SPAN_M = 12.7  # CAERO1 601: root and tip leading edges 12.7 m apart spanwise


def test_aesurf_becomes_a_control_surface():
    imported = import_deck(AILERON_DECK)
    aircraft = imported.aircraft()
    (surf,) = aircraft.surfaces
    (flap,) = surf.control_surfaces
    # the stations nearest the boxes' span, 0.6 and 0.9 of CAERO1's span (the beam's grids
    # are at 0 ... 11.63 m, 4 elements per bar: no station falls on a box edge)
    y_station = aircraft.structure.node_pos_A[surf.nodes, 1]
    expected = tuple(int(np.argmin(np.abs(y_station - f * WING_SPAN_M))) for f in (0.6, 0.9))
    assert flap.name == "AILERON"
    assert flap.stations == expected == (13, 20)
    assert flap.hinge_chord == 0.7  # boxes 7..9 of 10: the hinge line on the 70 % box edge
    notes = " | ".join(imported.notes)
    assert "AESURF 501 AILERON: boxes at span fraction 0.6 to 0.9" in notes
    assert "not imported yet" not in notes


def test_aesurf_written_toml_gives_the_same_aircraft(tmp_path):
    imported = import_deck(AILERON_DECK)
    a, b = imported.aircraft(), load_case(write_case(imported, tmp_path / "aileron.toml"))
    assert a.surfaces[0].control_surfaces == b.surfaces[0].control_surfaces
    for name in ("nodes", "chord", "elastic_axis"):
        np.testing.assert_array_equal(
            getattr(a.surfaces[0], name), getattr(b.surfaces[0], name), err_msg=name
        )
    np.testing.assert_array_equal(a.structure.node_pos_A, b.structure.node_pos_A)


def test_aileron_deflection_changes_the_lift_with_the_right_sign():
    """Steady rigid VLM at 100 m/s, alpha 2 deg: trailing edge down (Nastran's and flexwing's
    positive deflection about the hinge's y axis, outboard) raises the lift; at zero
    deflection the lift is the deck without the aileron."""
    from flexwing.aero.lattice import aircraft_grids
    from flexwing.aero.steady import steady_rigid

    aircraft = read_deck(AILERON_DECK)

    def CL(delta_deg):
        grids = aircraft_grids(aircraft, deflections={"AILERON": np.radians(delta_deg)})
        return steady_rigid(grids, 100.0, np.radians(2.0), 1.225).CL

    plain = steady_rigid(aircraft_grids(read_deck(DECK)), 100.0, np.radians(2.0), 1.225).CL
    down, zero, up = CL(5.0), CL(0.0), CL(-5.0)
    assert zero == pytest.approx(plain, rel=1e-12)  # same lattice: only rounding differs
    assert up < zero < down
    # a linear lattice rotated by +-5 deg: the two increments agree to O(delta^2) ~ 1 %
    assert down - zero == pytest.approx(zero - up, rel=0.02)


def test_aileron_case_runs_in_the_aero_command(tmp_path):
    import json

    from click.testing import CliRunner

    from flexwing.cli import main

    case = write_case(import_deck(AILERON_DECK), tmp_path / "aileron.toml")
    args = ["aero", str(case), "--rigid", "--speed", "100", "--alpha", "2", "--json"]
    r = CliRunner().invoke(main, args)
    assert r.exit_code == 0, r.output
    assert json.loads(r.output)["CL"] > 0


def _aileron_copy(tmp_path: Path) -> Path:
    _deck_copy(tmp_path)
    return tmp_path / "bah_aileron.bdf"


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        (
            "AESURF,501,AILERON,10,1001",
            "AESURF,501,AILERON,10,1002",
            "AESURF 501 AILERON ALID1: got 1002; expected an AELIST of the deck \\(\\[1001\\]\\)",
        ),
        (  # box 759 (strip 15, box 8) left out: a hole in the block
            "+AEL100,749,750,758,759,760",
            "+AEL100,749,750,758,760,770",
            "AELIST 1001: got .*; expected boxes filling one spanwise x chordwise block",
        ),
        (  # chordwise boxes 6..8 instead of 7..9: a flap that stops short of the trailing edge
            "AELIST,1001,728,729,730,738,739,740,748,+AEL100\n"
            "+AEL100,749,750,758,759,760,768,769,770,+AEL101\n"
            "+AEL101,778,779,780",
            "AELIST,1001,727,728,729,737,738,739,747,+AEL100\n"
            "+AEL100,748,749,757,758,759,767,768,769,+AEL101\n"
            "+AEL101,777,778,779",
            "AELIST 1001: got 'chordwise boxes 6..8'; expected a trailing-edge flap",
        ),
        (  # hinge y axis turned 10 deg in the panel's plane: off the 70 % chord line
            "+CRD100,13.88,8.97,0.",
            "+CRD100,13.88,5.97,0.",
            "AESURF 501 AILERON CORD2R 10: got .*; expected a hinge line along the panel's",
        ),
        (  # boxes of the tail CAERO1 901 (not imported) in the aileron's list
            "+AEL101,778,779,780",
            "+AEL101,778,779,780,901",
            "AELIST 1001: got \\[901\\]; expected boxes of one CAERO1 \\(601",
        ),
        (  # the second box set on the same, imported surface
            "AESURF,501,AILERON,10,1001",
            "AESURF,501,AILERON,10,1001,10,1001",
            "AESURF 501 AILERON ALID2: got 1001; expected boxes on a surface not imported",
        ),
    ],
    ids=[
        "missing-aelist",
        "non-contiguous",
        "not-to-trailing-edge",
        "hinge-skewed",
        "two-caero",
        "alid2-on-the-wing",
    ],
)
def test_bad_aesurf_is_named(tmp_path, old, new, message):
    deck = _aileron_copy(tmp_path)
    _edit(deck.parent / "aileron_bah.inc", old, new)
    with pytest.raises(CaseError, match=message) as exc:
        import_deck(deck)
    assert "\n" not in str(exc.value)


@pytest.mark.parametrize(
    ("old", "new", "note"),
    [
        (  # hinge line 0.1 m aft of the 70 % box edge (2.6 % of the chord inboard, 3.5 % outboard)
            "CORD2R,10,2,1.18,7.62,0.,1.18,7.62,1.,+CRD100\n+CRD100,13.88,8.97,0.",
            "CORD2R,10,2,1.28,7.62,0.,1.28,7.62,1.,+CRD100\n+CRD100,13.98,8.97,0.",
            "hinge line of CORD2R 10 at 0.731 of the chord (mean over the flap), not on a box "
            "edge: hinged at the flap's leading box edge, 0.7 of the chord",
        ),
        (  # the hinge's x axis reversed about z: its y axis points to the root
            "+CRD100,13.88,8.97,0.",
            "+CRD100,-11.52,6.27,0.",
            "the hinge axis points to the root",
        ),
        (  # an elevator on the tail boxes, whose CAERO1 901 is not imported
            "AESURF,501,AILERON,10,1001",
            "AESURF,501,AILERON,10,1001\nAESURF,502,ELEV,10,1002\nAELIST,1002,901,902",
            "AESURF 502 ELEV on CAERO1 901: not imported",
        ),
        (  # the aileron's second box set on the tail
            "AESURF,501,AILERON,10,1001",
            "AESURF,501,AILERON,10,1001,10,1002\nAELIST,1002,901,902",
            "AESURF 501 AILERON: ALID2 boxes on CAERO1 901, not imported: not modelled",
        ),
    ],
    ids=["hinge-off-box-edge", "hinge-reversed", "aesurf-on-the-tail", "alid2-on-the-tail"],
)
def test_approximated_aesurf_is_noted(tmp_path, old, new, note):
    deck = _aileron_copy(tmp_path)
    _edit(deck.parent / "aileron_bah.inc", old, new)
    imported = import_deck(deck)
    assert note in " | ".join(imported.notes)
    (flap,) = imported.aircraft().surfaces[0].control_surfaces
    assert (flap.name, flap.stations, flap.hinge_chord) == ("AILERON", (13, 20), 0.7)
