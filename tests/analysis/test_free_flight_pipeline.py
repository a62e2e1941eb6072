"""The free-flight tracker's rigid-root search by shift-invert Arnoldi (analysis/free_flight.py
``_nearest_eigenvalues``, ``_search_disc``) and its order of work with a model per speed: the
roots of a speed are followed as soon as its model is there (a trimmed study's models arrive
from the workers speed by speed), and the crossings' probes are built together (``prefetch``)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from flexwing.analysis import free_flight
from flexwing.analysis.free_flight import (
    WATCHED_REDUCED_DAMPING,
    _nearest_eigenvalues,
    _search_disc,
    free_flight_stability,
)
from flexwing.cases.sfw import sfw
from flexwing.linear.assemble import coupled_model
from flexwing.linear.scheduled import ScheduledModel


def _matrix_with_eigenvalues(z: np.ndarray, seed: int = 0) -> np.ndarray:
    """A real non-normal matrix with the eigenvalues z (conjugate pairs as 2 x 2 blocks)."""
    rng = np.random.default_rng(seed)
    blocks = [np.array([[w.real, w.imag], [-w.imag, w.real]]) if w.imag else np.array([[w.real]])
              for w in z]  # fmt: skip
    D = scipy.linalg.block_diag(*blocks)
    X = np.eye(len(D)) + 0.3 * rng.standard_normal(D.shape) / np.sqrt(len(D))
    return X @ D @ np.linalg.inv(X)


def _disc_case(n_inside: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(A, its eigenvalues): ``n_inside`` pairs near z = 1, the rest (wake-like) near z = 0."""
    rng = np.random.default_rng(seed)
    near = 1.0 + 0.2 * rng.uniform(-1, 1, n_inside) + 0.2j * rng.uniform(0.01, 1, n_inside)
    far = 0.3 * rng.uniform(-1, 1, 150) + 0.3j * rng.uniform(0.01, 1, 150)
    z = np.concatenate([near, far])
    return _matrix_with_eigenvalues(z, seed), np.concatenate([z, z.conj()])


def test_nearest_eigenvalues_are_the_dense_ones_in_the_disc():
    """Every eigenvalue of A in |z - sigma| <= r, none outside, equal to the dense ones: with
    few inside (one Arnoldi pass) and with more than the first k (k raised). Tolerance 1e-8:
    ARPACK stops at 1e-10 of the shift-inverted Ritz values; the eigenvalues of this non-normal
    A are conditioned to about 1e2."""
    for n_inside in (5, 40):
        A, z = _disc_case(n_inside)
        sigma, radius = 1.0, 0.3
        found = np.sort_complex(_nearest_eigenvalues(A, sigma, radius))
        dense = np.sort_complex(scipy.linalg.eigvals(A))
        want = dense[np.abs(dense - sigma) <= radius]
        assert len(found) == len(want) >= 2 * min(n_inside, 5)
        np.testing.assert_allclose(found, want, atol=1e-8)


def test_search_disc_holds_every_lightly_damped_root_below_the_bound():
    """Any lambda with |Re lambda| c / 2V <= WATCHED_REDUCED_DAMPING and 0 <= Im lambda <=
    omega_max maps to z = exp(lambda dt) inside the disc; z = 1 (neutral) is not its centre."""
    V, c, dt, w = 40.0, 1.15, 0.0056, 60.0
    sigma, radius = _search_disc(dt, V, c, w)
    a = WATCHED_REDUCED_DAMPING * 2 * V / c
    rng = np.random.default_rng(1)
    lam = a * rng.uniform(-1, 1, 20000) + 1j * w * rng.uniform(0, 1, 20000)
    assert np.all(np.abs(np.exp(lam * dt) - sigma) <= radius)
    assert sigma != 1.0 and abs(1.0 - sigma) < radius


def test_roots_followed_before_the_last_model_is_built(monkeypatch):
    """The first speed's rigid roots are computed before the model of the last speed is asked
    for (before: every speed's time step was read first, which built or waited for every model,
    so the tracking never overlapped the workers' builds)."""
    ac = sfw(0.1, n_elements=10, m_chordwise=2)
    model = coupled_model(ac, 6, 2.0, 0.01, 2)
    built: list[float] = []

    def build(V: float):
        built.append(V)
        return model

    speeds = np.array([30.0, 34.0, 38.0])
    scheduled = ScheduledModel(build, model)
    seen: list[int] = []
    step = free_flight._RigidSweep.step

    def spy(self, V, lam_b):
        seen.append(len(built))
        return step(self, V, lam_b)

    monkeypatch.setattr(free_flight._RigidSweep, "step", spy)
    free_flight_stability(ac, speeds, n_modes=6, model=scheduled)
    assert seen[0] < len(speeds) and set(speeds) <= set(built)  # (and step halvings')


def test_prefetched_probes_are_the_models_built_one_by_one():
    """``prefetch`` of two off-grid speeds: one built here at once, one on the worker, each
    trimmed from the nearest grid trim; the worker's trim and model are those of the same
    continuation here (same start, same code: equal to the eigensolver's accuracy)."""
    from flexwing.analysis.trimmed import model_about_trim, trimmed_model
    from flexwing.coupling.trim import trim_sweep
    from flexwing.linear.beam import linear_beam
    from flexwing.structure.assembly import reference_state

    ac = sfw(0.1, n_elements=10, m_chordwise=2)
    sched = trimmed_model(ac, [30.0, 36.0], 1.225, 6, 2.0, controls=(), workers=2)
    sched.at(36.0)  # the worker's grid model, taken
    sched.prefetch([33.0, 34.0])
    assert 33.0 in sched._cache and 34.0 in sched.coming.run_of
    got = sched.at(34.0)
    tr = trim_sweep(ac, [34.0], 1.225, start=sched.references[36.0])[0]
    assert sched.references[34.0].alpha_deg == pytest.approx(tr.alpha_deg, abs=1e-12)
    basis = linear_beam(ac.structure, reference_state(ac.structure), 6)
    here = model_about_trim(ac, tr, basis, 2.0, 0.01, 2, 0, ())
    z = np.exp(complex(-1.0, 20.0) * here.dt(34.0))
    T_here = here.dynamic_matrix(z, 34.0, 1.225)
    # the worker's modal basis is its own eigensolve, in a process whose BLAS may run another
    # thread count: alone the two agree to round-off, in the full clean-clone suite they
    # differed by 5.6e-7 of the largest entry (likely a near-degenerate mode pair's round-off),
    # so compare to 1e-5 of it
    np.testing.assert_allclose(
        got.dynamic_matrix(z, 34.0, 1.225), T_here, rtol=0, atol=1e-5 * np.abs(T_here).max()
    )


def test_nearest_eigenvalues_with_an_eigenvalue_at_the_shift():
    """A - sigma I singular (an eigenvalue exactly at sigma): the dense eigenvalues in the disc,
    not an error or a NaN."""
    z = np.concatenate([[1.0, 1.05, 0.97], np.linspace(-0.5, 0.5, 297)])
    A = np.diag(z)
    found = np.sort(_nearest_eigenvalues(A, 1.0, 0.1).real)
    np.testing.assert_allclose(found, [0.97, 1.0, 1.05], atol=1e-12)
