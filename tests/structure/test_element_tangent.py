"""Closed-form element tangent (compiled, element_kernels) vs the complex-step oracle and central
finite differences."""

from __future__ import annotations

import numpy as np
import pytest

from flexwing.model.parts import skew
from flexwing.structure.element import element_forces, element_tangent
from flexwing.structure.element_kernels import _d_tangent
from flexwing.structure.element_tangent import SERIES
from flexwing.structure.rotations import crv_to_rot, tangent, tangent_inv

CS_TOL = 1e-8  # relative to max|K| of each element
FD_TOL = 1e-5
CS_STEP = 1e-30


def element_tangent_complex_step(x1, x2, R1, R2, Lam0, L0, S):
    """Element tangent K[i, j] = d f_i / d q_j (E, 12, 12), q = (x1, theta1, x2, theta2), spin
    variations theta (delta R = dtheta^ R); material plus geometric stiffness, exact to round-off
    (complex step of ``element_forces``)."""
    h = CS_STEP
    eye3 = np.eye(3)
    # 12 perturbed copies stacked on a leading axis: (12, n, ...)
    X1, X2, RR1, RR2 = (
        np.broadcast_to(a, (12,) + a.shape).astype(complex) for a in (x1, x2, R1, R2)
    )
    for k in range(3):
        X1[k] = X1[k] + 1j * h * eye3[k]
        X2[6 + k] = X2[6 + k] + 1j * h * eye3[k]
        RR1[3 + k] = RR1[3 + k] + 1j * h * (skew(eye3[k]) @ R1)
        RR2[9 + k] = RR2[9 + k] + 1j * h * (skew(eye3[k]) @ R2)
    same = (np.broadcast_to(a, (12,) + np.shape(a)) for a in (Lam0, L0, S))  # unperturbed
    f, _ = element_forces(X1, X2, RR1, RR2, *same)
    # f[j, e, i] = d f_i / d q_j * h  ->  K[e, i, j]
    return np.transpose(f.imag / h, (1, 2, 0))


def _random_rotations(rng, n, max_angle):
    v = rng.normal(size=(n, 3))
    v *= (rng.uniform(0.0, max_angle, n) / np.linalg.norm(v, axis=1))[:, None]
    return crv_to_rot(v)


def _spd(rng, n, scale=1.0):
    A = rng.normal(size=(n, 6, 6))
    D = np.diag([10.0, 3.0, 3.0, 1.0, 2.0, 2.0])
    return scale * (A @ np.swapaxes(A, -1, -2) + D)


def _state(rng, n, rel_angle=2.5, rel_vec=None):
    """Random element states: R2 = R1 exp(phi^) with |phi| <= rel_angle (or phi = rel_vec)."""
    R1 = _random_rotations(rng, n, np.pi)
    if rel_vec is None:
        Q = _random_rotations(rng, n, rel_angle)
    else:
        Q = crv_to_rot(rel_vec)
    R2 = R1 @ Q
    Lam0 = _random_rotations(rng, n, np.pi)
    L0 = rng.uniform(0.3, 2.0, n)
    x1 = rng.normal(size=(n, 3))
    x2 = x1 + L0[:, None] * rng.normal(size=(n, 3))
    return x1, x2, R1, R2, Lam0, L0, _spd(rng, n)


def _rel_err(K, Kref):
    return np.max(np.abs(K - Kref), axis=(1, 2)) / np.max(np.abs(Kref), axis=(1, 2))


def _fd_tangent(x1, x2, R1, R2, Lam0, L0, S, h=1e-6):
    """Central differences of element_forces, spin perturbations R_i -> exp(+-h e_k^) R_i."""
    n = len(L0)
    K = np.zeros((n, 12, 12))
    for j in range(12):
        node, k = divmod(j, 6)
        fs = []
        for sgn in (1.0, -1.0):
            a = [x1.copy(), x2.copy()]
            R = [R1.copy(), R2.copy()]
            e = np.zeros(3)
            if k < 3:
                e[k] = sgn * h
                a[node] = a[node] + e
            else:
                e[k - 3] = sgn * h
                R[node] = crv_to_rot(e) @ R[node]
            fs.append(element_forces(a[0], a[1], R[0], R[1], Lam0, L0, S)[0])
        K[:, :, j] = (fs[0] - fs[1]) / (2 * h)
    return K


def test_matches_complex_step_large_rotations():
    rng = np.random.default_rng(1)
    args = _state(rng, 400, rel_angle=2.5)
    err = _rel_err(element_tangent(*args), element_tangent_complex_step(*args))
    assert err.max() < CS_TOL, err.max()


def test_round_off_agreement_away_from_small_angles():
    """For 0.3 <= |phi| <= 2.5 the two are equal to round-off. (Closer to |phi| ~ 1e-3 the
    complex step inherits the cancellation of the closed-form T coefficients in rotations.py,
    ~1e-10 relative; the analytic tangent uses Taylor series there.)"""
    rng = np.random.default_rng(11)
    v = rng.normal(size=(200, 3))
    v *= (rng.uniform(0.3, 2.5, 200) / np.linalg.norm(v, axis=1))[:, None]
    args = _state(rng, 200, rel_vec=v)
    err = _rel_err(element_tangent(*args), element_tangent_complex_step(*args))
    assert err.max() < 1e-13, err.max()


def test_matches_finite_differences():
    rng = np.random.default_rng(2)
    args = _state(rng, 60, rel_angle=2.5)
    err = _rel_err(element_tangent(*args), _fd_tangent(*args))
    assert err.max() < FD_TOL, err.max()


@pytest.mark.parametrize("scale", [1e-9, 1e-6, 1e-3, 0.49, 0.51, 0.99, 1.01])
def test_small_and_threshold_angles(scale):
    """|phi| around the series switches (1e-4 in rotations, 0.5 for |psi| here, phi/2 -> 1)."""
    rng = np.random.default_rng(3)
    v = rng.normal(size=(50, 3))
    v *= scale / np.linalg.norm(v, axis=1)[:, None]
    args = _state(rng, 50, rel_vec=v)
    K = element_tangent(*args)
    assert _rel_err(K, element_tangent_complex_step(*args)).max() < CS_TOL
    assert _rel_err(K[:10], _fd_tangent(*(a[:10] for a in args))).max() < FD_TOL


def test_exactly_zero_relative_rotation():
    rng = np.random.default_rng(4)
    n = 20
    _, _, _, _, Lam0, L0, S = _state(rng, n)
    x1 = rng.normal(size=(n, 3))
    x2 = x1 + rng.normal(size=(n, 3))
    # R1 = R2 = I and R1 = R2 = a signed permutation: R1^T R2 == I exactly, phi == 0
    P = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, 0.0, 0.0]])
    for R in (np.broadcast_to(np.eye(3), (n, 3, 3)), np.broadcast_to(P, (n, 3, 3))):
        args = (x1, x2, R.copy(), R.copy(), Lam0, L0, S)
        K = element_tangent(*args)
        assert np.all(np.isfinite(K))
        assert _rel_err(K, element_tangent_complex_step(*args)).max() < CS_TOL
        assert _rel_err(K, _fd_tangent(*args)).max() < FD_TOL


def test_reference_configuration_is_linear_stiffness():
    """Unstressed straight element: K = B^T S B / L with the linear beam strain matrix."""
    rng = np.random.default_rng(5)
    n = 5
    Lam0 = _random_rotations(rng, n, np.pi)
    L0 = rng.uniform(0.5, 2.0, n)
    x1 = rng.normal(size=(n, 3))
    x2 = x1 + L0[:, None] * Lam0[:, :, 0]
    R = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
    S = _spd(rng, n)
    K = element_tangent(x1, x2, R, R, Lam0, L0, S)
    # gamma = Lam0^T (du2 - du1)/L + (Lam0^T t)^ ... in frame B: strain operator (6 x 12)
    LT = np.swapaxes(Lam0, -1, -2)
    half_tx = 0.5 * skew(L0[:, None] * Lam0[:, :, 0])  # (x2 - x1)^ / 2
    B = np.zeros((n, 6, 12))
    B[:, :3, 0:3] = -LT
    B[:, :3, 6:9] = LT
    B[:, :3, 3:6] = LT @ half_tx
    B[:, :3, 9:12] = LT @ half_tx
    B[:, 3:, 3:6] = -LT
    B[:, 3:, 9:12] = LT
    B /= L0[:, None, None]
    Klin = L0[:, None, None] * np.swapaxes(B, -1, -2) @ S @ B
    assert _rel_err(K, Klin).max() < 1e-13


def test_stressed_state_geometric_stiffness():
    """Strongly prestressed element (10% stretch, shear, curvature, twist, stiff section): the
    stress-dependent (geometric) terms are large and must still match the oracles."""
    rng = np.random.default_rng(6)
    n = 40
    Lam0 = _random_rotations(rng, n, np.pi)
    R1 = _random_rotations(rng, n, np.pi)
    L0 = rng.uniform(0.5, 2.0, n)
    kappa = rng.normal(scale=0.8, size=(n, 3)) / L0[:, None]  # frame B
    phi = np.einsum("nij,nj->ni", Lam0, kappa) * L0[:, None]
    E = crv_to_rot(0.5 * phi)
    gamma = np.array([0.1, 0.03, -0.02]) + rng.normal(scale=0.01, size=(n, 3))
    d = np.einsum("nij,nj->ni", E @ Lam0, L0[:, None] * (gamma + [1.0, 0.0, 0.0]))
    x1 = rng.normal(size=(n, 3))
    x2 = x1 + np.einsum("nij,nj->ni", R1, d)
    R2 = R1 @ crv_to_rot(phi)
    S = _spd(rng, n, scale=1e6)
    args = (x1, x2, R1, R2, Lam0, L0, S)
    K = element_tangent(*args)
    assert _rel_err(K, element_tangent_complex_step(*args)).max() < CS_TOL
    assert _rel_err(K, _fd_tangent(*args)).max() < FD_TOL
    strain = np.concatenate([gamma, kappa], axis=1)
    stress = np.einsum("nij,nj->ni", S, strain)
    assert np.all(np.abs(stress).max(axis=1) > 1e3)


def test_batch_shapes_and_single_element():
    rng = np.random.default_rng(8)
    args = _state(rng, 6)
    K = element_tangent(*args)
    K1 = element_tangent(*(a[2:3] for a in args))
    K0 = element_tangent(*(a[2] for a in args))  # one element, no batch axis
    assert K.shape == (6, 12, 12) and K1.shape == (1, 12, 12) and K0.shape == (12, 12)
    np.testing.assert_allclose(K1[0], K[2], rtol=0, atol=1e-14 * np.abs(K[2]).max())
    np.testing.assert_array_equal(K0, K1[0])


def test_complex_input_is_differentiated_by_its_imaginary_part():
    """A complex step of the section stiffness through element_tangent (as the sensitivities
    take it) gives the tangent of the stepped stiffness: K is linear in S, so exactly dK/dS."""
    rng = np.random.default_rng(10)
    x1, x2, R1, R2, Lam0, L0, S = _state(rng, 5)
    dS = _spd(rng, 5)
    h = 1e-30
    K = element_tangent(x1, x2, R1, R2, Lam0, L0, S + 1j * h * dS)
    np.testing.assert_allclose(K.real, element_tangent(x1, x2, R1, R2, Lam0, L0, S), rtol=1e-13)
    ref = element_tangent(x1, x2, R1, R2, Lam0, L0, dS)
    np.testing.assert_allclose(K.imag / h, ref, rtol=0, atol=1e-13 * np.abs(ref).max())


@pytest.mark.parametrize("angle", [0.0, 1e-9, 1e-5, 0.3, 0.5, 1.0, 2.5, 3.1])
def test_tangent_operator_derivatives(angle):
    """D[T^T](psi; v) and D[T^-T](psi; v) against the complex step of rotations.tangent(_inv)."""
    rng = np.random.default_rng(9)
    psi = rng.normal(size=(8, 3))
    psi *= angle / np.linalg.norm(psi, axis=1)[:, None]
    v = rng.normal(size=(8, 3))
    h = 1e-30
    for fun, inverse in ((tangent, False), (tangent_inv, True)):
        ref = np.zeros((8, 3, 3))
        for k in range(3):
            dp = np.zeros(3, dtype=complex)
            dp[k] = 1j * h
            ref[:, :, k] = np.einsum("nji,nj->ni", fun(psi + dp), v).imag / h
        got = np.array([_d_tangent(p, w, SERIES, inverse) for p, w in zip(psi, v, strict=True)])
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12)
