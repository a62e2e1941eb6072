"""Balanced truncation of the coupled linear model: the reduced model's frequency response stays
within the a-priori bound 2 sum(discarded Hankel values), and its lightly damped roots stay put.

Reference: the full-order model (Ricketts & Doggett 0 deg wing, coarse, 30 m/s, below flutter).
Measured: 200 states -> 12 for a bound of 1e-4 of the largest Hankel value; frequency-response
error 1.5e-7 against the bound 5.3e-7; the structural roots kept to < 1e-3."""

from __future__ import annotations

import numpy as np
import pytest

from flexwing.cases import ricketts_doggett
from flexwing.control.loops import frequency_responses
from flexwing.errors import CaseError
from flexwing.linear.assemble import coupled_model
from flexwing.linear.reduction import balanced_truncation
from flexwing.linear.statespace import DiscreteStateSpace, continuous_eigenvalues


@pytest.fixture(scope="module")
def full():
    ac = ricketts_doggett(0.0, n_elements=8, m_chordwise=4)
    ss = coupled_model(ac, n_modes=4, wake_chords=3.0).state_space(30.0, 1.0)
    # one gust input (uniform vertical gust), outputs the modal coordinates
    n = 4
    B = ss.B[:, 2::3].sum(axis=1, keepdims=True)
    return DiscreteStateSpace(
        ss.A, B, ss.C[:n], np.zeros((n, 1)), ss.dt, ss.state_names, ["gust_w"], ss.output_names[:n]
    )


def test_error_within_the_bound_and_roots_kept(full):
    red = balanced_truncation(full, tol=1e-4)
    assert red.model.n_states < full.n_states / 3
    w = 2 * np.pi * np.linspace(1.0, 60.0, 40)

    def frequency_response(ss):
        return frequency_responses(ss.A, ss.B, ss.C, np.exp(1j * w * ss.dt)) + ss.D[:, :, None]

    err = np.abs(frequency_response(full) - frequency_response(red.model)).max()
    assert err <= red.error_bound * (1 + 1e-6)
    lam_f = continuous_eigenvalues(np.linalg.eigvals(full.A), full.dt)
    lam_r = continuous_eigenvalues(np.linalg.eigvals(red.model.A), full.dt)
    low = lam_f[(lam_f.imag > 2 * np.pi * 5) & (lam_f.real > -20)]  # the structural roots
    for lam in low:
        assert np.min(np.abs(lam_r - lam)) / abs(lam) < 1e-3


def test_unstable_model_is_refused(full):
    bad = DiscreteStateSpace(
        1.01 * np.eye(2), np.ones((2, 1)), np.ones((1, 2)), np.zeros((1, 1)), 1.0
    )
    with pytest.raises(CaseError, match="stable"):
        balanced_truncation(bad, order=1)
