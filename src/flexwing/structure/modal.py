"""Modal analysis about the undeformed or a deformed static state, clamped or free-free.

K phi = omega^2 M phi with the tangent stiffness and mass of the beam at the state (DOFs
(u, theta) per node). Dense LAPACK for moderate sizes, shift-invert Lanczos (ARPACK) for large
meshes. For a free structure the six rigid-body modes (translations and rotations about the
centre of mass) are built exactly and the elastic modes are solved in their M-orthogonal
complement, so the rigid frequencies are exactly zero and cannot pollute the elastic ones.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import NDArray

from flexwing.errors import CaseError
from flexwing.model.parts import Structure, skew
from flexwing.model.units import ordinal
from flexwing.structure.assembly import (
    BeamState,
    free_dofs,
    mass_matrix,
    nodal_loads,
    reference_state,
    tangent_stiffness,
)
from flexwing.structure.element import element_strains

DENSE_LIMIT = 600  # free DOFs up to which the dense generalised eigensolver is used
FREE_SHIFT_HZ = 0.01  # shift-invert point below the elastic band for free structures (Hz)


@dataclass
class ModalResult:
    """Natural frequencies (Hz, ascending) and mass-normalised mode shapes (6N, n_modes) in
    (u, theta) per node, frame A. Rigid-body modes of a free structure come first."""

    frequencies_hz: NDArray[np.float64]
    omega: NDArray[np.float64]
    shapes: NDArray[np.float64]
    n_rigid: int
    modal_mass: NDArray[np.float64]  # generalised mass (kg), shape scaled to unit peak motion:
    # largest displacement 1 m (or, rotation-dominated, largest rotation x structure size)
    descriptions: list[str] = field(default_factory=list)
    kinds: list[str] = field(default_factory=list)
    energy_fractions: list[dict[str, float]] = field(default_factory=list)

    @property
    def elastic_frequencies_hz(self) -> NDArray[np.float64]:
        return self.frequencies_hz[self.n_rigid :]

    def to_dict(self) -> dict:
        sl = slice(self.n_rigid, None)
        return {
            "frequencies_hz": self.frequencies_hz[sl].tolist(),
            "descriptions": self.descriptions[sl],
            "kinds": self.kinds[sl],
            "modal_mass_kg": self.modal_mass[sl].tolist(),
            "n_rigid_body_modes": self.n_rigid,
            "energy_fractions": self.energy_fractions[sl],
        }


def rigid_body_modes(structure: Structure, state: BeamState) -> NDArray:
    """Six rigid-body motions (6N, 6): unit translations along x, y, z of A and unit rotations
    about axes through the origin of A (u = w x pos, theta = w)."""
    N = structure.n_nodes
    modes = np.zeros((N, 6, 6))
    modes[:, range(6), range(6)] = 1.0
    modes[:, :3, 3:] = -skew(state.pos_A)  # column k: e_k x pos = -pos^ e_k
    return modes.reshape(6 * N, 6)


def _m_orthonormal(V: NDArray, M: sp.spmatrix) -> NDArray:
    G = V.T @ (M @ V)
    L = np.linalg.cholesky(0.5 * (G + G.T))
    return np.linalg.solve(L, V.T).T


def _massless(structure: Structure, dof: int) -> CaseError:
    """The case field behind a free DOF without mass: the section mass or rotary inertia of
    a beam at that node (a zero inertia is accepted by the case and a static analysis; the
    modal analysis, and every analysis built on its modes, needs M > 0 on every free DOF)."""
    node, comp = divmod(dof, 6)
    e = int(np.nonzero((structure.elements == node).any(axis=1))[0][0])
    names = list(structure.beam_elements)
    k = next((i for i, n in enumerate(names) if e in structure.beam_elements[n]), None)
    where = f"beams[{k}] ({names[k]!r})" if k is not None else f"element {e}"
    need = (
        "mass and rotary inertia > 0 at every free node for a modal analysis (and the flutter "
        f"and free-flight ones on its modes), or a lumped mass with inertia at node {node}; "
        "a static analysis accepts zero"
    )
    section = structure.mass[e]
    if comp < 3:
        return CaseError(f"{where} mass_per_length", float(section[0, 0]), need)
    axis_B = structure.frame_B[e].T @ np.eye(3)[comp - 3]
    j = int(np.argmax(np.abs(axis_B)))
    value = float(section[3 + j, 3 + j])
    return CaseError(f"{where} section inertia I{j + 1} (inertia[{j}]) at node {node}", value, need)


def modal_analysis(
    structure: Structure,
    state: BeamState | None = None,
    n_modes: int = 10,
    describe: bool = True,
) -> ModalResult:
    """Natural modes at ``state`` (default: the reference configuration).

    Clamped structures return ``n_modes`` elastic modes; free structures return the 6
    rigid-body modes followed by ``n_modes`` elastic modes. The tangent at a deformed state
    includes the geometric stiffness and the follower-load stiffness of the case's loads.
    ``describe=False`` leaves ``kinds``, ``descriptions`` and ``energy_fractions`` empty (the
    strain-energy split of every mode: a quarter of a trimmed model's build, which only
    matches shapes).
    """
    if n_modes < 1:
        raise CaseError("n_modes", n_modes, "an integer >= 1")
    state = reference_state(structure) if state is None else state
    K = tangent_stiffness(structure, state)
    if structure.loads:
        K = K - nodal_loads(structure, state)[1]
    M = mass_matrix(structure, state)
    dofs = free_dofs(structure)
    Kf = K[dofs][:, dofs]
    Mf = M[dofs][:, dofs]
    Kf = 0.5 * (Kf + Kf.T)
    n_free = len(dofs)
    rigid = structure.is_free
    n_rigid = 6 if rigid else 0
    diag_m = Mf.diagonal()
    if np.any(diag_m <= 0):
        raise _massless(structure, int(dofs[int(np.argmin(diag_m))]))
    n_want = min(n_modes, n_free - n_rigid)
    if n_want < 1:
        raise CaseError("n_modes", n_modes, f"at most {n_free - n_rigid} modes for this mesh")

    if rigid:
        Vr = _m_orthonormal(rigid_body_modes(structure, state)[dofs], Mf)
    if n_free <= DENSE_LIMIT:
        Kd, Md = Kf.toarray(), Mf.toarray()
        if rigid:
            # project onto the M-orthogonal complement of the rigid modes; the rigid directions
            # get unit mass and a stiffness far above the requested elastic band
            MVr = Md @ Vr
            Pd = np.eye(n_free) - Vr @ MVr.T
            big = np.abs(np.diag(Kd)).max()
            Kd = Pd.T @ Kd @ Pd + big * 1e3 * MVr @ MVr.T
            Md = Pd.T @ Md @ Pd + MVr @ MVr.T
        w2, V = sla.eigh(Kd, Md, subset_by_index=[0, n_want - 1])
    else:
        # shift-invert Lanczos below zero; for a free structure the six near-zero roots are
        # the rigid modes, replaced by the exact ones (the sparse matrices stay sparse)
        # shift-invert at 0 (clamped) or just below 0 (free: K is singular); a shift scaled on
        # the largest stiffness would sit far above the lowest modes and stall the iteration
        shift = -((2 * np.pi * FREE_SHIFT_HZ) ** 2) if rigid else 0.0
        # a fixed, generic starting vector makes the run reproducible (ARPACK's default draws
        # a random one, so the last digits changed from run to run); tol=0 converges the Ritz
        # values to machine precision, so the frequencies are as accurate as the LU solves of
        # K - shift M allow (eps ||K|| ||M^-1|| / lambda relative to each eigenvalue lambda)
        v0 = np.random.default_rng(0).standard_normal(n_free)
        w2, V = spla.eigsh(
            Kf.tocsc(), k=n_want + n_rigid, M=Mf.tocsc(), sigma=shift, which="LM", v0=v0, tol=0
        )
        order = np.argsort(w2)
        w2, V = w2[order][n_rigid:], V[:, order][:, n_rigid:]
    if np.any(w2 < -1e-8 * max(abs(w2).max(), 1.0)):
        neg = w2[w2 < 0]
        raise CaseError(
            "tangent stiffness",
            f"negative eigenvalues {neg[:3].tolist()}",
            "a stable equilibrium (the structure has buckled or diverged at this state)",
        )
    omega = np.sqrt(np.clip(w2, 0.0, None))
    if rigid:
        V = np.concatenate([Vr, V], axis=1)
        omega = np.concatenate([np.zeros(6), omega])
    shapes = np.zeros((structure.n_dof, V.shape[1]))
    shapes[dofs] = V
    # unit peak motion: the largest displacement (m), or for a rotation-dominated shape (peak
    # displacement below a tenth of peak rotation x structure size) that rotation x size
    nodal = shapes.reshape(structure.n_nodes, 6, -1)
    size = float(np.ptp(structure.node_pos_A, axis=0).max())
    peak_u = np.abs(nodal[:, :3]).max(axis=(0, 1))
    peak_r = size * np.abs(nodal[:, 3:]).max(axis=(0, 1))
    peak = np.where(peak_u >= 0.1 * peak_r, peak_u, peak_r)
    peak = np.where(peak > 0, peak, 1.0)
    modal_mass = 1.0 / peak**2
    kinds, descriptions, fractions = (
        describe_modes(structure, state, shapes, n_rigid) if describe else ([], [], [])
    )
    return ModalResult(
        frequencies_hz=omega / (2 * np.pi),
        omega=omega,
        shapes=shapes,
        n_rigid=n_rigid,
        modal_mass=modal_mass,
        descriptions=descriptions,
        kinds=kinds,
        energy_fractions=fractions,
    )


def modal_strain_energy(structure: Structure, state: BeamState, shape: NDArray) -> NDArray:
    """Strain energy of a mode shape split by strain component (E, 6): the first variation of the
    mid-point strains along the shape (complex step), times S."""
    n1, n2 = structure.elements[:, 0], structure.elements[:, 1]
    R = state.R
    d = shape.reshape(-1, 6)
    h = 1e-30
    x = state.pos_A + 1j * h * d[:, :3]
    Rc = R + 1j * h * (skew(d[:, 3:]) @ R)
    g, k, _, _ = element_strains(
        x[n1], x[n2], Rc[n1], Rc[n2], structure.frame_B, structure.element_length
    )
    de = np.concatenate([g.imag, k.imag], axis=1) / h
    return (
        0.5
        * structure.element_length[:, None]
        * de
        * np.einsum("eij,ej->ei", structure.stiffness, de)
    )


def describe_modes(
    structure: Structure, state: BeamState, shapes: NDArray, n_rigid: int
) -> tuple[list[str], list[str], list[dict[str, float]]]:
    """Dominant deformation of each mode from its strain energy: flapwise bending (kappa2,
    gamma3), in-plane bending (kappa3, gamma2), torsion (kappa1), axial (gamma1)."""
    kinds, descs, fracs = [], [], []
    counts: dict[str, int] = {}
    label = {
        "flap": "flapwise bending",
        "inplane": "in-plane bending",
        "torsion": "torsion",
        "axial": "axial",
    }
    for j in range(shapes.shape[1]):
        if j < n_rigid:
            kinds.append("rigid")
            descs.append("rigid-body")
            fracs.append({})
            continue
        e = modal_strain_energy(structure, state, shapes[:, j]).sum(axis=0)
        tot = e.sum() if e.sum() > 0 else 1.0
        f = {
            "flap": float((e[4] + e[2]) / tot),
            "inplane": float((e[5] + e[1]) / tot),
            "torsion": float(e[3] / tot),
            "axial": float(e[0] / tot),
        }
        kind = max(f, key=f.get)
        counts[kind] = counts.get(kind, 0) + 1
        kinds.append(kind)
        fracs.append(f)
        second = sorted(f, key=f.get, reverse=True)[1]
        extra = f", {label[second]} {100 * f[second]:.0f}%" if f[second] > 0.05 else ""
        descs.append(f"{ordinal(counts[kind])} {label[kind]} ({100 * f[kind]:.0f}%{extra})")
    return kinds, descs, fracs
