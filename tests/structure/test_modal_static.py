"""Modal analysis (free-free rigid modes, deformed state) and static-solver failure modes."""

import numpy as np
import pytest
import scipy.linalg as sla

from flexwing.errors import CaseError, ConvergenceError
from flexwing.model import (
    LumpedMass,
    NodalLoad,
    beam_from_table,
    build_structure,
    sectional_mass,
    sectional_stiffness,
)
from flexwing.structure import modal
from flexwing.structure.assembly import mass_matrix, reference_state, tangent_stiffness
from flexwing.structure.modal import modal_analysis
from flexwing.structure.static import solve_static


def _free_wing(n=30, **kw):
    S = sectional_stiffness(1e7, 1e6, 1e6, 1e4, 2e4, 1e6)
    b = beam_from_table(
        "wing",
        (0, 0, 0),
        (0.3, 4.0, 0.2),
        n,
        S,
        sectional_mass(10.0, (0, 0.05, 0), (0.5, 0.1, 0.4)),
    )
    lm = LumpedMass(5, 40.0, np.array([0.1, 0.0, 0.0]), np.diag([1.0, 5.0, 1.0]))
    return build_structure([b], lumped_masses=[lm], **kw)


def test_free_free_beam_has_exactly_six_rigid_body_modes():
    s = _free_wing()
    res = modal_analysis(s, n_modes=4)
    assert res.n_rigid == 6
    w1 = res.omega[6]
    # the exact rigid modes carry (numerically) no strain energy: Rayleigh quotient < (1e-6 w1)^2
    st = reference_state(s)
    K, M = tangent_stiffness(s, st), mass_matrix(s, st)
    for j in range(6):
        phi = res.shapes[:, j]
        assert abs(phi @ (K @ phi)) / (phi @ (M @ phi)) < (1e-6 * w1) ** 2
    # an independent plain dense solve finds six roots at zero to round-off, then a clear gap.
    # A backward-stable (Cholesky-reduced) generalised solve perturbs each eigenvalue by up to
    # delta = eps ||K|| ||M^-1|| (Golub & Van Loan, Matrix Computations, 4th ed., sec. 8.7.2):
    # the rigid roots lie within |lambda| < delta, so their "frequencies" below sqrt(delta)
    # (4e-3 rad/s here against w1 = 56 rad/s; measured 2e-4), and w7 within delta / lambda7.
    Kd, Md = K.toarray(), M.toarray()
    delta = np.finfo(float).eps * np.linalg.norm(Kd, 2) / np.linalg.eigvalsh(Md)[0]
    w2 = sla.eigh(Kd, Md, eigvals_only=True)[:7]
    w = np.sqrt(np.abs(w2))
    assert np.sqrt(delta) < 1e-3 * w1  # the bound leaves a clear gap to the first elastic mode
    assert np.all(w[:6] < np.sqrt(delta))
    assert np.isclose(w[6], w1, rtol=delta / w1**2, atol=0)


def test_sparse_and_dense_eigensolvers_agree(monkeypatch):
    s = _free_wing(n=60)
    dense = modal_analysis(s, n_modes=5).frequencies_hz
    monkeypatch.setattr(modal, "DENSE_LIMIT", 10)
    sparse = modal_analysis(s, n_modes=5).frequencies_hz
    assert np.array_equal(sparse, modal_analysis(s, n_modes=5).frequencies_hz)  # fixed v0
    # both are exact to round-off in their solves: each eigenvalue lambda within
    # eps ||K|| ||M^-1|| of the exact one (Golub & Van Loan sec. 8.7.2); the dense solve adds
    # the rigid-mode penalty and the shift-invert its LU solves, a factor 20 covers both
    # (measured: up to 1.0e-8 relative on the third elastic frequency, 4.4e-8 = 10.7 delta /
    # lambda with the compiled element tangent, whose K differs from numpy's by 1 ulp)
    st = reference_state(s)
    K, M = tangent_stiffness(s, st).toarray(), mass_matrix(s, st).toarray()
    delta = np.finfo(float).eps * np.linalg.norm(K, 2) / np.linalg.eigvalsh(M)[0]
    lam = (2 * np.pi * dense[6:]) ** 2
    np.testing.assert_array_less(np.abs(sparse[6:] / dense[6:] - 1), 20 * delta / lam)
    assert np.all(sparse[:6] == 0) and np.all(dense[:6] == 0)


def test_mass_normalised_shapes():
    s = _free_wing(clamped_nodes=[0])
    res = modal_analysis(s, n_modes=5)
    M = mass_matrix(s).toarray()
    G = res.shapes.T @ M @ res.shapes
    assert np.allclose(G, np.eye(5), atol=1e-10)


def test_tension_stiffens_a_string_like_beam():
    """A tensile follower-free axial load raises the bending frequencies (geometric stiffness)."""
    S = sectional_stiffness(1e6, 1e6, 1e6, 1.0, 1.0, 1.0)
    b = beam_from_table(
        "b",
        (0, 0, 0),
        (1, 0, 0),
        20,
        S,
        sectional_mass(1.0, inertia_cg_B=(1e-3,) * 3),
        e2_hint_A=(0, 1, 0),
    )
    free = build_structure([b], clamped_nodes=[0])
    pulled = build_structure([b], clamped_nodes=[0], loads=[NodalLoad(20, np.array([50.0, 0, 0]))])
    st = solve_static(pulled).state
    f0 = modal_analysis(free, n_modes=1).frequencies_hz[0]
    f1 = modal_analysis(pulled, st, n_modes=1).frequencies_hz[0]
    assert f1 > 1.5 * f0


def test_static_needs_a_support():
    with pytest.raises(CaseError, match="clamped"):
        solve_static(_free_wing())


def test_static_raises_with_residual_history_when_it_cannot_converge():
    S = sectional_stiffness(1e6, 1e6, 1e6, 1.0, 1.0, 1.0)
    b = beam_from_table("b", (0, 0, 0), (1, 0, 0), 4, S, sectional_mass(1.0), e2_hint_A=(0, 1, 0))
    s = build_structure([b], clamped_nodes=[0], loads=[NodalLoad(4, np.array([0, 0, 1e9]))])
    with pytest.raises(ConvergenceError) as info:
        solve_static(s, max_iterations=3, max_halvings=2)
    assert len(info.value.residual_history) >= 3
    assert "did not converge" in str(info.value)


def test_modal_mass_of_a_cantilever_is_a_quarter_of_its_mass():
    """Unit tip deflection of the 1st bending mode of a uniform cantilever: m L / 4 (the exact
    Euler-Bernoulli value is 0.25 m L)."""
    from flexwing.cases import ricketts_doggett

    res = modal_analysis(ricketts_doggett(n_elements=40).structure, n_modes=3)
    m_total = 2712 * 0.127 * 0.00229 * 0.508
    assert abs(res.modal_mass[0] / (0.25 * m_total) - 1) < 0.01
    assert np.all(res.modal_mass < m_total)  # torsion: scaled by rotation x size, not blown up
