"""Newton on (N) with dT/dlambda kept once the steps are small (analysis/stability.py
``solve_roots``, issue 19): the same roots as with the derivative re-evaluated at every
iteration, with fewer evaluations of T."""

from __future__ import annotations

import numpy as np
import pytest

from flexwing.analysis import stability
from flexwing.analysis.stability import invacuo_modes, solve_roots, start_branches
from flexwing.cases import ricketts_doggett
from flexwing.linear.assemble import coupled_model


@pytest.fixture(scope="module")
def model():
    return coupled_model(ricketts_doggett(0.0, n_elements=8, m_chordwise=4), 6, 4.0)


def _counted(model, monkeypatch):
    n = [0]
    real = type(model).dynamic_matrices

    def counting(self, zs, V, rho):
        n[0] += len(np.atleast_1d(zs))
        return real(self, zs, V, rho)

    monkeypatch.setattr(type(model), "dynamic_matrices", counting)
    return n


def test_kept_derivative_gives_the_same_roots_with_fewer_evaluations(model, monkeypatch):
    omega, vec = invacuo_modes(model)
    pts0 = stability.invacuo_roots(model, 60.0, range(4))
    start = start_branches(model, 60.0, 1.225, pts0)
    guess = np.array([p.lam for p in start]) * 1.01  # a predictor's error of 1 %
    vs = [p.v for p in start]
    n = _counted(model, monkeypatch)
    kept = solve_roots(model, 62.0, 1.225, guess, vs)
    n_kept = n[0]
    monkeypatch.setattr(stability, "DT_REFRESH", 0.0)  # dT/dlambda at every iteration
    n[0] = 0
    fresh = solve_roots(model, 62.0, 1.225, guess, vs)
    assert all(p.converged for p in kept + fresh)
    for a, b in zip(kept, fresh, strict=True):
        # both stop at a Newton step below 1e-10 |lambda|: equal to ~1e-10 relative
        assert abs(a.lam - b.lam) <= 1e-8 * abs(b.lam)
    assert n_kept < n[0]
