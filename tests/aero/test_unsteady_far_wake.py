"""UVLM step: the wake behind its first row is convected once per state and its induced
velocity beyond FAR_WAKE_NEAR_CHORDS reused by the sub-iterations of a coupled step while its
Biot-Savart bound stays below FAR_WAKE_RTOL of the wind (aero.unsteady)."""

from dataclasses import replace

import numpy as np
import scipy.linalg

from flexwing.aero import rectangular_wing
from flexwing.aero.biot_savart import induced_velocity
from flexwing.aero.forces import joukowski_loads
from flexwing.aero.gust import free_stream, one_minus_cosine_gust
from flexwing.aero.system import bound_aic, build_system, induced_by_all
from flexwing.aero.unsteady import UVLM, UVLMOptions, gamma_rate

ALPHA = np.radians(4.0)


def _started():
    """A wing a few steps into a gust (a wake with distinct rows, 24 of them: 12 near, 12
    distant), and its stepper."""
    g = rectangular_wing(4.0, 1.0, 4, 6)
    flow = one_minus_cosine_gust(12.0 * np.array([np.cos(ALPHA), 0, np.sin(ALPHA)]), 2.0, 0.5,
                                 (0.0, 0.0, 1.0), 0.0)  # fmt: skip
    uv = UVLM(g, flow, options=UVLMOptions(wake_length_chords=6.0))
    st = uv.initial_state("steady")
    for _ in range(4):
        st, _ = uv.step(st)
    return uv, st, g


def _bent(g, dz: float):
    """The wing with its corners moved up by dz times the span station squared."""
    y = g.zeta_A[..., 1]
    z = g.zeta_A.copy()
    z[..., 2] += dz * y**2
    return replace(g, zeta_A=z)


def test_step_is_the_full_wake_formulation_of_eq_3():
    """Near row + reused far wake is Eq. (3) and the Joukowski loads with the whole wake (one
    induced-velocity sum split in two: round-off apart)."""
    uv, st, g = _started()
    grids = [_bent(g, 1e-3)]
    new, loads = uv.step(st, grids)
    system = build_system(grids)
    A = bound_aic(system, uv.options.core_radius)
    v = uv.flow(system.colloc_A, new.t) - system.colloc_vel_A
    v += induced_by_all(system.colloc_A, system, st.gamma, new.wakes, uv.options.core_radius, False)
    gamma = scipy.linalg.solve(A, -np.einsum("ri,ri->r", v, system.normal_A))
    np.testing.assert_allclose(new.gamma, gamma, rtol=1e-11, atol=1e-13 * np.abs(gamma).max())
    ref = joukowski_loads(system, gamma, new.wakes, uv.flow, new.t, uv.options.rho,
                          uv.options.core_radius, gamma_rate(gamma, st, uv.dt, 2))  # fmt: skip
    np.testing.assert_allclose(loads.force_A, ref.force_A, atol=1e-10 * np.abs(ref.force_A).max())
    np.testing.assert_allclose(loads.node_forces_A[0], ref.node_forces_A[0],
                               atol=1e-10 * np.abs(ref.node_forces_A[0]).max())  # fmt: skip


def test_sub_iterations_reuse_the_far_wake_only_where_it_cannot_matter():
    """Stepping again from the same state: the same lattice gives the same numbers bit for
    bit; a lattice moved 4e-13 m (distant wake reused) agrees with a fresh stepper to 1e-8 of
    the loads; one moved 4e-4 m (its bound 1e-5 m/s above FAR_WAKE_RTOL of the 12 m/s wind:
    recomputed) agrees to round-off."""
    uv, st, g = _started()
    first = uv.step(st, [_bent(g, 1e-3)])[1]
    again = uv.step(st, [_bent(g, 1e-3)])[1]
    np.testing.assert_array_equal(again.node_forces_A[0], first.node_forces_A[0])
    for dz, rtol, reuse in ((1e-3 + 1e-13, 1e-8, True), (1e-3 + 1e-4, 1e-12, False)):
        v_before = uv._far.v
        reused = uv.step(st, [_bent(g, dz)])[1]
        assert (uv._far.v is v_before) == reuse
        fresh_uv = UVLM(uv.grids0, uv.flow, dt=uv.dt, options=uv.options)
        fresh = fresh_uv.step(st, [_bent(g, dz)])[1]
        scale = np.abs(fresh.node_forces_A[0]).max()
        np.testing.assert_allclose(reused.node_forces_A[0], fresh.node_forces_A[0],
                                   atol=rtol * scale)  # fmt: skip


def _distant_fresh(uv, st, grids):
    """The points of a step on ``grids`` and the distant rows' velocity there (but for their
    front segments), evaluated afresh."""
    system = build_system(grids)
    points = np.concatenate([system.colloc_A, 0.5 * (system.segments.a + system.segments.b)])
    far, core = uv._far, uv.options.core_radius
    v = induced_by_all(points, system, st.gamma, far.rows(far.split, None), core, False)
    return points, v - induced_velocity(points, *far.front_segments(far.split), core)


def test_reused_distant_velocity_is_within_its_bound():
    """A lattice moved 4e-5 m (the bound 1.1e-6 m/s, under FAR_WAKE_RTOL of the wind, 1.2e-6):
    the distant rows' velocity is reused, and differs from a fresh one by less than the bound
    (by about a tenth of it here); the bound is no looser than 20 times the true change."""
    uv, st, g = _started()
    uv.step(st, [_bent(g, 1e-3)])
    far = uv._far
    assert far.split == 13 and all(len(w.gamma) > far.split for w in far.wakes)
    v_before = far.v
    grids = [_bent(g, 1e-3 + 1e-5)]
    uv.step(st, grids)
    assert uv._far.v is v_before
    points, fresh = _distant_fresh(uv, st, grids)
    moved = float(np.linalg.norm(points - far.points, axis=1).max())
    change = float(np.linalg.norm(fresh - v_before, axis=1).max())
    bound = moved * far.gradient(moved)
    assert 0.0 < change <= bound <= 20.0 * change


def test_a_large_motion_recomputes_the_distant_velocity():
    """A lattice moved 4e-3 m: the bound fails, the distant velocity is evaluated at the new
    points (equal to a fresh evaluation to round-off)."""
    uv, st, g = _started()
    uv.step(st, [_bent(g, 1e-3)])
    v_before = uv._far.v
    grids = [_bent(g, 2e-3)]
    uv.step(st, grids)
    assert uv._far.v is not v_before
    points, fresh = _distant_fresh(uv, st, grids)
    np.testing.assert_array_equal(uv._far.points, points)
    np.testing.assert_allclose(uv._far.v, fresh, rtol=0, atol=1e-14 * np.abs(fresh).max())


def test_a_one_row_wake_has_no_far_part():
    """A wake of one row (the shortest): the step still runs, the far wake empty."""
    g = rectangular_wing(4.0, 1.0, 2, 3)
    uv = UVLM(g, free_stream(12.0, ALPHA), options=UVLMOptions(wake_length_chords=0.4))
    assert uv.n_wake == [1]
    st = uv.initial_state("steady")
    st1, ld = uv.step(st)
    st2, ld2 = uv.step(st)
    assert np.isfinite(ld.force_A).all()
    np.testing.assert_array_equal(ld2.force_A, ld.force_A)


def test_mid_point_bound_velocity_is_the_direct_sum_on_every_pass(monkeypatch):
    """The bound rings' velocity at the segment mid-points is summed on each pass's own lattice
    (a pass after the factor's, on a lattice moved since), by the grid kernel as by the segment
    list: the direct sum of joukowski_loads to round-off (one sum, two orders)."""
    from flexwing.aero import unsteady

    uv, st, g = _started()
    uv.step(st, [_bent(g, 1e-3)])  # the factor's lattice
    system = build_system([_bent(g, 1e-3 + 1e-9)])  # a later pass's: the factor reused
    mid = 0.5 * (system.segments.a + system.segments.b)
    ref = induced_by_all(mid, system, st.gamma, [], uv.options.core_radius)
    for above in (0, 10**12):  # the grid kernel, the segment list
        monkeypatch.setattr(unsteady, "MID_GRID_ABOVE", above)
        got = uv._bound_at_mid(system, mid, st.gamma)
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12 * np.abs(ref).max())


def test_a_tiny_motion_reuses_both_tiers_a_larger_one_the_distant_only():
    """Points moved 4e-13 m: the middle tier (rows within FAR_WAKE_NEAR_CHORDS) and the distant
    rows are both reused (the clamped sub-iterations' case); moved 4e-5 m: the sum of the bounds
    fails, the middle tier (the larger bound) is evaluated anew and the distant one kept."""
    uv, st, g = _started()
    uv.step(st, [_bent(g, 1e-3)])
    mid, distant = uv._far.cache["mid"][1], uv._far.cache["distant"][1]
    uv.step(st, [_bent(g, 1e-3 + 1e-13)])
    assert uv._far.cache["mid"][1] is mid and uv._far.cache["distant"][1] is distant
    uv.step(st, [_bent(g, 1e-3 + 1e-5)])
    assert uv._far.cache["mid"][1] is not mid and uv._far.cache["distant"][1] is distant
