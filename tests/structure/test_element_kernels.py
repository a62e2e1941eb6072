"""The compiled element and body loops (structure.element_kernels) against the numpy path on
random states of the three example beams (examples/*.toml), lumped masses included."""

from pathlib import Path

import numpy as np
import pytest

from flexwing.cases import get_case
from flexwing.structure.assembly import (
    BeamState,
    _element_arrays,
    internal_forces,
    scatter_vector,
    sectional_loads,
)
from flexwing.structure.element import element_forces
from flexwing.structure.element_kernels import crv_to_rot_kernel, rot_to_crv_kernel
from flexwing.structure.inertia import (
    _gather,
    add_vector,
    body_inertia_forces,
    inertia_bodies,
    inertia_forces,
    inertia_mass,
    inertia_tangents,
)
from flexwing.structure.inertia import _tangents_numpy as _numpy_tangents
from flexwing.structure.rotations import crv_to_rot

EXAMPLES = sorted((Path(__file__).parents[2] / "examples").glob("*.toml"))
# same formulas in another order of the sums: a few ulps of the largest term per entry; the
# largest terms are stiffness x strain ~ |S| |eps| and M |a|, so 1e-12 of the vector's max
# leaves three orders of margin over 1e-16 x (a few ops) without hiding a wrong term
REL = 1e-12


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
        ref = scatter_vector(structure, fe)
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
        R1, R2, Y, Yd = _gather(bodies, R, y, yd)
        ref = add_vector(bodies.dofs, structure.n_dof, body_inertia_forces(R1, R2, Y, Yd, bodies))
        got = inertia_forces(bodies, R, y, yd)
        assert np.allclose(got, ref, rtol=0, atol=REL * np.abs(ref).max())


@pytest.mark.parametrize("rot", [1e-9, 0.3, 2.5])
def test_inertia_mass_and_tangent_kernels_equal_the_numpy_path(structure, rng, rot):
    bodies = inertia_bodies(structure)
    R = crv_to_rot(_random_state(structure, rng, rot).psi)
    y, yd = rng.normal(size=(2, structure.n_dof))
    # the numpy path: the same functions on a complex copy with zero imaginary part
    Rc, yc, ydc = (a + 0j for a in (R, y, yd))
    M_ref = inertia_mass(bodies, Rc).real
    assert np.allclose(inertia_mass(bodies, R).toarray(), M_ref.toarray(), rtol=0,
                       atol=REL * abs(M_ref).max())  # fmt: skip
    pairs = zip(inertia_tangents(bodies, R, y, yd), _numpy_tangents(bodies, R, y, yd), strict=True)
    for got, ref in pairs:
        assert np.allclose(got.toarray(), ref.toarray(), rtol=0, atol=REL * abs(ref).max())
