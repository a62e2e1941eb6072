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


def test_contraction_stops_a_step_early_at_the_same_root(model, monkeypatch):
    pts0 = stability.invacuo_roots(model, 60.0, range(4))
    start = start_branches(model, 60.0, 1.225, pts0)
    guess = np.array([p.lam for p in start]) * (1 + 1e-4)  # a predictor's error
    vs = [p.v for p in start]
    early = solve_roots(model, 62.0, 1.225, guess, vs)
    monkeypatch.setattr(stability, "CONTRACTION", 0.0)  # only a step below tol stops
    full = solve_roots(model, 62.0, 1.225, guess, vs)
    assert sum(p.iterations for p in early) < sum(p.iterations for p in full)
    for a, b in zip(early, full, strict=True):
        # the estimate (step times contraction) is below tol = 1e-10 |lambda|: 1e-9 for margin
        assert a.converged and abs(a.lam - b.lam) <= 1e-9 * abs(b.lam)


def test_quadratic_predictor_is_exact_on_a_parabola():
    lam = lambda V: (1 - 2j) + (0.3 + 0.1j) * V + (0.02 - 0.05j) * V**2  # noqa: E731
    Vs = [10.0, 12.0, 15.0]  # V-2, Vm, V0 (uneven steps)
    s_old = (lam(Vs[1]) - lam(Vs[0])) / (Vs[1] - Vs[0])
    s = (lam(Vs[2]) - lam(Vs[1])) / (Vs[2] - Vs[1])
    c = (s - s_old) / (Vs[2] - Vs[0])
    V1 = 18.0
    pred = lam(Vs[2]) + stability.quadratic_slope(s, c, V1, Vs[1]) * (V1 - Vs[2])
    assert abs(pred - lam(V1)) < 1e-12 * abs(lam(V1))


def test_a_non_finite_guess_ends_as_not_converged_beside_the_others(model):
    """A NaN guess (a lost branch's point, as the SFW 20 % study met in CI) compares False with
    the kept-derivative threshold; it must still get its dT and end as not converged, while the
    root beside it converges as alone (it crashed in einsum on a None dT)."""
    pts0 = stability.invacuo_roots(model, 60.0, range(2))
    start = start_branches(model, 60.0, 1.225, pts0)
    guess = np.array([start[0].lam, np.nan + 1j * np.nan])
    vs = [start[0].v, np.full_like(start[1].v, np.nan)]
    good, bad = solve_roots(model, 62.0, 1.225, guess, vs)
    alone = solve_roots(model, 62.0, 1.225, guess[:1], vs[:1])[0]
    assert good.converged and abs(good.lam - alone.lam) <= 1e-8 * abs(alone.lam)
    assert not bad.converged
