"""The runs' dense solves under the thread policy: a trim, a free flight's start and march, and
a clamped run from its static equilibrium factorise on one BLAS thread, whatever OpenBLAS runs
outside (two threads on this machine's two cores with the thread variables unset)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from flexwing import threads
from flexwing.cases import ricketts_doggett
from flexwing.coupling.body_frame_dynamic import simulate_free_flight_aeroelastic
from flexwing.coupling.dynamic import simulate_aeroelastic
from flexwing.coupling.trim import trim

SPEED, RHO = 30.0, 1.225


@pytest.fixture
def blas_calls(monkeypatch):
    """Every OpenBLAS at two threads (restored after); the BLAS threads at each dense
    factorisation or solve of scipy.linalg (the steady VLM's one-shot LU, the bordered tangents'
    lu_factor), as the largest over the libraries, one entry a call."""
    libs = threads._openblas()
    old = [int(get()) for _, get in libs]
    for set_threads, _ in libs:
        set_threads(2)
    if not libs or any(int(get()) < 2 for _, get in libs):
        pytest.skip("no OpenBLAS that runs two threads here")
    seen: list[int] = []
    for name in ("solve", "lu_factor"):
        plain = getattr(scipy.linalg, name)

        def recorded(*a, _plain=plain, **k):
            seen.append(max(int(get()) for _, get in libs))
            return _plain(*a, **k)

        monkeypatch.setattr(scipy.linalg, name, recorded)
    yield seen
    for (set_threads, _), k in zip(libs, old, strict=True):
        set_threads(k)


def test_trim_and_free_flight_solve_on_one_blas_thread(aircraft, blas_calls):
    tr = trim(aircraft, SPEED, RHO)
    assert blas_calls and set(blas_calls) == {1}, "trim"
    blas_calls.clear()
    r = simulate_free_flight_aeroelastic(aircraft, 1e-9, trim_result=tr)
    assert blas_calls and set(blas_calls) == {1}, "free flight"
    assert np.all(np.isfinite(r.beta))


def test_clamped_run_from_its_static_equilibrium_solves_on_one_blas_thread(blas_calls):
    ac = ricketts_doggett(0.0, n_elements=8, m_chordwise=4, n_span_per_element=1)
    simulate_aeroelastic(ac, 20.0, 1e-9, alpha_deg=3.0, initial="static", progress=False)
    assert blas_calls and set(blas_calls) == {1}
