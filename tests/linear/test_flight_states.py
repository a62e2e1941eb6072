"""Flight-dynamics rigid states (linear/flight_states.py): an exact similarity of the SFW model
about its trim at 40 m/s, the kinematics of the derivation and the make-up of the rigid roots."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from numpy.typing import NDArray

from flexwing.analysis.stability import blas_threads
from flexwing.analysis.trimmed import free_flight_state_space, trimmed_model
from flexwing.cases import sfw
from flexwing.errors import CaseError
from flexwing.linear.beam import newmark_pz
from flexwing.linear.flight_states import (
    FD_NAMES,
    flight_amplitudes,
    flight_dynamics_states,
    flight_state_map,
    rigid_to_cg,
)
from flexwing.linear.statespace import load_npz
from flexwing.structure.mass import mass_properties

V, RHO, G = 40.0, 1.225, 9.80665
CASE = {"n_elements": 10, "m_chordwise": 3}  # sfw(0.1) needs a node at 10 % span
MODEL = {"n_modes": 10, "wake_chords": 3.0}
LATERAL = ("v", "p", "r", "phi", "psi")


@pytest.fixture(scope="module")
def sfw40() -> SimpleNamespace:
    ac = sfw(0.1, **CASE)
    sched = trimmed_model(ac, [V], RHO, **MODEL)
    tr = next(iter(sched.references.values()))
    model, state = sched.reference, tr.equilibrium.state
    ss = model.state_space(V, RHO)
    alpha = float(np.radians(tr.alpha_deg))
    fd = flight_dynamics_states(ss, model, alpha, V, ac, state)
    with blas_threads(1):
        z0 = np.linalg.eigvals(ss.A)
        z, X = np.linalg.eig(fd.A)
    return SimpleNamespace(
        ac=ac, model=model, state=state, ss=ss, alpha=alpha, fd=fd, z0=z0, z=z, X=X,
        lam=np.log(z.astype(complex)) / fd.dt,
    )  # fmt: skip


def _well_conditioned(z: NDArray, dt: float) -> NDArray:
    """The rigid and structural roots, |lambda| < 200 1/s (eigenvalue condition numbers below
    1e7; the deeper aerodynamic lag roots reach 1e11 and more), away from the z = 1 Jordan
    blocks of the neutral rigid coordinates (sqrt(eps)-sensitive)."""
    lam = np.log(z.astype(complex)) / dt
    return z[(np.abs(lam) < 200.0) & (np.abs(z - 1.0) > 1e-4)]


def _same_spectrum(z_ref: NDArray, z: NDArray, dt: float) -> float:
    """Largest relative distance from a well-conditioned eigenvalue of z_ref to those of z."""
    a = _well_conditioned(z_ref, dt)
    return float(np.max(np.min(np.abs(a[:, None] - z[None, :]), axis=1) / np.abs(a)))


def _rigid_root(m: SimpleNamespace, lo_rad_s: float, hi_rad_s: float, most_damped: bool) -> int:
    """Index of the longitudinal oscillatory root with lo < Im lambda < hi (the least or most
    damped one), the lateral states of its eigenvector negligible."""
    cand = []
    for i in np.where((m.lam.imag > lo_rad_s) & (m.lam.imag < hi_rad_s))[0]:
        amp = flight_amplitudes(m.fd, m.X[:, i])
        # longitudinal: lateral content at round-off of the trim's symmetry, amplified by the
        # near-by slow lateral roots (1.1e-6 for the phugoid with a continued trim)
        if max(amp[s] for s in LATERAL) < 1e-4:
            cand.append(i)
    damping = [-m.lam[i].real / abs(m.lam[i]) for i in cand]
    return cand[int(np.argmax(damping) if most_damped else np.argmin(np.abs(damping)))]


def test_similarity_keeps_eigenvalues_and_markov_parameters(sfw40):
    m = sfw40
    assert m.fd.A.shape == m.ss.A.shape
    assert _same_spectrum(m.z0, m.z, m.fd.dt) < 1e-10
    assert np.sum(np.abs(m.z - 1.0) <= 1e-4) == np.sum(np.abs(m.z0 - 1.0) <= 1e-4)
    u = np.random.default_rng(0).standard_normal(m.ss.B.shape[1])
    y0, y1 = m.ss.B @ u, m.fd.B @ u
    for _ in range(3):  # C A^k B: invariant under x' = T x
        np.testing.assert_allclose(
            m.fd.C @ y1, m.ss.C @ y0, rtol=0, atol=1e-10 * np.abs(m.ss.C @ y0).max()
        )
        y0, y1 = m.ss.A @ y0, m.fd.A @ y1


def test_state_names(sfw40):
    names, old = sfw40.fd.state_names, sfw40.ss.state_names
    assert len(names) == len(old) and names[-12:] == FD_NAMES
    rigid = [f"mode{j}" for j in range(1, 7)]
    assert not set(rigid + [f"{s}_dot" for s in rigid]) & set(names)
    assert names[: old.index("mode1")] == old[: old.index("mode1")]  # aerodynamic states
    assert "mode7" in names and "mode7_dot" in names and "mode7_lag1" in names
    assert "dtheta_lag1" in names and "dz_E_lag9" in names and "mode1_lag1" not in names


def test_frame_a_axes_are_the_same_model(sfw40):
    m = sfw40
    fa = flight_dynamics_states(m.ss, m.model, m.alpha, V, m.ac, m.state, axes="A")
    assert fa.state_names[-12:-6] == ["vx_A", "vy_A", "vz_A", "wx_A", "wy_A", "wz_A"]
    with blas_threads(1):
        za = np.linalg.eigvals(fa.A)
    assert _same_spectrum(m.z, za, m.fd.dt) < 1e-10


def test_speed_must_be_that_of_the_model(sfw40):
    m = sfw40
    with pytest.raises(CaseError, match="V"):
        flight_dynamics_states(m.ss, m.model, m.alpha, 30.0, m.ac, m.state)
    with pytest.raises(CaseError, match="axes"):
        flight_dynamics_states(m.ss, m.model, m.alpha, None, m.ac, m.state, axes="B")


def test_pure_translation_and_pitch(sfw40):
    """Velocity along the body x axis (fore) -> pure u; along the flight direction -> (u, w) =
    (cos alpha, sin alpha) (body axes, pitched by theta0 = alpha); displacement along the flight
    direction -> pure x_E (earth axes along the flight path); a pitch rotation th about
    the CoG at rest in the model's frame -> theta = th with w = V cos(alpha) th and
    u = -V sin(alpha) th (the incidence grows by th: the velocity keeps its direction)."""
    m = sfw40
    a = m.alpha
    cg = mass_properties(m.ac, m.state).cg_A
    P = rigid_to_cg(m.model.beam.Phi[:, :6], m.ac.structure, m.state, cg)
    T = flight_state_map(P, a, V)
    e = dict(zip(FD_NAMES, np.eye(12), strict=True))
    path = -np.array([np.cos(a), 0.0, np.sin(a)])  # flight direction in A
    q_path = np.linalg.solve(P, np.r_[path, 0.0, 0.0, 0.0])
    q_nose = np.linalg.solve(P, np.r_[-1.0, 0.0, 0.0, 0.0, 0.0, 0.0])  # x fore = -x_A
    np.testing.assert_allclose(T @ np.r_[np.zeros(6), q_nose], e["u"], atol=1e-12)
    along = np.cos(a) * e["u"] + np.sin(a) * e["w"]
    np.testing.assert_allclose(T @ np.r_[np.zeros(6), q_path], along, atol=1e-12)
    np.testing.assert_allclose(T @ np.r_[q_path, np.zeros(6)], e["x_E"], atol=1e-12)
    q_pitch = np.linalg.solve(P, np.r_[0.0, 0.0, 0.0, 0.0, 1.0, 0.0])
    expect = e["theta"] + V * np.cos(a) * e["w"] - V * np.sin(a) * e["u"]
    np.testing.assert_allclose(T @ np.r_[q_pitch, np.zeros(6)], expect, atol=1e-10)
    # the bound-lattice normal wash of that pitch is cancelled by the velocity it implies
    n = m.model.n
    x = np.linalg.solve(T, e["theta"])
    q, qd = np.zeros(n), np.zeros(n)
    q[:6], qd[:6] = x[:6], x[6:]
    wash = -V * m.model.X1 @ q + m.model.X2 @ qd
    q[:6], qd[:6] = q_pitch, 0.0
    assert np.linalg.norm(wash) < 1e-3 * np.linalg.norm(-V * m.model.X1 @ q)


def test_euler_and_navigation_kinematics_on_every_rigid_root(sfw40):
    """Theta_dot = E(theta0) (p, q, r) and the navigation equations, with the Newmark rate of
    each eigenvalue (qd = p(z) / (s(z) dt) q)."""
    m = sfw40
    a, k = m.alpha, m.fd.n_states - 12
    for i in np.where(np.abs(m.lam) < 30.0)[0]:
        if abs(m.z[i] - 1.0) < 1e-4:
            continue
        p_, s_ = newmark_pz(complex(m.z[i]), m.model.alpha)
        r = p_ / (s_ * m.fd.dt)
        x = m.X[k:, i] / np.max(np.abs(m.X[k : k + 9, i]))
        u, v, w, p, q, rr, ph, th, ps, xe, ye, ze = x
        res = [
            r * ph - (p + np.tan(a) * rr),
            r * th - q,
            r * ps - rr / np.cos(a),
            r * xe - (u * np.cos(a) + w * np.sin(a)),
            r * ye - (v + V * ps - V * np.sin(a) * ph),
            r * ze - (-u * np.sin(a) + w * np.cos(a) - V * th),
        ]
        assert np.max(np.abs(res)) < 1e-8, (m.lam[i], res)


def test_position_is_an_exact_integrator(sfw40):
    m = sfw40
    assert m.fd.info["position_integrator_residual"] < 1e-9
    short = flight_dynamics_states(m.ss, m.model, m.alpha, V, m.ac, m.state, keep_position=False)
    assert short.n_states == m.fd.n_states - 3 and short.state_names[-1] == "psi"
    with blas_threads(1):
        zs = np.linalg.eigvals(short.A)
    # exact but for the roundoff left in the integrator columns (1e-11 of max |A|), divided
    # by the distance |z - 1| ~ 4e-3 of the slow rigid roots to the dropped z = 1
    assert _same_spectrum(m.z, zs, m.fd.dt) < 1e-8
    assert np.sum(np.abs(zs - 1.0) < 1e-4) == np.sum(np.abs(m.z - 1.0) < 1e-4) - 3


def test_phugoid_is_speed_and_pitch_attitude(sfw40):
    m = sfw40
    i = _rigid_root(m, 0.1, 1.0, most_damped=False)
    assert abs(m.lam[i].imag) == pytest.approx(np.sqrt(2) * G / V, rel=0.15)
    amp = flight_amplitudes(m.fd, m.X[:, i])
    top = sorted(amp, key=amp.get)[-2:]
    assert set(top) == {"u", "theta"}
    assert amp["w"] < 0.1 * min(amp["u"], amp["theta"])  # at constant incidence


def test_short_period_is_incidence_and_pitch_rate(sfw40):
    m = sfw40
    i = _rigid_root(m, 2 * np.pi * 1.0, 2 * np.pi * 5.0, most_damped=True)
    amp = flight_amplitudes(m.fd, m.X[:, i])
    assert max(amp, key=amp.get) == "q"
    assert amp["w"] > 10 * amp["u"]  # at constant speed
    assert amp["w"] > 0.5 * amp["theta"]


def test_free_flight_state_space_saves(sfw40, tmp_path):
    ss = free_flight_state_space(sfw(0.1, **CASE), V, RHO, **MODEL)
    np.testing.assert_allclose(ss.A, sfw40.fd.A, rtol=0, atol=1e-12 * np.abs(ss.A).max())
    files = ss.save(tmp_path / "sfw40")
    back = load_npz(files[0])
    assert back.state_names == ss.state_names and back.dt == ss.dt
    np.testing.assert_array_equal(back.A, ss.A)


def test_control_inputs_and_states_pass_through(sfw40):
    """With the elevons as inputs (their delta states after the q history) the transform keeps
    the control states and the input-output map."""
    m = sfw40
    ss = m.model.state_space(V, RHO, controls="all")
    fd = flight_dynamics_states(ss, m.model, m.alpha, None, m.ac, m.state)
    assert fd.state_names[-12:] == FD_NAMES and fd.info["n_history"] == m.fd.info["n_history"]
    assert [s for s in fd.state_names if s.startswith("delta")] == [
        s for s in ss.state_names if s.startswith("delta")
    ]
    u = np.zeros(ss.B.shape[1])
    u[ss.input_names.index("delta_right_outboard1")] = 1.0
    y0, y1 = ss.B @ u, fd.B @ u
    for _ in range(3):
        ref = ss.C @ y0
        np.testing.assert_allclose(fd.C @ y1, ref, rtol=0, atol=1e-10 * np.abs(ref).max())
        y0, y1 = ss.A @ y0, fd.A @ y1
