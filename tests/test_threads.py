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


def test_small_kernel_calls_run_on_one_thread():
    before = numba.get_num_threads()
    with threads.numba_threads_for(threads.SERIAL_BELOW - 1):
        assert numba.get_num_threads() == 1
    with threads.numba_threads_for(threads.SERIAL_BELOW):
        assert numba.get_num_threads() == before
    assert numba.get_num_threads() == before
