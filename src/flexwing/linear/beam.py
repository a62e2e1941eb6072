"""Linear beam about a reference state: M, C, K (Eq. 6, clamped) on the free DOFs or on N
vibration modes, and its Newmark-beta discretisation.

Newmark-beta with numerical damping alpha (gamma = 1/2 + alpha, beta = (1 + alpha)^2 / 4):

    q_{k+1}     = q_k + dt qd_k + dt^2 [(1/2 - beta) a_k + beta a_{k+1}],
    qd_{k+1}    = qd_k + dt [(1 - gamma) a_k + gamma a_{k+1}],   M a = Q - C qd - K q.     (N)

In the z-domain (x_k = z^k x) this is q = dt^2 s(z) a, qd = dt p(z) a with
p = (1 - gamma + gamma z) / (z - 1), s = [p + 1/2 - beta + beta z] / (z - 1), hence the exact
discrete dynamic stiffness [M / (dt^2 s) + C p / (dt s) + K] q = Q (-> M lambda^2 + C lambda + K
as dt -> 0).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from flexwing.linear.statespace import DiscreteStateSpace
from flexwing.model.parts import Structure
from flexwing.structure.assembly import (
    BeamState,
    free_dofs,
    mass_matrix,
    nodal_loads,
    reference_state,
    tangent_stiffness,
)
from flexwing.structure.body_frame import newmark_parameters
from flexwing.structure.modal import modal_analysis


def newmark_pz(z, alpha: float):
    """(p(z), s(z)) of the z-domain Newmark relations qd = dt p a, q = dt^2 s a."""
    gamma, beta = newmark_parameters(alpha)
    p = (1.0 - gamma + gamma * z) / (z - 1.0)
    s = (p + 0.5 - beta + beta * z) / (z - 1.0)
    return p, s


@dataclass
class LinearBeam:
    """Eq. (6) for a clamped structure at rest: M qdd + C qd + K q = Phi^T f, with nodal DOFs
    eta = Phi q (6N,). Modal (Phi the mass-normalised shapes, M = I, K = diag omega^2) or physical
    (Phi selects the free DOFs)."""

    M: NDArray
    C: NDArray
    K: NDArray
    Phi: NDArray  # (6N, n)
    names: list[str]
    frequencies_hz: NDArray = field(default_factory=lambda: np.zeros(0))
    descriptions: list[str] = field(default_factory=list)
    modal: bool = True

    @property
    def n(self) -> int:
        return self.M.shape[0]

    def to_dict(self) -> dict:
        return {
            "n": self.n,
            "modal": self.modal,
            "frequencies_hz": self.frequencies_hz.tolist(),
            "descriptions": list(self.descriptions),
        }


def linear_beam(
    structure: Structure,
    state: BeamState | None = None,
    n_modes: int | None = 20,
    load_stiffness=None,
    basis: LinearBeam | None = None,
    mass: sp.spmatrix | None = None,
) -> LinearBeam:
    """M, C, K at ``state`` (a structure at rest: C = 0, no gyroscopic terms), projected on
    ``n_modes`` vibration modes, or on all free DOFs (``n_modes=None``).

    ``load_stiffness`` (6N, 6N): d F / d eta of external loads not modelled elsewhere (a follower
    thrust), subtracted from K. About a deformed state the modal stiffness is the full Galerkin
    projection Phi^T K_T Phi: the exact rigid modes of a prestressed free structure are not
    orthogonal to it.

    ``basis``: project on the shapes of another LinearBeam instead (its names and descriptions
    kept), M = Phi^T M(state) Phi and K = Phi^T K(state) Phi, so that models at several
    references share their generalised coordinates; ``mass``: ``mass_matrix(structure, state)``
    when the caller has it (a trimmed model's ``trim_basis`` does), for the ``basis`` and the
    all-DOF projections (the modal one takes M from its eigensolution)."""
    state = reference_state(structure) if state is None else state
    if basis is not None:
        Phi = basis.Phi
        M = np.asarray(Phi.T @ ((mass_matrix(structure, state) if mass is None else mass) @ Phi))
        return dataclasses.replace(
            basis,
            M=0.5 * (M + M.T),
            C=np.zeros_like(M),
            K=_projected_stiffness(structure, state, Phi, load_stiffness),
        )
    deformed = bool(np.any(state.psi)) or not np.allclose(state.pos_A, structure.node_pos_A)
    if n_modes is not None:
        res = modal_analysis(structure, state, n_modes)
        n = res.shapes.shape[1]
        K = np.diag(res.omega**2)
        if deformed or load_stiffness is not None:
            K = _projected_stiffness(structure, state, res.shapes, load_stiffness)
        return LinearBeam(
            M=np.eye(n),
            C=np.zeros((n, n)),
            K=K,
            Phi=res.shapes,
            names=[f"mode{j + 1}" for j in range(n)],
            frequencies_hz=res.frequencies_hz,
            descriptions=list(res.descriptions),
            modal=True,
        )
    dofs = free_dofs(structure)
    M = (mass_matrix(structure, state) if mass is None else mass)[dofs][:, dofs].toarray()
    K = linearised_stiffness(structure, state, load_stiffness)[dofs][:, dofs].toarray()
    Phi = np.zeros((structure.n_dof, len(dofs)))
    Phi[dofs, np.arange(len(dofs))] = 1.0
    comp = ("ux", "uy", "uz", "thx", "thy", "thz")
    return LinearBeam(
        M=M,
        C=np.zeros_like(M),
        K=K,
        Phi=Phi,
        names=[f"n{d // 6}_{comp[d % 6]}" for d in dofs],
        modal=False,
    )


def linearised_stiffness(structure: Structure, state: BeamState, load_stiffness=None):
    """(K_T - dF/deta of the case's own loads, symmetrised as modal_analysis does) minus
    ``load_stiffness`` (kept as given: a follower load's stiffness is not symmetric)."""
    K = tangent_stiffness(structure, state)
    if structure.loads:
        K = K - nodal_loads(structure, state)[1]
    K = 0.5 * (K + K.T)
    return K if load_stiffness is None else K - load_stiffness


def _projected_stiffness(structure, state, Phi: NDArray, load_stiffness=None) -> NDArray:
    """Phi^T K Phi (Galerkin projection of ``linearised_stiffness``)."""
    return np.asarray(Phi.T @ (linearised_stiffness(structure, state, load_stiffness) @ Phi))


def newmark_matrices(beam: LinearBeam, dt: float, alpha: float = 0.01):
    """(N0, Na, Nb) of (N) in first-order form s = (q, qd): s_{k+1} = N0 s_k + Na a_k + Nb a_{k+1},
    and Minv."""
    gamma, beta = newmark_parameters(alpha)
    n = beam.n
    I, Z = np.eye(n), np.zeros((n, n))
    N0 = np.block([[I, dt * I], [Z, I]])
    Na = np.vstack([dt**2 * (0.5 - beta) * I, dt * (1 - gamma) * I])
    Nb = np.vstack([dt**2 * beta * I, dt * gamma * I])
    return N0, Na, Nb, np.linalg.inv(beam.M)


def newmark_state_space(beam: LinearBeam, dt: float, alpha: float = 0.01) -> DiscreteStateSpace:
    """The beam alone as x(k+1) = A x(k) + B u(k), x = (q, qd), u = (Q_k, Q_{k+1}): the generalised
    forces at both ends of the step, as (N) needs them; y = x."""
    N0, Na, Nb, Minv = newmark_matrices(beam, dt, alpha)
    KC = np.hstack([beam.K, beam.C])
    # s' = N0 s + Na Minv (Q - KC s) + Nb Minv (Q' - KC s')
    E = np.eye(2 * beam.n) + Nb @ Minv @ KC
    A = np.linalg.solve(E, N0 - Na @ Minv @ KC)
    B = np.linalg.solve(E, np.hstack([Na @ Minv, Nb @ Minv]))
    names = beam.names + [f"{s}_dot" for s in beam.names]
    return DiscreteStateSpace(
        A, B, np.eye(2 * beam.n), np.zeros((2 * beam.n, 2 * beam.n)), float(dt),
        names, [f"Q_{s}" for s in beam.names] + [f"Q_{s}_next" for s in beam.names], names,
        {"alpha": alpha},
    )  # fmt: skip
