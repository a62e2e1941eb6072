"""Linear UVLM about a lifting reference (reference-loading terms, linear/loading.py).

References: (1) central differences of the nonlinear boundary condition and Joukowski forces
(aero/system.py, aero/forces.py) with the circulation held at the reference; (2) the nonlinear
UVLM (aero/unsteady.py, prescribed wake) started from the steady solution of a flat wing at
5 deg incidence and given a small pitch or plunge (2.5e-4 rad / m). Tolerance: 1 % of the peak
of each force component (issue 5). Measured: drag 0.19 % / 0.06 %, lift 0.0004 % / 0.0008 %
(pitch / plunge; the drag difference is the second-order drag of the motion: it halves with the
amplitude and does not change with the incidence); without the loading terms the drag
perturbation is wrong by 84 % / 46 % of its peak. With the wake frozen beyond its first row
(the wake geometry not following the trailing edge) the lift differed by 0.1-0.3 %.
"""

from __future__ import annotations

import numpy as np
import pytest

from flexwing.aero.forces import joukowski_loads
from flexwing.aero.lattice import moved, rectangular_wing
from flexwing.aero.system import Wake, build_system, induced_by_all
from flexwing.aero.unsteady import UVLM, UVLMOptions
from flexwing.linear.uvlm import flatten_grids, linear_uvlm

ALPHA = np.radians(5.0)
E = np.array([np.cos(ALPHA), 0.0, np.sin(ALPHA)])


def _motion(g0, t, dt, kind, amp=2.5e-4, omega=2 * np.pi * 0.8):
    """Pitch about the quarter chord (axis y) or plunge along z of amp sin(omega t), ramped in
    over 20 steps; returns corner positions and velocities (analytic)."""
    s = np.minimum(t / (20 * dt), 1.0)
    ramp, ramp_d = np.sin(s * np.pi / 2) ** 2, 0.0
    if t < 20 * dt:
        ramp_d = np.pi / 2 * np.sin(s * np.pi) / (20 * dt)
    th = amp * np.sin(omega * t) * ramp
    thd = amp * (omega * np.cos(omega * t) * ramp + np.sin(omega * t) * ramp_d)
    z0 = g0.zeta_A
    if kind == "plunge":
        ez = np.array([0.0, 0.0, 1.0])
        return z0 + th * ez, np.broadcast_to(thd * ez, z0.shape).copy()
    r = z0 - np.array([0.25, 0.0, 0.0])
    c, sn = np.cos(th), np.sin(th)
    R = np.array([[c, 0, sn], [0, 1, 0], [-sn, 0, c]])
    Rd = np.array([[-sn, 0, c], [0, 0, 0], [-c, 0, -sn]]) * thd
    return np.array([0.25, 0.0, 0.0]) + r @ R.T, r @ Rd.T


def _reference(m=3, n=4):
    g0 = rectangular_wing(4.0, 1.0, m, n, mirror=True)
    lin = linear_uvlm([g0], E, wake_chords=2.0)
    return g0, lin


def _perturbed(g0, lin, dz):
    """The lattice moved by dz (flat), its wake with row 0 on the moved trailing edge and the
    later rows frozen, strengths at the reference."""
    z = g0.zeta_A + dz.reshape(g0.zeta_A.shape)
    g = moved(g0, z, np.zeros_like(z))
    zw = lin.wake_zeta_A[0].copy()
    zw[0] = z[-1]
    gw = np.broadcast_to(lin.gamma0[-g0.shape[1] :], (zw.shape[0] - 1, g0.shape[1]))
    return build_system([g]), [Wake(zw, gw.copy(), True)]


def _symmetric_columns(g0) -> np.ndarray:
    """Lattice DOFs a mirrored model can move: not the y of points in the mirror plane."""
    pos = g0.zeta_A.reshape(-1, 3)
    return ~((np.abs(pos[:, 1]) < 1e-12)[:, None] & (np.arange(3) == 1)[None, :]).ravel()


def _fd(fun, n, h=1e-6):
    cols = []
    for k in range(n):
        d = np.zeros(n)
        d[k] = h
        cols.append((fun(d) - fun(-d)) / (2 * h))
    return np.stack(cols, 1)


def test_normalwash_geometry_derivative_matches_differences():
    g0, lin = _reference()
    P3 = 3 * lin.n_points

    def bc(dz):
        s, w = _perturbed(g0, lin, dz)
        u = E + induced_by_all(s.colloc_A, s, lin.gamma0, w, lin.core_radius)
        return np.einsum("ri,ri->r", u, s.normal_A)

    assert np.abs(bc(np.zeros(P3))).max() < 1e-12  # the reference satisfies Eq. (7)
    ok = _symmetric_columns(g0)
    fd = _fd(bc, P3)[:, ok]
    assert np.allclose(lin.B_disp.toarray()[:, ok], fd, atol=1e-7 * np.abs(fd).max())


def test_force_geometry_derivative_matches_differences():
    g0, lin = _reference()
    P3 = 3 * lin.n_points
    flow = lambda p, t: np.broadcast_to(E, np.shape(p)).copy()  # noqa: E731

    def forces(dz):
        s, w = _perturbed(g0, lin, dz)
        loads = joukowski_loads(s, lin.gamma0, w, flow, 0.0, 1.0, lin.core_radius)
        return flatten_grids(loads.node_forces_A)

    assert np.allclose(forces(np.zeros(P3)), lin.f0, atol=1e-12)
    # step 1e-5: well outside the cut-off core (1e-6 of a segment) of collinear neighbours
    ok = _symmetric_columns(g0)
    fd = _fd(forces, P3, 1e-5)[:, ok]
    assert np.allclose(lin.F_disp.toarray()[:, ok], fd, atol=1e-7 * np.abs(fd).max())


@pytest.mark.parametrize("kind", ["pitch", "plunge"])
def test_loaded_linear_uvlm_matches_nonlinear(kind):
    V = 10.0
    g0 = rectangular_wing(8.0, 1.0, 4, 8, mirror=True)

    def flow(p, t):
        return np.broadcast_to(V * E, np.shape(p)).copy()

    uv = UVLM(g0, flow, options=UVLMOptions(rho=1.0, wake_length_chords=5.0))
    errs = {}
    for loaded in (True, False):
        lin = linear_uvlm([g0], E, wake_chords=5.0, reference_loading=loaded)
        st = uv.initial_state("steady")
        F0 = uv.step(st, [g0])[1].force_A
        F, dz, dzd = [], [], []
        for k in range(1, 101):
            zn, zd = _motion(g0, k * uv.dt, uv.dt, kind)
            st, loads = uv.step(st, [moved(g0, zn, zd)])
            F.append(loads.force_A - F0)
            dz.append((zn - g0.zeta_A).ravel())
            dzd.append(zd.ravel())
        f, _ = lin.simulate(V, 1.0, np.array(dz), np.array(dzd))
        Fl, F = f.reshape(100, -1, 3).sum(1), np.array(F)
        errs[loaded] = np.abs(Fl - F).max(0) / np.abs(F).max(0)
    assert errs[True][0] < 0.01 and errs[True][2] < 0.01, errs[True]
    assert errs[False][0] > 0.3  # the loading terms are what makes the drag right


def test_force_velocity_and_circulation_derivatives_match_differences():
    g0, lin = _reference()
    P3, R = 3 * lin.n_points, lin.n_rings
    flow = lambda p, t: np.broadcast_to(E, np.shape(p)).copy()  # noqa: E731
    s0, w0 = _perturbed(g0, lin, np.zeros(P3))

    def by_velocity(dzd):
        g = moved(g0, g0.zeta_A, dzd.reshape(g0.zeta_A.shape))
        loads = joukowski_loads(build_system([g]), lin.gamma0, w0, flow, 0.0, 1.0, 1e-6)
        return flatten_grids(loads.node_forces_A)

    def by_gamma(dg):
        loads = joukowski_loads(s0, lin.gamma0 + dg, w0, flow, 0.0, 1.0, 1e-6)
        return flatten_grids(loads.node_forces_A)

    fd = _fd(by_velocity, P3)
    assert np.allclose(lin.F_vel.toarray(), fd, atol=1e-8 * np.abs(fd).max())
    fd = _fd(by_gamma, R)
    assert np.allclose(lin.F_gamma.toarray(), fd, atol=1e-8 * np.abs(fd).max())


def test_steady_sideslip_derivatives_match_the_nonlinear_vlm():
    """A lifting swept flying wing (the SFW lattice, two surfaces, at 6.5 deg) moving sideways
    at constant speed: the linear UVLM settles to the side force, rolling and yawing moments per
    radian of sideslip of the nonlinear steady VLM (wake as long). Measured: -15.460, 2304.68,
    -68.19 (N, N m per rad), equal to 1e-5 relative."""
    from flexwing.aero.lattice import aircraft_grids
    from flexwing.aero.steady import steady_rigid
    from flexwing.cases import sfw

    grids = aircraft_grids(sfw(0.1, n_elements=10, m_chordwise=4))
    al, V, rho, b = np.radians(6.5), 30.0, 1.225, 1e-3
    lin = linear_uvlm(grids, (np.cos(al), 0.0, np.sin(al)), wake_chords=4.0)
    length = lin.wake_delay.max() * lin.ds

    def loads(beta):
        r = steady_rigid(grids, V, al, rho, beta=beta, wake_length=length)
        return np.concatenate([r.force_A, r.moment_A])

    ref = (loads(b) - loads(-b)) / (2 * b)
    v, n, dt = V * np.sin(b), 400, lin.ds / V  # the wind from -y: the lattice moving +y
    dz, dzd = np.zeros((n, 3 * lin.n_points)), np.zeros((n, 3 * lin.n_points))
    dz[:, 1::3] = v * dt * np.arange(1, n + 1)[:, None]
    dzd[:, 1::3] = v
    f, _ = lin.simulate(V, rho, dz, dzd)
    pts = np.concatenate([g.zeta_A.reshape(-1, 3) for g in grids]) + dz[-1].reshape(-1, 3)
    fl = f[-1].reshape(-1, 3)
    got = np.concatenate([fl.sum(0), np.cross(pts, fl).sum(0)]) / b
    for k in (1, 3, 5):  # side force, rolling and yawing moments
        assert got[k] == pytest.approx(ref[k], rel=1e-4), (k, got, ref)


def test_loaded_state_space_reproduces_simulate():
    """The UVLM-alone state space about a lifting reference (last-input and trailing-edge
    history states) steps exactly as ``simulate`` (first-order Gamma_dot in both: the state
    space cannot switch order at its first step)."""
    g0 = rectangular_wing(4.0, 1.0, 3, 4, mirror=True)
    lin = linear_uvlm([g0], E, wake_chords=2.0, gamma_dot_order=1)
    ss = lin.state_space(10.0, 1.2)
    assert ss.n_states == len(ss.state_names)
    rng = np.random.default_rng(3)
    n, P3 = 12, 3 * lin.n_points
    dz, dzd = 1e-3 * rng.normal(size=(n, P3)), 1e-2 * rng.normal(size=(n, P3))
    f_ref, _ = lin.simulate(10.0, 1.2, dz, dzd)
    x = np.zeros(ss.n_states)
    for k in range(n):
        u = np.concatenate([dz[k], dzd[k], np.zeros(3 * lin.n_rings)])
        x = ss.A @ x + ss.B @ u
        assert np.allclose(ss.C @ x, f_ref[k], atol=1e-12 * np.abs(f_ref).max()), k
