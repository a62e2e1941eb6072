"""Rigid-body content of the elastic modes in flight-dynamics axes (issue 7, item 3; Figure 6)."""

import numpy as np
import pytest

from flexwing.analysis.modes import (
    body_axes_motion,
    name_modes,
    rigid_body_content,
    rigid_body_content_dicts,
)
from flexwing.cases import sfw
from flexwing.errors import CaseError
from flexwing.structure.assembly import reference_state
from flexwing.structure.mass import mass_properties
from flexwing.structure.modal import modal_analysis, rigid_body_modes

LATERAL, LONGITUDINAL = [1, 3, 5], [0, 2, 4]  # (y, roll, yaw), (x, z, pitch)


@pytest.fixture(scope="module")
def coarse():
    ac = sfw(n_elements=10, m_chordwise=4)
    r = modal_analysis(ac.structure, n_modes=8)
    return ac, r, name_modes(ac.structure, r)[r.n_rigid :], rigid_body_content(ac.structure, r)


def test_symmetric_modes_carry_no_lateral_motion_and_vice_versa(coarse):
    """Zero to the round-off of the eigenvectors, which are (anti)symmetric to ~3e-7 of their
    peak (|P phi -+ phi| / |phi|, dense LAPACK on the projected problem)."""
    _, _, names, c = coarse
    sym = np.array([n.startswith(tuple(f"{k}s" for k in range(1, 10))) for n in names])
    assert sym.any() and (~sym).any()
    big = np.abs(c).max()
    assert np.abs(c[np.ix_(sym, LATERAL)]).max() < 1e-6 * big
    assert np.abs(c[np.ix_(~sym, LONGITUDINAL)]).max() < 1e-6 * big


def test_first_bending_heaves_and_pitches_the_body(coarse):
    """The 1sfb mode moves the body axes (the paper: low modes carry rigid-body motion)."""
    _, _, names, c = coarse
    assert names[0] == "1sfb"
    assert abs(c[0, 2]) > 0.05 and abs(c[0, 4]) > 0.05


def test_rigid_motion_plus_elastic_part_is_recovered(coarse):
    """phi = Phi_r q + phi_e with phi_e = 0 at the reference node gives back q (frame A, CoG)."""
    ac, r, _, _ = coarse
    s = ac.structure
    state = reference_state(s)
    cg = mass_properties(s, state).cg_A
    rng = np.random.default_rng(7)
    q = rng.normal(size=6)  # translation of the CoG and rotation, frame A
    Phi = rigid_body_modes(s, state)  # rotations about the origin of A
    rigid = Phi @ np.concatenate([q[:3] - np.cross(q[3:], cg), q[3:]])
    elastic = rng.normal(size=s.n_dof)
    elastic[:6] = 0.0  # node 0, the reference, does not move relative to the body axes
    got = body_axes_motion(s, (rigid + elastic)[:, None], state, reference_node=0)[0]
    np.testing.assert_allclose(got, q, atol=1e-12)


def test_content_is_in_flight_dynamics_axes():
    """A shape that is a pure rotation about +z of A (yaw left) reads yaw = -1 in FD axes."""
    ac = sfw(n_elements=10, m_chordwise=4)
    s = ac.structure
    state = reference_state(s)
    Phi = rigid_body_modes(s, state)
    got = body_axes_motion(s, Phi[:, [5, 0]], state)  # rotation about z_A, translation x_A
    from flexwing.structure.mass import C_FD_A

    fd = got @ np.kron(np.eye(2), C_FD_A).T
    assert fd[0, 5] == pytest.approx(-1.0) and fd[1, 0] == pytest.approx(-1.0)


def test_dicts_and_bad_reference_node(coarse):
    ac, r, _, c = coarse
    d = rigid_body_content_dicts(c)
    assert len(d) == len(c) and set(d[0]) == {"x", "y", "z", "roll", "pitch", "yaw"}
    with pytest.raises(CaseError, match="reference_node"):
        rigid_body_content(ac.structure, r, reference_node=10_000)
