"""Automatic names of the modes of a symmetric aircraft, in the paper's notation.

Symmetry from the mirror image of the mode shape in the plane y = 0 (a symmetric mode equals its
image, an antisymmetric one its negative): s = phi^T M P phi / phi^T M phi with P the mirror map
(u_x, -u_y, u_z; -theta_x, theta_y, -theta_z at the mirrored node). The dominant deformation
comes from the strain-energy split of ``structure.modal``: flapwise bending (fb), lead-lag
(in-plane) bending (llb), torsion (T). Names are counted per symmetry and kind: 1sfb, 1asfb,
2asfb/1asT (a second deformation with more than ``mixed_threshold`` of the energy is appended).

Rigid-body content (the paper's Figure 6): the motion of the body axes carried by each elastic
mode, in flight-dynamics axes; see ``rigid_body_content``.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from flexwing.errors import CaseError
from flexwing.model.parts import Structure
from flexwing.structure.assembly import BeamState, mass_matrix, reference_state
from flexwing.structure.mass import C_FD_A, mass_properties
from flexwing.structure.modal import ModalResult

KIND_CODE = {"flap": "fb", "inplane": "llb", "torsion": "T", "axial": "ax"}


def mirror_map(structure: Structure, tol: float = 1e-8) -> sp.csr_matrix:
    """The permutation-and-sign matrix P of the mirror image in y = 0 (raises if the mesh is not
    symmetric)."""
    pos = structure.node_pos_A
    mirrored = pos * np.array([1.0, -1.0, 1.0])
    scale = max(np.abs(pos).max(), 1.0)
    d = np.linalg.norm(pos[:, None, :] - mirrored[None, :, :], axis=2)
    partner = np.argmin(d, axis=1)
    if np.any(d[np.arange(len(pos)), partner] > tol * scale):
        k = int(np.argmax(d[np.arange(len(pos)), partner]))
        raise CaseError("structure.node_pos_A", pos[k].tolist(), "a mesh symmetric about y = 0")
    sign = np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0])
    rows = (6 * partner[:, None] + np.arange(6)).ravel()
    cols = (6 * np.arange(len(pos))[:, None] + np.arange(6)).ravel()
    vals = np.tile(sign, len(pos))
    n = structure.n_dof
    return sp.csr_matrix((vals, (rows, cols)), shape=(n, n))


def symmetry_scores(
    structure: Structure, shapes: NDArray, state: BeamState | None = None
) -> NDArray:
    """s in [-1, 1] per mode: +1 symmetric, -1 antisymmetric about y = 0."""
    state = reference_state(structure) if state is None else state
    M = mass_matrix(structure, state)
    P = mirror_map(structure)
    MP = M @ (P @ shapes)
    num = np.einsum("ij,ij->j", shapes, MP)
    den = np.einsum("ij,ij->j", shapes, M @ shapes)
    return num / den


def name_modes(
    structure: Structure,
    result: ModalResult,
    state: BeamState | None = None,
    mixed_threshold: float = 0.2,
) -> list[str]:
    """Paper-style names of the elastic modes of a symmetric structure (rigid modes: 'rigid')."""
    sym = symmetry_scores(structure, result.shapes, state)
    counts: dict[str, int] = {}
    names = []
    for j in range(result.shapes.shape[1]):
        if j < result.n_rigid:
            names.append("rigid")
            continue
        tag = "s" if sym[j] >= 0 else "as"
        f = result.energy_fractions[j]
        order = sorted(f, key=f.get, reverse=True)
        parts = []
        for k, kind in enumerate(order[:2]):
            if k == 1 and f[kind] < mixed_threshold:
                break
            key = tag + KIND_CODE[kind]
            counts[key] = counts.get(key, 0) + 1
            parts.append(f"{counts[key]}{key}")
        names.append("/".join(parts))
    return names


RIGID_FD_KEYS = ("x", "y", "z", "roll", "pitch", "yaw")


def body_axes_motion(
    structure: Structure, shapes: NDArray, state: BeamState | None = None, reference_node: int = 0
) -> NDArray:
    """Rigid motion (n, 6) of body axes attached at ``reference_node`` carried by ``shapes``
    (6N, n): the CoG translation u_cg = u_r + theta_r x (c - x_r) and the rotation theta_r,
    frame A, Eq. (R1) of ``rigid_body_content``."""
    state = reference_state(structure) if state is None else state
    if not 0 <= reference_node < structure.n_nodes:
        raise CaseError("reference_node", reference_node, f"a node in [0, {structure.n_nodes})")
    nodal = np.asarray(shapes, dtype=float).reshape(structure.n_nodes, 6, -1)
    u_r, th_r = nodal[reference_node, :3].T, nodal[reference_node, 3:].T
    arm = mass_properties(structure, state).cg_A - state.pos_A[reference_node]
    return np.concatenate([u_r + np.cross(th_r, arm), th_r], axis=1)


def rigid_body_content(
    structure: Structure,
    result: ModalResult,
    state: BeamState | None = None,
    reference_node: int = 0,
) -> NDArray:
    """Rigid-body content (n_elastic, 6) of each elastic mode in flight-dynamics axes: CoG
    translations (x fore, y starboard, z down) and rotations (roll, pitch, yaw), per unit peak
    motion of the mode (the scaling of ``modal_mass``).

    As in the paper (SHARPy, Figure 6), the body axes are attached to the structure at a
    reference node (the root, node 0, for the built-in cases) and the elastic displacements are
    measured from them, so a free-free mode phi splits into a rigid motion of the body axes and
    an elastic part that vanishes at that node:

        phi = Phi_r q + phi_e,  phi_e(x_r) = 0,  q = (u_r, theta_r),
        content = [C_FD_A (u_r + theta_r x (c - x_r)); C_FD_A theta_r] / peak(phi)     (R1)

    with c the CoG, x_r the reference node and C_FD_A = diag(-1, 1, -1) (a rotation by pi about
    y, so rotation vectors transform like positions: roll = -theta_x, pitch = theta_y,
    yaw = -theta_z). The mass-weighted least-squares (mean-axes) fit
    q = (Phi_r^T M Phi_r)^-1 Phi_r^T M phi is identically zero for elastic modes, which are
    M-orthogonal to the rigid ones: the mean axes carry no rigid motion, the paper's do.
    """
    elastic = result.shapes[:, result.n_rigid :]
    q = body_axes_motion(structure, elastic, state, reference_node)
    C = np.kron(np.eye(2), C_FD_A)
    peak = np.sqrt(result.modal_mass[result.n_rigid :])  # 1 / peak of the mass-normalised shape
    return (q @ C.T) * peak[:, None]


def rigid_body_content_dicts(content: NDArray) -> list[dict[str, float]]:
    """Rows of ``rigid_body_content`` as {"x", "y", "z", "roll", "pitch", "yaw"} dicts."""
    return [dict(zip(RIGID_FD_KEYS, map(float, row), strict=True)) for row in content]
