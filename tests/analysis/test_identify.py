"""analysis.identify: the matrix pencil recovers the poles and amplitudes of a synthetic record."""

import numpy as np
import pytest

from flexwing.analysis.identify import matrix_pencil


def test_matrix_pencil_recovers_two_damped_modes():
    dt = 0.01
    lam = np.array([-0.5 + 2j * np.pi * 3.0, 1.2 + 2j * np.pi * 7.5])
    lam = np.concatenate([lam, lam.conj()])
    a = np.array([1.0 + 0.5j, 0.3 - 0.2j])
    a = np.concatenate([a, a.conj()])
    t = dt * np.arange(200)
    y = (a[None, :] * np.exp(np.outer(t, lam))).sum(axis=1).real
    poles, amps = matrix_pencil(y, dt, 4, amplitudes=True)
    for target, amp in zip(lam, a, strict=True):
        i = np.argmin(np.abs(poles - target))
        assert poles[i] == pytest.approx(target, abs=1e-8)
        assert amps[i] == pytest.approx(amp, abs=1e-8)


def test_matrix_pencil_refuses_a_short_record():
    with pytest.raises(ValueError, match="at least"):
        matrix_pencil(np.ones(5), 0.1, 4)


def test_dominant_oscillation_is_the_largest_oscillatory_term():
    """A decaying 3.8 Hz oscillation over a larger slow decay, a small 18 Hz term and an
    offset: the dominant oscillation above 0.5 Hz is the 3.8 Hz pole (exact signal: the
    pencil recovers it to round-off), not the slow term of larger amplitude."""
    from flexwing.analysis.identify import dominant_oscillation

    t = np.arange(2000) * 0.005
    lam = complex(-0.46, 2 * np.pi * 3.8)
    y = 0.03 * np.exp(lam.real * t) * np.cos(lam.imag * t) + 0.1 * np.exp(-1.4 * t)
    y += 0.001 * np.exp(-1.1 * t) * np.cos(2 * np.pi * 18.2 * t) + 0.5
    pole, amp, poles, _ = dominant_oscillation(t, y, 0.0, 8, 0.5)
    assert pole == pytest.approx(lam, rel=1e-6)
    assert amp == pytest.approx(0.015, rel=1e-3)  # a cosine: two conjugate terms of a/2
