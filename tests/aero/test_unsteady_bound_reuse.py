"""The bound AIC's LU is reused within the passes from one state while the lattice's shape
barely changes (aero.unsteady.BOUND_RTOL): its shape measured relative to the lattice's rigid
motion, so two surfaces moving together keep their factorisation."""

from dataclasses import replace

import numpy as np
import pytest
import scipy.linalg

from flexwing.aero import rectangular_wing, unsteady
from flexwing.aero.gust import free_stream
from flexwing.aero.lattice import moved
from flexwing.aero.unsteady import UVLM

ALPHA = np.radians(3.0)


def _two_wings():
    """A wing and a tailplane behind it (two surfaces, no mirror image)."""
    wing = replace(rectangular_wing(4.0, 1.0, 4, 8), name="wing")
    tail = rectangular_wing(1.5, 0.5, 3, 4)
    tail = replace(moved(tail, tail.zeta_A + [3.0, 0.0, 0.3], tail.zeta_dot_A), name="tail")
    return wing, tail


def _rigidly(grids, angle: float, shift):
    """The lattice rotated by ``angle`` about the axis (1, 2, 3) and shifted (no velocity)."""
    axis = np.array([1.0, 2.0, 3.0]) / np.sqrt(14.0)
    k = np.cross(np.eye(3), axis)  # [axis]_x
    rot = np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * k @ k
    return tuple(moved(g, g.zeta_A @ rot.T + shift, g.zeta_dot_A) for g in grids)


def test_a_rigid_motion_of_two_surfaces_is_no_shape_change():
    """Rotated and shifted together: zero to round-off (the code before counted the rotation
    as strain and each surface's motion over the shortest side: 1e-3 and 2e-2 / side here)."""
    grids = _two_wings()
    assert unsteady._shape_change(grids, _rigidly(grids, 1e-3, [1e-2, -2e-2, 5e-3])) < 1e-12


def test_relative_motion_of_two_surfaces_is_a_shape_change():
    """The tail lifted alone by h: their corners' relative motion over their distance (the
    closest pair 2 m apart: h / 2, to the rigid fit's share of it)."""
    wing, tail = _two_wings()
    h = 1e-6
    lifted = (wing, moved(tail, tail.zeta_A + [0.0, 0.0, h], tail.zeta_dot_A))
    change = unsteady._shape_change((wing, tail), lifted)
    assert 0.2 * h / 2.0 < change < 4.0 * h / 2.0
    assert unsteady._shape_change((wing, tail), lifted, limit=0.0) > 0.0  # a cheap early out


def test_a_rigidly_moving_lattice_keeps_its_factorisation(monkeypatch):
    """Two passes from one state, the second on the lattice rotated and shifted rigidly by
    1e-7: one LU; the lattice stretched by 1e-5 instead: a second LU (above BOUND_RTOL)."""
    calls = []
    real = scipy.linalg.lu_factor
    monkeypatch.setattr(unsteady.scipy.linalg, "lu_factor",
                        lambda *a, **k: calls.append(1) or real(*a, **k))  # fmt: skip
    grids = _two_wings()
    uv = UVLM(grids, free_stream(10.0, ALPHA))
    st = uv.initial_state("steady")
    uv.step(st)
    assert len(calls) == 1
    uv.step(st, _rigidly(grids, 1e-7, [1e-7, 0.0, -1e-7]))
    assert len(calls) == 1
    stretched = tuple(moved(g, g.zeta_A * [1.0 + 1e-5, 1.0, 1.0], g.zeta_dot_A) for g in grids)
    uv.step(st, stretched)
    assert len(calls) == 2


@pytest.mark.parametrize("shift_z", [0.0, 1e-4])
def test_mirrored_surface_rotating_about_y_is_no_shape_change(shift_z):
    """A half wing with its image: a pitch about y and a shift in x-z keep the mirror plane
    (zero); a roll about x moves the image (positive)."""
    g = rectangular_wing(4.0, 1.0, 4, 6, mirror=True)
    c, s = np.cos(1e-4), np.sin(1e-4)
    pitch = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    pitched = moved(g, g.zeta_A @ pitch.T + [1e-3, 0.0, shift_z], g.zeta_dot_A)
    assert unsteady._shape_change((g,), (pitched,)) < 1e-12
    roll = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    rolled = moved(g, g.zeta_A @ roll.T, g.zeta_dot_A)
    assert unsteady._shape_change((g,), (rolled,)) > 1e-5
