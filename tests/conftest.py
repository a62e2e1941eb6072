"""Shared test fixtures."""

import os

# The lattices and beams of the tests are small: one BLAS thread is faster on 2 cores than
# OpenBLAS's thread pool (measured 75x on a 320 x 320 LU under load). Set before numpy loads.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import pytest  # noqa: E402


@pytest.fixture
def rng():
    return np.random.default_rng(20261212)
