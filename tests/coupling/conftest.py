"""Shared free-flight fixtures: the small SFW (10 elements per wing, 3 chordwise panels) and its
trim at 30 m/s, sea level (computed once per test session)."""

import pytest

from flexwing.analysis.stability import blas_threads
from flexwing.cases import sfw
from flexwing.coupling.trim import trim

SPEED, RHO = 30.0, 1.225


@pytest.fixture(scope="session")
def aircraft():
    return sfw(0.1, n_elements=10, m_chordwise=3)


@pytest.fixture(scope="session")
def trimmed(aircraft):
    with blas_threads(1):
        return trim(aircraft, SPEED, RHO)
