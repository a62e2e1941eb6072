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

from flexwing.model.parts import Structure, sectional_mass
from flexwing.structure.assembly import add_matrix, node_pair_dofs
from flexwing.structure.element import CONSISTENT_WEIGHTS, body_mass_A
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


def body_momenta(M_A: NDArray, W: NDArray, Y: NDArray) -> NDArray:
    """mu_a = dT/dy_a = sum_b W_ab M_A y_b (B, 2, 6)."""
    return W @ (Y @ np.swapaxes(M_A, -1, -2))


def _gather(bodies: InertiaBodies, R: NDArray, y: NDArray, yd: NDArray):
    y6, yd6 = y.reshape(-1, 6), yd.reshape(-1, 6)
    Y = np.stack([y6[bodies.n1], y6[bodies.n2]], axis=1)
    Yd = np.stack([yd6[bodies.n1], yd6[bodies.n2]], axis=1)
    return R[bodies.n1], R[bodies.n2], Y, Yd


def inertia_forces(bodies: InertiaBodies, R: NDArray, y: NDArray, yd: NDArray) -> NDArray:
    """Q_inertia (6N,) at nodal rotations R (N, 3, 3), velocities y and accelerations yd (6N,):
    F_a of the module docstring, by the compiled body loop."""
    b = bodies
    return inertia_forces_kernel(R, y, yd, b.n1, b.n2, b.W, b.Lam0, b.M0)


def inertia_mass(bodies: InertiaBodies, R: NDArray) -> sp.csr_matrix:
    """M = d Q_inertia / d ydot: the consistent mass (equal to ``assembly.mass_matrix``), blocks
    W_ab M_A by the compiled body loop."""
    b = bodies
    return add_matrix(b.dofs, 6 * len(R), body_mass_kernel(R, b.n1, b.n2, b.W, b.Lam0, b.M0))


def inertia_tangents(
    bodies: InertiaBodies, R: NDArray, y: NDArray, yd: NDArray
) -> tuple[sp.csr_matrix, sp.csr_matrix]:
    """C_gyr = d Q_inertia / d y and K_in = d Q_inertia / d q (spin variations, delta R =
    dtheta^ R, at fixed y and ydot), exact to round-off by complex steps of the body forces
    in the compiled body loop."""
    n, b = 6 * len(R), bodies
    Ce, Ke = inertia_tangents_kernel(R, y, yd, b.n1, b.n2, b.W, b.Lam0, b.M0, _CS_STEP)
    return add_matrix(b.dofs, n, Ce), add_matrix(b.dofs, n, Ke)


def kinetic_energy(bodies: InertiaBodies, R: NDArray, y: NDArray) -> float:
    """T = 1/2 sum_a y_a . mu_a over all bodies."""
    R1, R2, Y, _ = _gather(bodies, R, y, y)
    Lam, _, _ = body_triad(R1, R2, bodies.Lam0)
    mu = body_momenta(body_mass_A(Lam, bodies.M0), bodies.W, Y)
    return 0.5 * float(np.einsum("bai,bai->", Y, mu))


def momenta(
    bodies: InertiaBodies, pos_A: NDArray, R: NDArray, y: NDArray
) -> tuple[NDArray, NDArray]:
    """Linear momentum sum_a p_a and angular momentum about the origin sum_a (x_a x p_a + h_a),
    by the compiled body loop."""
    b = bodies
    return momenta_kernel(R, pos_A, np.ascontiguousarray(y), b.n1, b.n2, b.W, b.Lam0, b.M0)
