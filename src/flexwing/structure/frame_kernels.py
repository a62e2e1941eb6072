"""Compiled loops of the moving-frame step (``body_frame``): the momenta of the rigid rows and
their spin tangent, the inertial accelerations in A, the attitude update of frame A, and the
load transfer of a lattice.

Same formulas, term for term, as the numpy they replace: ``aero.mapping.transfer_loads`` keeps
its T_f for complex input; ``inertia.momenta`` and the moving frame's
(``body_frame.momentum_spin_tangent``, ``absolute_acceleration``, ``_FrameStep.frame`` and
``kinematics``) are only compiled, their vectorised forms the tests' oracles. On the lattices of
a free-flight step (16-40 elements, a few hundred panels) those were per-call numpy overhead: a
few hundred microseconds each, called ten times a step.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray

from flexwing.structure.element_kernels import (
    body_forces,
    body_mass_into,
    body_scratch,
    cross_kernel,
    crv_coefficients,
    gather_kernel,
    rotation_log,
    skew_quadratic,
)

_SMALL2 = 0.01  # rotations._SMALL**2: below it the Taylor series (rotations.quat_from_crv)


@njit(cache=True, inline="always")
def _body_momenta_add(MA, Wb, Y, pos_A, i, j, mu, P, H) -> None:
    """P += sum_a p_a, H += sum_a x_a x p_a + h_a of one body, mu_a = sum_b W_ab M_A y_b."""
    for a_ in range(2):
        for r in range(6):
            acc = 0.0
            for b_ in range(2):
                my = MA[r, 0] * Y[b_, 0]
                for c in range(1, 6):
                    my += MA[r, c] * Y[b_, c]
                acc += Wb[a_, b_] * my
            mu[r] = acc
        node = i if a_ == 0 else j
        x0, x1, x2 = pos_A[node, 0], pos_A[node, 1], pos_A[node, 2]
        c0, c1, c2 = cross_kernel(x0, x1, x2, mu[0], mu[1], mu[2])
        P[0] += mu[0]
        P[1] += mu[1]
        P[2] += mu[2]
        H[0] += c0 + mu[3]
        H[1] += c1 + mu[4]
        H[2] += c2 + mu[5]


@njit(cache=True)
def momenta_kernel(R, pos_A, y, n1, n2, W, Lam0, M0) -> tuple[NDArray, NDArray]:
    """(P_A, H_A) = (sum_a p_a, sum_a x_a x p_a + h_a), mu_a = sum_b W_ab M_A y_b over the
    inertial bodies (``inertia.momenta``; arguments: nodal R, positions, velocities y (6N,) and
    the InertiaBodies fields)."""
    m3, m6, _ = body_scratch(np.float64)
    Y, mu = np.empty((2, 6)), np.empty(6)
    P, H = np.zeros(3), np.zeros(3)
    for bdy in range(n1.shape[0]):
        i, j = _body_at(R, y, n1, n2, Lam0, M0, bdy, m3, m6, Y)
        _body_momenta_add(m6[0], W[bdy], Y, pos_A, i, j, mu, P, H)
    return P, H


@njit(cache=True, inline="always")
def _body_at(R, y, n1, n2, Lam0, M0, bdy, m3, m6, Y):
    """Body ``bdy``'s nodes (i, j), its mass in A into m6[0] (``body_mass_into``) and its
    nodes' velocities into Y (2, 6)."""
    i, j = n1[bdy], n2[bdy]
    body_mass_into(R[i], R[j], Lam0[bdy], M0[bdy], m3, m6)
    gather_kernel(y, i, j, Y)
    return i, j


@njit(cache=True, inline="always")
def _nodes_add(out, i, j, F) -> None:
    """out (6N,) += a body's nodal forces F (2, 6) at its nodes i and j."""
    for k in range(6):
        out[6 * i + k] += F[0, k]
        out[6 * j + k] += F[1, k]


@njit(cache=True)
def step_inertia_kernel(R, pos_A, y, yd, g6, n1, n2, W, Lam0, M0):
    """The inertial terms of one free-flight residual with each body's mass in A formed once
    (``body_frame.step_residual``): Q_inertia(y, yd) (``inertia_forces_kernel``), the weight
    M g6 = Q_inertia(0, g6) (``body_frame._weight``) and the momenta (P_A, H_A)
    (``momenta_kernel``), each summed as its own kernel sums it."""
    f, weight = np.zeros(y.shape[0]), np.zeros(y.shape[0])
    m3, m6, m26 = body_scratch(np.float64)
    Y, Yd, F = np.empty((2, 6)), np.empty((2, 6)), np.empty((2, 6))
    Z, G = np.zeros((2, 6)), np.empty((2, 6))
    P, H = np.zeros(3), np.zeros(3)
    mu = np.empty(6)
    for bdy in range(n1.shape[0]):
        i, j = _body_at(R, y, n1, n2, Lam0, M0, bdy, m3, m6, Y)
        gather_kernel(yd, i, j, Yd)
        gather_kernel(g6, i, j, G)
        for out, vel, acc in ((f, Y, Yd), (weight, Z, G)):
            body_forces(m6[0], m3[6], W[bdy], vel, acc, m26, F)
            _nodes_add(out, i, j, F)
        _body_momenta_add(m6[0], W[bdy], Y, pos_A, i, j, mu, P, H)
    return f, weight, P, H


@njit(cache=True)
def frame_acceleration_kernel(pos_A, eta_dot, eta_ddot, beta, beta_dot) -> NDArray:
    """A-components of the inertial nodal accelerations (6N,) (``body_frame`` module docstring):
    a_v = vd_rel + vd_A + omegad x x + 2 omega x v_rel + omega x (v_A + omega x x),
    a_w = wd_rel + omegad + omega x w_rel."""
    N = pos_A.shape[0]
    out = np.empty(6 * N)
    v0, v1, v2, w0, w1, w2 = beta[0], beta[1], beta[2], beta[3], beta[4], beta[5]
    d0, d1, d2 = beta_dot[0], beta_dot[1], beta_dot[2]
    e0, e1, e2 = beta_dot[3], beta_dot[4], beta_dot[5]
    for n in range(N):
        k = 6 * n
        x0, x1, x2 = pos_A[n, 0], pos_A[n, 1], pos_A[n, 2]
        a0, a1, a2 = cross_kernel(e0, e1, e2, x0, x1, x2)
        b0, b1, b2 = cross_kernel(w0, w1, w2, eta_dot[k], eta_dot[k + 1], eta_dot[k + 2])
        c0, c1, c2 = cross_kernel(w0, w1, w2, x0, x1, x2)
        g0, g1, g2 = cross_kernel(w0, w1, w2, v0 + c0, v1 + c1, v2 + c2)
        out[k] = eta_ddot[k] + d0 + a0 + 2.0 * b0 + g0
        out[k + 1] = eta_ddot[k + 1] + d1 + a1 + 2.0 * b1 + g1
        out[k + 2] = eta_ddot[k + 2] + d2 + a2 + 2.0 * b2 + g2
        h0, h1, h2 = cross_kernel(w0, w1, w2, eta_dot[k + 3], eta_dot[k + 4], eta_dot[k + 5])
        out[k + 3] = eta_ddot[k + 3] + e0 + h0
        out[k + 4] = eta_ddot[k + 4] + e1 + h1
        out[k + 5] = eta_ddot[k + 5] + e2 + h2
    return out


@njit(cache=True)
def attitude_kernel(chi, phi) -> tuple[NDArray, NDArray]:
    """chi_n+1 = chi_n (x) q(phi), renormalised, and exp(phi^) (Rodrigues): the attitude update
    of frame A (``body_frame._FrameStep.frame``; rotations.quat_from_crv, crv_to_rot)."""
    p0, p1, p2 = phi[0], phi[1], phi[2]
    t2 = p0 * p0 + p1 * p1 + p2 * p2
    if t2 < _SMALL2:
        half = 0.5 - t2 / 48 + t2**2 / 3840
        q0 = 1 - t2 / 8 + t2**2 / 384
        u = t2
        sinc = 1 - u / 6 * (1 - u / 20 * (1 - u / 42 * (1 - u / 72)))
        a = 0.5 - u / 24 + u**2 / 720 - u**3 / 40320 + u**4 / 3628800
    else:
        t = np.sqrt(t2)
        half = np.sin(t / 2) / t
        q0 = np.cos(t / 2)
        sinc = np.sin(t) / t
        a = 2 * np.sin(0.5 * t) ** 2 / t2
    qv0, qv1, qv2 = half * p0, half * p1, half * p2
    s0, sv0, sv1, sv2 = chi[0], chi[1], chi[2], chi[3]
    c0, c1, c2 = cross_kernel(sv0, sv1, sv2, qv0, qv1, qv2)
    out = np.empty(4)
    out[0] = s0 * q0 - (sv0 * qv0 + sv1 * qv1 + sv2 * qv2)
    out[1] = s0 * qv0 + q0 * sv0 + c0
    out[2] = s0 * qv1 + q0 * sv1 + c1
    out[3] = s0 * qv2 + q0 * sv2 + c2
    out /= np.sqrt(out[0] ** 2 + out[1] ** 2 + out[2] ** 2 + out[3] ** 2)
    # R = I + sinc P + a P^2, P = phi^
    P = np.array([[0.0, -p2, p1], [p2, 0.0, -p0], [-p1, p0, 0.0]])
    R = np.eye(3) + sinc * P + a * (P @ P)
    return out, R


@njit(cache=True)
def transfer_kernel(R, node_a, node_b, weight, offset_a, offset_b, f, out) -> None:
    """out (N, 6) += the nodal forces and moments of grid forces f (M+1, N+1, 3), Eq. (2) of
    ``aero.mapping``: (1 - w) f and (1 - w) (R_s o_s) x f at node a, w and R_s+1 o_s+1 at b."""
    for j in range(f.shape[1]):
        for side in range(2):
            node = node_a[j] if side == 0 else node_b[j]
            wt = 1.0 - weight[j] if side == 0 else weight[j]
            Rn = R[node]
            for i in range(f.shape[0]):
                o = offset_a[i, j] if side == 0 else offset_b[i, j]
                r0, r1, r2 = _rotated(Rn, o)
                f0, f1, f2 = wt * f[i, j, 0], wt * f[i, j, 1], wt * f[i, j, 2]
                m0, m1, m2 = cross_kernel(r0, r1, r2, f0, f1, f2)
                out[node, 0] += f0
                out[node, 1] += f1
                out[node, 2] += f2
                out[node, 3] += m0
                out[node, 4] += m1
                out[node, 5] += m2


@njit(cache=True)
def momentum_spin_kernel(R, pos_A, y, n1, n2, W, Lam0, M0) -> NDArray:
    """d(P_A, H_A)/d theta (6, 6N) at fixed velocities y and positions (``body_frame.
    momentum_spin_tangent``): per body d(M_A y_b)/dO = -[nu_v^; nu_w^] + M_A [v_b^; w_b^],
    nu = M_A y_b, summed with W into d mu_a / dO, then dP = sum_a d p_a, dH = sum_a (x_a^ d p_a
    + d h_a), mapped to the nodal spins by O = A1 dtheta1 + A2 dtheta2."""
    m3, m6, _ = body_scratch(np.float64)
    Y = np.empty((2, 6))
    dnu = np.empty((2, 6, 3))
    dmu = np.empty((6, 3))
    J = np.empty((6, 3))
    E = np.eye(3)
    out = np.zeros((6, y.shape[0]))
    for bdy in range(n1.shape[0]):
        i, j = n1[bdy], n2[bdy]
        body_mass_into(R[i], R[j], Lam0[bdy], M0[bdy], m3, m6)
        gather_kernel(y, i, j, Y)
        MA, A2 = m6[0], m3[6]
        for b_ in range(2):
            for r in range(6):
                nu = 0.0
                for c in range(6):
                    nu += MA[r, c] * Y[b_, c]
                m6[1][r, 0] = nu  # nu_b in a column of the scratch
            for r in range(6):
                for k in range(3):
                    # M_A [v^; w^] e_k: columns v x e_k, w x e_k
                    acc = 0.0
                    for blk in (0, 3):
                        v0, v1, v2 = Y[b_, blk], Y[b_, blk + 1], Y[b_, blk + 2]
                        s0, s1, s2 = cross_kernel(v0, v1, v2, E[k, 0], E[k, 1], E[k, 2])
                        acc += MA[r, blk] * s0 + MA[r, blk + 1] * s1 + MA[r, blk + 2] * s2
                    dnu[b_, r, k] = acc
            for blk in (0, 3):  # - nu^ e_k = -(nu x e_k)
                n0, n1_, n2_ = m6[1][blk, 0], m6[1][blk + 1, 0], m6[1][blk + 2, 0]
                for k in range(3):
                    s0, s1, s2 = cross_kernel(n0, n1_, n2_, E[k, 0], E[k, 1], E[k, 2])
                    dnu[b_, blk, k] -= s0
                    dnu[b_, blk + 1, k] -= s1
                    dnu[b_, blk + 2, k] -= s2
        J[:, :] = 0.0
        for a_ in range(2):
            for r in range(6):
                for k in range(3):
                    dmu[r, k] = W[bdy, a_, 0] * dnu[0, r, k] + W[bdy, a_, 1] * dnu[1, r, k]
            node = i if a_ == 0 else j
            x0, x1, x2 = pos_A[node, 0], pos_A[node, 1], pos_A[node, 2]
            for k in range(3):
                c0, c1, c2 = cross_kernel(x0, x1, x2, dmu[0, k], dmu[1, k], dmu[2, k])
                J[0, k] += dmu[0, k]
                J[1, k] += dmu[1, k]
                J[2, k] += dmu[2, k]
                J[3, k] += c0 + dmu[3, k]
                J[4, k] += c1 + dmu[4, k]
                J[5, k] += c2 + dmu[5, k]
        for r in range(6):  # J A1 at node i, J A2 at node j (A1 = I - A2)
            for c in range(3):
                ja2 = J[r, 0] * A2[0, c] + J[r, 1] * A2[1, c] + J[r, 2] * A2[2, c]
                out[r, 6 * i + 3 + c] += J[r, c] - ja2
                out[r, 6 * j + 3 + c] += ja2
    return out


@njit(cache=True, inline="always")
def _rotated(Rn, o):
    """R o of a 3 x 3 rotation and an offset, by components (the transfer loop's sums)."""
    r0 = Rn[0, 0] * o[0] + Rn[0, 1] * o[1] + Rn[0, 2] * o[2]
    r1 = Rn[1, 0] * o[0] + Rn[1, 1] * o[1] + Rn[1, 2] * o[2]
    r2 = Rn[2, 0] * o[0] + Rn[2, 1] * o[1] + Rn[2, 2] * o[2]
    return r0, r1, r2


@njit(cache=True)
def grid_points_kernel(R, pos_A, node_a, node_b, weight, offset_a, offset_b) -> NDArray:
    """Grid points (M+1, N+1, 3) of a deformed surface, Eq. (1) of ``aero.mapping``:
    (1 - w) (x_s + R_s o_s) + w (x_s+1 + R_s+1 o_s+1), in ``grid_points``' order of operations."""
    ni, nj = offset_a.shape[0], offset_a.shape[1]
    out = np.empty((ni, nj, 3))
    for j in range(nj):
        na, nb, w = node_a[j], node_b[j], weight[j]
        for i in range(ni):
            ra = _rotated(R[na], offset_a[i, j])
            rb = _rotated(R[nb], offset_b[i, j])
            for c in range(3):
                out[i, j, c] = (1 - w) * (pos_A[na, c] + ra[c]) + w * (pos_A[nb, c] + rb[c])
    return out


@njit(cache=True)
def grid_velocities_kernel(R, d, node_a, node_b, weight, offset_a, offset_b) -> NDArray:
    """Linearised grid motion (M+1, N+1, 3) for nodal (dx, dtheta) d (N, 6) (``aero.mapping.
    grid_velocities``): (1 - w) (dx_s + dtheta_s x R_s o_s) + w (...)_s+1."""
    ni, nj = offset_a.shape[0], offset_a.shape[1]
    out = np.empty((ni, nj, 3))
    for j in range(nj):
        na, nb, w = node_a[j], node_b[j], weight[j]
        for i in range(ni):
            a0, a1, a2 = _rotated(R[na], offset_a[i, j])
            b0, b1, b2 = _rotated(R[nb], offset_b[i, j])
            ca = cross_kernel(d[na, 3], d[na, 4], d[na, 5], a0, a1, a2)
            cb = cross_kernel(d[nb, 3], d[nb, 4], d[nb, 5], b0, b1, b2)
            for c in range(3):
                out[i, j, c] = (1 - w) * (d[na, c] + ca[c]) + w * (d[nb, c] + cb[c])
    return out


@njit(cache=True)
def rigid_modes_kernel(pos_A) -> NDArray:
    """The six rigid-body motions (6N, 6) about A's origin (``modal.rigid_body_modes``): per node
    [[I, -x^], [0, I]]."""
    N = pos_A.shape[0]
    out = np.zeros((6 * N, 6))
    for n in range(N):
        k = 6 * n
        for c in range(6):
            out[k + c, c] = 1.0
        x0, x1, x2 = pos_A[n, 0], pos_A[n, 1], pos_A[n, 2]
        out[k, 4], out[k, 5] = x2, -x1  # -x^ = [[0, z, -y], [-z, 0, x], [y, -x, 0]]
        out[k + 1, 3], out[k + 1, 5] = -x2, x0
        out[k + 2, 3], out[k + 2, 4] = x1, -x0
    return out


@njit(cache=True)
def newmark_kinematics_kernel(R, R_n, pos_A, pos_n, mask, eta_dot_n, a_rel_n, dt, beta, gamma):
    """D = (x - x_n, log(R R_n^T)) mask, a_n+1 = (D - dt eta_dot_n - dt^2 (1/2 - beta) a_n) /
    (beta dt^2) and eta_dot_n+1 = eta_dot_n + dt ((1 - gamma) a_n + gamma a_n+1), the last two
    times mask, in one node loop (``body_frame._FrameStep.kinematics``: the same operations
    element by element; R R_n^T summed in index order)."""
    N = pos_A.shape[0]
    D, y1, a1 = np.empty(6 * N), np.empty(6 * N), np.empty(6 * N)
    Q = np.empty((3, 3))
    c_a, den, g1 = dt**2 * (0.5 - beta), beta * dt**2, 1 - gamma
    for n in range(N):
        for i in range(3):
            for j in range(3):
                Q[i, j] = (
                    R[n, i, 0] * R_n[n, j, 0]
                    + R[n, i, 1] * R_n[n, j, 1]
                    + R[n, i, 2] * R_n[n, j, 2]
                )
        th0, th1, th2 = rotation_log(Q)
        k = 6 * n
        for c in range(3):
            D[k + c] = (pos_A[n, c] - pos_n[n, c]) * mask[k + c]
        D[k + 3], D[k + 4], D[k + 5] = th0 * mask[k + 3], th1 * mask[k + 4], th2 * mask[k + 5]
        for c in range(k, k + 6):
            a = (D[c] - dt * eta_dot_n[c] - c_a * a_rel_n[c]) / den
            y = eta_dot_n[c] + dt * (g1 * a_rel_n[c] + gamma * a)
            y1[c], a1[c] = y * mask[c], a * mask[c]
    return D, y1, a1


@njit(cache=True)
def free_norm_max_kernel(free, a, b, c) -> float:
    """max(|a[free]|, |b[free]|, |c[free]|) (the structural force scale of the residual test)."""
    sa = sb = sc = 0.0
    for i in free:
        sa += a[i] * a[i]
        sb += b[i] * b[i]
        sc += c[i] * c[i]
    return np.sqrt(max(sa, sb, sc))


@njit(cache=True)
def newton_measures_kernel(r, free, n, dz, pos_A, pos_0, psi, beta):
    """|r[free]|, |r[n:]|, |r over the unknowns| (the two together), |dz| and the state size
    1 + |(x - x_0, psi)| + |beta| of the Newton convergence test, in one pass."""
    s_S = 0.0
    for i in free:
        s_S += r[i] * r[i]
    s_R = 0.0
    for i in range(n, r.shape[0]):
        s_R += r[i] * r[i]
    s_z = 0.0
    for i in range(dz.shape[0]):
        s_z += dz[i] * dz[i]
    s_e = 0.0
    for k in range(pos_A.shape[0]):
        for c in range(3):
            u = pos_A[k, c] - pos_0[k, c]
            s_e += u * u + psi[k, c] * psi[k, c]
    s_b = 0.0
    for i in range(beta.shape[0]):
        s_b += beta[i] * beta[i]
    size = 1.0 + np.sqrt(s_e) + np.sqrt(s_b)
    return np.sqrt(s_S + s_R), np.sqrt(s_S), np.sqrt(s_R), np.sqrt(s_z), size


@njit(cache=True)
def trial_update_kernel(pos_A, R, dq):
    """The Newton update of a trial (``BeamState.updated``): x + dx, R' = exp(dtheta^) R, its
    CRV of angle <= pi (``rotations.rescale_crv``) and R' again from that CRV (the trial's
    ``nodal_rotations``, the same Rodrigues loop as ``crv_to_rot_kernel``), one node loop."""
    N = pos_A.shape[0]
    pos1, psi1, R1 = np.empty((N, 3)), np.empty((N, 3)), np.empty((N, 3, 3))
    E, Q = np.empty((3, 3)), np.empty((3, 3))
    for n in range(N):
        k = 6 * n
        for c in range(3):
            pos1[n, c] = pos_A[n, c] + dq[k + c]
        p0, p1, p2 = dq[k + 3], dq[k + 4], dq[k + 5]
        sinc, a, _, _ = crv_coefficients(p0 * p0 + p1 * p1 + p2 * p2)
        skew_quadratic(p0, p1, p2, sinc, a, E)
        for i in range(3):
            for j in range(3):
                Q[i, j] = E[i, 0] * R[n, 0, j] + E[i, 1] * R[n, 1, j] + E[i, 2] * R[n, 2, j]
        q0, q1, q2 = rotation_log(Q)
        t = np.sqrt(q0 * q0 + q1 * q1 + q2 * q2)
        if t > np.pi:  # the equivalent CRV psi (1 - 2 pi k / t)
            f = (t - 2 * np.pi * np.floor((t + np.pi) / (2 * np.pi))) / t
            q0, q1, q2 = q0 * f, q1 * f, q2 * f
        psi1[n, 0], psi1[n, 1], psi1[n, 2] = q0, q1, q2
        sinc, a, _, _ = crv_coefficients(q0 * q0 + q1 * q1 + q2 * q2)
        skew_quadratic(q0, q1, q2, sinc, a, R1[n])
    return pos1, psi1, R1
