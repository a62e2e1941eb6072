"""Biot-Savart kernels: the law itself, the core, and consistency of the influence forms."""

import numpy as np
import pytest

from flexwing.aero.biot_savart import induced_velocity, normalwash_influence, velocity_influence
from flexwing.aero.lattice import check_core_radius, rectangular_wing, ring_segments
from flexwing.aero.system import bound_aic, build_system
from flexwing.errors import CaseError


def test_long_segment_is_an_infinite_line():
    """v = Gamma / (2 pi d) about an infinite line (Biot-Savart), to 1e-6 for L = 1e4 d."""
    a = np.array([[0.0, -1e4, 0.0]])
    b = np.array([[0.0, 1e4, 0.0]])
    p = np.array([[0.0, 0.0, 2.0]])
    v = induced_velocity(p, a, b, np.array([3.0]), 1e-9)
    expected = 3.0 / (2 * np.pi * 2.0)
    # segment along +y, point above it: velocity along +x... right-hand rule: y x z = x
    assert v[0, 0] == pytest.approx(expected, rel=1e-6)
    assert abs(v[0, 1]) < 1e-12 and abs(v[0, 2]) < 1e-12


def test_finite_segment_closed_form():
    """Point on the perpendicular bisector of a segment of half-length h at distance d:
    v = Gamma / (4 pi d) * 2 h / sqrt(h^2 + d^2)."""
    h, d = 0.7, 0.3
    v = induced_velocity(np.array([[d, 0, 0]]), np.array([[0, 0, -h]]), np.array([[0, 0, h]]),
                         np.array([1.0]), 0.0)  # fmt: skip
    assert np.linalg.norm(v) == pytest.approx(2 * h / (4 * np.pi * d * np.hypot(h, d)), rel=1e-12)


def test_core_makes_velocity_linear_inside_and_exact_outside():
    a, b = np.array([[0.0, -1e3, 0.0]]), np.array([[0.0, 1e3, 0.0]])
    rc = 0.1
    d = np.array([0.0, 0.02, 0.05, 0.1, 0.2])
    p = np.stack([np.zeros_like(d), np.zeros_like(d), d], axis=1)
    v = induced_velocity(p, a, b, np.ones(1), rc)[:, 0]
    assert v[0] == 0.0
    assert v[1] / v[2] == pytest.approx(0.02 / 0.05, rel=1e-6)  # solid-body rotation
    assert v[4] == pytest.approx(1 / (2 * np.pi * 0.2), rel=1e-6)  # unaffected outside
    assert np.all(np.isfinite(v))


def test_point_on_segment_gives_no_singularity():
    a, b = np.array([[0.0, 0.0, 0.0]]), np.array([[0.0, 1.0, 0.0]])
    pts = np.array([[0.0, 0.5, 0.0], [0.0, 0.0, 0.0], [0.0, 2.0, 0.0]])
    v = induced_velocity(pts, a, b, np.ones(1), 0.0)
    assert np.all(np.abs(v) < 1e-6)


def test_influence_forms_agree_with_direct_sums(rng):
    grid = rectangular_wing(3.0, 1.0, 3, 5)
    system = build_system([grid])
    A = bound_aic(system, 1e-6)
    gamma = rng.normal(size=system.n_rings)
    s = system.segments_all
    v = induced_velocity(system.colloc_A, s.a, s.b, s.strengths(gamma), 1e-6)
    assert np.allclose(A @ gamma, np.einsum("ri,ri->r", v, system.normal_A), rtol=1e-12, atol=1e-12)
    AU = velocity_influence(system.colloc_A, s.a, s.b, s.ring, s.sign, system.n_rings, 1e-6)
    assert np.allclose(AU @ gamma, v, atol=1e-12)
    assert np.allclose(np.einsum("pir,pi->pr", AU, system.normal_A), A, atol=1e-13)


def test_serial_and_threaded_paths_agree(rng):
    pts = rng.normal(size=(600, 3))
    a, b = rng.normal(size=(500, 3)), rng.normal(size=(500, 3))
    g = rng.normal(size=500)
    from flexwing import threads

    old = threads.SERIAL_BELOW
    try:
        threads.SERIAL_BELOW = 0  # threaded
        big = induced_velocity(pts, a, b, g, 1e-3)
        threads.SERIAL_BELOW = 10**12
        small = induced_velocity(pts, a, b, g, 1e-3)
    finally:
        threads.SERIAL_BELOW = old
    assert np.allclose(big, small, rtol=1e-12, atol=1e-14)


def test_ring_of_unit_strength_matches_four_segments():
    z = rectangular_wing(1.0, 1.0, 1, 1).zeta_A
    seg = ring_segments(z)
    p = np.array([[0.3, 0.1, 0.2]])
    n = np.array([[0.0, 0.0, 1.0]])
    A = normalwash_influence(p, n, seg.a, seg.b, seg.ring, seg.sign, 1, 0.0)
    corners = [z[0, 0], z[0, 1], z[1, 1], z[1, 0], z[0, 0]]
    v = sum(induced_velocity(p, c0[None], c1[None], np.ones(1), 0.0) for c0, c1 in
            zip(corners[:-1], corners[1:], strict=True))  # fmt: skip
    assert A[0, 0] == pytest.approx(v[0, 2], rel=1e-12)
    # the ring turns clockwise seen from +z (LE along +y): it induces downwash inside
    assert induced_velocity(np.array([[0.5, 0.0, 0.0]]) + [[z[0, 0, 0], 0, 0]], seg.a, seg.b,
                            seg.strengths(np.ones(1)), 0.0)[0, 2] < 0  # fmt: skip


def test_negative_core_radius_is_rejected():
    with pytest.raises(CaseError) as err:
        check_core_radius(-1e-3)
    assert err.value.field == "core_radius"


def _lattice_with_wake(aircraft, rng, rows=6):
    """Bound grids of a case and a wake of ``rows`` rings per surface, convected and rolled up
    a little (random heave) so no two segments are parallel by construction."""
    from flexwing.aero.lattice import aircraft_grids
    from flexwing.aero.system import Wake

    grids = aircraft_grids(aircraft)
    wakes = []
    for g in grids:
        te = g.zeta_A[-1]
        zw = te[None] + (np.arange(rows + 1) * 0.3)[:, None, None] * np.array([1.0, 0.0, 0.0])
        zw[1:, :, 2] += 0.02 * rng.normal(size=zw[1:, :, 2].shape)
        wakes.append(Wake(zw, rng.normal(size=(rows, g.shape[1])), g.mirror))
    return grids, wakes


@pytest.mark.parametrize("grid_above", [0, 10**12])  # the vertex-shared path; the list path
@pytest.mark.parametrize("case, n_el", [("ricketts_doggett", 4), ("sfw", 10)])
def test_grid_kernels_equal_segment_kernels_on_case_lattices(case, n_el, grid_above, rng,
                                                             monkeypatch):  # fmt: skip
    """The vertex-shared kernels are the segment-list kernels regrouped: equal to round-off
    (1e-12 of the largest entry: a few ulps amplified by the near-collocation 1/d terms)."""
    from flexwing import cases
    from flexwing.aero import biot_savart
    from flexwing.aero.lattice import with_images
    from flexwing.aero.system import induced_by_all, wake_aic, wake_aic_on_te, wake_segments

    monkeypatch.setattr(biot_savart, "GRID_ABOVE", grid_above)
    build = getattr(cases, case)
    grids, wakes = _lattice_with_wake(build(n_elements=n_el, m_chordwise=3), rng)
    assert any(g.mirror for g in grids) == (case == "ricketts_doggett")  # images; free-free
    system = build_system(grids)
    rc = 1e-6
    s = system.segments_all
    ref = normalwash_influence(
        system.colloc_A, system.normal_A, s.a, s.b, s.ring, s.sign, system.n_rings, rc
    )
    A = bound_aic(system, rc)
    assert np.abs(A - ref).max() <= 1e-12 * np.abs(ref).max()
    parts, off = [], 0
    for w in wakes:
        parts.append(with_images(ring_segments(w.zeta_A, offset=off), w.mirror))
        off += w.gamma.size
    ws = type(s).concat(parts)
    ref_w = normalwash_influence(
        system.colloc_A, system.normal_A, ws.a, ws.b, ws.ring, ws.sign, off, rc
    )
    assert np.abs(wake_aic(system, wakes, rc) - ref_w).max() <= 1e-12 * np.abs(ref_w).max()
    te = np.concatenate([ref_w[:, k * w.gamma.size:(k + 1) * w.gamma.size] for k, w in
                         enumerate(wakes)], axis=1)  # fmt: skip
    ref_te = np.zeros_like(ref)
    for k, w in enumerate(wakes):
        cols = np.broadcast_to(system.te_rings(k), w.gamma.shape).ravel()
        n0 = sum(v.gamma.size for v in wakes[:k])
        np.add.at(ref_te.T, cols, te[:, n0 : n0 + w.gamma.size].T)
    assert np.abs(wake_aic_on_te(system, wakes, rc) - ref_te).max() <= 1e-12 * np.abs(ref).max()
    gamma = rng.normal(size=system.n_rings)
    wseg, wg = wake_segments(wakes)
    pts = np.concatenate([system.colloc_A, 0.5 * (s.a + s.b), rng.normal(size=(20, 3))])
    a, b = np.concatenate([s.a, wseg.a]), np.concatenate([s.b, wseg.b])
    ref_u = induced_velocity(pts, a, b, np.concatenate([s.strengths(gamma), wg]), rc)
    u = induced_by_all(pts, system, gamma, wakes, rc)
    assert np.abs(u - ref_u).max() <= 1e-12 * np.abs(ref_u).max()


@pytest.mark.parametrize("scatter", [False, True])  # rows on consecutive columns; scattered
def test_grid_normalwash_row_runs_and_scattered_columns_equal_segment_list(scatter, rng):
    """The row-by-row normal-wash kernel (each segment's wash once, added to the rings either
    side, contiguous stores where a row's columns run on) is the segment-list kernel regrouped:
    equal to round-off (1e-12 of the largest entry), columns permuted or not, with images."""
    from flexwing.aero.biot_savart import grid_normalwash_influence, ring_grids
    from flexwing.aero.lattice import with_images

    grid = rectangular_wing(3.0, 1.0, 3, 5, mirror=True)
    zw = grid.zeta_A[-1][None] + (np.arange(5) * 0.4)[:, None, None] * np.array([1.0, 0, 0])
    zw[1:, :, 2] += 0.02 * rng.normal(size=zw[1:, :, 2].shape)
    system = build_system([grid])
    cols = [np.arange(15).reshape(3, 5), np.arange(15, 35).reshape(4, 5)]
    if scatter:
        perm = rng.permutation(35)
        cols = [perm[c] for c in cols]
    grids = ring_grids([grid.zeta_A, zw], [True, True], 1e-6, cols)
    assert (grids.row_col < 0).any() == scatter
    A = grid_normalwash_influence(system.colloc_A, system.normal_A, grids, 35)
    s = type(system.segments).concat([
        with_images(ring_segments(z, ring_index=c), True)
        for z, c in zip([grid.zeta_A, zw], cols, strict=True)
    ])  # fmt: skip
    pts, nrm = system.colloc_A, system.normal_A
    ref = normalwash_influence(pts, nrm, s.a, s.b, s.ring, s.sign, 35, 1e-6)
    assert np.abs(A - ref).max() <= 1e-12 * np.abs(ref).max()


def test_grid_kernels_equal_segment_list_in_the_core_on_the_line_far_away_and_collapsed(rng):
    """The grid kernels' classical form (|r1| + |r2|) / (|r1||r2| (|r1||r2| + r1 . r2)) is the
    segment list's r0 . (r1/|r1| - r2/|r2|) / |r1 x r2|^2 rewritten: equal to round-off inside
    the core, on a segment (zero), beside its extension, far away, and on a collapsed tip
    whose zero-length segment induces nothing."""
    from flexwing.aero.biot_savart import (
        grid_induced_velocity,
        grid_normalwash_influence,
        ring_grids,
    )

    zeta = rectangular_wing(2.0, 1.0, 3, 4).zeta_A.copy()
    zeta[1:, :, 2] += 0.05 * rng.normal(size=zeta[1:, :, 2].shape)
    zeta[1, -1] = zeta[0, -1]  # collapsed tip: a zero-length chordwise segment
    rc = 0.05
    s = ring_segments(zeta)
    assert (np.linalg.norm(s.b - s.a, axis=1) == 0.0).sum() == 1
    mid, r0 = 0.5 * (s.a + s.b), s.b - s.a
    side = np.cross(r0, [0.3, -0.2, 1.0])
    side *= 0.3 * rc / np.maximum(np.linalg.norm(side, axis=1), 1e-300)[:, None]
    near = [mid, mid + side, s.b + 0.5 * r0 + 0.1 * side]  # on, in the core, by the extension
    pts = np.concatenate(near + [rng.normal(size=(20, 3))])
    far = 200.0 * rng.normal(size=(20, 3))
    gamma = rng.normal(size=(3, 4))
    grids = ring_grids([zeta], [False], rc)
    g = s.strengths(gamma.ravel())
    for p, tol in ((pts, 1e-12), (far, 1e-9)):  # far: the list's form loses (|r| / |r0|)^2 ulps
        ref = induced_velocity(p, s.a, s.b, g, rc)
        u = grid_induced_velocity(p, grids, [gamma])
        assert np.abs(u - ref).max() <= tol * np.abs(ref).max()
        nrm = rng.normal(size=p.shape)
        ref_a = normalwash_influence(p, nrm, s.a, s.b, s.ring, s.sign, 12, rc)
        A = grid_normalwash_influence(p, nrm, grids, 12)
        assert np.abs(A - ref_a).max() <= tol * np.abs(ref_a).max()
    assert np.abs(grid_induced_velocity(mid[:1], grids, [gamma])).max() > 0  # others still see it


def test_grid_normalwash_stores_first_writers_and_zeroes_columns_no_ring_reaches(rng):
    """Grids that first reach their columns store into them (the row is not zeroed) only when
    they write every column once: with columns no ring reaches, those stay exactly zero, and
    a wake on the trailing-edge columns adds to the bound grid's stores."""
    from flexwing.aero.biot_savart import _first_writers, grid_normalwash_influence, ring_grids
    from flexwing.aero.lattice import with_images

    grid = rectangular_wing(3.0, 1.0, 2, 4, mirror=True)
    zw = grid.zeta_A[-1][None] + (np.arange(4) * 0.4)[:, None, None] * np.array([1.0, 0, 0])
    system = build_system([grid])
    te = np.broadcast_to(np.arange(4, 8), (3, 4))  # wake rows on the trailing-edge rings
    grids = ring_grids([grid.zeta_A, zw], [True, True], 1e-6, [np.arange(8).reshape(2, 4), te])
    assert list(_first_writers(grids, 8)) == [1, 0, 0, 0]  # the grid; its image, wake add
    assert not _first_writers(grids, 10).any()  # columns 8, 9: no ring, so zero the rows
    pts, nrm = system.colloc_A, system.normal_A
    A8, A10 = (grid_normalwash_influence(pts, nrm, grids, k) for k in (8, 10))
    assert np.all(A10[:, 8:] == 0.0)
    assert np.abs(A10[:, :8] - A8).max() <= 1e-14 * np.abs(A8).max()  # summation order only
    s = type(system.segments).concat([
        with_images(ring_segments(z, ring_index=c), True)
        for z, c in zip([grid.zeta_A, zw], [np.arange(8).reshape(2, 4), te], strict=True)
    ])  # fmt: skip
    ref = normalwash_influence(pts, nrm, s.a, s.b, s.ring, s.sign, 8, 1e-6)
    assert np.abs(A8 - ref).max() <= 1e-12 * np.abs(ref).max()


def _classical_reference(points, normals, grids, gk):
    """Today's vertex-shared law in numpy, segment by segment (``_shared_factor``: the classical
    form outside the core, the cored one inside, zero on the line): velocities (P, 3) for
    per-segment weights gk and per-segment normal washes (P, S) for the unit weights."""
    from flexwing.aero.biot_savart import _TINY, FOUR_PI_INV

    v = np.stack([grids.vx, grids.vy, grids.vz], axis=1)
    ia, ib, iseg = [], [], []
    for v0, m, n, s0, _ in grids.layout:
        span = (m + 1) * (n + 1) - 1
        j, c = np.arange(span), np.arange(m * (n + 1))
        ia += [v0 + j, v0 + c]
        ib += [v0 + j + 1, v0 + c + n + 1]
        iseg += [s0 + j, s0 + span + 1 + c]
    ia, ib, iseg = (np.concatenate(x) for x in (ia, ib, iseg))
    r1, r2 = points[:, None, :] - v[ia], points[:, None, :] - v[ib]
    n1, n2 = (np.linalg.norm(r, axis=2) + _TINY for r in (r1, r2))
    c = np.cross(r1, r2)
    c2, nn, t = (c * c).sum(2), n1 * n2, (r1 * r2).sum(2)
    core_den, on_line = grids.core_den[iseg], grids.on_line[iseg]
    outside = c2 >= core_den
    k = (
        (n1 + n2)
        * np.where(outside, 1.0, nn - t)
        / (nn * np.where(outside, nn + t, core_den) + _TINY)
    )
    k = np.where(c2 < on_line, 0.0, k)
    u = np.einsum("ps,psi->pi", gk[iseg] * k, c)
    w = np.zeros((len(points), grids.n_segments))
    w[:, iseg] = FOUR_PI_INV * grids.weight[iseg] * k * np.einsum("psi,pi->ps", c, normals)
    return u, w


def _ring_washes(w, grids, n_cols):
    """Normal-wash matrix of per-segment washes w (P, S): + leading - trailing spanwise, + right
    - left chordwise segment of every ring, into its column."""
    out = np.zeros((len(w), n_cols))
    for _, m, n, s0, q0 in grids.layout:
        sc = s0 + (m + 1) * (n + 1)
        for r in range(m):
            for j in range(n):
                col = grids.ring_col[q0 + r * n + j]
                lead, trail = s0 + r * (n + 1) + j, s0 + (r + 1) * (n + 1) + j
                left = sc + r * (n + 1) + j
                out[:, col] += w[:, lead] - w[:, trail] + w[:, left + 1] - w[:, left]
    return out


@pytest.mark.parametrize("rc", [1e-6, 0.02])
def test_grid_kernels_equal_todays_law_where_points_lie_on_lines_and_in_cores(rc, rng):
    """The sweeps outside the cores plus the flagged segments' cored form equal today's law
    segment for segment (to round-off: 1e-14 of the largest entry) on a flat mirrored wing
    and a straight wake, whose mid-points and wake corners sit on every chordwise line's
    continuation (every sweep of the chordwise stretch flagged), with points in the cores."""
    from flexwing.aero.biot_savart import (
        FOUR_PI_INV,
        _segment_strengths,
        grid_induced_velocity,
        grid_normalwash_influence,
        ring_grids,
    )

    grid = rectangular_wing(3.0, 1.0, 3, 6, mirror=True)
    zw = grid.zeta_A[-1][None] + (np.arange(9) * 0.25)[:, None, None] * np.array([1.0, 0, 0])
    system = build_system([grid])
    s = system.segments_all
    mid = 0.5 * (s.a + s.b)
    side = np.cross(s.b - s.a, [0.3, -0.2, 1.0])
    side *= 0.3 * rc / np.linalg.norm(side, axis=1)[:, None]
    pts = np.concatenate([system.colloc_A, mid, mid + side, zw.reshape(-1, 3),
                          rng.normal(size=(20, 3))])  # fmt: skip
    nrm = rng.normal(size=pts.shape)
    grids = ring_grids([grid.zeta_A, zw], [True, True], rc)
    gam = [rng.normal(size=(3, 6)), rng.normal(size=(8, 6))]
    gk = FOUR_PI_INV * grids.weight * _segment_strengths(grids, gam)
    u_ref, w_ref = _classical_reference(pts, nrm, grids, gk)
    u = grid_induced_velocity(pts, grids, gam)
    assert np.abs(u - u_ref).max() <= 1e-14 * np.abs(u_ref).max()
    A_ref = _ring_washes(w_ref, grids, 18 + 48)
    A = grid_normalwash_influence(pts, nrm, grids, 18 + 48)
    assert np.abs(A - A_ref).max() <= 1e-14 * np.abs(A_ref).max()


def test_normalwash_fills_a_reused_out_buffer_whatever_it_held(rng):
    """``out=``: the caller's buffer (dirty: NaN) is filled and returned, equal to a fresh
    matrix, on the vertex-shared and the segment-list path; a wrong buffer is refused."""
    from flexwing.aero.biot_savart import (
        grid_normalwash_influence,
        lattice_normalwash_influence,
        ring_grids,
    )

    grid = rectangular_wing(3.0, 1.0, 3, 5, mirror=True)
    system = build_system([grid])
    pts, nrm, s = system.colloc_A, system.normal_A, system.segments_all
    grids = ring_grids([grid.zeta_A], [True], 1e-6)
    for n_cols in (15, 17):  # every column written by a store; two columns no ring reaches
        buf = np.full((15, n_cols), np.nan)
        A = grid_normalwash_influence(pts, nrm, grids, n_cols, out=buf)
        assert A is buf
        assert np.array_equal(A, grid_normalwash_influence(pts, nrm, grids, n_cols))
        buf[:] = np.nan
        A = normalwash_influence(pts, nrm, s.a, s.b, s.ring, s.sign, n_cols, 1e-6, out=buf)
        assert A is buf
        assert np.array_equal(
            A, normalwash_influence(pts, nrm, s.a, s.b, s.ring, s.sign, n_cols, 1e-6)
        )
    buf = np.full((15, 15), np.nan)
    A = lattice_normalwash_influence(pts, nrm, [grid.zeta_A], [True], 15, 1e-6, out=buf)
    assert A is buf and np.array_equal(A, bound_aic(system, 1e-6))
    for bad in (np.empty((15, 14)), np.empty((15, 15), np.float32), np.empty((15, 30))[:, ::2]):
        with pytest.raises(ValueError, match="out: got"):
            grid_normalwash_influence(pts, nrm, grids, 15, out=bad)
