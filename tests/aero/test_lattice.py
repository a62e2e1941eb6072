"""Lattice generation on the beam: geometry, kinematics, control surfaces and bad input."""

import numpy as np
import pytest

from flexwing.aero.gust import free_stream
from flexwing.aero.lattice import (
    collocation_points,
    rectangular_wing,
    ring_geometry,
    surface_grid,
)
from flexwing.aero.unsteady import UVLM
from flexwing.errors import CaseError
from flexwing.model.parts import ControlSurface, LiftingSurface


def straight_beam(n_nodes=5, span=4.0):
    y = np.linspace(0.0, span, n_nodes)
    return np.stack([np.zeros_like(y), y, np.zeros_like(y)], axis=1)


def surface(n_nodes=5, **kw):
    args = dict(
        name="wing",
        nodes=np.arange(n_nodes),
        chord=np.full(n_nodes, 1.0),
        elastic_axis=np.full(n_nodes, 0.25),
        m_chordwise=4,
    )
    args.update(kw)
    return LiftingSurface(**args)


def rot_y(theta):
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def test_beam_lattice_equals_rigid_rectangular_wing():
    p0 = straight_beam()
    g = surface_grid(surface(n_span_per_element=2), p0)
    ref = rectangular_wing(8.0, 1.0, 4, 8, mirror=True)
    # beam at x = 0 on the quarter chord: leading edge at x = -c/4
    assert g.zeta_A.shape == (5, 9, 3)
    assert np.allclose(g.zeta_A - [-0.25, 0, 0], ref.zeta_A)
    assert g.area == pytest.approx(4.0)
    assert np.allclose(ring_geometry(g.zeta_A)[1], [0, 0, 1])


def test_collocation_on_three_quarter_panel_chord():
    g = rectangular_wing(2.0, 1.0, 4, 1)
    x = collocation_points(g.zeta_A)[:, 0, 0]
    assert np.allclose(x, (np.arange(4) + 0.75) / 4)


def test_section_rotates_and_moves_with_its_node():
    p0 = straight_beam()
    theta, omega = np.radians(5.0), np.array([0.0, 0.3, 0.0])
    R = np.broadcast_to(rot_y(theta), (5, 3, 3))
    pos = p0 + [0.0, 0.0, 0.1]
    vel = np.tile([0.0, 0.0, 2.0], (5, 1))
    om = np.tile(omega, (5, 1))
    g = surface_grid(surface(), p0, pos, R, vel, om)
    r = g.zeta_A - pos[0]
    r[..., 1] = 0.0
    # nose-up rotation about +y: the trailing edge goes down
    assert g.zeta_A[-1, 0, 2] < 0.1 < g.zeta_A[0, 0, 2]
    assert np.allclose(g.zeta_dot_A, vel[0] + np.cross(omega, r), atol=1e-14)


def test_twist_and_port_wing_pitch_nose_up():
    p0 = straight_beam()
    g = surface_grid(surface(twist=np.full(5, 0.1)), p0)
    port = surface_grid(surface(twist=np.full(5, 0.1)), p0 * [1, -1, 1])
    for grid in (g, port):
        assert grid.zeta_A[-1, 2, 2] < 0 < grid.zeta_A[0, 2, 2]


def test_control_surface_deflection_moves_flap_down():
    p0 = straight_beam()
    s = surface(control_surfaces=(ControlSurface("aileron", (2, 4), 0.75),), m_chordwise=8)
    g = surface_grid(s, p0, deflections={"aileron": np.radians(10.0)})
    assert np.allclose(g.zeta_A[:, :2, 2], 0.0)  # stations 0, 1 untouched
    assert g.zeta_A[-1, 3, 2] == pytest.approx(-np.sin(np.radians(10)) * (1 + 1 / 32 - 0.75))
    assert np.allclose(g.zeta_A[:6, 3, 2], 0.0)  # ring corners ahead of the hinge (xi < 0.75)


def test_cosine_spacing_clusters_at_edges():
    p0 = straight_beam()
    g = surface_grid(surface(chordwise_spacing="cosine", m_chordwise=8), p0)
    dx = np.diff(g.zeta_A[:, 0, 0])
    assert dx[0] < dx[3] and dx[-1] < dx[3]


@pytest.mark.parametrize(
    "kw, field",
    [
        (dict(m_chordwise=0), "m_chordwise"),
        (dict(chord=np.array([1.0, 1.0, 0.0, 1.0, 1.0])), "chord"),
        (dict(nodes=np.array([], dtype=int)), "nodes"),
        (dict(n_span_per_element=0), "n_span_per_element"),
    ],
)
def test_bad_surfaces_raise_case_error(kw, field):
    with pytest.raises(CaseError) as err:
        surface_grid(surface(**kw), straight_beam())
    assert field in err.value.field


@pytest.mark.parametrize("kw", [dict(m=0, n=4), dict(m=4, n=0)])
def test_zero_panels_rigid_wing(kw):
    with pytest.raises(CaseError):
        rectangular_wing(4.0, 1.0, **kw)


def test_zero_chord_rigid_wing():
    with pytest.raises(CaseError) as err:
        rectangular_wing(4.0, 0.0, 4, 4)
    assert err.value.field == "chord"


@pytest.mark.parametrize("dt", [0.0, -0.1, 1e-9, float("nan")])
def test_degenerate_time_step(dt):
    g = rectangular_wing(4.0, 1.0, 4, 4)
    with pytest.raises(CaseError) as err:
        UVLM(g, free_stream(10.0), dt=dt)
    assert err.value.field == "dt"


def test_degenerate_wake_without_flow():
    g = rectangular_wing(4.0, 1.0, 4, 4)
    with pytest.raises(CaseError):
        UVLM(g, free_stream(0.0))


def test_flap_rotation_equals_rodrigues_station_by_station():
    """The flap of every station at once (vectorised) equals Rodrigues' rotation of each
    station's aft corners about its own beam axis through the hinge (the per-station loop it
    replaced), on a swept, twisted, tapered wing (to 1e-12 m: round-off of metre-sized offsets)."""
    from flexwing.aero.lattice import chordwise_fractions, cross, ring_fractions, section_offsets

    y = np.linspace(0.0, 4.0, 6)
    p0 = np.stack([0.3 * y, y, 0.05 * y**2], axis=1)
    s = surface(6, chord=np.linspace(1.2, 0.6, 6), twist=np.radians(np.linspace(3, -2, 6)),
                control_surfaces=(ControlSurface("flap", (1, 4), 0.7),), m_chordwise=6)  # fmt: skip
    delta = np.radians(12.0)
    plain, flapped = section_offsets(s, p0), section_offsets(s, p0, {"flap": delta})
    xi = ring_fractions(chordwise_fractions(6, s.chordwise_spacing))
    aft = xi > 0.7
    for st in range(6):
        if not 1 <= st <= 4:
            assert np.array_equal(flapped[st], plain[st])
            continue
        chord_vec = (plain[st, -1] - plain[st, 0]) / (xi[-1] - xi[0])
        hinge = plain[st, 0] + (0.7 - xi[0]) * chord_vec
        t = np.gradient(p0, axis=0)[st]
        t /= np.linalg.norm(t)
        k = t if cross(chord_vec, t)[2] >= 0 else -t
        v = plain[st, aft] - hinge
        c, sn = np.cos(delta), np.sin(delta)
        rot = v * c + cross(k, v) * sn + np.outer(v @ k, k) * (1 - c)
        assert np.allclose(flapped[st, aft], hinge + rot, rtol=0, atol=1e-12)
        assert np.array_equal(flapped[st, ~aft], plain[st, ~aft])
    assert np.allclose(cross([1.0, 2, 3], [[4.0, 5, 6]]), np.cross([1.0, 2, 3], [[4.0, 5, 6]]))
