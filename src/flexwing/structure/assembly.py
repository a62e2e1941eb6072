"""Assembly of the beam: state, internal forces, tangent stiffness, external loads, mass.

Degrees of freedom per node, in frame A: (u_x, u_y, u_z, theta_x, theta_y, theta_z); theta is the
spatial spin of the node (delta R = dtheta^ R). The stored nodal rotation is the CRV psi of the
rotation from the reference configuration, kept within |psi| <= pi.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from flexwing.model.parts import Structure, sectional_mass, skew
from flexwing.structure.element import element_mass, element_tangent
from flexwing.structure.element_kernels import crv_to_rot_kernel, internal_forces_kernel
from flexwing.structure.rotations import crv_to_rot, rescale_crv, rot_to_crv

# An external-load model: state -> (nodal force vector (6N,), its tangent d f / d q (6N, 6N)).
LoadModel = Callable[["BeamState"], tuple[NDArray, sp.spmatrix | None]]


@dataclass(frozen=True)
class BeamState:
    """Nodal positions (N, 3) and CRVs of the rotations from the reference (N, 3), frame A."""

    pos_A: NDArray[np.float64]
    psi: NDArray[np.float64]

    @property
    def R(self) -> NDArray[np.float64]:
        return nodal_rotations(self.psi)

    def displacement(self, structure: Structure) -> NDArray[np.float64]:
        return self.pos_A - structure.node_pos_A

    def updated(self, dq: NDArray) -> BeamState:
        """Apply an increment (6N,) of displacements and spatial spins."""
        d = dq.reshape(-1, 6)
        R = nodal_rotations(d[:, 3:]) @ self.R
        return BeamState(self.pos_A + d[:, :3], rescale_crv(rot_to_crv(R)))

    def as_vector(self, structure: Structure) -> NDArray[np.float64]:
        """eta = (u, psi) per node, flattened (6N,)."""
        return np.concatenate([self.displacement(structure), self.psi], axis=1).ravel()


def nodal_rotations(psi: NDArray) -> NDArray:
    """R = exp(psi^) of each node (N, 3, 3); real CRVs by the compiled Rodrigues loop (given
    C-contiguous, as a state's psi: a spin increment's d[:, 3:] would compile it again)."""
    if all_real(psi) and np.ndim(psi) == 2:
        return crv_to_rot_kernel(np.ascontiguousarray(psi))
    return crv_to_rot(psi)


def reference_state(structure: Structure) -> BeamState:
    return BeamState(structure.node_pos_A.copy(), np.zeros_like(structure.node_pos_A))


def node_pair_dofs(n1: NDArray, n2: NDArray) -> NDArray[np.int64]:
    """Global DOF numbers (B, 12) of two-noded bodies: the six of node n1, then of n2."""
    six = np.arange(6)
    return np.concatenate([6 * n1[:, None] + six, 6 * n2[:, None] + six], axis=1)


def element_dofs(structure: Structure) -> NDArray[np.int64]:
    """Global DOF numbers of each element (E, 12)."""
    return node_pair_dofs(structure.elements[:, 0], structure.elements[:, 1])


def _element_arrays(structure: Structure, state: BeamState):
    n1, n2 = structure.elements[:, 0], structure.elements[:, 1]
    R = state.R
    return (
        state.pos_A[n1],
        state.pos_A[n2],
        R[n1],
        R[n2],
        structure.frame_B,
        structure.element_length,
        structure.stiffness,
    )


# sparsity patterns of assembled body matrices: (DOF table, n_dof) -> (slot of each body
# entry, indptr, indices); a mesh has a few (elements, bodies), kept while the process runs
_PATTERNS: dict[tuple[bytes, tuple[int, ...], int], tuple[NDArray, NDArray, NDArray]] = {}


def _pattern(dofs: NDArray, n_dof: int) -> tuple[NDArray, NDArray, NDArray]:
    """The CSR pattern of body matrices at ``dofs`` and where each body entry is summed."""
    key = (dofs.tobytes(), dofs.shape, n_dof)
    if key not in _PATTERNS:
        if len(_PATTERNS) >= 64:  # many meshes in one process (a sweep): start over
            _PATTERNS.clear()
        shape = dofs.shape + dofs.shape[1:]
        rows = np.broadcast_to(dofs[:, :, None], shape).ravel().astype(np.int64)
        cols = np.broadcast_to(dofs[:, None, :], shape).ravel().astype(np.int64)
        entry, slot = np.unique(rows * n_dof + cols, return_inverse=True)
        indptr = np.searchsorted(entry // n_dof, np.arange(n_dof + 1))
        _PATTERNS[key] = (slot.ravel(), indptr, entry % n_dof)
    return _PATTERNS[key]


def add_matrix(dofs: NDArray, n_dof: int, Ke: NDArray) -> sp.csr_matrix:
    """The (n_dof, n_dof) sparse sum of body matrices Ke (B, 12, 12) at their DOFs (B, 12)."""
    slot, indptr, indices = _pattern(np.asarray(dofs), n_dof)
    flat, nnz = Ke.ravel(), len(indices)
    data = np.bincount(slot, weights=flat.real, minlength=nnz)
    if np.iscomplexobj(flat):
        data = data + 1j * np.bincount(slot, weights=flat.imag, minlength=nnz)
    # copies: a caller may sort or prune the matrix in place
    return sp.csr_matrix((data, indices.copy(), indptr.copy()), shape=(n_dof, n_dof))


def scatter_matrix(structure: Structure, Ke: NDArray) -> sp.csr_matrix:
    return add_matrix(element_dofs(structure), structure.n_dof, Ke)


def _element_loop(structure: Structure, state: BeamState) -> tuple[NDArray, NDArray]:
    """(Q_stif, [N; M]) of a real state by the compiled element loop (``element_kernels``)."""
    s = structure
    n1, n2 = s.elements[:, 0], s.elements[:, 1]
    return internal_forces_kernel(state.pos_A, state.R, n1, n2, s.frame_B, s.element_length,
                                  s.stiffness)  # fmt: skip


def all_real(*arrays: NDArray) -> bool:
    """Every array real float64: the compiled loops apply (complex steps take the numpy path)."""
    return all(np.asarray(a).dtype == np.float64 for a in arrays)


def internal_forces(structure: Structure, state: BeamState) -> NDArray:
    """Q_stif: nodal internal forces (6N,) conjugate to (dx, dtheta) (the compiled loop)."""
    return _element_loop(structure, state)[0]


def sectional_loads(structure: Structure, state: BeamState) -> NDArray:
    """Sectional forces and moments [N; M] at each element mid-point (E, 6), frame B."""
    return _element_loop(structure, state)[1]


def tangent_stiffness(structure: Structure, state: BeamState) -> sp.csr_matrix:
    """K = d Q_stif / d q (sparse), material plus geometric stiffness."""
    return scatter_matrix(structure, element_tangent(*_element_arrays(structure, state)))


def nodal_loads(structure: Structure, state: BeamState) -> tuple[NDArray, sp.csr_matrix]:
    """The case's nodal loads at a state: dead loads fixed; follower loads R_i F0. Returns the
    force vector and its tangent d f / d q (non-zero for follower loads: -(R F0)^)."""
    f = np.zeros(structure.n_dof)
    blocks = []
    R = state.R
    for ld in structure.loads:
        i = 6 * int(ld.node)
        F, M = np.asarray(ld.force_A, float), np.asarray(ld.moment_A, float)
        if ld.follower:
            F, M = R[ld.node] @ F, R[ld.node] @ M
            for off, vec in ((0, F), (3, M)):
                blocks.append((np.arange(3) + i + off, np.arange(3) + i + 3, -skew(vec)))
        f[i : i + 3] += F
        f[i + 3 : i + 6] += M
    return f, _sparse_from_blocks(structure.n_dof, blocks)


def _sparse_from_blocks(n: int, blocks: list[tuple[NDArray, NDArray, NDArray]]) -> sp.csr_matrix:
    """The (n, n) sparse sum of dense blocks, each at (its row DOFs, its column DOFs)."""
    if not blocks:
        return sp.csr_matrix((n, n))
    grids = [np.meshgrid(r, c, indexing="ij") for r, c, _ in blocks]
    rows = np.concatenate([r.ravel() for r, _ in grids])
    cols = np.concatenate([c.ravel() for _, c in grids])
    vals = np.concatenate([block.ravel() for _, _, block in blocks])
    return sp.csr_matrix((vals, (rows, cols)), shape=(n, n))


def mass_matrix(structure: Structure, state: BeamState | None = None) -> sp.csr_matrix:
    """Tangent mass matrix (sparse) for nodal (velocity, angular velocity) in frame A: consistent
    element mass plus lumped masses (offset and inertia rotated with their node)."""
    state = reference_state(structure) if state is None else state
    n1, n2 = structure.elements[:, 0], structure.elements[:, 1]
    R = state.R
    Me = element_mass(R[n1], R[n2], structure.frame_B, structure.element_length, structure.mass)
    M = scatter_matrix(structure, Me)
    if structure.lumped_masses:
        blocks = []
        for lm in structure.lumped_masses:
            Ri = R[lm.node]
            # the rigid-body mass of the point, offset and inertia turned with its node
            block = sectional_mass(lm.mass, Ri @ np.asarray(lm.offset_A, float),
                                   Ri @ np.asarray(lm.inertia_A, float) @ Ri.T)  # fmt: skip
            dofs = 6 * int(lm.node) + np.arange(6)
            blocks.append((dofs, dofs, block))
        M = M + _sparse_from_blocks(structure.n_dof, blocks)
    return M.tocsr()


def free_dofs(structure: Structure) -> NDArray[np.int64]:
    """DOFs not fixed by a clamp."""
    fixed = np.zeros(structure.n_dof, dtype=bool)
    for node in structure.clamped_nodes:
        fixed[6 * int(node) : 6 * int(node) + 6] = True
    return np.nonzero(~fixed)[0]
