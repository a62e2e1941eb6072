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
