"""Compiled loops over the beam's elements and inertial bodies: the nodal internal forces of
``element.element_forces`` and the inertial forces F_a of ``inertia``'s module docstring, one
pass of scalar 3x3 algebra per element, summed straight into the global vector; and the
closed-form element tangent of ``element_tangent`` (1.4 -> 0.16 ms for 32 elements).

Same formulas, term for term, as vectorised numpy: ``element_forces``, which stays the
complex-step path of the forces, and the bodies' numpy form, the oracle of their tests only
(src gives the bodies real states); a 32-element residual was mostly numpy call overhead.
Scratch 3x3 arrays are allocated once per call, not per element. The element tangent and the
log map (``rotations.rot_to_crv``) are only here, for real and complex (complex-step) states
alike; the tangent's oracle is the complex step of ``element.element_forces`` (tests).
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray

_SMALL2 = 0.01  # rotations._SMALL**2: below it the Taylor series of the coefficients


@njit(cache=True, inline="always")
def crv_coefficients(t2):
    """sin t/t, (1-cos t)/t^2, (t-sin t)/t^3, 1/t^2 - (1+cos t)/(2t sin t) (rotations)."""
    u = t2
    if t2.real < _SMALL2:
        sinc = 1 - u / 6 * (1 - u / 20 * (1 - u / 42 * (1 - u / 72)))
        a = 0.5 - u / 24 + u**2 / 720 - u**3 / 40320 + u**4 / 3628800
        b = 1 / 6 - u / 120 + u**2 / 5040 - u**3 / 362880 + u**4 / 39916800
        cinv = 1 / 12 + u / 720 + u**2 / 30240 + u**3 / 1209600 + u**4 / 47900160
        return sinc, a, b, cinv
    t = np.sqrt(t2)
    s, c = np.sin(t), np.cos(t)
    sh = np.sin(0.5 * t)
    return s / t, 2 * sh**2 / t2, (t - s) / (t2 * t), 1 / t2 - (1 + c) / (2 * t * s)


@njit(cache=True, inline="always")
def skew_quadratic(p0, p1, p2, c1, c2, out):
    """out = I + c1 psi^ + c2 psi^2 (rotations._quadratic_in_skew)."""
    # psi^2 = psi psi^T - |psi|^2 I
    t2 = p0 * p0 + p1 * p1 + p2 * p2
    out[0, 0] = 1 + c2 * (p0 * p0 - t2)
    out[1, 1] = 1 + c2 * (p1 * p1 - t2)
    out[2, 2] = 1 + c2 * (p2 * p2 - t2)
    out[0, 1] = -c1 * p2 + c2 * p0 * p1
    out[1, 0] = c1 * p2 + c2 * p0 * p1
    out[0, 2] = c1 * p1 + c2 * p0 * p2
    out[2, 0] = -c1 * p1 + c2 * p0 * p2
    out[1, 2] = -c1 * p0 + c2 * p1 * p2
    out[2, 1] = c1 * p0 + c2 * p1 * p2


@njit(cache=True)
def crv_to_rot_kernel(psi: NDArray) -> NDArray:
    """Rodrigues R = I + sin t/t psi^ + (1-cos t)/t^2 psi^2 of each CRV (n, 3) -> (n, 3, 3)."""
    n = psi.shape[0]
    R = np.empty((n, 3, 3))
    for i in range(n):
        p0, p1, p2 = psi[i, 0], psi[i, 1], psi[i, 2]
        sinc, a, _, _ = crv_coefficients(p0 * p0 + p1 * p1 + p2 * p2)
        skew_quadratic(p0, p1, p2, sinc, a, R[i])
    return R


@njit(cache=True, inline="always")
def rotation_log(Q):
    """The CRV (|psi| <= pi) of a rotation: Shepperd quaternion, then 2 atan (rotations)."""
    tr = Q[0, 0] + Q[1, 1] + Q[2, 2]
    d21, d02, d10 = Q[2, 1] - Q[1, 2], Q[0, 2] - Q[2, 0], Q[1, 0] - Q[0, 1]
    s01, s02, s12 = Q[0, 1] + Q[1, 0], Q[0, 2] + Q[2, 0], Q[1, 2] + Q[2, 1]
    k, best = 0, tr
    for j, dj in ((1, Q[0, 0]), (2, Q[1, 1]), (3, Q[2, 2])):
        if dj.real > best.real:  # first maximum, as np.argmax
            k, best = j, dj
    if k == 0:
        c0, c1, c2, c3, big = 1 + tr, d21, d02, d10, 1 + tr
    elif k == 1:
        big = 1 + 2 * Q[0, 0] - tr
        c0, c1, c2, c3 = d21, big, s01, s02
    elif k == 2:
        big = 1 + 2 * Q[1, 1] - tr
        c0, c1, c2, c3 = d02, s01, big, s12
    else:
        big = 1 + 2 * Q[2, 2] - tr
        c0, c1, c2, c3 = d10, s02, s12, big
    scale = 0.5 / np.sqrt(big)
    q0, v0, v1, v2 = c0 * scale, c1 * scale, c2 * scale, c3 * scale
    if q0.real < 0:
        q0, v0, v1, v2 = -q0, -v0, -v1, -v2
    s2 = v0 * v0 + v1 * v1 + v2 * v2
    q0s = q0 if q0.real > 0 else 1.0 + 0.0 * q0
    if s2.real < 1e-16:
        ratio = 2.0 / q0s * (1 - s2 / (3 * q0s**2) + s2**2 / (5 * q0s**4))
    else:
        s = np.sqrt(s2)
        half = np.arctan(s / q0s) if q0.real >= s.real else np.pi / 2 - np.arctan(q0 / s)
        ratio = 2 * half / s
    return ratio * v0, ratio * v1, ratio * v2


@njit(cache=True, inline="always")
def _relative_rotation(Q, E, Th, Ti):
    """phi = log(Q) of an element's relative rotation Q = R1^T R2, and into E, Th, Ti the
    operators exp(phi^/2), T(phi/2) and T(phi)^-1 of its mid-point strains and forces."""
    ph0, ph1, ph2 = rotation_log(Q)
    h0, h1, h2 = 0.5 * ph0, 0.5 * ph1, 0.5 * ph2
    sinc, a, b, _ = crv_coefficients(h0 * h0 + h1 * h1 + h2 * h2)
    skew_quadratic(h0, h1, h2, sinc, a, E)  # E = exp(phi^/2)
    skew_quadratic(h0, h1, h2, a, b, Th)  # T(phi/2)
    _, _, _, cinv = crv_coefficients(ph0 * ph0 + ph1 * ph1 + ph2 * ph2)
    skew_quadratic(ph0, ph1, ph2, -0.5, cinv, Ti)  # T(phi)^-1
    return ph0, ph1, ph2


@njit(cache=True, inline="always")
def _mv(A, x0, x1, x2):
    """A x."""
    return (
        A[0, 0] * x0 + A[0, 1] * x1 + A[0, 2] * x2,
        A[1, 0] * x0 + A[1, 1] * x1 + A[1, 2] * x2,
        A[2, 0] * x0 + A[2, 1] * x1 + A[2, 2] * x2,
    )


@njit(cache=True, inline="always")
def _mtv(A, x0, x1, x2):
    """A^T x."""
    return _mv(A.T, x0, x1, x2)


@njit(cache=True, inline="always")
def _mm(A, B, out, scale):
    """out = scale A B (3x3)."""
    for r in range(3):
        for c in range(3):
            out[r, c] = scale * (A[r, 0] * B[0, c] + A[r, 1] * B[1, c] + A[r, 2] * B[2, c])


@njit(cache=True, inline="always")
def cross_kernel(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@njit(cache=True)
def internal_forces_kernel(
    pos: NDArray, R: NDArray, n1: NDArray, n2: NDArray, Lam0: NDArray, L0: NDArray, S: NDArray
) -> tuple[NDArray, NDArray]:
    """Q_stif (6N,) and the sectional forces [N; M] (E, 6) of ``element.element_forces``."""
    n_el = n1.shape[0]
    f = np.zeros(6 * pos.shape[0])
    stress = np.empty((n_el, 6))
    Q, E, Th, Ti = np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3))
    eps = np.empty(6)
    for e in range(n_el):
        i, j = n1[e], n2[e]
        _mm(R[i].T, R[j], Q, 1.0)
        ph0, ph1, ph2 = _relative_rotation(Q, E, Th, Ti)
        dx0, dx1, dx2 = pos[j, 0] - pos[i, 0], pos[j, 1] - pos[i, 1], pos[j, 2] - pos[i, 2]
        d0, d1, d2 = _mtv(R[i], dx0, dx1, dx2)
        u0, u1, u2 = _mtv(E, d0, d1, d2)
        L, Lm = L0[e], Lam0[e]
        g0, g1, g2 = _mtv(Lm, u0, u1, u2)
        k0, k1, k2 = _mtv(Lm, ph0, ph1, ph2)
        eps[0], eps[1], eps[2] = g0 / L - 1.0, g1 / L, g2 / L
        eps[3], eps[4], eps[5] = k0 / L, k1 / L, k2 / L
        for r in range(6):
            acc = 0.0
            for c in range(6):
                acc += S[e, r, c] * eps[c]
            stress[e, r] = acc
        # g = E Lam0 N, p = Lam0 M + T(phi/2)^T (g x d)/2, q = R1 T(phi)^-T p
        w0, w1, w2 = _mv(Lm, stress[e, 0], stress[e, 1], stress[e, 2])
        g0, g1, g2 = _mv(E, w0, w1, w2)
        x0, x1, x2 = cross_kernel(g0, g1, g2, d0, d1, d2)
        m0, m1, m2 = _mv(Lm, stress[e, 3], stress[e, 4], stress[e, 5])
        t0, t1, t2 = _mtv(Th, x0, x1, x2)
        p0, p1, p2 = m0 + 0.5 * t0, m1 + 0.5 * t1, m2 + 0.5 * t2
        p0, p1, p2 = _mtv(Ti, p0, p1, p2)
        q0, q1, q2 = _mv(R[i], p0, p1, p2)
        F0, F1, F2 = _mv(R[i], g0, g1, g2)
        hh0, hh1, hh2 = _mv(R[i], x0, x1, x2)
        a1, a2 = 6 * i, 6 * j
        f[a1], f[a1 + 1], f[a1 + 2] = f[a1] - F0, f[a1 + 1] - F1, f[a1 + 2] - F2
        f[a1 + 3] += hh0 - q0
        f[a1 + 4] += hh1 - q1
        f[a1 + 5] += hh2 - q2
        f[a2], f[a2 + 1], f[a2 + 2] = f[a2] + F0, f[a2 + 1] + F1, f[a2 + 2] + F2
        f[a2 + 3] += q0
        f[a2 + 4] += q1
        f[a2 + 5] += q2
    return f, stress


@njit(cache=True)
def body_mass_into(R1, R2, Lam0, M0, m3, m6):
    """M_A = G M0 G^T, G = diag(Lam, Lam), Lam = R1 exp(phi/2) Lam0, into m6[0], and the spin
    map A2 = R1 T(phi/2) T(phi)^-1 R1^T / 2 into m3[6] (inertia.body_triad, body_mass_A)."""
    Q, E, Th, Ti, RE, Lam, A2, H = m3
    MA, MG, G = m6
    _mm(R1.T, R2, Q, 1.0)
    _relative_rotation(Q, E, Th, Ti)
    _mm(R1, E, RE, 1.0)
    _mm(RE, Lam0, Lam, 1.0)
    _mm(Th, Ti, H, 0.5)
    _mm(R1, H, Q, 1.0)
    _mm(Q, R1.T, A2, 1.0)
    G[:, :] = 0.0
    G[:3, :3] = Lam
    G[3:, 3:] = Lam
    for r in range(6):
        for c in range(6):
            acc = G[r, 0] * M0[0, c]
            for k in range(1, 6):
                acc += G[r, k] * M0[k, c]
            MG[r, c] = acc
    for r in range(6):
        for c in range(6):
            acc = MG[r, 0] * G[c, 0]
            for k in range(1, 6):
                acc += MG[r, k] * G[c, k]
            MA[r, c] = acc


@njit(cache=True)
def body_forces(MA, A2, W, Y, Yd, m26, F):
    """F (2, 6) = d(mu_a)/dt + [0; h_a x w_a] - [0; A_a^T g] of one body (inertia, F_a)."""
    Ys, Z, mu = m26
    # Omega = A1 w1 + A2 w2 = w1 + A2 (w2 - w1)
    o0, o1, o2 = _mv(A2, Y[1, 3] - Y[0, 3], Y[1, 4] - Y[0, 4], Y[1, 5] - Y[0, 5])
    o0, o1, o2 = Y[0, 3] + o0, Y[0, 4] + o1, Y[0, 5] + o2
    for a_ in range(2):  # Omega^ y blockwise
        for blk in (0, 3):
            s0, s1, s2 = cross_kernel(o0, o1, o2, Y[a_, blk], Y[a_, blk + 1], Y[a_, blk + 2])
            Ys[a_, blk], Ys[a_, blk + 1], Ys[a_, blk + 2] = s0, s1, s2
    for a_ in range(2):  # mu_a, and Z_a = sum_b W_ab M_A (ydot_b - Omega^ y_b)
        for r in range(6):
            mu[a_, r] = 0.0
            Z[a_, r] = 0.0
            for b_ in range(2):
                my, mz = MA[r, 0] * Y[b_, 0], MA[r, 0] * (Yd[b_, 0] - Ys[b_, 0])
                for c in range(1, 6):
                    my += MA[r, c] * Y[b_, c]
                    mz += MA[r, c] * (Yd[b_, c] - Ys[b_, c])
                mu[a_, r] += W[a_, b_] * my
                Z[a_, r] += W[a_, b_] * mz
    gs0, gs1, gs2 = 0.0 * o0, 0.0 * o0, 0.0 * o0
    for a_ in range(2):
        for blk in (0, 3):
            s0, s1, s2 = cross_kernel(o0, o1, o2, mu[a_, blk], mu[a_, blk + 1], mu[a_, blk + 2])
            F[a_, blk] = Z[a_, blk] + s0
            F[a_, blk + 1] = Z[a_, blk + 1] + s1
            F[a_, blk + 2] = Z[a_, blk + 2] + s2
        hw0, hw1, hw2 = cross_kernel(mu[a_, 3], mu[a_, 4], mu[a_, 5], Y[a_, 3], Y[a_, 4], Y[a_, 5])
        pv0, pv1, pv2 = cross_kernel(mu[a_, 0], mu[a_, 1], mu[a_, 2], Y[a_, 0], Y[a_, 1], Y[a_, 2])
        gs0, gs1, gs2 = gs0 + pv0 + hw0, gs1 + pv1 + hw1, gs2 + pv2 + hw2
        F[a_, 3], F[a_, 4], F[a_, 5] = F[a_, 3] + hw0, F[a_, 4] + hw1, F[a_, 5] + hw2
    # A2^T g and A1^T g = g - A2^T g
    t0, t1, t2 = _mtv(A2, gs0, gs1, gs2)
    F[0, 3], F[0, 4], F[0, 5] = F[0, 3] - (gs0 - t0), F[0, 4] - (gs1 - t1), F[0, 5] - (gs2 - t2)
    F[1, 3], F[1, 4], F[1, 5] = F[1, 3] - t0, F[1, 4] - t1, F[1, 5] - t2


@njit(cache=True)
def body_scratch(dtype):
    """The per-call work arrays of one body: eight 3x3, three 6x6, three 2x6."""
    m3 = (np.empty((3, 3), dtype), np.empty((3, 3), dtype), np.empty((3, 3), dtype),
          np.empty((3, 3), dtype), np.empty((3, 3), dtype), np.empty((3, 3), dtype),
          np.empty((3, 3), dtype), np.empty((3, 3), dtype))  # fmt: skip
    m6 = (np.empty((6, 6), dtype), np.empty((6, 6), dtype), np.empty((6, 6), dtype))
    m26 = (np.empty((2, 6), dtype), np.empty((2, 6), dtype), np.empty((2, 6), dtype))
    return m3, m6, m26


@njit(cache=True)
def gather_kernel(y, i, j, Y):
    for k in range(6):
        Y[0, k], Y[1, k] = y[6 * i + k], y[6 * j + k]


@njit(cache=True)
def inertia_forces_kernel(R, y, yd, n1, n2, W, Lam0, M0) -> NDArray:
    """Q_inertia (6N,) of ``inertia.inertia_forces`` (arguments: nodal R, y, yd and the
    InertiaBodies fields): per body F_a = d(mu_a)/dt + [0; h_a x w_a]
    - [0; A_a^T g] (inertia module docstring)."""
    f = np.zeros(y.shape[0])
    m3, m6, m26 = body_scratch(np.float64)
    Y, Yd, F = np.empty((2, 6)), np.empty((2, 6)), np.empty((2, 6))
    for bdy in range(n1.shape[0]):
        i, j = n1[bdy], n2[bdy]
        body_mass_into(R[i], R[j], Lam0[bdy], M0[bdy], m3, m6)
        gather_kernel(y, i, j, Y)
        gather_kernel(yd, i, j, Yd)
        body_forces(m6[0], m3[6], W[bdy], Y, Yd, m26, F)
        for k in range(6):
            f[6 * i + k] += F[0, k]
            f[6 * j + k] += F[1, k]
    return f


@njit(cache=True)
def body_mass_kernel(
    R: NDArray, n1: NDArray, n2: NDArray, W: NDArray, Lam0: NDArray, M0: NDArray
) -> NDArray:
    """Body mass matrices (B, 12, 12), blocks W_ab M_A (inertia.inertia_mass, mass_blocks)."""
    Me = np.empty((n1.shape[0], 12, 12))
    m3, m6, _ = body_scratch(np.float64)
    for bdy in range(n1.shape[0]):
        body_mass_into(R[n1[bdy]], R[n2[bdy]], Lam0[bdy], M0[bdy], m3, m6)
        for a_ in range(2):
            for b_ in range(2):
                Me[bdy, 6 * a_ : 6 * a_ + 6, 6 * b_ : 6 * b_ + 6] = W[bdy, a_, b_] * m6[0]
    return Me


@njit(cache=True, inline="always")
def _spin_perturbed(R, k, h, out):
    """out = R + i h e_k^ R: the complex step of a spin about axis k."""
    for c in range(3):
        v0, v1, v2 = R[0, c], R[1, c], R[2, c]
        s = (0.0, -v2, v1) if k == 0 else ((v2, 0.0, -v0) if k == 1 else (-v1, v0, 0.0))
        out[0, c] = v0 + 1j * h * s[0]
        out[1, c] = v1 + 1j * h * s[1]
        out[2, c] = v2 + 1j * h * s[2]


@njit(cache=True)
def inertia_tangents_kernel(R, y, yd, n1, n2, W, Lam0, M0, h) -> tuple[NDArray, NDArray]:
    """Body blocks (B, 12, 12) of C_gyr = dQ/dy and K_in = dQ/dq (spins) by complex steps of
    the body forces, as ``inertia.inertia_tangents``: 12 velocity steps at the real triad, 6
    spin steps of the nodal rotations (positions do not enter the inertia)."""
    B = n1.shape[0]
    Ce, Ke = np.zeros((B, 12, 12)), np.zeros((B, 12, 12))
    m3, m6, _ = body_scratch(np.float64)
    c3, c6, c26 = body_scratch(np.complex128)
    Y, Yd = np.empty((2, 6)), np.empty((2, 6))
    Yc, F = np.empty((2, 6), np.complex128), np.empty((2, 6), np.complex128)
    R1c, R2c = np.empty((3, 3), np.complex128), np.empty((3, 3), np.complex128)
    for bdy in range(B):
        i, j = n1[bdy], n2[bdy]
        gather_kernel(y, i, j, Y)
        gather_kernel(yd, i, j, Yd)
        body_mass_into(R[i], R[j], Lam0[bdy], M0[bdy], m3, m6)
        Yc[:, :] = Y
        for col in range(12):
            a_, k = col // 6, col % 6
            Yc[a_, k] = Y[a_, k] + 1j * h
            body_forces(m6[0], m3[6], W[bdy], Yc, Yd, c26, F)
            Yc[a_, k] = Y[a_, k]
            for r in range(12):
                Ce[bdy, r, col] = F[r // 6, r % 6].imag / h
        for col in range(6):
            a_, k = col // 3, col % 3
            R1c[:, :] = R[i]
            R2c[:, :] = R[j]
            _spin_perturbed(R[i] if a_ == 0 else R[j], k, h, R1c if a_ == 0 else R2c)
            body_mass_into(R1c, R2c, Lam0[bdy], M0[bdy], c3, c6)
            body_forces(c6[0], c3[6], W[bdy], Y, Yd, c26, F)
            for r in range(12):
                Ke[bdy, r, 6 * a_ + 3 + k] = F[r // 6, r % 6].imag / h
    return Ce, Ke


@njit(cache=True)
def rot_to_crv_kernel(R: NDArray) -> NDArray:
    """The CRV (|psi| <= pi) of each rotation matrix (n, 3, 3) -> (n, 3) (rotations.rot_to_crv)."""
    n = R.shape[0]
    psi = np.empty((n, 3), R.dtype)
    for i in range(n):
        psi[i, 0], psi[i, 1], psi[i, 2] = rotation_log(R[i])
    return psi


# ---------------------------------------------------------------------------------------------
# the closed-form element tangent (element_tangent's eqs. 1-4), element by element; real or
# complex (complex steps of the section properties and positions), all arrays of one dtype

_SERIES_T2 = 0.25  # element_tangent._SERIES_T2


@njit(cache=True, inline="always")
def _m3(A, B):
    """A B (3x3)."""
    out = np.empty((3, 3), A.dtype)
    _mm(A, B, out, 1.0)
    return out


@njit(cache=True, inline="always")
def _v3(A, x):
    """A x (3x3, 3)."""
    return np.array(_mv(A, x[0], x[1], x[2]))


@njit(cache=True, inline="always")
def _sk(v):
    """skew(v)."""
    out = np.zeros((3, 3), v.dtype)
    out[0, 1], out[0, 2], out[1, 2] = -v[2], v[1], -v[0]
    out[1, 0], out[2, 0], out[2, 1] = v[2], -v[1], v[0]
    return out


@njit(cache=True, inline="always")
def _poly(coef, x):
    """sum coef_k x^k (Horner)."""
    s = 0.0 * x
    for k in range(coef.shape[0] - 1, -1, -1):
        s = s * x + coef[k]
    return s


@njit(cache=True, inline="always")
def _tangent_coefficients(t2, series):
    """a, b, c, a', b', c' of element_tangent's docstring (series: element_tangent.SERIES)."""
    if t2.real < _SERIES_T2:
        return (_poly(series[0], t2), _poly(series[1], t2), _poly(series[2], t2),
                _poly(series[3], t2), _poly(series[4], t2), _poly(series[5], t2))  # fmt: skip
    t = np.sqrt(t2)
    sh, ch = np.sin(0.5 * t), np.cos(0.5 * t)
    sinc = 2.0 * sh * ch / t
    omc = 2.0 * sh * sh
    a = omc / t2
    b = (1.0 - sinc) / t2
    c = 1.0 / t2 - ch / (2.0 * t * sh)
    a1 = (sinc - 2.0 * a) / t2
    b1 = (a - 3.0 * b) / t2
    c1 = 1.0 / (2.0 * t2 * omc) + ch / (2.0 * t2 * t * sh) - 2.0 / (t2 * t2)
    return a, b, c, a1, b1, c1


@njit(cache=True, inline="always")
def _d_tangent(psi, v, series, inverse):
    """D[T^T](psi; v), or (inverse) D[T^-T](psi; v) (element_tangent's docstring)."""
    t2 = psi[0] ** 2 + psi[1] ** 2 + psi[2] ** 2
    a, b, c, a1, b1, c1 = _tangent_coefficients(t2, series)
    pv = psi[0] * v[0] + psi[1] * v[1] + psi[2] * v[2]
    V = _sk(v)
    Vpsi = _v3(V, psi)
    out = np.empty((3, 3), psi.dtype)
    for i in range(3):
        r = psi[i] * pv - v[i] * t2
        for j in range(3):
            w = psi[i] * v[j] - 2.0 * v[i] * psi[j] + (pv if i == j else 0.0)
            if inverse:
                out[i, j] = -0.5 * V[i, j] + c * w + c1 * r * psi[j]
            else:
                out[i, j] = a * V[i, j] + a1 * Vpsi[i] * psi[j] + b * w + b1 * r * psi[j]
    return out


@njit(cache=True)
def element_tangent_kernel(x1, x2, R1, R2, Lam0, L0, S, series) -> NDArray:
    """Element tangent K = d f / d q (E, 12, 12) of element_tangent's eqs. (1)-(4), one element
    at a time in 3x3 algebra; ``series`` (6, n) the Taylor series of its coefficients."""
    n_el = x1.shape[0]
    K = np.zeros((n_el, 12, 12), x1.dtype)
    work = np.empty((4, 3, 3), x1.dtype)
    Q, E, Th, Ti = work[0], work[1], work[2], work[3]
    row_map = (0, 1, 0, 2)
    col_map = (1, 0, 1, 2)
    for e in range(n_el):
        L = L0[e]
        Lam = np.ascontiguousarray(Lam0[e])
        LamT = np.ascontiguousarray(Lam.T)
        r1 = np.ascontiguousarray(R1[e])
        _mm(r1.T, R2[e], Q, 1.0)
        p0, p1, p2 = _relative_rotation(Q, E, Th, Ti)
        phi = np.array([p0, p1, p2])
        half = 0.5 * phi
        ET = np.ascontiguousarray(E.T)
        d = _v3(np.ascontiguousarray(r1.T), x2[e] - x1[e])
        ev = _v3(ET, d)
        strain = np.empty(6, x1.dtype)
        gl = _v3(LamT, ev) / L
        gl[0] -= 1.0
        kl = _v3(LamT, phi) / L
        strain[:3], strain[3:] = gl, kl
        Se = np.ascontiguousarray(S[e])
        stress = np.zeros(6, x1.dtype)
        for i in range(6):
            for j in range(6):
                stress[i] += Se[i, j] * strain[j]
        N, M = stress[:3].copy(), stress[3:].copy()
        ELam = _m3(E, Lam)
        g = _v3(ELam, N)
        h0, h1, h2 = cross_kernel(g[0], g[1], g[2], d[0], d[1], d[2])
        h = np.array([h0, h1, h2])
        ThT = np.ascontiguousarray(Th.T)
        p = _v3(Lam, M) + 0.5 * _v3(ThT, h)
        TiT = np.ascontiguousarray(Ti.T)
        ql = _v3(TiT, p)
        # (2) strain and stress variations
        Gd = _m3(LamT, ET) / L
        Gp = _m3(_m3(LamT, _sk(ev)), ThT) / (2.0 * L)
        Kp = LamT / L
        S11 = np.ascontiguousarray(Se[:3, :3])
        S12 = np.ascontiguousarray(Se[:3, 3:])
        S21 = np.ascontiguousarray(Se[3:, :3])
        S22 = np.ascontiguousarray(Se[3:, 3:])
        Nd, Np = _m3(S11, Gd), _m3(S11, Gp) + _m3(S12, Kp)
        Md, Mp = _m3(S21, Gd), _m3(S21, Gp) + _m3(S22, Kp)
        # (3) local force derivatives
        G, Dm = _sk(g), _sk(d)
        gd = _m3(ELam, Nd)
        gp = _m3(ELam, Np) - 0.5 * _m3(G, Th)
        hd = G - _m3(Dm, gd)
        hp = -_m3(Dm, gp)
        pd = _m3(Lam, Md) + 0.5 * _m3(ThT, hd)
        pp = _m3(Lam, Mp) + 0.5 * _m3(ThT, hp) + 0.25 * _d_tangent(half, h, series, False)
        qd = _m3(TiT, pd)
        qp = _m3(TiT, pp) + _d_tangent(phi, p, series, True)
        # (4) distinct blocks X[r, c] (rows g, h - ql, ql; columns a1, dx2, a2), rotated
        Fd = (gd, hd - qd, qd)
        Fp = (gp, hp - qp, qp)
        Floc = (g, h - ql, ql)
        X = np.empty((3, 3, 3, 3), x1.dtype)
        for r in range(3):
            col_a2 = _m3(Fp[r], Ti)
            col_a1 = _m3(Fd[r], Dm) - col_a2 - _sk(Floc[r])
            X[r, 0] = _m3(_m3(r1, col_a1), np.ascontiguousarray(r1.T))
            X[r, 1] = _m3(_m3(r1, Fd[r]), np.ascontiguousarray(r1.T))
            X[r, 2] = _m3(_m3(r1, col_a2), np.ascontiguousarray(r1.T))
        for row in range(4):
            for col in range(4):
                sign = -1.0 if (row == 0) != (col == 0) else 1.0
                blk = X[row_map[row], col_map[col]]
                for i in range(3):
                    for j in range(3):
                        K[e, 3 * row + i, 3 * col + j] = sign * blk[i, j]
    return K
