"""Automatic names of the modes of a symmetric aircraft, in the paper's notation.

Symmetry from the mirror image of the mode shape in the plane y = 0 (a symmetric mode equals its
image, an antisymmetric one its negative): s = phi^T M P phi / phi^T M phi with P the mirror map
(u_x, -u_y, u_z; -theta_x, theta_y, -theta_z at the mirrored node). The dominant deformation
comes from the strain-energy split of ``structure.modal``: flapwise bending (fb), lead-lag
(in-plane) bending (llb), torsion (T). Names are counted per symmetry and kind: 1sfb, 1asfb,
2asfb/1asT (a second deformation with more than ``mixed_threshold`` of the energy is appended).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from flexwing.errors import CaseError
from flexwing.model.parts import Structure
from flexwing.structure.assembly import BeamState, mass_matrix, reference_state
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
