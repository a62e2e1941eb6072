"""Finite-rotation utilities: exponential and logarithmic maps, tangent operator, quaternions."""

import numpy as np
import pytest

from flexwing.structure.rotations import (
    crv_to_rot,
    quat_from_crv,
    quat_to_rot,
    rescale_crv,
    rot_to_crv,
    tangent,
    tangent_inv,
    vee,
)


@pytest.mark.parametrize("scale", [1e-12, 1e-5, 1e-3, 0.5, 2.0, 3.1])
def test_exp_log_round_trip(rng, scale):
    axis = rng.normal(size=(50, 3))
    psi = scale * axis / np.linalg.norm(axis, axis=1, keepdims=True)
    R = crv_to_rot(psi)
    assert np.allclose(R @ np.swapaxes(R, 1, 2), np.eye(3), atol=1e-14)
    assert np.allclose(np.linalg.det(R), 1.0)
    assert np.allclose(rot_to_crv(R), psi, atol=1e-12, rtol=1e-11)


@pytest.mark.parametrize("scale", [1e-6, 0.3, 2.5])
def test_tangent_operator_is_the_spin_of_a_variation(rng, scale):
    """delta R R^T = (T(psi) delta psi)^, checked by central differences."""
    psi = scale * rng.normal(size=(20, 3))
    dpsi = rng.normal(size=(20, 3))
    h = 1e-6
    dR = (crv_to_rot(psi + h * dpsi) - crv_to_rot(psi - h * dpsi)) / (2 * h)
    spin = vee(dR @ np.swapaxes(crv_to_rot(psi), 1, 2))
    assert np.allclose(spin, np.einsum("eij,ej->ei", tangent(psi), dpsi), atol=1e-8)
    assert np.allclose(tangent_inv(psi) @ tangent(psi), np.eye(3), atol=1e-12)


def test_rescale():
    psi = np.array([[0.0, 0.0, 1.5 * np.pi], [7.0, 0.0, 0.0]])
    out = rescale_crv(psi)
    assert np.all(np.linalg.norm(out, axis=1) <= np.pi + 1e-12)
    assert np.allclose(crv_to_rot(out), crv_to_rot(psi), atol=1e-12)


def test_quaternions(rng):
    psi = rng.normal(size=(10, 3))
    psi = rescale_crv(psi)
    q = quat_from_crv(psi)
    assert np.allclose(np.linalg.norm(q, axis=1), 1.0)
    assert np.allclose(quat_to_rot(q), crv_to_rot(psi), atol=1e-13)


def test_log_is_complex_step_safe(rng):
    """The log map differentiates exactly by complex step (used for exact tangents)."""
    psi = rng.normal(size=3)
    d = rng.normal(size=3)
    h = 1e-30
    cs = rot_to_crv(crv_to_rot(psi + 1j * h * d)).imag / h
    fd = (rot_to_crv(crv_to_rot(psi + 1e-6 * d)) - rot_to_crv(crv_to_rot(psi - 1e-6 * d))) / 2e-6
    assert np.allclose(cs, fd, atol=1e-8)


def test_rescale_crv_keeps_a_complex_step():
    """A complex step through rescale_crv keeps its imaginary part (it was cast away by
    dtype=float) and gives the derivative of the real map, inside and beyond |psi| = pi."""
    from flexwing.structure.rotations import rescale_crv

    h = 1e-30
    for psi0 in (np.array([[0.3, -0.2, 0.5]]), np.array([[2.5, 2.0, -1.5]])):
        d = np.array([[0.1, 0.7, -0.4]])
        step = rescale_crv(psi0 + 1j * h * d).imag / h
        fd = (rescale_crv(psi0 + 1e-7 * d) - rescale_crv(psi0 - 1e-7 * d)) / 2e-7
        np.testing.assert_allclose(step, fd, rtol=1e-6, atol=1e-9)  # central FD: O(h^2) ~ 1e-14
        np.testing.assert_array_equal(rescale_crv(psi0 + 1j * h * d).real, rescale_crv(psi0))
