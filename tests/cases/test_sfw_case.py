"""The built-in SFW case: its parameters, the readings of the paper it offers, bad input."""

import numpy as np
import pytest

from flexwing.cases import sfw
from flexwing.errors import CaseError


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"mass_span_fraction": 1.2}, "mass_span_fraction"),
        ({"n_elements": 15}, "n_elements"),  # no node at 10 % span
        ({"section_inertia_ratio": -1.0}, "section_inertia_ratio"),
        ({"section_inertia_ratio": "big"}, "section_inertia_ratio"),
        ({"section_inertia_ratio": float("inf")}, "section_inertia_ratio"),
        ({"section_cg_axis": "chord"}, "section_cg_axis"),
        ({"lumped_offset_axis": "x"}, "lumped_offset_axis"),
        ({"lumped_inertia_axis": "roll"}, "lumped_inertia_axis"),
    ],
)
def test_bad_parameters_name_the_field(kwargs, field):
    with pytest.raises(CaseError, match=field):
        sfw(**kwargs)


def _section_mass(a, element=5):
    """The 6x6 sectional mass of an element of the right wing (about its reference line, B)."""
    return a.structure.mass[a.structure.beam_elements["right_wing"][element]]


def test_section_inertia_ratio_sets_j2_and_j3_about_the_section_cg():
    """J = diag(I1, a I1, a I1) about the section centre of mass (a = 0.5 by default): the
    reference-line inertia is that plus the parallel-axis terms of the offset along e2."""
    a = sfw(n_elements=10, section_cg_axis="section")
    M = _section_mass(a)
    m, xi = M[0, 0], M[3, 2] / M[0, 0]  # m xi^ block: [3, 2] = m xi_2
    eta = 0.55  # element 5 of 10
    I1 = 0.5 + (0.1 - 0.5) * eta
    J = M[3:, 3:] + m * np.diag([-(xi**2), 0.0, -(xi**2)])
    np.testing.assert_allclose(np.diag(J), [I1, 0.5 * I1, 0.5 * I1], rtol=1e-12)


def test_streamwise_readings_move_the_offsets_off_e2():
    """'streamwise' puts the section cg along x of A (with a component along the swept beam) and
    the lumped masses 0.1 m aft along x; 'section' keeps them in the section plane along e2."""
    s = sfw(n_elements=10, section_cg_axis="streamwise", lumped_offset_axis="streamwise")
    e = sfw(n_elements=10, section_cg_axis="section", lumped_offset_axis="section")
    xi_s = np.array([_section_mass(s)[5, 1], _section_mass(s)[3, 2]]) / _section_mass(s)[0, 0]
    assert abs(xi_s[0]) > 0.1 * abs(xi_s[1])  # an e1 component: the cg is not in the section
    assert abs(_section_mass(e)[5, 1]) < 1e-12
    np.testing.assert_allclose(s.structure.lumped_masses[0].offset_A, [0.1, 0.0, 0.0])
    off = e.structure.lumped_masses[0].offset_A
    assert np.isclose(np.linalg.norm(off), 0.1) and 0.0 < off[0] < 0.1 and abs(off[1]) > 0.01


def test_lumped_inertia_about_the_pitch_axis_or_the_beam_axis():
    pitch = sfw(n_elements=10).structure.lumped_masses[0].inertia_A
    beam = sfw(n_elements=10, lumped_inertia_axis="beam").structure.lumped_masses[0].inertia_A
    np.testing.assert_allclose(pitch, np.diag([0.0, 5.0, 0.0]))
    assert np.isclose(np.trace(beam), 5.0) and beam[0, 0] > 0.5  # sin^2(21.4 deg) x 5 = 0.67
