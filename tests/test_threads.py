"""The one thread policy (flexwing/threads.py): BLAS and numba threads set together."""

from __future__ import annotations

import numba

from flexwing import threads


def test_blas_threads_leaves_numba_the_remaining_cores_and_restores():
    before = numba.get_num_threads()
    for n in (1, 2, 64):
        with threads.blas_threads(n):
            inside = numba.get_num_threads()
            blas = max(1, min(n, threads.cores()))
            # their product never exceeds the cores (nor numba's own pool)
            assert inside * blas <= max(threads.cores(), 1)
            assert inside == max(1, min(numba.config.NUMBA_NUM_THREADS, threads.cores() // blas))
        assert numba.get_num_threads() == before


def test_small_kernel_calls_run_on_one_thread(monkeypatch):
    monkeypatch.setattr(threads.os, "getloadavg", lambda: (1.0, 0.0, 0.0))  # an idle machine
    before = numba.get_num_threads()
    with threads.numba_threads_for(threads.SERIAL_BELOW - 1):
        assert numba.get_num_threads() == 1
    with threads.numba_threads_for(threads.SERIAL_BELOW):
        assert numba.get_num_threads() == before
    assert numba.get_num_threads() == before


def test_large_kernel_calls_leave_busy_cores_alone(monkeypatch):
    """On a machine whose other work holds every core, a large call runs on one thread (split
    threads would wait on each other a scheduler slice at a time); idle, on the pool."""
    before = numba.get_num_threads()
    monkeypatch.setattr(threads.os, "getloadavg", lambda: (1.0 + threads.cores(), 0.0, 0.0))
    with threads.numba_threads_for(10 * threads.SERIAL_BELOW):
        assert numba.get_num_threads() == 1
    monkeypatch.setattr(threads.os, "getloadavg", lambda: (1.0, 0.0, 0.0))
    with threads.numba_threads_for(10 * threads.SERIAL_BELOW):
        assert numba.get_num_threads() == min(before, threads.cores())
    assert numba.get_num_threads() == before
