"""Element forces and tangents checked against finite differences of the nonlinear residual."""

import numpy as np
import pytest

from flexwing.model import (
    LumpedMass,
    NodalLoad,
    beam_from_table,
    build_structure,
    sectional_mass,
    sectional_stiffness,
)
from flexwing.structure.assembly import (
    BeamState,
    internal_forces,
    mass_matrix,
    nodal_loads,
    tangent_stiffness,
)
from flexwing.structure.element import element_forces, element_strains, element_tangent
from flexwing.structure.rotations import crv_to_rot


def _random_elements(rng, n=6, rot=0.6):
    x1 = rng.normal(size=(n, 3))
    x2 = x1 + np.array([0.7, 0.1, -0.2]) + 0.2 * rng.normal(size=(n, 3))
    R1 = crv_to_rot(rng.normal(size=(n, 3)))
    R2 = R1 @ crv_to_rot(rot * rng.normal(size=(n, 3)))
    Lam0 = crv_to_rot(np.tile([0.1, -0.3, 0.2], (n, 1)))
    L0 = 0.5 + rng.random(n)
    A = rng.normal(size=(n, 6, 6))
    S = A @ np.swapaxes(A, 1, 2) + 6 * np.eye(6)
    return x1, x2, R1, R2, Lam0, L0, S


def _perturbed(args, j, s):
    x1, x2, R1, R2, Lam0, L0, S = args
    n = len(x1)
    ek = np.broadcast_to(np.eye(3)[j % 3] * s, (n, 3))
    if j < 3:
        x1 = x1 + ek
    elif j < 6:
        R1 = crv_to_rot(ek) @ R1
    elif j < 9:
        x2 = x2 + ek
    else:
        R2 = crv_to_rot(ek) @ R2
    return x1, x2, R1, R2, Lam0, L0, S


def _energy(args):
    x1, x2, R1, R2, Lam0, L0, S = args
    g, k, _, _ = element_strains(x1, x2, R1, R2, Lam0, L0)
    e = np.concatenate([g, k], axis=-1)
    return 0.5 * L0 * np.einsum("ei,eij,ej->e", e, S, e)


@pytest.mark.parametrize("rot", [1e-7, 0.6, 2.0])
def test_element_forces_are_the_gradient_of_the_strain_energy(rng, rot):
    args = _random_elements(rng, rot=rot)
    f, _ = element_forces(*args)
    h = 1e-6
    fd = np.stack(
        [
            (_energy(_perturbed(args, j, h)) - _energy(_perturbed(args, j, -h))) / (2 * h)
            for j in range(12)
        ],
        axis=1,
    )
    assert np.abs(f - fd).max() <= 1e-7 * np.abs(f).max()


@pytest.mark.parametrize("rot", [1e-7, 0.6, 2.0])
def test_element_tangent_matches_finite_differences(rng, rot):
    args = _random_elements(rng, rot=rot)
    K = element_tangent(*args)
    h = 1e-6
    Kfd = np.stack(
        [
            (
                element_forces(*_perturbed(args, j, h))[0]
                - element_forces(*_perturbed(args, j, -h))[0]
            )
            / (2 * h)
            for j in range(12)
        ],
        axis=2,
    )
    assert np.abs(K - Kfd).max() <= 1e-6 * np.abs(K).max()


def _loaded_structure():
    S = sectional_stiffness(1e4, 3e3, 3e3, 50.0, 80.0, 400.0)
    b = beam_from_table(
        "b", (0, 0, 0), (0.2, 2.0, 0.1), 5, S, sectional_mass(1.0, (0, 0.02, 0), (0.1, 0.05, 0.05))
    )
    loads = [
        NodalLoad(5, np.array([1.0, -2.0, 3.0]), np.array([0.5, 0.2, -0.1]), follower=True),
        NodalLoad(3, np.array([0.0, 0.0, 4.0]), np.zeros(3), follower=False),
    ]
    return build_structure(
        [b],
        clamped_nodes=[0],
        loads=loads,
        lumped_masses=[LumpedMass(2, 3.0, np.array([0.1, 0, 0]))],
    )


def test_assembled_tangent_with_follower_loads_matches_finite_differences(rng):
    """d(Q_stif - Q_ext)/dq against central differences of the assembled residual."""
    s = _loaded_structure()
    state = BeamState(s.node_pos_A + 0.05 * rng.normal(size=(6, 3)), 0.4 * rng.normal(size=(6, 3)))

    def residual(st):
        return internal_forces(s, st) - nodal_loads(s, st)[0]

    K = (tangent_stiffness(s, state) - nodal_loads(s, state)[1]).toarray()
    h = 1e-6
    Kfd = np.zeros_like(K)
    for j in range(s.n_dof):
        dq = np.zeros(s.n_dof)
        dq[j] = h
        Kfd[:, j] = (residual(state.updated(dq)) - residual(state.updated(-dq))) / (2 * h)
    assert np.abs(K - Kfd).max() <= 1e-6 * np.abs(K).max()
    # the follower-load part alone is not zero: the test sees it
    assert np.abs(nodal_loads(s, state)[1].toarray()).max() > 0.1


def test_mass_matrix_is_symmetric_positive_definite():
    s = _loaded_structure()
    M = mass_matrix(s).toarray()
    assert np.allclose(M, M.T, atol=1e-14)
    assert np.linalg.eigvalsh(M)[0] > 0
    # total mass: distributed plus lumped
    L = np.linalg.norm([0.2, 2.0, 0.1])
    u = np.zeros(s.n_dof)
    u[0::6] = 1.0
    assert np.isclose(u @ M @ u, 1.0 * L + 3.0, rtol=1e-12)
