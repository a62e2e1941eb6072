"""GMRES with a block-Jacobi preconditioner (aero.krylov)."""

import numpy as np
import pytest
import scipy.linalg

from flexwing.aero.krylov import block_jacobi, gmres
from flexwing.errors import ConvergenceError


def _system(rng, n=120):
    """A well-conditioned nonsymmetric matrix: identity plus a small random part."""
    A = np.eye(n) + 0.3 * rng.normal(size=(n, n)) / np.sqrt(n)
    return A, rng.normal(size=n)


def test_gmres_meets_its_tolerance_and_the_direct_solution(rng):
    """||b - A x|| <= rtol ||b||, so x is within cond(A) rtol of the LU solution."""
    A, b = _system(rng)
    blocks = np.array_split(np.arange(len(b)), 4)
    diagonal = [(idx, A[np.ix_(idx, idx)]) for idx in blocks]
    x, history = gmres(lambda v: A @ v, b, block_jacobi(diagonal), 1e-11, 100)
    assert np.linalg.norm(b - A @ x) <= 1e-11 * np.linalg.norm(b)
    exact = scipy.linalg.solve(A, b)
    cond = np.linalg.cond(A)
    assert np.linalg.norm(x - exact) <= 2 * cond * 1e-11 * np.linalg.norm(exact)
    assert history[0] == 1.0 and history[-1] <= 1e-11 and len(history) < 60


def test_gmres_raises_with_its_residual_history():
    """Too few iterations: ConvergenceError carrying the residuals, not a silent answer."""
    A, b = _system(np.random.default_rng(3))
    with pytest.raises(ConvergenceError) as err:
        gmres(lambda v: A @ v, b, lambda v: v, 1e-12, 3)
    assert len(err.value.residual_history) == 5  # start, 3 iterations, the true residual
    assert err.value.residual_history[-1] > 1e-12
