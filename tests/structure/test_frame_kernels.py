"""The compiled loops of the moving-frame step (structure.frame_kernels) against the numpy code
they replace (here, as their oracles; transfer_loads on complex-typed rotations of zero
imaginary part takes T_f), and the free-flight step's factor carried across steps against a
fresh one a step."""

import numpy as np
import pytest

from flexwing.aero.mapping import aircraft_maps, transfer_loads
from flexwing.cases import sfw
from flexwing.coupling.body_frame_dynamic import simulate_free_flight_aeroelastic
from flexwing.model.parts import skew
from flexwing.structure import body_frame as bf
from flexwing.structure.assembly import BeamState
from flexwing.structure.element import body_mass_A
from flexwing.structure.frame_kernels import attitude_kernel
from flexwing.structure.inertia import (
    _gather,
    body_momenta,
    body_triad,
    inertia_bodies,
    inertia_mass,
    momenta,
)
from flexwing.structure.modal import rigid_body_modes
from flexwing.structure.rotations import crv_to_rot, quat_from_crv

# same formulas summed in another order: a few ulps of the largest term, so 1e-12 of the
# result's largest entry leaves margin over round-off without hiding a wrong term
REL = 1e-12


@pytest.fixture(scope="module")
def aircraft():
    return sfw(0.25, n_elements=8, m_chordwise=2)


def _state(structure, rng, rot=0.3):
    span = np.ptp(structure.node_pos_A, axis=0).max()
    pos = structure.node_pos_A + 0.05 * span * rng.normal(size=structure.node_pos_A.shape)
    return BeamState(pos, rot * rng.uniform(-1, 1, size=pos.shape))


def _close(new, old):
    old = np.real(old)
    assert np.abs(new - old).max() <= REL * np.abs(old).max()


def test_momenta_kernel_is_the_numpy_momenta(aircraft, rng):
    s = aircraft.structure
    b = inertia_bodies(s)
    eta = _state(s, rng)
    y = rng.normal(size=s.n_dof)
    P, H = momenta(b, eta.pos_A, eta.R, y)  # compiled
    R1, R2, Y, _ = _gather(b, eta.R, y, y)  # numpy: sum_a p_a, sum_a (x_a x p_a + h_a)
    mu = body_momenta(body_mass_A(body_triad(R1, R2, b.Lam0)[0], b.M0), b.W, Y)
    X = np.stack([eta.pos_A[b.n1], eta.pos_A[b.n2]], axis=1)
    P0, H0 = mu[..., :3].sum(axis=(0, 1)), (np.cross(X, mu[..., :3]) + mu[..., 3:]).sum(axis=(0, 1))
    _close(P, P0)
    _close(H, H0)
    # and the momenta are Phi^T M y, the rigid rows' definition
    Phi = rigid_body_modes(s, eta)
    _close(np.concatenate([P, H]), Phi.T @ (inertia_mass(b, eta.R) @ y))


def _numpy_momentum_spin(bodies, pos_A, R, y):
    """``momentum_spin_tangent`` vectorised (the compiled loop's oracle)."""
    n1, n2 = bodies.n1, bodies.n2
    Lam, A1, A2 = body_triad(R[n1], R[n2], bodies.Lam0)
    M_A = body_mass_A(Lam, bodies.M0)
    y6 = y.reshape(-1, 6)
    Y = np.stack([y6[n1], y6[n2]], axis=1)  # (B, 2, 6)
    nu = Y @ np.swapaxes(M_A, -1, -2)  # M_A y_b (B, 2, 6)
    # d(M_A y_b)/dO = -[nu_v^; nu_w^] + M_A [v_b^; w_b^]  (B, 2, 6, 3)
    dnu = -np.concatenate([skew(nu[..., :3]), skew(nu[..., 3:])], axis=-2)
    dnu = dnu + M_A[:, None] @ np.concatenate([skew(Y[..., :3]), skew(Y[..., 3:])], axis=-2)
    dmu = np.einsum("bac,bcij->baij", bodies.W, dnu)  # d mu_a / dO (B, 2, 6, 3)
    X = np.stack([pos_A[n1], pos_A[n2]], axis=1)
    dP = dmu[..., :3, :].sum(axis=1)
    dH = (skew(X) @ dmu[..., :3, :] + dmu[..., 3:, :]).sum(axis=1)
    J = np.concatenate([dP, dH], axis=1)  # (B, 6, 3)
    out = np.zeros((6, len(y6), 6))
    np.add.at(out, (slice(None), n1, slice(3, 6)), np.transpose(J @ A1, (1, 0, 2)))
    np.add.at(out, (slice(None), n2, slice(3, 6)), np.transpose(J @ A2, (1, 0, 2)))
    return out.reshape(6, -1)


def _numpy_acceleration(pos_A, eta_dot, eta_ddot, beta, beta_dot):
    """``absolute_acceleration`` vectorised (the compiled loop's oracle)."""
    y, a = eta_dot.reshape(-1, 6), eta_ddot.reshape(-1, 6)
    v, w, vd, wd = beta[:3], beta[3:], beta_dot[:3], beta_dot[3:]
    if not (np.any(w) or np.any(wd)):  # a frame that does not turn: the cross terms vanish
        return np.concatenate([a[:, :3] + vd, a[:, 3:]], axis=1).ravel()
    a_v = (
        a[:, :3]
        + vd
        + np.cross(wd, pos_A)
        + 2.0 * np.cross(w, y[:, :3])
        + np.cross(w, v + np.cross(w, pos_A))
    )
    a_w = a[:, 3:] + wd + np.cross(w, y[:, 3:])
    return np.concatenate([a_v, a_w], axis=1).ravel()


def _quat_mul(p, q):
    p0, pv, q0, qv = p[0], p[1:], q[0], q[1:]
    return np.concatenate([[p0 * q0 - pv @ qv], p0 * qv + q0 * pv + np.cross(pv, qv)])


def test_momentum_spin_kernel_is_the_numpy_one(aircraft, rng):
    """d(P_A, H_A)/d theta compiled equals the vectorised numpy (elements and lumped masses)."""
    s = aircraft.structure
    b = inertia_bodies(s)
    eta = _state(s, rng)
    y = rng.normal(size=s.n_dof)
    J = bf.momentum_spin_tangent(b, eta.pos_A, eta.R, y)  # compiled
    _close(J, _numpy_momentum_spin(b, eta.pos_A, eta.R, y))


@pytest.mark.parametrize("turning", [True, False])
def test_frame_acceleration_kernel_is_the_numpy_one(aircraft, rng, turning):
    s = aircraft.structure
    pos = _state(s, rng).pos_A
    yd, ydd = rng.normal(size=s.n_dof), rng.normal(size=s.n_dof)
    beta, beta_dot = rng.normal(size=6), rng.normal(size=6)
    if not turning:
        beta[3:], beta_dot[3:] = 0.0, 0.0
    new = bf.absolute_acceleration(pos, yd, ydd, beta, beta_dot)
    old = _numpy_acceleration(pos, yd, ydd, beta, beta_dot)
    _close(new, old)


@pytest.mark.parametrize("size", [1e-9, 0.05, 0.2, 2.5])
def test_attitude_kernel_is_quaternion_product_and_rodrigues(rng, size):
    chi = rng.normal(size=4)
    chi /= np.linalg.norm(chi)
    phi = size * rng.uniform(-1, 1, size=3) / np.sqrt(3)
    q, E = attitude_kernel(chi, phi)
    old = _quat_mul(chi, quat_from_crv(phi))
    assert np.allclose(q, old / np.linalg.norm(old), rtol=0, atol=1e-15)
    assert np.allclose(E, crv_to_rot(phi), rtol=0, atol=1e-15)


@pytest.mark.filterwarnings("ignore::numpy.exceptions.ComplexWarning")  # numpy path, real out
def test_transfer_kernel_is_the_numpy_transfer(aircraft, rng):
    eta = _state(aircraft.structure, rng)
    eta_c = BeamState(eta.pos_A, eta.psi.astype(complex))  # complex rotations: the numpy path
    for smap in aircraft_maps(aircraft):
        f = rng.normal(size=(*smap.shape, 3))
        _close(transfer_loads(smap, eta, f), transfer_loads(smap, eta_c, f))


def test_rigid_body_modes_are_unit_translations_and_rotations(aircraft, rng):
    s = aircraft.structure
    eta = _state(s, rng)
    Phi = rigid_body_modes(s, eta).reshape(s.n_nodes, 6, 6)
    for k in range(3):
        assert np.array_equal(Phi[:, :3, k], np.broadcast_to(np.eye(3)[k], (s.n_nodes, 3)))
        assert np.array_equal(Phi[:, 3:, 3 + k], np.broadcast_to(np.eye(3)[k], (s.n_nodes, 3)))
        assert np.allclose(Phi[:, :3, 3 + k], np.cross(np.eye(3)[k], eta.pos_A), rtol=0, atol=0)


def test_weight_is_the_mass_matrix_times_the_field(aircraft, rng):
    s = aircraft.structure
    b = inertia_bodies(s)
    eta = _state(s, rng)
    g6 = bf.gravity_field(rng.normal(size=3), s.n_nodes)
    _close(bf._weight(b, eta.R, g6), inertia_mass(b, eta.R) @ g6)


def test_free_flight_carries_the_tangent_and_keeps_the_answer(aircraft, monkeypatch):
    """The factor carried into the next step saves factorisations; the histories stay those of
    a fresh tangent a step to the coupling tolerance."""
    kw = dict(speed=30.0, rho=1.225, alpha_deg=2.0, gravity=False, tol_coupling=1e-8)
    made = []
    of = bf._Factor.of.__func__
    monkeypatch.setattr(bf._Factor, "of", classmethod(lambda c, *a: made.append(1) or of(c, *a)))
    carried = simulate_free_flight_aeroelastic(aircraft, 8 * 0.004, dt=0.004, **kw)
    n_carried = len(made)
    made.clear()
    monkeypatch.setattr(bf, "_carry_factor", lambda prob, step: None)
    fresh = simulate_free_flight_aeroelastic(aircraft, 8 * 0.004, dt=0.004, **kw)
    assert n_carried < len(made)
    # both converge the loads to 1e-8: their histories differ by about that of the motion
    for a, b in ((carried.tip_displacement_A, fresh.tip_displacement_A),
                 (carried.beta, fresh.beta)):  # fmt: skip
        motion = np.abs(b - b[0]).max()
        assert np.abs(a - b).max() <= 1e-5 * motion


def test_a_poor_carried_tangent_is_refreshed_and_keeps_the_answer(aircraft, monkeypatch):
    """A carried factor of a wrong matrix (the tangent's sign flipped: modified Newton would
    diverge) is refreshed by the slow-contraction test; the answer is a fresh tangent's."""
    kw = dict(speed=30.0, rho=1.225, alpha_deg=2.0, gravity=False, tol_coupling=1e-8)
    good = simulate_free_flight_aeroelastic(aircraft, 4 * 0.004, dt=0.004, **kw)
    carry = bf._carry_factor

    def flipped(prob, step):
        carry(prob, step)
        if step.factor:
            f = step.factor[0]
            step.factor[:] = [bf._Factor.of(-f.matrix, f.n_border, f.scale)]

    monkeypatch.setattr(bf, "_carry_factor", flipped)
    poor = simulate_free_flight_aeroelastic(aircraft, 4 * 0.004, dt=0.004, **kw)
    assert poor.newton_iterations.sum() > good.newton_iterations.sum()  # it was used
    motion = np.abs(good.beta - good.beta[0]).max()
    assert np.abs(poor.beta - good.beta).max() <= 1e-5 * motion
