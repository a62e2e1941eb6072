"""The compiled element and body loops (structure.element_kernels) against the numpy path on
random states of the three example beams (examples/*.toml), lumped masses included: the
elements' numpy path in src (element_forces, kept for complex steps), the bodies' here (the
vectorised inertial forces of inertia's module docstring, the compiled loops' oracle)."""

from pathlib import Path

import numpy as np
import pytest

from flexwing.cases import get_case
from flexwing.model.parts import skew
from flexwing.structure.assembly import (
    BeamState,
    _element_arrays,
    add_matrix,
    element_dofs,
    internal_forces,
    sectional_loads,
)
from flexwing.structure.element import body_mass_A, element_forces, mass_blocks
from flexwing.structure.element_kernels import crv_to_rot_kernel, rot_to_crv_kernel
from flexwing.structure.inertia import (
    _gather,
    body_momenta,
    body_triad,
    inertia_bodies,
    inertia_forces,
    inertia_mass,
    inertia_tangents,
)
from flexwing.structure.rotations import crv_to_rot

EXAMPLES = sorted((Path(__file__).parents[2] / "examples").glob("*.toml"))
# same formulas in another order of the sums: a few ulps of the largest term per entry; the
# largest terms are stiffness x strain ~ |S| |eps| and M |a|, so 1e-12 of the vector's max
# leaves three orders of margin over 1e-16 x (a few ops) without hiding a wrong term
REL = 1e-12


def add_vector(dofs, n_dof, fe):
    """The (n_dof,) sum of body vectors fe (B, 12) at their DOFs (B, 12), by np.add.at."""
    out = np.zeros(n_dof, dtype=fe.dtype)
    np.add.at(out, dofs.ravel(), fe.ravel())
    return out


def _spin6(Om, y):
    """Omega^ (..., 3) acting blockwise on nodal 6-vectors y (..., 2, 6)."""
    O = Om[..., None, :]
    return np.concatenate([np.cross(O, y[..., :3]), np.cross(O, y[..., 3:])], axis=-1)


def _forces(M_A, A1, A2, W, Y, Yd):
    """F_a = d(mu_a)/dt + [0; h_a x w_a] - [0; A_a^T g] for given M_A and spin maps A_a (B, 12)
    (inertia's module docstring), vectorised over the bodies and any leading axes."""
    mu = body_momenta(M_A, W, Y)
    Om = (A1 @ Y[..., 0, 3:, None] + A2 @ Y[..., 1, 3:, None])[..., 0]
    F = body_momenta(M_A, W, Yd) + _spin6(Om, mu) - body_momenta(M_A, W, _spin6(Om, Y))
    p, h = mu[..., :3], mu[..., 3:]
    v, w = Y[..., :3], Y[..., 3:]
    hw = np.cross(h, w)
    g = (np.cross(p, v) + hw).sum(axis=-2)
    F[..., 3:] += hw
    F[..., 0, 3:] -= (g[..., None, :] @ A1)[..., 0, :]
    F[..., 1, 3:] -= (g[..., None, :] @ A2)[..., 0, :]
    return F.reshape(F.shape[:-2] + (12,))


def _numpy_inertia_forces(bodies, R, y, yd):
    R1, R2, Y, Yd = _gather(bodies, R, y, yd)
    Lam, A1, A2 = body_triad(R1, R2, bodies.Lam0)
    fe = _forces(body_mass_A(Lam, bodies.M0), A1, A2, bodies.W, Y, Yd)
    return add_vector(bodies.dofs, 6 * len(R), fe)


def _numpy_mass(bodies, R):
    Lam, _, _ = body_triad(R[bodies.n1], R[bodies.n2], bodies.Lam0)
    return add_matrix(bodies.dofs, 6 * len(R), mass_blocks(bodies.W, body_mass_A(Lam, bodies.M0)))


def _numpy_tangents(bodies, R, y, yd):
    """C_gyr and K_in by vectorised complex steps of the body forces."""
    n = 6 * len(R)
    R1, R2, Y, Yd = _gather(bodies, R, y, yd)
    h = 1e-30
    Lam, A1, A2 = body_triad(R1, R2, bodies.Lam0)
    M_A = body_mass_A(Lam, bodies.M0)
    # C: 12 velocity perturbations on a leading axis, the triad is unchanged
    YY = np.broadcast_to(Y, (12,) + Y.shape).astype(complex)
    YY = YY + 1j * h * np.eye(12).reshape(12, 1, 2, 6)
    Ce = np.transpose(_forces(M_A, A1, A2, bodies.W, YY, Yd).imag / h, (1, 2, 0))
    # K: 6 spin perturbations (3 per node; positions do not enter the inertia)
    RR1 = np.broadcast_to(R1, (6,) + R1.shape).astype(complex)
    RR2 = np.broadcast_to(R2, (6,) + R2.shape).astype(complex)
    for k in range(3):
        RR1[k] = RR1[k] + 1j * h * (skew(np.eye(3)[k]) @ R1)
        RR2[3 + k] = RR2[3 + k] + 1j * h * (skew(np.eye(3)[k]) @ R2)
    Lc, A1c, A2c = body_triad(RR1, RR2, bodies.Lam0)
    dK = np.transpose(_forces(body_mass_A(Lc, bodies.M0), A1c, A2c, bodies.W, Y, Yd).imag / h,
                      (1, 2, 0))  # fmt: skip
    Ke = np.zeros_like(Ce)
    Ke[:, :, 3:6] = dK[:, :, :3]
    Ke[:, :, 9:12] = dK[:, :, 3:]
    return add_matrix(bodies.dofs, n, Ce), add_matrix(bodies.dofs, n, Ke)


def _random_state(structure, rng, rot):
    """Nodes moved by 10 % of the span, rotations of up to ``rot`` rad, velocities O(1)."""
    span = np.ptp(structure.node_pos_A, axis=0).max()
    pos = structure.node_pos_A + 0.1 * span * rng.normal(size=structure.node_pos_A.shape)
    psi = rot * rng.uniform(-1, 1, size=pos.shape) / np.sqrt(3)
    return BeamState(pos, psi)


@pytest.fixture(scope="module", params=EXAMPLES, ids=lambda p: p.stem)
def structure(request):
    return get_case(str(request.param)).structure


def test_three_example_beams_are_found():
    assert {p.stem for p in EXAMPLES} >= {"elbow_cantilever", "ricketts_doggett", "sfw"}


@pytest.mark.parametrize("rot", [1e-9, 0.05, 1.0, 3.0])
def test_crv_to_rot_kernel_is_rodrigues(rng, rot):
    psi = rot * rng.uniform(-1, 1, size=(50, 3)) / np.sqrt(3)
    assert np.allclose(crv_to_rot_kernel(psi), crv_to_rot(psi), rtol=0, atol=1e-15)
    R = crv_to_rot(psi)  # the log map: each Shepperd branch and both atan forms are reached
    assert np.allclose(rot_to_crv_kernel(R), psi, rtol=0, atol=1e-14)  # |psi| <= pi: the CRV


@pytest.mark.parametrize("rot", [1e-9, 0.3, 2.5])
def test_internal_forces_kernel_equals_the_numpy_path(structure, rng, rot):
    for _ in range(3):
        state = _random_state(structure, rng, rot)
        fe, stress = element_forces(*_element_arrays(structure, state))
        ref = add_vector(element_dofs(structure), structure.n_dof, fe)
        assert np.allclose(internal_forces(structure, state), ref, rtol=0,
                           atol=REL * np.abs(ref).max())  # fmt: skip
        assert np.allclose(sectional_loads(structure, state), stress, rtol=0,
                           atol=REL * np.abs(stress).max())  # fmt: skip


@pytest.mark.parametrize("rot", [1e-9, 0.3, 2.5])
def test_inertia_forces_kernel_equals_the_numpy_path(structure, rng, rot):
    bodies = inertia_bodies(structure)
    for _ in range(3):
        R = crv_to_rot(_random_state(structure, rng, rot).psi)
        y, yd = rng.normal(size=(2, structure.n_dof))
        ref = _numpy_inertia_forces(bodies, R, y, yd)
        got = inertia_forces(bodies, R, y, yd)
        assert np.allclose(got, ref, rtol=0, atol=REL * np.abs(ref).max())


@pytest.mark.parametrize("rot", [1e-9, 0.3, 2.5])
def test_inertia_mass_and_tangent_kernels_equal_the_numpy_path(structure, rng, rot):
    bodies = inertia_bodies(structure)
    R = crv_to_rot(_random_state(structure, rng, rot).psi)
    y, yd = rng.normal(size=(2, structure.n_dof))
    M_ref = _numpy_mass(bodies, R)
    assert np.allclose(inertia_mass(bodies, R).toarray(), M_ref.toarray(), rtol=0,
                       atol=REL * abs(M_ref).max())  # fmt: skip
    pairs = zip(inertia_tangents(bodies, R, y, yd), _numpy_tangents(bodies, R, y, yd), strict=True)
    for got, ref in pairs:
        assert np.allclose(got.toarray(), ref.toarray(), rtol=0, atol=REL * abs(ref).max())
