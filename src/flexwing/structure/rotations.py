"""Finite rotations: Cartesian rotation vector (CRV), its tangent operator, quaternions.

All functions are vectorised over leading axes and complex-safe (no abs, no real-only branch
functions of the argument), so that complex-step differentiation passes through them.

Convention: R = exp(psi^) maps vectors of the rotated triad to the fixed frame. The spatial
tangent operator T(psi) gives the spin of a variation, delta R R^T = (T(psi) delta psi)^, and
R^T delta R = (T(psi)^T delta psi)^ (Geradin & Cardona 2001, ch. 4).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from flexwing.model.parts import skew
from flexwing.structure.element_kernels import rot_to_crv_kernel

__all__ = [
    "skew",
    "vee",
    "crv_to_rot",
    "rot_to_crv",
    "tangent",
    "tangent_inv",
    "rescale_crv",
    "quat_to_rot",
    "rot_to_quat",
    "quat_from_crv",
]

_SMALL = 0.1  # below this angle (rad) 5-term Taylor series replace the closed forms (<1e-15)


def vee(W: NDArray) -> NDArray:
    """Axial vector of the skew part of W: vee(skew(a)) == a."""
    return 0.5 * np.stack(
        [W[..., 2, 1] - W[..., 1, 2], W[..., 0, 2] - W[..., 2, 0], W[..., 1, 0] - W[..., 0, 1]],
        axis=-1,
    )


def _angle2(psi: NDArray) -> NDArray:
    return np.einsum("...i,...i->...", psi, psi)


def _coefficients(t2: NDArray) -> tuple[NDArray, NDArray, NDArray, NDArray, NDArray]:
    """sin t/t, (1-cos t)/t^2, (t-sin t)/t^3, 1/t^2 - (1+cos t)/(2t sin t), functions of t^2."""
    small = np.real(t2) < _SMALL**2
    t2s = np.where(small, 1.0, t2)
    t = np.sqrt(t2s)
    s, c = np.sin(t), np.cos(t)
    u = t2  # series in t^2, truncation below 1e-15 relative for t < 0.1
    sinc = np.where(small, 1 - u / 6 * (1 - u / 20 * (1 - u / 42 * (1 - u / 72))), s / t)
    sh = np.sin(0.5 * t)
    a = np.where(small, 0.5 - u / 24 + u**2 / 720 - u**3 / 40320 + u**4 / 3628800, 2 * sh**2 / t2s)
    b = np.where(
        small, 1 / 6 - u / 120 + u**2 / 5040 - u**3 / 362880 + u**4 / 39916800, (t - s) / (t2s * t)
    )
    # guard sin t -> 0 at t = pi; the CRV is kept within |psi| <= pi by rescale_crv
    denom = np.where(small, 1.0, 2 * t * s)
    cinv = np.where(
        small,
        1 / 12 + u / 720 + u**2 / 30240 + u**3 / 1209600 + u**4 / 47900160,
        1 / t2s - (1 + c) / denom,
    )
    return sinc, a, b, cinv, small


def _quadratic_in_skew(psi: NDArray, c1: float | NDArray, c2: NDArray) -> NDArray:
    """I + c1 psi^ + c2 psi^2, the form of every operator below (c1, c2 per vector)."""
    P = skew(psi)
    eye = np.broadcast_to(np.eye(3), P.shape)
    return eye + np.asarray(c1)[..., None, None] * P + c2[..., None, None] * (P @ P)


def crv_to_rot(psi: NDArray) -> NDArray:
    """Rodrigues: R = I + sin(t)/t psi^ + (1-cos t)/t^2 psi^2, t = |psi|."""
    psi = np.asarray(psi)
    sinc, a, _, _, _ = _coefficients(_angle2(psi))
    return _quadratic_in_skew(psi, sinc, a)


def tangent(psi: NDArray) -> NDArray:
    """Spatial tangent operator T(psi) = I + (1-cos t)/t^2 psi^ + (t-sin t)/t^3 psi^2."""
    psi = np.asarray(psi)
    _, a, b, _, _ = _coefficients(_angle2(psi))
    return _quadratic_in_skew(psi, a, b)


def tangent_inv(psi: NDArray) -> NDArray:
    """Inverse of T: T^-1(psi) = I - psi^/2 + (1/t^2 - (1+cos t)/(2 t sin t)) psi^2."""
    psi = np.asarray(psi)
    _, _, _, cinv, _ = _coefficients(_angle2(psi))
    return _quadratic_in_skew(psi, -0.5, cinv)


def rot_to_quat(R: NDArray) -> NDArray:
    """Quaternion (q0, q1, q2, q3), q0 >= 0, of a rotation matrix (Shepperd's method)."""
    R = np.asarray(R)
    tr = R[..., 0, 0] + R[..., 1, 1] + R[..., 2, 2]
    diag = np.stack([tr, R[..., 0, 0], R[..., 1, 1], R[..., 2, 2]], axis=-1)
    k = np.argmax(np.real(diag), axis=-1)
    q = np.zeros(R.shape[:-2] + (4,), dtype=R.dtype)
    d21 = R[..., 2, 1] - R[..., 1, 2]
    d02 = R[..., 0, 2] - R[..., 2, 0]
    d10 = R[..., 1, 0] - R[..., 0, 1]
    s01 = R[..., 0, 1] + R[..., 1, 0]
    s02 = R[..., 0, 2] + R[..., 2, 0]
    s12 = R[..., 1, 2] + R[..., 2, 1]
    cases = [
        (1 + tr, d21, d02, d10),
        (d21, 1 + 2 * R[..., 0, 0] - tr, s01, s02),
        (d02, s01, 1 + 2 * R[..., 1, 1] - tr, s12),
        (d10, s02, s12, 1 + 2 * R[..., 2, 2] - tr),
    ]
    for j, comps in enumerate(cases):
        sel = k == j
        if not np.any(sel):
            continue
        big = comps[j][sel]
        scale = 0.5 / np.sqrt(big)
        for i in range(4):
            q[..., i][sel] = comps[i][sel] * scale
    sign = np.where(np.real(q[..., 0]) < 0, -1.0, 1.0)
    return q * sign[..., None]


def quat_to_rot(q: NDArray) -> NDArray:
    """Rotation matrix of a unit quaternion (q0 scalar first)."""
    q = np.asarray(q)
    q0, v = q[..., 0], q[..., 1:]
    V = skew(v)
    eye = np.broadcast_to(np.eye(3), V.shape)
    return eye + 2 * q0[..., None, None] * V + 2 * (V @ V)


def quat_from_crv(psi: NDArray) -> NDArray:
    """Quaternion of exp(psi^): (cos t/2, sin(t/2)/t psi)."""
    psi = np.asarray(psi)
    t2 = _angle2(psi)
    small = np.real(t2) < _SMALL**2
    t = np.sqrt(np.where(small, 1.0, t2))
    half = np.where(small, 0.5 - t2 / 48 + t2**2 / 3840, np.sin(t / 2) / t)
    q0 = np.where(small, 1 - t2 / 8 + t2**2 / 384, np.cos(t / 2))
    return np.concatenate([q0[..., None], half[..., None] * psi], axis=-1)


def rot_to_crv(R: NDArray) -> NDArray:
    """Logarithmic map: the CRV psi, |psi| <= pi, with exp(psi^) == R: Shepperd's quaternion
    (q0 >= 0), then psi = 2 atan(s/q0) v/s, s = |v| (compiled, element_kernels; complex-safe)."""
    R = np.asarray(R)
    flat = np.ascontiguousarray(R.reshape(-1, 3, 3), dtype=np.result_type(R, float))
    return rot_to_crv_kernel(flat).reshape(R.shape[:-1])


def rescale_crv(psi: NDArray) -> NDArray:
    """The equivalent CRV of angle <= pi (psi and psi (1 - 2 pi/t) give the same rotation)."""
    psi = np.asarray(psi)
    psi = psi.astype(np.result_type(psi.dtype, float), copy=False)  # a complex step keeps its part
    t = np.sqrt(_angle2(psi))
    big = t.real > np.pi
    if not np.any(big):
        return psi
    out = psi.copy()
    tb = t[big]
    k = np.floor((tb.real + np.pi) / (2 * np.pi))
    out[big] = psi[big] * ((tb - 2 * np.pi * k) / tb)[..., None]
    return out
