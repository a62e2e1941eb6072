"""Inertia of the beam in terms of nodal velocities and spatial angular velocities (frame A).

Every inertial body (an element, or a lumped mass) carries a reference 6x6 mass M0 attached to a
triad Lam that turns with the structure: an element's mid-point triad Lam = R1 exp(phi/2) Lam0
(the triad of ``element_mass``), a lumped mass's node rotation R. Its mass in frame A is
M_A = G M0 G^T, G = diag(Lam, Lam), and its kinetic energy, with nodal y_a = (v_a, w_a),

    T = 1/2 sum_ab W_ab y_a^T M_A y_b,     W = L [[1/3, 1/6], [1/6, 1/3]] (element)

is that of the consistent ``mass_matrix``. A lumped mass is a degenerate body with n1 = n2 and
W = [[1, 0], [0, 0]]. The spin of Lam is linear in the nodal spins, Omega = A1 w1 + A2 w2, with
A2 = R1 H R1^T, A1 = I - A2, H = 1/2 T(phi/2) T(phi)^-1 (for a lumped mass A1 + A2 = I).

The inertial forces are Lagrange's equations in the spatial quasi-velocities (Euler-Poincare,
delta w = d(dtheta)/dt - w x dtheta), mu_a = dT/dy_a = (p_a, h_a):

    F_a = d(mu_a)/dt + [0; h_a x w_a] - [0; A_a^T g],    g = sum_a (p_a x v_a + h_a x w_a)
    d(mu_a)/dt = sum_b W_ab (M_A ydot_b + Omega^ M_A y_b - M_A Omega^ y_b)

(Omega^ acting blockwise on 6-vectors). For a single rigid section with no offset this is
d/dt(J_A w) = J_A dw/dt + w x J_A w. Because T is one scalar, y . F = dT/dt exactly, and
because T is invariant under rigid motions, the linear momentum sum_a p_a and the angular
momentum sum_a (x_a x p_a + h_a) about the origin are conserved in free flight.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from flexwing.model.parts import Structure, sectional_mass, skew
from flexwing.structure.assembly import add_matrix, add_vector, all_real, node_pair_dofs
from flexwing.structure.element import CONSISTENT_WEIGHTS, body_mass_A, mass_blocks
from flexwing.structure.element_kernels import (
    body_mass_kernel,
    inertia_forces_kernel,
    inertia_tangents_kernel,
)
from flexwing.structure.frame_kernels import momenta_kernel
from flexwing.structure.rotations import crv_to_rot, rot_to_crv, tangent, tangent_inv

_CS_STEP = 1e-30


@dataclass(frozen=True)
class InertiaBodies:
    """The inertial bodies of a structure: elements, then lumped masses (B bodies)."""

    n1: NDArray[np.int64]  # (B,) first node
    n2: NDArray[np.int64]  # (B,) second node (== n1 for a lumped mass)
    W: NDArray[np.float64]  # (B, 2, 2) interpolation weights of the kinetic energy
    Lam0: NDArray[np.float64]  # (B, 3, 3) reference triad of M0 (relative to R1 exp(phi/2))
    M0: NDArray[np.float64]  # (B, 6, 6) reference mass

    @property
    def dofs(self) -> NDArray[np.int64]:
        """Global DOFs of each body (B, 12), as ``element_dofs``."""
        return node_pair_dofs(self.n1, self.n2)


def inertia_bodies(structure: Structure) -> InertiaBodies:
    """Elements (consistent mass, mid-point triad) and lumped masses as inertial bodies."""
    n1 = [structure.elements[:, 0]]
    n2 = [structure.elements[:, 1]]
    W = [structure.element_length[:, None, None] * CONSISTENT_WEIGHTS]
    Lam0 = [structure.frame_B]
    M0 = [structure.mass]
    for lm in structure.lumped_masses:
        blk = sectional_mass(lm.mass, lm.offset_A, lm.inertia_A)  # a rigid body at the node
        n1.append(np.array([lm.node]))
        n2.append(np.array([lm.node]))
        W.append(np.array([[[1.0, 0.0], [0.0, 0.0]]]))
        Lam0.append(np.eye(3)[None])
        M0.append(blk[None])
    return InertiaBodies(
        n1=np.concatenate(n1).astype(np.int64),
        n2=np.concatenate(n2).astype(np.int64),
        W=np.concatenate(W),
        Lam0=np.concatenate(Lam0),
        M0=np.concatenate(M0),
    )


def body_triad(R1: NDArray, R2: NDArray, Lam0: NDArray) -> tuple[NDArray, NDArray, NDArray]:
    """Lam = R1 exp(phi/2) Lam0 and the maps of its spin, dtheta_Lam = A1 dtheta1 + A2 dtheta2."""
    Q = np.swapaxes(R1, -1, -2) @ R2
    phi = rot_to_crv(Q)
    Lam = R1 @ crv_to_rot(0.5 * phi) @ Lam0
    H = 0.5 * tangent(0.5 * phi) @ tangent_inv(phi)
    A2 = R1 @ H @ np.swapaxes(R1, -1, -2)
    A1 = np.eye(3) - A2
    return Lam, A1, A2


def _spin6(Om: NDArray, y: NDArray) -> NDArray:
    """Omega^ (..., 3) acting blockwise on nodal 6-vectors y (..., 2, 6)."""
    O = Om[..., None, :]
    return np.concatenate([_cross(O, y[..., :3]), _cross(O, y[..., 3:])], axis=-1)


def _cross(a: NDArray, b: NDArray) -> NDArray:
    """a x b over the last axis (broadcasting; faster than np.cross for small trailing axes)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def body_momenta(M_A: NDArray, W: NDArray, Y: NDArray) -> NDArray:
    """mu_a = dT/dy_a = sum_b W_ab M_A y_b (B, 2, 6)."""
    return W @ (Y @ np.swapaxes(M_A, -1, -2))


def body_inertia_forces(
    R1: NDArray, R2: NDArray, Y: NDArray, Yd: NDArray, bodies: InertiaBodies
) -> NDArray:
    """Inertial nodal forces (B, 12) of the bodies (module docstring, F_a), from nodal rotations,
    velocities Y = (v, w) (B, 2, 6) and accelerations Yd (B, 2, 6)."""
    Lam, A1, A2 = body_triad(R1, R2, bodies.Lam0)
    return _forces(body_mass_A(Lam, bodies.M0), A1, A2, bodies.W, Y, Yd)


def _forces(M_A: NDArray, A1: NDArray, A2: NDArray, W: NDArray, Y: NDArray, Yd: NDArray):
    """F_a = d(mu_a)/dt + [0; h_a x w_a] - [0; A_a^T g] for given M_A and spin maps A_a."""
    mu = body_momenta(M_A, W, Y)
    Om = (A1 @ Y[..., 0, 3:, None] + A2 @ Y[..., 1, 3:, None])[..., 0]
    F = body_momenta(M_A, W, Yd) + _spin6(Om, mu) - body_momenta(M_A, W, _spin6(Om, Y))
    p, h = mu[..., :3], mu[..., 3:]
    v, w = Y[..., :3], Y[..., 3:]
    hw = _cross(h, w)
    g = (_cross(p, v) + hw).sum(axis=-2)
    F[..., 3:] += hw
    F[..., 0, 3:] -= (g[..., None, :] @ A1)[..., 0, :]
    F[..., 1, 3:] -= (g[..., None, :] @ A2)[..., 0, :]
    return F.reshape(F.shape[:-2] + (12,))


def _gather(bodies: InertiaBodies, R: NDArray, y: NDArray, yd: NDArray):
    y6, yd6 = y.reshape(-1, 6), yd.reshape(-1, 6)
    Y = np.stack([y6[bodies.n1], y6[bodies.n2]], axis=1)
    Yd = np.stack([yd6[bodies.n1], yd6[bodies.n2]], axis=1)
    return R[bodies.n1], R[bodies.n2], Y, Yd


def inertia_forces(bodies: InertiaBodies, R: NDArray, y: NDArray, yd: NDArray) -> NDArray:
    """Q_inertia (6N,) at nodal rotations R (N, 3, 3), velocities y and accelerations yd (6N,)."""
    if all_real(R, y, yd):  # the compiled body loop
        b = bodies
        return inertia_forces_kernel(R, y, yd, b.n1, b.n2, b.W, b.Lam0, b.M0)
    R1, R2, Y, Yd = _gather(bodies, R, y, yd)
    fe = body_inertia_forces(R1, R2, Y, Yd, bodies)
    return add_vector(bodies.dofs, 6 * len(R), fe)


def inertia_mass(bodies: InertiaBodies, R: NDArray) -> sp.csr_matrix:
    """M = d Q_inertia / d ydot: the consistent mass (equal to ``assembly.mass_matrix``)."""
    if all_real(R):  # the compiled body loop
        b = bodies
        return add_matrix(b.dofs, 6 * len(R), body_mass_kernel(R, b.n1, b.n2, b.W, b.Lam0, b.M0))
    R1, R2 = R[bodies.n1], R[bodies.n2]
    Lam, _, _ = body_triad(R1, R2, bodies.Lam0)
    Me = mass_blocks(bodies.W, body_mass_A(Lam, bodies.M0))
    return add_matrix(bodies.dofs, 6 * len(R), Me)


def inertia_tangents(
    bodies: InertiaBodies, R: NDArray, y: NDArray, yd: NDArray
) -> tuple[sp.csr_matrix, sp.csr_matrix]:
    """C_gyr = d Q_inertia / d y and K_in = d Q_inertia / d q (spin variations, delta R =
    dtheta^ R, at fixed y and ydot), exact to round-off by complex step of the body forces."""
    n = 6 * len(R)
    if all_real(R, y, yd):  # the same complex steps in the compiled body loop
        b = bodies
        Ce, Ke = inertia_tangents_kernel(R, y, yd, b.n1, b.n2, b.W, b.Lam0, b.M0, _CS_STEP)
        return add_matrix(b.dofs, n, Ce), add_matrix(b.dofs, n, Ke)
    return _tangents_numpy(bodies, R, y, yd)


def _tangents_numpy(bodies: InertiaBodies, R: NDArray, y: NDArray, yd: NDArray):
    """``inertia_tangents`` by vectorised complex steps (the reference of the compiled loop)."""
    n = 6 * len(R)
    R1, R2, Y, Yd = _gather(bodies, R, y, yd)
    h = _CS_STEP
    Lam, A1, A2 = body_triad(R1, R2, bodies.Lam0)
    M_A = body_mass_A(Lam, bodies.M0)
    # C: 12 velocity perturbations on a leading axis, the triad is unchanged
    YY = np.broadcast_to(Y, (12,) + Y.shape).astype(complex)
    pert = np.eye(12).reshape(12, 1, 2, 6)
    YY = YY + 1j * h * pert
    fC = _forces(M_A, A1, A2, bodies.W, YY, Yd)
    Ce = np.transpose(fC.imag / h, (1, 2, 0))
    # K: 6 spin perturbations (3 per node; positions do not enter the inertia)
    eye3 = np.eye(3)
    RR1 = np.broadcast_to(R1, (6,) + R1.shape).astype(complex)
    RR2 = np.broadcast_to(R2, (6,) + R2.shape).astype(complex)
    for k in range(3):
        RR1[k] = RR1[k] + 1j * h * (skew(eye3[k]) @ R1)
        RR2[3 + k] = RR2[3 + k] + 1j * h * (skew(eye3[k]) @ R2)
    Lc, A1c, A2c = body_triad(RR1, RR2, bodies.Lam0)
    fK = _forces(body_mass_A(Lc, bodies.M0), A1c, A2c, bodies.W, Y, Yd)
    Ke = np.zeros_like(Ce)
    dK = np.transpose(fK.imag / h, (1, 2, 0))
    Ke[:, :, 3:6] = dK[:, :, :3]
    Ke[:, :, 9:12] = dK[:, :, 3:]
    return add_matrix(bodies.dofs, n, Ce), add_matrix(bodies.dofs, n, Ke)


def kinetic_energy(bodies: InertiaBodies, R: NDArray, y: NDArray) -> float:
    """T = 1/2 sum_a y_a . mu_a over all bodies."""
    R1, R2, Y, _ = _gather(bodies, R, y, y)
    Lam, _, _ = body_triad(R1, R2, bodies.Lam0)
    mu = body_momenta(body_mass_A(Lam, bodies.M0), bodies.W, Y)
    return 0.5 * float(np.einsum("bai,bai->", Y, mu))


def momenta(
    bodies: InertiaBodies, pos_A: NDArray, R: NDArray, y: NDArray
) -> tuple[NDArray, NDArray]:
    """Linear momentum sum_a p_a and angular momentum about the origin sum_a (x_a x p_a + h_a)."""
    if all_real(R, pos_A, y):  # the compiled body loop
        b = bodies
        return momenta_kernel(R, pos_A, np.ascontiguousarray(y), b.n1, b.n2, b.W, b.Lam0, b.M0)
    R1, R2, Y, _ = _gather(bodies, R, y, y)
    Lam, _, _ = body_triad(R1, R2, bodies.Lam0)
    mu = body_momenta(body_mass_A(Lam, bodies.M0), bodies.W, Y)
    X = np.stack([pos_A[bodies.n1], pos_A[bodies.n2]], axis=1)
    p, h = mu[..., :3], mu[..., 3:]
    return p.sum(axis=(0, 1)), (np.cross(X, p) + h).sum(axis=(0, 1))
