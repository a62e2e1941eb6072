"""Linear UVLM (Eqs. 7-8) against the nonlinear stepper with a small prescribed motion.

Reference: the nonlinear UVLM (aero/unsteady.py, prescribed wake, Joukowski + dGamma/dt loads).
Tolerance: 1 % of the peak lift (issue 5); the measured difference is ~1e-7, the second-order
terms of a 1e-3 rad motion about zero incidence.
"""

from __future__ import annotations

import numpy as np
import pytest

from flexwing.aero.lattice import aircraft_grids, moved, rectangular_wing
from flexwing.aero.unsteady import UVLM, UVLMOptions
from flexwing.cases import ricketts_doggett
from flexwing.linear.assemble import coupling_matrices
from flexwing.linear.uvlm import gamma_dot_filter, linear_uvlm
from flexwing.structure.assembly import reference_state
from flexwing.structure.modal import modal_analysis
from flexwing.structure.rotations import crv_to_rot

V, CHORD = 10.0, 1.0


def _motion(g0, t, dt, kind, amp=1e-3, omega=2 * np.pi * 0.8):
    """Pitch about the quarter chord or plunge, amp sin(omega t) with a smooth start."""
    ramp = lambda s: np.sin(np.minimum(s / (20 * dt), 1.0) * np.pi / 2) ** 2  # noqa: E731
    h = 1e-7
    th = amp * np.sin(omega * t) * ramp(t)
    thd = (amp * np.sin(omega * (t + h)) * ramp(t + h) - th) / h
    z0 = g0.zeta_A
    if kind == "plunge":
        ez = np.array([0.0, 0.0, 1.0])
        return z0 + th * ez, np.broadcast_to(thd * ez, z0.shape).copy()
    piv = np.array([0.25 * CHORD, 0.0, 0.0])
    r = z0 - piv
    c, s = np.cos(th), np.sin(th)
    R = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    Rd = np.array([[-s, 0, c], [0, 0, 0], [-c, 0, -s]]) * thd
    return piv + r @ R.T, r @ Rd.T


@pytest.mark.parametrize("kind", ["pitch", "plunge"])
@pytest.mark.parametrize("order", [1, 2])
def test_linear_uvlm_matches_nonlinear_prescribed_motion(kind, order):
    g0 = rectangular_wing(8.0, CHORD, 4, 8, mirror=True)

    def flow(p, t):
        return np.broadcast_to(np.array([V, 0.0, 0.0]), np.shape(p)).copy()

    uv = UVLM(g0, flow, options=UVLMOptions(rho=1.0, wake_length_chords=5.0, gamma_dot_order=order))
    lin = linear_uvlm([g0], wake_chords=5.0, gamma_dot_order=order)
    assert lin.n_wake == uv.n_wake[0] * g0.shape[1]
    assert np.isclose(lin.ds / V, uv.dt)
    st = uv.initial_state("rest")
    fz, dz, dzd = [], [], []
    for k in range(1, 101):
        zn, zd = _motion(g0, k * uv.dt, uv.dt, kind)
        st, loads = uv.step(st, [moved(g0, zn, zd)])
        fz.append(loads.force_A[2])
        dz.append((zn - g0.zeta_A).ravel())
        dzd.append(zd.ravel())
    f, _ = lin.simulate(V, 1.0, np.array(dz), np.array(dzd))
    fz_lin = f.reshape(len(fz), -1, 3)[:, :, 2].sum(axis=1)
    err = np.max(np.abs(fz_lin - np.array(fz))) / np.max(np.abs(fz))
    assert err < 0.01, err


def test_gamma_dot_filter_is_backward_difference():
    z = np.exp(0.1j)
    assert np.isclose(gamma_dot_filter(z, 1), 1 - 1 / z)
    assert np.isclose(gamma_dot_filter(z, 2), (3 - 4 / z + 1 / z**2) / 2)


def _modal_motion_error(sweep: float, mode: int, V: float = 60.0) -> float:
    """Peak lift difference (relative) between the linear and nonlinear UVLM for a small motion
    amp sin(omega t) of vibration mode ``mode`` of the Ricketts & Doggett wing (mirrored)."""
    ac = ricketts_doggett(sweep, n_elements=8, m_chordwise=4)
    res = modal_analysis(ac.structure, n_modes=3)
    phi = res.shapes[:, mode].reshape(-1, 6)
    phi = phi / max(np.abs(phi[:, :3]).max(), 0.5 * 0.127 * np.abs(phi[:, 3:]).max())
    g0 = aircraft_grids(ac)

    def flow(p, t):
        return np.broadcast_to(np.array([V, 0.0, 0.0]), np.shape(p)).copy()

    uv = UVLM(g0, flow, options=UVLMOptions(rho=1.0, wake_length_chords=4.0))
    lin = linear_uvlm(g0, wake_chords=4.0)
    Z, _ = coupling_matrices(ac, reference_state(ac.structure), phi.reshape(-1, 1), lin)
    p0 = ac.structure.node_pos_A
    amp, om, ramp_t = 1e-4, res.omega[mode], 20 * uv.dt

    def q_of(t):
        return amp * np.sin(om * t) * np.sin(min(t / ramp_t, 1.0) * np.pi / 2) ** 2

    st = uv.initial_state("rest")
    fz, dz, dzd = [], [], []
    for k in range(1, 81):
        t = k * uv.dt
        q, qd = q_of(t), (q_of(t + 1e-9) - q_of(t)) / 1e-9
        grids = aircraft_grids(
            ac, pos_A=p0 + q * phi[:, :3], R=crv_to_rot(q * phi[:, 3:]),
            vel_A=qd * phi[:, :3], omega_A=qd * phi[:, 3:],
        )  # fmt: skip
        st, loads = uv.step(st, grids)
        fz.append(loads.force_A[2])
        dz.append(Z[:, 0] * q)
        dzd.append(Z[:, 0] * qd)
    f, _ = lin.simulate(V, 1.0, np.array(dz), np.array(dzd))
    fz_lin = f.reshape(len(fz), -1, 3)[:, :, 2].sum(axis=1)
    return float(np.max(np.abs(fz_lin - np.array(fz))) / np.max(np.abs(fz)))


@pytest.mark.parametrize("sweep, mode", [(0.0, 2), (-20.0, 1)])
def test_linear_uvlm_matches_nonlinear_modal_motion(sweep, mode):
    """A small prescribed vibration-mode motion of the Ricketts & Doggett wing (1st torsion at
    0 deg, 2nd bending at -20 deg; beam kinematics through the lattice generator for the
    nonlinear run, Z = T_s Phi from the mapping for the linear one): total lift within 1 %
    (issue 5)."""
    assert _modal_motion_error(sweep, mode) < 0.01


@pytest.mark.parametrize("order", [1, 2])
def test_linear_uvlm_state_space_matches_stepping(order):
    """The aero-only discrete state-space reproduces the stepped Eqs. (7)-(8) (from step 2 on:
    the stepper starts order 2 with a first-order Gamma_dot, as the nonlinear one does)."""
    g0 = rectangular_wing(4.0, CHORD, 3, 4, mirror=True)
    lin = linear_uvlm([g0], wake_chords=3.0, gamma_dot_order=order)
    ss = lin.state_space(V, 1.2)
    rng = np.random.default_rng(0)
    n = 30
    dz = 1e-3 * rng.standard_normal((n, 3 * lin.n_points))
    dzd = 1e-2 * rng.standard_normal((n, 3 * lin.n_points))
    ug = 1e-2 * rng.standard_normal((n, lin.n_rings, 3))
    f_step, _ = lin.simulate(V, 1.2, dz, dzd, ug)
    x = np.zeros(ss.n_states)
    f_ss = []
    for k in range(n):
        x = ss.A @ x + ss.B @ np.concatenate([dz[k], dzd[k], ug[k].ravel()])
        f_ss.append(ss.C @ x)
    f_ss = np.array(f_ss)
    assert np.allclose(f_ss[1:], f_step[1:], atol=1e-10 * np.abs(f_step).max())
    assert len(ss.input_names) == ss.B.shape[1] and len(ss.output_names) == ss.C.shape[0]
