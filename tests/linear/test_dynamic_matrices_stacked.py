"""T(z) at several z in stacked products (linear/assemble.py, issue 19: per-z numpy calls were
most of the root tracking) equals T(z) one z at a time, and the stacked Newton step of the
tracker (analysis/stability.py) keeps a bad Jacobian to its own root."""

from __future__ import annotations

import numpy as np
import pytest

from flexwing.analysis.stability import _newton_steps
from flexwing.cases import ricketts_doggett
from flexwing.linear.assemble import coupled_model


@pytest.fixture(scope="module")
def small():
    return coupled_model(ricketts_doggett(0.0, n_elements=8, m_chordwise=4), 6, 4.0)


def test_stacked_dynamic_matrices_equal_one_at_a_time(small):
    V, rho = 80.0, 1.225
    zs = np.exp(np.array([20j, -1 + 30j, -5 + 2j, 0.3 + 60j]) * small.dt(V))
    T = small.dynamic_matrices(zs, V, rho)
    assert T.shape == (4, small.n, small.n)
    for z, Tz in zip(zs, T, strict=True):
        one = small.dynamic_matrix(z, V, rho)
        assert np.allclose(Tz, one, rtol=1e-12, atol=1e-12 * np.abs(one).max())  # round-off


def test_a_non_finite_jacobian_spoils_only_its_own_root():
    n = 3
    T_ok = np.eye(n, dtype=complex)
    T_bad = np.full((n, n), np.nan + 0j)
    Tl = np.array([T_ok, T_bad])  # T at lam of two roots
    dT = np.array([T_ok, T_bad])  # and dT/dlambda
    v = np.ones(n, complex) / n
    steps = _newton_steps(Tl, dT, [v, v], [v, v])
    assert steps[0] is not None and np.all(np.isfinite(steps[0]))
