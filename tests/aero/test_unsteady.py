"""UVLM stepper: kinematic invariance, mirror images, LU reuse, free wake, gust fields."""

from dataclasses import replace

import numpy as np
import pytest

from flexwing.aero import rectangular_wing
from flexwing.aero.gust import (
    UserGust,
    free_stream,
    one_minus_cosine_gust,
    sharp_edged_gust,
)
from flexwing.aero.unsteady import UVLM, UVLMOptions
from flexwing.errors import CaseError

ALPHA = np.radians(4.0)


def run(uv, n, grids_of_step=None):
    st = uv.initial_state()
    loads = []
    for k in range(n):
        grids = None if grids_of_step is None else grids_of_step(k + 1, uv.dt)
        st, ld = uv.step(st, grids)
        loads.append(ld)
    return st, loads


def test_translating_in_still_air_equals_free_stream():
    """The kinematics path: a wing moving at -V through still air (lattice velocities -V)
    has the loads of the wing at rest in a free stream V, step by step (to 1e-9)."""
    V = 12.0 * np.array([np.cos(ALPHA), 0.0, np.sin(ALPHA)])
    g = rectangular_wing(4.0, 1.0, 4, 6)
    _, fixed = run(UVLM(g, free_stream(12.0, ALPHA)), 12)

    def moving(k, dt):
        return [replace(g, zeta_A=g.zeta_A - V * k * dt, zeta_dot_A=np.zeros_like(g.zeta_A) - V)]

    still = UVLM(replace(g, zeta_dot_A=np.zeros_like(g.zeta_A) - V), free_stream(0.0))
    _, mov = run(still, 12, moving)
    for a, b in zip(fixed, mov, strict=True):
        assert np.allclose(a.force_A, b.force_A, rtol=1e-9, atol=1e-12)
        assert np.allclose(a.node_forces_A[0], b.node_forces_A[0], rtol=1e-9, atol=1e-10)


def test_symmetric_wing_at_zero_incidence_has_no_lift():
    _, loads = run(UVLM(rectangular_wing(4.0, 1.0, 4, 6), free_stream(10.0)), 8)
    assert all(abs(ld.force_A[2]) < 1e-12 for ld in loads)


def test_mirror_half_wing_equals_full_wing_unsteady():
    full = UVLM(rectangular_wing(4.0, 1.0, 4, 8), free_stream(10.0, ALPHA))
    half = UVLM(rectangular_wing(4.0, 1.0, 4, 4, mirror=True), free_stream(10.0, ALPHA))
    _, lf = run(full, 10)
    _, lh = run(half, 10)
    for a, b in zip(lf, lh, strict=True):
        assert 2 * b.force_A[[0, 2]] == pytest.approx(a.force_A[[0, 2]], rel=1e-9)
        assert np.allclose(b.strip_forces_A[0], a.strip_forces_A[0][4:], rtol=1e-9, atol=1e-12)
    # and the full wing's loads are mirror-symmetric
    s = lf[-1].strip_forces_A[0]
    assert np.allclose(s[:, 2], s[::-1, 2], rtol=1e-10)


def test_influence_matrix_factorised_once_for_fixed_geometry():
    uv = UVLM(rectangular_wing(4.0, 1.0, 4, 6), free_stream(10.0, ALPHA))
    st = uv.initial_state()
    st, _ = uv.step(st)
    lu = uv._lu
    for _ in range(5):
        st, _ = uv.step(st)
    assert uv._lu is lu


def test_wake_is_dropped_beyond_its_length():
    uv = UVLM(rectangular_wing(4.0, 1.0, 4, 6), free_stream(10.0, ALPHA),
              options=UVLMOptions(wake_length_chords=2.0))  # fmt: skip
    st, _ = run(uv, 20)
    assert st.Gamma_wake[0].shape == (8, 6)  # 2 chords of 4 panels
    x = st.zeta_wake[0][:, 0, 0]
    assert x[-1] - x[0] == pytest.approx(2.0 * np.cos(ALPHA), rel=1e-9)


def test_free_wake_rolls_up_without_blowing_up():
    """Free wake (Eq. 5, local velocity) of an AR = 4 wing at 4 deg, 12 chords of travel with a
    core of 0.02 c: finite, rolled up at the tips, and CL within 3 % of the prescribed wake's."""
    g = rectangular_wing(4.0, 1.0, 4, 12)
    opts = dict(core_radius=0.02, wake_length_chords=12.0)
    free = UVLM(g, free_stream(10.0, ALPHA), options=UVLMOptions(free_wake=True, **opts))
    st_f, lf = run(free, 48)
    st_p, lp = run(UVLM(g, free_stream(10.0, ALPHA), options=UVLMOptions(**opts)), 48)
    zw = st_f.zeta_wake[0]
    assert np.all(np.isfinite(zw))
    rows = slice(8, 32)  # between the trailing edge and the starting vortex
    tip_y = zw[rows, -1, 1]
    assert np.all(tip_y < 2.0) and np.all(np.diff(tip_y) < 0)  # moves inboard downstream
    tip_up = zw[rows, -1, 2] - zw[rows, 6, 2]
    assert np.all(tip_up > 0)  # and rolls up over the sheet
    mid_z = zw[rows, 6, 2] - st_p.zeta_wake[0][rows, 6, 2]
    assert np.all(mid_z < 0)  # the middle of the sheet moves down (downwash)
    assert np.max(np.abs(np.diff(zw[:, -1, :], axis=0))) < 1.0  # no blown-up panels
    q_s = 0.5 * 1.225 * 100.0 * g.area
    cl_free, cl_pres = lf[-1].force_A[2] / q_s, lp[-1].force_A[2] / q_s
    print(f"free-wake CL {cl_free:.5f}, prescribed {cl_pres:.5f}")
    assert cl_free == pytest.approx(cl_pres, rel=0.03)


def test_gust_profiles_are_convected_with_the_free_stream():
    V = (10.0, 0.0, 0.0)
    g1 = one_minus_cosine_gust(V, length=4.0, amplitude=2.0)
    p = np.array([[0.0, 0, 0], [5.0, 0, 0]])
    # at t = 0.2 s the front has travelled 2 m past x = 0: half the gust length, peak value
    assert g1(p, 0.2)[:, 2] == pytest.approx([2.0, 0.0])
    assert g1(p, 0.7)[:, 2] == pytest.approx([0.0, 2.0])  # and 5 m further on, 0.5 s later
    assert np.allclose(g1(p, 0.2)[:, 0], 10.0)
    se = sharp_edged_gust(V, 1.5)
    assert se(p, 0.3)[:, 2] == pytest.approx([1.5, 0.0])
    user = UserGust(np.array(V), lambda pts, t: np.tile([0.0, 0.0, t], (len(pts), 1)))
    assert user(p, 0.5)[:, 2] == pytest.approx([0.5, 0.5])


def test_bad_gust_and_options():
    with pytest.raises(CaseError):
        one_minus_cosine_gust((10.0, 0, 0), length=0.0, amplitude=1.0)
    with pytest.raises(CaseError):
        sharp_edged_gust((0.0, 0, 0), 1.0)
    with pytest.raises(CaseError) as err:
        UVLM(
            rectangular_wing(4.0, 1.0, 2, 2), free_stream(10.0), options=UVLMOptions(core_radius=-1)
        )
    assert err.value.field == "core_radius"


def wing_and_tail():
    wing = rectangular_wing(6.0, 1.0, 4, 8, name="wing")
    tail = rectangular_wing(2.0, 0.5, 2, 4, name="tail")
    tail = replace(tail, zeta_A=tail.zeta_A + [4.0, 0.0, 0.3])
    return wing, tail


def test_wake_influence_matrix_matches_direct_sum(rng):
    from flexwing.aero.system import build_system, induced_by_all, wake_aic

    uv = UVLM(wing_and_tail(), free_stream(10.0, ALPHA), options=UVLMOptions(wake_length_chords=3))
    st, _ = run(uv, 5)
    system = build_system(st.grids)
    Astar = wake_aic(system, st.wakes, 1e-6)
    gw = np.concatenate([w.gamma.ravel() for w in st.wakes])
    v = induced_by_all(system.colloc_A, system, st.gamma, st.wakes, 1e-6, bound=False)
    assert np.allclose(Astar @ gw, np.einsum("ri,ri->r", v, system.normal_A), atol=1e-12)


def test_two_surfaces_steady_start_matches_steady_vlm():
    """Wing and tail: the UVLM started from its steady state with a 100-chord wake gives the
    steady VLM's lift (1000-span wake) within 0.5 %, on each surface."""
    from flexwing.aero import steady_rigid

    grids = wing_and_tail()
    ref = steady_rigid(grids, 10.0, ALPHA)
    uv = UVLM(grids, free_stream(10.0, ALPHA), options=UVLMOptions(wake_length_chords=100.0))
    st, ld = uv.step(uv.initial_state("steady"))
    for k in range(2):
        lift_ref = ref.loads.strip_forces_A[k].sum(0)[2]
        assert ld.strip_forces_A[k].sum(0)[2] == pytest.approx(lift_ref, rel=5e-3)


def test_beam_driven_lattice_equals_prescribed_pitching_wing():
    """The coupling interface: a wing on beam nodes pitched through nodal rotations R and
    angular velocities gives the loads of the rigid lattice pitched about the same axis."""
    from flexwing.aero import surface_grid
    from flexwing.model.parts import LiftingSurface

    y = np.linspace(0.0, 2.0, 5)
    p0 = np.stack([np.zeros_like(y), y, np.zeros_like(y)], axis=1)
    surf = LiftingSurface("w", np.arange(5), np.ones(5), np.full(5, 0.25), m_chordwise=4,
                          n_span_per_element=2, mirror=True)  # fmt: skip
    om = 3.0
    opts = UVLMOptions(wake_length_chords=4.0)

    def beam_grid(k, dt):
        a, ad = 0.05 * np.sin(om * k * dt), 0.05 * om * np.cos(om * k * dt)
        c, s = np.cos(a), np.sin(a)
        R = np.broadcast_to(np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]), (5, 3, 3))
        return [surface_grid(surf, p0, p0, R, np.zeros((5, 3)), np.tile([0, ad, 0], (5, 1)))]

    def rigid_grid(k, dt):
        a, ad = 0.05 * np.sin(om * k * dt), 0.05 * om * np.cos(om * k * dt)
        g = rectangular_wing(4.0, 1.0, 4, 8, mirror=True, pitch=a, pivot_chord=0.25)
        g = replace(g, zeta_A=g.zeta_A - [0.25, 0, 0])
        return [replace(g, zeta_dot_A=np.cross([0.0, ad, 0.0], g.zeta_A))]

    _, lb = run(UVLM(beam_grid(0, 0.0), free_stream(10.0), options=opts), 12, beam_grid)
    _, lr = run(UVLM(rigid_grid(0, 0.0), free_stream(10.0), options=opts), 12, rigid_grid)
    for a, b in zip(lb, lr, strict=True):  # round-off of two ways of rotating the sections
        assert np.allclose(a.force_A, b.force_A, rtol=1e-7, atol=1e-10)
    c = lb[-1].coefficients(np.array([10.0, 0, 0]), 1.225, 2.0, 1.0)
    assert c["CL"] == pytest.approx(lb[-1].force_A[2] / (0.5 * 1.225 * 100.0 * 2.0))


def test_variable_step_rate_is_exact_for_a_quadratic():
    """Second-order backward difference with a changing step: exact for Gamma = t^2."""
    from flexwing.aero.unsteady import UVLMState, gamma_rate

    t0, t1, t2 = 0.3, 0.5, 0.6
    st = UVLMState(t1, 2, (), np.array([t1**2]), np.array([t0**2]), np.zeros(1), [], t0)
    assert gamma_rate(np.array([t2**2]), st, t2 - t1, 2)[0] == pytest.approx(2 * t2, rel=1e-12)


def test_changed_lattice_shape_is_rejected():
    uv = UVLM(rectangular_wing(4.0, 1.0, 4, 6), free_stream(10.0))
    with pytest.raises(CaseError):
        uv.step(uv.initial_state(), [rectangular_wing(4.0, 1.0, 4, 5)])


def test_a_whole_number_of_wake_rows_is_not_raised_by_round_off(monkeypatch):
    """10 chords of a 0.3 m chord in 6 rings are 60 wake rows; the ratio chords c / (V dt)
    lands 2 ulp above 60, whose ceiling was 61 (the SFW's 80 rows turned 81 with the last
    bits of its trim). The linear model calls the same wake_rows."""
    import flexwing.aero.unsteady as unsteady

    ratios = []
    rows = unsteady.wake_rows
    monkeypatch.setattr(
        unsteady, "wake_rows", lambda *a: ratios.append(a[0] * a[1] / a[2]) or rows(*a)
    )
    g = rectangular_wing(2.0, 0.3, 6, 4)
    uv = UVLM(g, free_stream(10.0), options=UVLMOptions(wake_length_chords=10.0))
    assert ratios[0] > 60.0  # the round-off the old ceiling turned into a 61st row
    assert uv.n_wake == [60]
    assert rows(10.0, 1.0, 0.1) == 100 and rows(10.0, 1.0, 0.099) == 102
