"""Free-flight dynamic aeroelasticity in the moving body frame (coupling.body_frame_dynamic):
trimmed level flight stays level, the moving-frame path agrees with the inertial-frame
``simulate_aeroelastic`` on a free flight, and an elevon pulse excites the short period."""

import numpy as np
import pytest

from flexwing.aero.unsteady import UVLMOptions
from flexwing.analysis.identify import matrix_pencil
from flexwing.analysis.stability import blas_threads
from flexwing.coupling.body_frame_dynamic import pitch_attitude, simulate_free_flight_aeroelastic
from flexwing.coupling.dynamic import FrameFlow, euler_angles
from flexwing.coupling.trim import G
from flexwing.errors import CaseError
from flexwing.structure.rotations import quat_to_rot

SPEED = 30.0
RHO = 1.225
WAKE = UVLMOptions(rho=RHO, wake_length_chords=40.0)  # within 0.2 % of the trim VLM's lift


def test_frame_flow_is_the_air_seen_from_the_moving_frame():
    """Eq. (1): u_A = C_AG V_air_G - v_A - omega_A x p, and the attitude helpers."""
    from flexwing.structure.assembly import BeamState
    from flexwing.structure.body_frame import BodyFrameState

    chi = pitch_attitude(0.3)
    C = quat_to_rot(chi)
    np.testing.assert_allclose(np.degrees(euler_angles(C)), [0.0, np.degrees(0.3), 0.0])
    np.testing.assert_allclose(C.T @ [0, 0, -G], G * np.array([np.sin(0.3), 0, -np.cos(0.3)]))
    eta = BeamState(np.zeros((2, 3)), np.zeros((2, 3)))
    st = BodyFrameState(eta, np.zeros(12), np.array([1.0, 2.0, 3.0, 0.1, -0.2, 0.3]), chi)
    flow = FrameFlow(np.array([5.0, 0.0, 1.0]))
    flow.set(0.0, st)
    p = np.array([[1.0, -2.0, 0.5]])
    expect = C.T @ [5.0, 0.0, 1.0] - st.beta[:3] - np.cross(st.beta[3:], p[0])
    np.testing.assert_allclose(flow(p, 0.0)[0], expect)
    with pytest.raises(CaseError):
        flow(p, 1.0)


def test_trimmed_flight_stays_level(aircraft, trimmed):
    """Released at trim (30 m/s, the trim's deformed state, pitch attitude alpha, elevons and
    thrust held), the SFW flies straight and level for 0.5 s. The trim balances the steady VLM
    loads (1000-span wake) to 1e-6 W; the UVLM's 40-chord wake gives slightly different loads,
    and that imbalance, not the trim residual, sets the tolerance: the net force at t = 0
    (aerodynamic + thrust + weight) over the mass bounds the drifts, |dh| <= a_z t^2 (twice
    the constant-acceleration value) and |dV| <= 2 a_x t, plus 1e-4 m / 1e-4 m/s."""
    with blas_threads(1):
        r = simulate_free_flight_aeroelastic(aircraft, 0.5, trim_result=trimmed, uvlm_options=WAKE)
    t = r.time_s[-1]
    W = trimmed.weight_N
    thrust_G = -trimmed.thrust_N * quat_to_rot(r.chi[0]) @ [1.0, 0.0, 0.0]
    net = r.force_G[0] + thrust_G + [0.0, 0.0, -W]
    a = np.abs(net) / (W / G)
    dh = np.abs(r.altitude_m).max()
    dV = np.abs(r.airspeed - SPEED).max()
    dpitch = np.abs(r.pitch_deg - r.pitch_deg[0]).max()
    print(f"net force at t = 0: {net} N ({np.abs(net).max() / W:.2e} W); "
          f"|dh| {dh:.2e} m, |dV| {dV:.2e} m/s, |dpitch| {dpitch:.2e} deg over {t:.2f} s, "
          f"{r.subiterations[1:].mean():.1f} sub-iterations, {r.wall_time_s:.1f} s")  # fmt: skip
    assert r.pitch_deg[0] == pytest.approx(trimmed.alpha_deg, abs=1e-9)
    assert r.airspeed[0] == pytest.approx(SPEED, rel=1e-12)
    assert np.abs(net).max() < 3e-3 * W
    assert dh <= a[2] * t**2 + 1e-4
    assert dV <= 2 * a[0] * t + 1e-4
    assert dpitch < 0.01  # deg
    assert np.abs(r.beta[:, [1, 3, 5]]).max() < 1e-8  # symmetric: no lateral motion
    np.testing.assert_allclose(np.linalg.norm(r.chi, axis=1), 1.0, atol=1e-12)
    assert np.all(r.coupling_residual[1:] <= 1e-6)


def test_simulate_aeroelastic_of_a_free_aircraft_is_the_free_flight_run(aircraft, trimmed):
    """One coupled driver: ``simulate_aeroelastic`` of a free aircraft (A = G at t = 0, the air
    blowing at V, gravity at the trim attitude) and ``simulate_free_flight_aeroelastic`` from the
    trim (G translating with the aircraft, ``inertial_frame='trim'``, A pitched by alpha) are
    the same moving-frame march seen from G's rotated by alpha: the velocities of A in A, the
    tip displacements relative to A and the loads agree to round-off of the rotated inputs
    (1e-9 of the motion), with no thrust (the aircraft decelerates and pitches)."""
    from flexwing.coupling.dynamic import simulate_aeroelastic

    t_end, dt = 0.1, 0.01
    alpha = np.radians(trimmed.alpha_deg)
    delta = np.radians(trimmed.elevon_deg)
    controls = {e: (lambda t: delta) for e in trimmed.elevons}
    with blas_threads(1):
        r = simulate_free_flight_aeroelastic(
            aircraft, t_end, dt=dt, trim_result=trimmed, thrust_N=0.0, inertial_frame="trim"
        )
        h = simulate_aeroelastic(
            aircraft, SPEED, t_end, dt=dt, alpha_deg=trimmed.alpha_deg, rho=RHO,
            control_history=controls, initial=trimmed.equilibrium.state,
            gravity_A=G * np.array([np.sin(alpha), 0.0, -np.cos(alpha)]), progress=False,
        )  # fmt: skip
    d_beta = np.abs(h.rigid_velocity - r.beta).max()
    d_tip = np.abs(h.tip_displacement - r.tip_displacement_A).max()
    print(f"beta {d_beta:.2e} of {np.abs(r.beta).max():.2e}, tip {d_tip:.2e} m")
    assert np.abs(r.beta).max() > 1e-3  # it moved
    assert d_beta < 1e-9 * max(1.0, np.abs(r.beta).max())
    assert d_tip < 1e-9 * max(1.0, np.abs(r.tip_displacement_A).max())


def test_elevon_pulse_excites_the_linear_short_period(aircraft, trimmed):
    """A 1 deg, 0.1 s 1-cos pulse on the trim elevons (smooth: the hinge rates enter the lattice
    velocities): the pitch rate omega_A,y after the pulse (0.15-0.8 s) holds a 1.9 Hz mode, the
    short period of the linear model about the same trim (trimmed_model, 10 modes, 10-chord
    wake, its state_space eigenvalues: the least damped longitudinal root in 0.5-3 Hz).
    Measured: nonlinear 1.9053 Hz, damping ratio 0.244; linear 1.8939 Hz, 0.235; pitch
    excursion 0.569 deg."""
    from flexwing.analysis.trimmed import trimmed_model
    from flexwing.linear.flight_states import flight_amplitudes, flight_dynamics_states

    d0, amp, width = np.radians(trimmed.elevon_deg), np.radians(1.0), 0.1

    def pulse(t: float) -> float:
        return d0 + (0.5 * amp * (1 - np.cos(2 * np.pi * t / width)) if t < width else 0.0)

    with blas_threads(1):
        r = simulate_free_flight_aeroelastic(
            aircraft,
            0.8,
            trim_result=trimmed,
            control_history=dict.fromkeys(trimmed.elevons, pulse),
        )
        sched = trimmed_model(aircraft, [SPEED], RHO, n_modes=10, wake_chords=10.0,
                              trims={SPEED: trimmed})  # fmt: skip
        ss = sched.reference.state_space(SPEED, RHO)
        fd = flight_dynamics_states(ss, sched.reference, np.radians(trimmed.alpha_deg), SPEED,
                                    aircraft, trimmed.equilibrium.state)  # fmt: skip
        z, X = np.linalg.eig(fd.A)
    lam = np.log(z.astype(complex)) / fd.dt
    lateral = ("v", "p", "r", "phi", "psi")
    cand = [
        i for i in np.where((lam.imag > 2 * np.pi * 0.5) & (lam.imag < 2 * np.pi * 3.0))[0]
        if max(flight_amplitudes(fd, X[:, i])[s] for s in lateral) < 1e-4
    ]  # fmt: skip
    sp = lam[min(cand, key=lambda i: -lam[i].real / abs(lam[i]))]
    sel = r.time_s >= 0.15 - 1e-9
    poles, a = matrix_pencil(r.beta[sel, 4], r.dt, 4, amplitudes=True)
    band = (poles.imag > 2 * np.pi * 0.5) & (poles.imag < 2 * np.pi * 3.0)
    nl = poles[band][np.argmax(np.abs(a[band]))]
    f_nl, f_lin = nl.imag / (2 * np.pi), sp.imag / (2 * np.pi)
    print(f"short period: nonlinear {f_nl:.4f} Hz (damping {-nl.real / abs(nl):.3f}), "
          f"linear {f_lin:.4f} Hz ({-sp.real / abs(sp):.3f}); pitch excursion "
          f"{np.ptp(r.pitch_deg):.3f} deg")  # fmt: skip
    assert np.ptp(r.pitch_deg) > 0.1  # deg: the pulse pitched the aircraft
    assert abs(f_nl / f_lin - 1) < 0.05
    assert abs(-nl.real / abs(nl) - (-sp.real / abs(sp))) < 0.05


def _pulse_run(aircraft, trimmed, t_end: float, **kw):
    d0, amp, width = np.radians(trimmed.elevon_deg), np.radians(1.0), 0.1

    def pulse(t: float) -> float:
        return d0 + (0.5 * amp * (1 - np.cos(2 * np.pi * t / width)) if t < width else 0.0)

    with blas_threads(1):
        return simulate_free_flight_aeroelastic(
            aircraft, t_end, trim_result=trimmed,
            control_history=dict.fromkeys(trimmed.elevons, pulse), **kw,
        )  # fmt: skip


def test_weak_coupling_lags_the_strong_one(aircraft, trimmed):
    """Weak coupling (one pass, loads of the step start) against strong coupling over the
    elevon pulse, 0.4 s at dt = 0.01 s: one sub-iteration a step, the CoG altitude within 10 %
    of its motion (measured with the default G moving with the aircraft: 4.4 %, 8.9e-4 m on
    2.0e-2 m; pitch 0.105 deg apart on 0.569 deg: the one-step load lag is first order in
    dt)."""
    s = _pulse_run(aircraft, trimmed, 0.4)
    w = _pulse_run(aircraft, trimmed, 0.4, coupling="weak")
    assert np.all(w.subiterations[1:] == 1) and np.all(s.subiterations[1:] >= 2)
    d_alt = np.abs(s.altitude_m - w.altitude_m).max()
    print(f"altitude {d_alt:.2e} m of {np.ptp(s.altitude_m):.2e} m")
    assert d_alt < 0.1 * np.ptp(s.altitude_m)


@pytest.mark.xfail(strict=True, reason="measured: the earth-fixed and the trim-translating "
                   "inertial frames give pitch histories 4.6 % of the motion apart over the "
                   "elevon pulse at dt = 0.01 s (4.1 % with centred sections, 1.5 % at dt = "
                   "0.005 s; 3.1 % at Newmark alpha = 0), from three parts measured in "
                   "docs/body-frame.md: the numerical damping (gamma != 1/2) in the momentum-"
                   "form rigid rows, the Newmark relations of the rigid variables in A with A "
                   "attached at the root away from the centre of mass (test_beam_dynamics.py::"
                   "test_body_frame_uniform_boost_depends_on_where_A_is_attached) and the "
                   "section-offset inertia; the 'trim' frame keeps v_A small and agrees with "
                   "the inertial-frame run")  # fmt: skip
def test_inertial_frame_choice_is_galilean(aircraft, trimmed):
    """G fixed to the earth or translating with the trimmed velocity: the same physics, so the
    pitch histories should agree to 1 % of the motion."""
    e = _pulse_run(aircraft, trimmed, 0.4, inertial_frame="earth")
    t = _pulse_run(aircraft, trimmed, 0.4, inertial_frame="trim")
    d = np.abs(e.pitch_deg - t.pitch_deg).max()
    print(f"pitch {d:.3e} deg of {np.ptp(t.pitch_deg):.3e} deg")
    assert d < 0.01 * np.ptp(t.pitch_deg)


def test_untrimmed_release_sinks_and_pitches(aircraft):
    """``alpha_deg`` instead of a trim: the undeformed SFW released in level flight at 3 deg,
    elevons neutral, no thrust. Its lift (975 N at t = 0) is below the weight (1501 N): it sinks
    and bends up, and the wing's moment pitches it nose up (measured after 0.05 s: v_z in G
    -0.17 m/s, +0.38 deg, 4-5 sub-iterations and 11-15 Newton iterations a step at
    dt = c / (M V) = 0.01 s)."""
    with blas_threads(1):
        r = simulate_free_flight_aeroelastic(aircraft, 0.05, speed=SPEED, rho=RHO, alpha_deg=3.0)
    C = quat_to_rot(r.chi[-1])
    v_G = C @ r.beta[-1, :3] + r.frame_velocity_G
    assert r.trim is None and r.pitch_deg[0] == pytest.approx(3.0)
    assert r.force_G[0, 2] < 0.7 * 1501.0
    assert v_G[2] < -0.1 and r.altitude_m[-1] < 0
    assert r.pitch_deg[-1] > r.pitch_deg[0] + 0.1
    assert r.tip_displacement_A[-1, 2] > 0.01
