"""TOML case files: malformed input gives a CaseError naming field and value; valid input builds
the expected Aircraft; --set overrides; bad input through the Python API."""

from __future__ import annotations

import numpy as np
import pytest

from flexwing.errors import CaseError
from flexwing.model import (
    ControlSurface,
    LiftingSurface,
    LumpedMass,
    Structure,
    beam_from_table,
    build_structure,
    element_frames,
    sectional_mass,
    sectional_stiffness,
)
from flexwing.model.casefile import (
    apply_overrides,
    load_case,
    loads_case,
    parse_overrides,
    parse_toml,
    parse_value,
)

BASE = """
name = "test-wing"
description = "a small wing"

[[beams]]
name = "wing"
root = [0.0, 0.0, 0.0]
tip = [0.0, 2.0, 0.0]
n_elements = 4
e2_hint = [1.0, 0.0, 0.0]

[beams.root_section]
EA = 1.0e7
GA2 = 5.0e6
GA3 = 5.0e6
GJ = 100.0
EI2 = 200.0
EI3 = 3000.0
mass_per_length = 1.5
cg = [0.0, 0.01, 0.0]
inertia = [0.02, 0.001, 0.019]

[[lumped_masses]]
beam = "wing"
node = 2
mass = 4.0
offset = [0.1, 0.0, 0.0]
inertia = [0.1, 0.2, 0.3]

[[clamped]]
beam = "wing"
node = 0

[[loads]]
beam = "wing"
node = -1
force = [0.0, 0.0, 10.0]

[[surfaces]]
beam = "wing"
chord_root = 0.5
chord_tip = 0.3
elastic_axis = 0.4
m_chordwise = 4
mirror = true

[[surfaces.control_surfaces]]
name = "aileron"
first_station = 2
last_station = 4
"""

SECOND_BEAM = """
[[beams]]
name = "left"
root = [0.0, 0.0, 0.0]
tip = [0.0, -2.0, 0.0]
n_elements = 2

[beams.root_section]
stiffness = [
  [1.0e7, 0, 0, 0, 0, 0],
  [0, 5.0e6, 0, 0, 0, 0],
  [0, 0, 5.0e6, 0, 0, 0],
  [0, 0, 0, 100.0, 0, 0],
  [0, 0, 0, 0, 200.0, 0],
  [0, 0, 0, 0, 0, 3000.0],
]
mass_per_length = 1.5
"""


def edit(old: str, new: str, text: str = BASE) -> str:
    """``text`` with ``old`` replaced by ``new`` (``old`` must be there, once)."""
    assert text.count(old) == 1, old
    return text.replace(old, new)


def case_error(text: str, overrides: dict | None = None) -> CaseError:
    with pytest.raises(CaseError) as info:
        loads_case(text, overrides)
    return info.value


# ---------------------------------------------------------------------------------------------
# malformed case files: (change to BASE, field path in the message, value in the message)

MALFORMED = {
    "missing required field": (
        ("n_elements = 4\n", ""),
        "beams[0].n_elements",
        "missing",
    ),
    "unknown key at the top": (('description = "a', 'wings = 2\ndescription = "a'), "wings", "2"),
    "unknown key in a section": (("GJ = 100.0", "GJ = 100.0\nEJ = 5.0"), "root_section.EJ", "5.0"),
    "wrong type": (("n_elements = 4", 'n_elements = "four"'), "beams[0].n_elements", "'four'"),
    "float for an integer": (("n_elements = 4", "n_elements = 4.5"), "beams[0].n_elements", "4.5"),
    "string for a bool": (("mirror = true", 'mirror = "yes"'), "surfaces[0].mirror", "'yes'"),
    "negative stiffness": (("GJ = 100.0", "GJ = -100.0"), "beams[0].root_section.GJ", "-100.0"),
    "zero stiffness": (("EI2 = 200.0", "EI2 = 0.0"), "beams[0].root_section.EI2", "0.0"),
    "not a number": (("EI3 = 3000.0", "EI3 = nan"), "beams[0].root_section.EI3", "nan"),
    "stiffness scalar missing": (("EA = 1.0e7\n", ""), "beams[0].root_section.EA", "missing"),
    "negative mass": (
        ("mass_per_length = 1.5", "mass_per_length = -1.5"),
        "beams[0].root_section.mass_per_length",
        "-1.5",
    ),
    "zero-length beam": (("tip = [0.0, 2.0, 0.0]", "tip = [0.0, 0.0, 0.0]"), "beams[0].tip", "0.0"),
    "vector of two": (("tip = [0.0, 2.0, 0.0]", "tip = [0.0, 2.0]"), "beams[0].tip", "2.0"),
    "e2 along the beam": (
        ("e2_hint = [1.0, 0.0, 0.0]", "e2_hint = [0.0, 1.0, 0.0]"),
        "beams[0].e2_hint",
        "1.0",
    ),
    "no elements": (("n_elements = 4", "n_elements = 0"), "beams[0].n_elements", "0"),
    "lumped mass on a missing node": (("node = 2", "node = 9"), "lumped_masses[0].node", "9"),
    "lumped mass negative": (("mass = 4.0", "mass = -4.0"), "lumped_masses[0].mass", "-4.0"),
    "lumped mass negative inertia": (
        ("inertia = [0.1, 0.2, 0.3]", "inertia = [0.1, -0.2, 0.3]"),
        "lumped_masses[0].inertia",
        "-0.2",
    ),
    "clamp on a missing beam": (
        ('[[clamped]]\nbeam = "wing"', '[[clamped]]\nbeam = "tail"'),
        "clamped[0].beam",
        "'tail'",
    ),
    "node and span_fraction": (
        ("node = 0\n", "node = 0\nspan_fraction = 0.5\n"),
        "clamped[0].node",
        "0.5",
    ),
    "span fraction above one": (("node = 2\n", "span_fraction = 1.5\n"), "span_fraction", "1.5"),
    "load on a missing node": (("node = -1", "node = -6"), "loads[0].node", "-6"),
    "surface on a missing beam": (
        ('[[surfaces]]\nbeam = "wing"', '[[surfaces]]\nbeam = "wig"'),
        "surfaces[0].beam",
        "'wig'",
    ),
    "zero chord": (("chord_root = 0.5", "chord_root = 0.0"), "surfaces[0].chord_root", "0.0"),
    "negative tip chord": (("chord_tip = 0.3", "chord_tip = -0.3"), "chord_tip", "-0.3"),
    "elastic axis off the chord": (
        ("elastic_axis = 0.4", "elastic_axis = 40.0"),
        "surfaces[0].elastic_axis",
        "40.0",
    ),
    "no chordwise panels": (("m_chordwise = 4", "m_chordwise = 0"), "surfaces[0].m_chordwise", "0"),
    "bad spacing name": (
        ("m_chordwise = 4", 'm_chordwise = 4\nchordwise_spacing = "cos"'),
        "surfaces[0].chordwise_spacing",
        "'cos'",
    ),
    "control surface past the tip": (
        ("last_station = 4", "last_station = 5"),
        "surfaces[0].control_surfaces[0].last_station",
        "5",
    ),
    "control surface reversed": (
        ("first_station = 2", "first_station = 4"),
        "surfaces[0].control_surfaces[0].first_station",
        "4",
    ),
    "hinge off the chord": (
        ("last_station = 4", "last_station = 4\nhinge_chord = 1.2"),
        "control_surfaces[0].hinge_chord",
        "1.2",
    ),
}


@pytest.mark.parametrize("change, field, value", MALFORMED.values(), ids=MALFORMED.keys())
def test_malformed_case_names_field_and_value(change, field, value):
    err = case_error(edit(*change))
    assert field in err.field
    assert field in str(err)
    assert value in str(err)
    assert "expected" in str(err)


def test_duplicate_beam_names():
    err = case_error(BASE + SECOND_BEAM.replace('name = "left"', 'name = "wing"'))
    assert err.field == "beams[1].name"
    assert "'wing'" in str(err) and "beams[0]" in str(err)


def test_stiffness_matrix_not_positive_definite():
    text = BASE + SECOND_BEAM.replace("[0, 0, 0, 100.0, 0, 0]", "[0, 0, 0, 100.0, 500.0, 0]")
    text = text.replace("[0, 0, 0, 0, 200.0, 0]", "[0, 0, 0, 500.0, 200.0, 0]")
    err = case_error(text)
    assert err.field == "beams[1].root_section.stiffness"
    assert "positive definite" in str(err) and "min eigenvalue" in str(err)


def test_stiffness_matrix_not_symmetric():
    text = BASE + SECOND_BEAM.replace("[0, 0, 0, 100.0, 0, 0]", "[0, 0, 0, 100.0, 5.0, 0]")
    err = case_error(text)
    assert err.field == "beams[1].root_section.stiffness"
    assert "symmetric" in str(err)


def test_stiffness_matrix_wrong_size():
    text = BASE + SECOND_BEAM.replace("  [0, 0, 0, 0, 0, 3000.0],\n", "")
    err = case_error(text)
    assert err.field == "beams[1].root_section.stiffness"
    assert "6x6" in str(err)


def test_stiffness_given_twice():
    text = BASE + SECOND_BEAM.replace("mass_per_length = 1.5", "mass_per_length = 1.5\nGJ = 1.0")
    err = case_error(text)
    assert err.field == "beams[1].root_section.GJ"
    assert "either stiffness" in str(err)


def test_mass_given_twice():
    mass = "mass = " + str(np.eye(6).tolist())
    err = case_error(edit("mass_per_length = 1.5\n", mass + "\n"))
    assert err.field == "beams[0].root_section.cg"
    assert "either mass" in str(err)


def test_file_not_utf8(tmp_path):
    path = tmp_path / "latin1.toml"
    path.write_bytes(BASE.replace("a small wing", "une aile l\u00e9g\u00e8re").encode("latin-1"))
    with pytest.raises(CaseError) as info:
        load_case(path)
    assert str(path) in str(info.value) and "UTF-8" in str(info.value)


def test_misspelt_key_is_reported_with_a_suggestion():
    err = case_error(edit("n_elements = 4", "n_elments = 4"))
    assert err.field == "beams[0].n_elments"
    assert "did you mean 'n_elements'" in str(err)


def test_toml_syntax_error_names_file_and_line(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(edit("n_elements = 4", "n_elements = = 4"))
    with pytest.raises(CaseError) as info:
        load_case(path)
    line = BASE.splitlines().index("n_elements = 4") + 1
    assert str(path) in info.value.field
    assert f"line {line}" in info.value.field
    assert "n_elements = = 4" in str(info.value)


def test_file_that_does_not_exist(tmp_path):
    missing = tmp_path / "nope.toml"
    with pytest.raises(CaseError) as info:
        load_case(missing)
    assert info.value.field == "case file"
    assert str(missing) in str(info.value)


def test_directory_is_not_a_case_file(tmp_path):
    with pytest.raises(CaseError, match="directory"):
        load_case(tmp_path)


def test_no_beams():
    err = case_error('name = "empty"\n')
    assert err.field == "beams"


def test_case_error_is_a_value_error():
    with pytest.raises(ValueError):
        loads_case(edit("GJ = 100.0", "GJ = -1.0"))


# ---------------------------------------------------------------------------------------------
# valid case files build the expected Aircraft


def test_round_trip_structure():
    ac = loads_case(BASE)
    s = ac.structure
    assert ac.name == "test-wing" and ac.description == "a small wing"
    assert s.n_nodes == 5 and s.n_elements == 4
    np.testing.assert_allclose(s.node_pos_A[-1], [0.0, 2.0, 0.0])
    np.testing.assert_allclose(s.element_length, 0.5)
    expected_k = sectional_stiffness(1e7, 5e6, 5e6, 100.0, 200.0, 3000.0)
    np.testing.assert_array_equal(s.stiffness, np.broadcast_to(expected_k, (4, 6, 6)))
    expected_m = sectional_mass(1.5, [0.0, 0.01, 0.0], [0.02, 0.001, 0.019])
    np.testing.assert_array_equal(s.mass, np.broadcast_to(expected_m, (4, 6, 6)))
    np.testing.assert_allclose(s.frame_B[0], np.eye(3)[:, [1, 0, 2]] * [1, 1, -1], atol=1e-15)
    assert s.clamped_nodes == (0,)


def test_round_trip_lumped_mass_and_load():
    s = loads_case(BASE).structure
    (lm,) = s.lumped_masses
    assert lm.node == 2 and lm.mass == 4.0
    np.testing.assert_array_equal(lm.offset_A, [0.1, 0.0, 0.0])
    np.testing.assert_array_equal(lm.inertia_A, np.diag([0.1, 0.2, 0.3]))
    (load,) = s.loads
    assert load.node == 4 and not load.follower
    np.testing.assert_array_equal(load.force_A, [0.0, 0.0, 10.0])
    np.testing.assert_array_equal(load.moment_A, [0.0, 0.0, 0.0])


def test_span_fraction_picks_the_nearest_node():
    s = loads_case(edit("node = 2\n", "span_fraction = 0.3\n")).structure
    assert s.lumped_masses[0].node == 1  # 0.3 * 4 = 1.2


def test_round_trip_surface():
    (surf,) = loads_case(BASE).surfaces
    assert surf.name == "wing" and surf.mirror and surf.m_chordwise == 4
    np.testing.assert_array_equal(surf.nodes, [0, 1, 2, 3, 4])
    np.testing.assert_allclose(surf.chord, [0.5, 0.45, 0.4, 0.35, 0.3])
    np.testing.assert_array_equal(surf.elastic_axis, 0.4)
    assert surf.chordwise_spacing == "uniform" and surf.twist is None
    assert surf.control_surfaces == (ControlSurface("aileron", (2, 4), 0.75),)


TIP_SECTION = """
[beams.tip_section]
EA = 1.0e7
GA2 = 5.0e6
GA3 = 5.0e6
GJ = 20.0
EI2 = 40.0
EI3 = 1000.0
mass_per_length = 0.5
"""


def test_tip_section_varies_linearly():
    s = loads_case(BASE + TIP_SECTION).structure  # a [beams.x] table belongs to the last beam
    eta = (np.arange(4) + 0.5) / 4
    np.testing.assert_allclose(s.stiffness[:, 3, 3], 100.0 + (20.0 - 100.0) * eta)
    np.testing.assert_allclose(s.mass[:, 0, 0], 1.5 + (0.5 - 1.5) * eta)


def test_twist_in_degrees():
    s = loads_case(edit("n_elements = 4\n", "n_elements = 4\ntwist_root_deg = 90.0\n")).structure
    # right-handed about e1 = +y: e2 turns from aft (+x) to e3 = e1 x e2 = -z (nose up)
    np.testing.assert_allclose(s.frame_B[0][:, 1], [0.0, 0.0, -1.0], atol=1e-12)


def test_two_beams_share_the_root_node():
    ac = loads_case(BASE + SECOND_BEAM + '\n[[clamped]]\nbeam = "left"\nnode = 0\n')
    s = ac.structure
    assert s.n_nodes == 5 + 2 and s.n_elements == 6
    np.testing.assert_array_equal(s.beam_nodes["left"], [0, 5, 6])
    expected_k = sectional_stiffness(1e7, 5e6, 5e6, 100.0, 200.0, 3000.0)
    np.testing.assert_array_equal(s.stiffness[4], expected_k)
    assert s.clamped_nodes == (0, 0)


def test_load_case_from_file_records_its_source(tmp_path):
    path = tmp_path / "wing.toml"
    path.write_text(BASE)
    ac = load_case(path)
    assert ac.parameters["source"] == str(path)
    assert ac.structure.n_nodes == 5


# ---------------------------------------------------------------------------------------------
# --set overrides


def test_parse_overrides():
    got = parse_overrides(["beams.0.n_elements=40", "name = my-wing", "surfaces.0.mirror=false"])
    assert got == {"beams.0.n_elements": "40", "name": "my-wing", "surfaces.0.mirror": "false"}


@pytest.mark.parametrize("item", ["beams.0.n_elements", "=3", ""])
def test_parse_overrides_rejects_items_without_key_and_value(item):
    with pytest.raises(CaseError) as info:
        parse_overrides([item])
    assert info.value.field == "--set"


def test_parse_value_reads_toml_values():
    assert parse_value("40") == 40 and isinstance(parse_value("40"), int)
    assert parse_value("1.5e3") == 1500.0
    assert parse_value("true") is True
    assert parse_value("[0, 0.5, 0]") == [0, 0.5, 0]
    assert parse_value('"wing"') == "wing"
    assert parse_value("my-wing") == "my-wing"


def test_override_changes_the_mesh():
    s = loads_case(BASE, {"beams.0.n_elements": "8"}).structure
    assert s.n_nodes == 9
    assert s.loads[0].node == 8  # node = -1 is still the tip


def test_override_with_brackets_and_vector_entries():
    s = loads_case(BASE, {"beams[0].tip.1": "4.0", "beams.0.root_section.GJ": "50"}).structure
    np.testing.assert_allclose(s.node_pos_A[-1], [0.0, 4.0, 0.0])
    np.testing.assert_array_equal(s.stiffness[:, 3, 3], 50.0)


def test_override_a_field_left_at_its_default():
    (surf,) = loads_case(BASE, {"surfaces.0.chordwise_spacing": "cosine"}).surfaces
    assert surf.chordwise_spacing == "cosine"


def test_override_values_are_validated():
    err = case_error(BASE, {"beams.0.root_section.GJ": "-1"})
    assert err.field == "beams[0].root_section.GJ" and "-1" in str(err)


def test_override_unknown_key_lists_valid_keys():
    err = case_error(BASE, {"beams.0.n_elemnts": "8"})
    assert err.field == "beams.0.n_elemnts"
    assert "n_elemnts" in str(err)
    assert "valid keys here" in str(err) and "did you mean 'n_elements'" in str(err)


def test_override_unknown_top_level_key():
    err = case_error(BASE, {"sweep_deg": "-15"})
    assert err.field == "sweep_deg" and "beams" in str(err)


def test_override_index_out_of_range():
    err = case_error(BASE, {"beams.3.n_elements": "8"})
    assert err.field == "beams.3.n_elements" and "0..0" in str(err)


def test_override_can_start_a_table_the_file_leaves_out():
    err = case_error(BASE, {"beams.0.tip_section.EA": "1.0e7"})
    assert err.field == "beams[0].tip_section.GA2"  # the rest of the tip section is missing


def test_override_below_a_value():
    err = case_error(BASE, {"name.first": "x"})
    assert err.field == "name.first"


def test_override_does_not_change_the_document():
    doc = parse_toml(BASE)
    out = apply_overrides(doc, {"beams.0.n_elements": 8})
    assert doc["beams"][0]["n_elements"] == 4 and out["beams"][0]["n_elements"] == 8


# ---------------------------------------------------------------------------------------------
# bad input through the Python API


def _beam(n: int = 4, **kw):
    k = kw.pop("stiffness", sectional_stiffness(1e7, 5e6, 5e6, 100.0, 200.0, 3000.0))
    return beam_from_table("wing", (0, 0, 0), (0, 2, 0), n, k, sectional_mass(1.5), **kw)


def test_api_negative_bending_stiffness():
    k = sectional_stiffness(1e7, 5e6, 5e6, 100.0, -200.0, 3000.0)
    with pytest.raises(CaseError) as info:
        build_structure([_beam(stiffness=k)])
    assert info.value.field == "structure.stiffness[0]"
    assert "-200" in str(info.value) and "positive definite" in str(info.value)


def test_api_negative_sectional_mass():
    beam = beam_from_table("w", (0, 0, 0), (0, 1, 0), 2, np.eye(6), sectional_mass(-1.0))
    with pytest.raises(CaseError) as info:
        build_structure([beam])
    assert info.value.field == "structure.mass[0][0][0]" and "-1.0" in str(info.value)


def test_api_structure_with_mismatched_shapes():
    s = build_structure([_beam()])
    with pytest.raises(CaseError) as info:
        Structure(s.node_pos_A, s.elements, s.stiffness[:3], s.mass, s.frame_B)
    assert info.value.field == "structure.stiffness"
    assert "(3, 6, 6)" in str(info.value) and "(4, 6, 6)" in str(info.value)


def test_api_structure_with_element_on_a_missing_node():
    s = build_structure([_beam()])
    elements = s.elements.copy()
    elements[-1, 1] = 7
    with pytest.raises(CaseError) as info:
        Structure(s.node_pos_A, elements, s.stiffness, s.mass, s.frame_B)
    assert info.value.field == "structure.elements[3]" and "7" in str(info.value)


def test_api_structure_with_float_elements():
    s = build_structure([_beam()])
    with pytest.raises(CaseError, match="integer"):
        Structure(s.node_pos_A, s.elements.astype(float), s.stiffness, s.mass, s.frame_B)


def test_api_zero_elements_and_zero_length():
    with pytest.raises(CaseError, match="n_elements"):
        _beam(n=0)
    with pytest.raises(CaseError, match="tip_A"):
        beam_from_table("w", (0, 1, 0), (0, 1, 0), 2, np.eye(6), np.eye(6))


def test_api_e2_hint_along_the_beam():
    with pytest.raises(CaseError) as info:
        element_frames(np.array([[0.0, 0, 0], [0, 1, 0]]), (0.0, 1.0, 0.0))
    assert info.value.field == "e2_hint_A"


def test_api_lumped_mass_on_a_missing_node():
    with pytest.raises(CaseError) as info:
        build_structure([_beam()], lumped_masses=[LumpedMass(node=9, mass=1.0)])
    assert info.value.field == "lumped_masses[0].node" and "9" in str(info.value)


def test_api_duplicate_beam_names():
    with pytest.raises(CaseError, match="unique beam names"):
        build_structure([_beam(), _beam()])


def test_api_surface_checks():
    from flexwing.model import Aircraft

    s = build_structure([_beam()], clamped_nodes=[0])
    good = dict(name="w", nodes=np.arange(5), chord=np.full(5, 0.3), elastic_axis=np.full(5, 0.5))
    Aircraft("ok", s, (LiftingSurface(**good),))
    bad = {
        "chord": dict(chord=np.full(4, 0.3)),
        "twist": dict(twist=np.zeros(3)),
        "chord_dir_A": dict(chord_dir_A=np.tile([2.0, 0.0, 0.0], (5, 1))),
        "control_surfaces[0].stations": dict(control_surfaces=(ControlSurface("f", (3, 5)),)),
    }
    for field, change in bad.items():
        with pytest.raises(CaseError) as info:
            Aircraft("bad", s, (LiftingSurface(**{**good, **change}),))
        assert info.value.field.startswith(f"surfaces[0].{field}")
