"""Two-noded geometrically-exact (Reissner-Simo) beam element, one-point (mid-point) rule.

Strains at the mid-point, objective and path-independent (Crisfield & Jelenic 1999 style
interpolation of the relative rotation):
    Q = R1^T R2 = exp(phi^),   E = exp(phi^/2),   d = R1^T (x2 - x1)
    gamma = Lam0^T E^T d / L - e1,          kappa = Lam0^T phi / L
with Lam0 the element's reference triad and L its reference length. Sectional forces
[N; M] = S [gamma; kappa] (frame B). The internal virtual work L (N.dgamma + M.dkappa) gives the
nodal forces conjugate to (dx1, dtheta1, dx2, dtheta2), dtheta the spatial spin of each node:
    g = E Lam0 N,  p = Lam0 M + T(phi/2)^T (g x d) / 2,  q = R1 T(phi)^-T p,  h = R1 (g x d)
    f_x1 = -R1 g,  f_x2 = R1 g,  f_theta1 = h - q,  f_theta2 = q.
The element tangent is the exact derivative of these forces, in closed form (derived in
``element_tangent``, compiled in ``element_kernels``; its oracle, the complex step of
``element_forces``, is in the tests).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from flexwing.structure.element_kernels import element_tangent_kernel
from flexwing.structure.element_tangent import SERIES
from flexwing.structure.rotations import crv_to_rot, rot_to_crv, tangent, tangent_inv


def element_strains(
    x1: NDArray, x2: NDArray, R1: NDArray, R2: NDArray, Lam0: NDArray, L0: NDArray
) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """Mid-point strains (gamma, kappa) in frame B, and the relative rotation phi and chord d."""
    Q = np.swapaxes(R1, -1, -2) @ R2
    phi = rot_to_crv(Q)
    E = crv_to_rot(0.5 * phi)
    d = np.einsum("...ji,...j->...i", R1, x2 - x1)
    Lam0T = np.swapaxes(Lam0, -1, -2)
    EtD = np.einsum("...ji,...j->...i", E, d)
    gamma = np.einsum("...ij,...j->...i", Lam0T, EtD) / L0[..., None]
    gamma = gamma - np.array([1.0, 0.0, 0.0])
    kappa = np.einsum("...ij,...j->...i", Lam0T, phi) / L0[..., None]
    return gamma, kappa, phi, d


def element_forces(
    x1: NDArray, x2: NDArray, R1: NDArray, R2: NDArray, Lam0: NDArray, L0: NDArray, S: NDArray
) -> tuple[NDArray, NDArray]:
    """Internal nodal forces (..., 12) ordered (f_x1, f_theta1, f_x2, f_theta2), and the
    sectional forces [N; M] (..., 6) in frame B."""
    gamma, kappa, phi, d = element_strains(x1, x2, R1, R2, Lam0, L0)
    eps = np.concatenate([gamma, kappa], axis=-1)
    stress = np.einsum("...ij,...j->...i", S, eps)
    N, M = stress[..., :3], stress[..., 3:]
    E = crv_to_rot(0.5 * phi)
    g = np.einsum("...ij,...j->...i", E @ Lam0, N)
    gxd = np.cross(g, d)
    p = np.einsum("...ij,...j->...i", Lam0, M) + 0.5 * np.einsum(
        "...ji,...j->...i", tangent(0.5 * phi), gxd
    )
    Tinv = tangent_inv(phi)
    q = np.einsum("...ij,...j->...i", R1, np.einsum("...ji,...j->...i", Tinv, p))
    fx2 = np.einsum("...ij,...j->...i", R1, g)
    h = np.einsum("...ij,...j->...i", R1, gxd)
    f = np.concatenate([-fx2, h - q, fx2, q], axis=-1)
    return f, stress


def element_tangent(
    x1: NDArray, x2: NDArray, R1: NDArray, R2: NDArray, Lam0: NDArray, L0: NDArray, S: NDArray
) -> NDArray:
    """Element tangent K[i, j] = d f_i / d q_j (E, 12, 12), q = (x1, theta1, x2, theta2), spin
    variations theta (delta R = dtheta^ R); material plus geometric stiffness, closed form
    (compiled element by element, element_kernels; complex input for complex steps). One
    element without the batch axis gives (12, 12)."""
    arrays = [np.asarray(a) for a in (x1, x2, R1, R2, Lam0, L0, S)]
    single = arrays[0].ndim == 1
    dtype = np.result_type(*arrays, float)
    batch = [np.ascontiguousarray(a[None] if single else a, dtype=dtype) for a in arrays]
    K = element_tangent_kernel(*batch, SERIES)
    return K[0] if single else K


# kinetic energy weights of linear interpolation over an element of unit length
CONSISTENT_WEIGHTS = np.array([[1 / 3, 1 / 6], [1 / 6, 1 / 3]])


def element_mass(R1: NDArray, R2: NDArray, Lam0: NDArray, L0: NDArray, Msec: NDArray) -> NDArray:
    """Consistent element mass (E, 12, 12) for (v1, w1, v2, w2) in frame A: linear interpolation
    of velocity and angular velocity, sectional mass rotated by the mid-point triad."""
    phi = rot_to_crv(np.swapaxes(R1, -1, -2) @ R2)
    M_A = body_mass_A(R1 @ crv_to_rot(0.5 * phi) @ Lam0, Msec)
    return mass_blocks(np.asarray(L0)[:, None, None] * CONSISTENT_WEIGHTS, M_A)


def body_mass_A(Lam: NDArray, M0: NDArray) -> NDArray:
    """M_A = G M0 G^T, G = diag(Lam, Lam) (B, 6, 6)."""
    Z = np.zeros_like(Lam)
    G = np.block([[Lam, Z], [Z, Lam]])
    return G @ M0 @ np.swapaxes(G, -1, -2)


def mass_blocks(W: NDArray, M_A: NDArray) -> NDArray:
    """The (B, 12, 12) mass of bodies whose kinetic energy is 1/2 sum_ab W_ab y_a^T M_A y_b."""
    return np.einsum("bij,bkl->bikjl", W, M_A).reshape(-1, 12, 12)
