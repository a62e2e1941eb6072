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


def _shape_change(ref, grids, limit=None) -> float:
    """The relative change of the bound AIC's geometry from ``ref`` to ``grids``."""
    return unsteady._ShapeRef(tuple(ref)).change(grids, limit)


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
    assert _shape_change(grids, _rigidly(grids, 1e-3, [1e-2, -2e-2, 5e-3])) < 1e-12


def test_relative_motion_of_two_surfaces_is_a_shape_change():
    """The tail lifted alone by h: their corners' relative motion over their distance (the
    closest pair 2 m apart: h / 2, to the rigid fit's share of it)."""
    wing, tail = _two_wings()
    h = 1e-6
    lifted = (wing, moved(tail, tail.zeta_A + [0.0, 0.0, h], tail.zeta_dot_A))
    change = _shape_change((wing, tail), lifted)
    assert 0.2 * h / 2.0 < change < 4.0 * h / 2.0
    assert _shape_change((wing, tail), lifted, limit=0.0) > 0.0  # a cheap early out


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
    assert _shape_change((g,), (pitched,)) < 1e-12
    roll = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    rolled = moved(g, g.zeta_A @ roll.T, g.zeta_dot_A)
    assert _shape_change((g,), (rolled,)) > 1e-5


@pytest.mark.parametrize("block", [3, 256])  # many blocks, one block a surface
def test_between_surface_strain_by_blocks_is_the_whole_matrix_one(block, monkeypatch):
    """The corners' relative motion over their distance, by blocks of GAP_BLOCK corners: the
    max over every pair of the (P, Q) formula (the same elementwise arithmetic)."""
    monkeypatch.setattr(unsteady, "GAP_BLOCK", block)
    wing, tail = _two_wings()
    rng = np.random.default_rng(3)
    d_w, d_t = (1e-6 * rng.standard_normal((g.zeta_A[..., 0].size, 3)) for g in (wing, tail))
    x_w, x_t = (g.zeta_A.reshape(-1, 3) for g in (wing, tail))
    gap2 = np.sum((x_w[:, None] - x_t[None]) ** 2, axis=-1)
    d2 = np.sum((d_w[:, None] - d_t[None]) ** 2, axis=-1)
    whole = np.sqrt((d2 / np.maximum(gap2, 0.25**2)).max())
    blocks = unsteady._gap_strain((x_w, x_t), (d_w, d_t), 0.25)
    assert blocks == pytest.approx(whole, rel=1e-12)  # |a|^2 + |b|^2 - 2 a.b: round-off 1e-16
    assert unsteady._gap_strain((x_w, x_t), (d_w, d_t), 0.25, limit=0.0) > 0.0  # early out
    kept = [unsteady._inv_gap2(x_w[b], x_t, 0.25) for b in unsteady._blocks(x_w)]
    assert unsteady._gap_strain((x_w, x_t), (d_w, d_t), 0.25, kept=kept) == blocks


def test_shape_change_with_the_gaps_kept_is_the_one_computed_each_pass(monkeypatch):
    """Small lattices keep 1 / their corner distances^2 (GAP_KEPT); the same strain bit for bit
    as computing them each pass."""
    grids = _two_wings()
    rng = np.random.default_rng(5)
    new = tuple(moved(g, g.zeta_A + 1e-6 * rng.standard_normal(g.zeta_A.shape), g.zeta_dot_A)
                for g in grids)  # fmt: skip
    kept = unsteady._ShapeRef(grids)
    assert kept.inv_gap2
    monkeypatch.setattr(unsteady, "GAP_KEPT", 0)
    each_pass = unsteady._ShapeRef(grids)
    assert not each_pass.inv_gap2
    assert kept.change(new) == each_pass.change(new) > 0.0


def test_shape_check_of_two_large_surfaces_keeps_no_corners_by_corners_matrix():
    """Review finding: two 2,700-corner surfaces kept a 2,700 x 2,700 matrix (57 MB) a
    factorisation and made ~170 MB of temporaries a pass, uncounted by check_memory; by
    blocks the check's peak is a few (GAP_BLOCK, 2,700) blocks (~6 MB each)."""
    import tracemalloc

    wing = replace(rectangular_wing(40.0, 1.0, 8, 299), name="wing")
    tail = rectangular_wing(40.0, 1.0, 8, 299)
    tail = replace(moved(tail, tail.zeta_A + [3.0, 0.0, 0.3], tail.zeta_dot_A), name="tail")
    lifted = (wing, moved(tail, tail.zeta_A + [0.0, 0.0, 1e-6], tail.zeta_dot_A))
    tracemalloc.start()
    try:
        change = _shape_change((wing, tail), lifted)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert change > 0.0
    assert peak < 30e6  # the full matrix alone is 58 MB
