"""Load-balanced grid kernels: the claim counter, and results bit for bit those of one thread
whatever the block, the threads and the number of points."""

import numba
import numpy as np
import pytest
from numba import njit, prange

from flexwing import threads
from flexwing.aero import parallel
from flexwing.aero.biot_savart import (
    grid_induced_velocity,
    grid_normalwash_influence,
    induced_velocity,
    normalwash_influence,
    ring_grids,
)
from flexwing.aero.lattice import Segments, rectangular_wing, ring_segments, with_images
from flexwing.aero.parallel import claim, fetch_add, new_counter

POOL = numba.config.NUMBA_NUM_THREADS


@njit
def _add_twice(counter, value):
    return fetch_add(counter, value), fetch_add(counter, value), counter[0]


@njit(parallel=True)
def _count_claims(n_rows, block, slots, counter):
    """How often each row is claimed."""
    hits = np.zeros(n_rows, np.int64)
    for _ in prange(slots):
        first, end = claim(counter, block, n_rows)
        while first < n_rows:
            for i in range(first, end):
                hits[i] += 1
            first, end = claim(counter, block, n_rows)
    return hits


@njit(parallel=True)
def _add_ones(slots, n, counter):
    for _slot in prange(slots):
        for _k in range(n):
            fetch_add(counter, 1)
    return counter[0]


def test_fetch_add_returns_the_old_value():
    counter = new_counter()
    assert _add_twice(counter, 5) == (0, 5, 10)
    assert counter[1:].sum() == 0  # the rest of its line untouched


def test_fetch_add_is_atomic_across_threads():
    slots = max(2, min(POOL, 4))
    assert _add_ones(slots, 100_000, new_counter()) == slots * 100_000


@pytest.mark.parametrize("n_rows", [0, 1, 3, 7, 64, 1001])
@pytest.mark.parametrize("block", [1, 5, 64, 2000])
def test_every_row_is_claimed_once(n_rows, block):
    slots = max(2, min(POOL, 3))  # more slots than a 1-row run has rows
    assert (_count_claims(n_rows, block, slots, new_counter()) == 1).all()


def test_rows_per_block_by_cost_within_a_share():
    assert parallel.rows_per_block(1024, 20_000, 2) == 12  # 250k evaluations a block
    assert parallel.rows_per_block(1024, 100, 2) == 64  # an eighth of a thread's share
    assert parallel.rows_per_block(3, 20_000, 2) == 1  # fewer rows than 8 a thread
    assert parallel.rows_per_block(10, 1e9, 2) == 1


def _lattice(rng, m=5, n=7, wake_rows=9, mirror=True):
    wing = rectangular_wing(4.0, 1.0, m, n, mirror=mirror)
    zw = wing.zeta_A[-1][None] + (np.arange(wake_rows + 1) / m)[:, None, None] * [1.0, 0, 0]
    zw[1:, :, 2] += 0.02 * rng.normal(size=zw[1:, :, 2].shape)
    return wing, zw


def _run(fn, n_threads, block, monkeypatch):
    """fn() on n_threads numba threads, every call threaded (no serial cut-off, every core
    taken as idle), with claims of ``block`` points."""
    with monkeypatch.context() as mp:
        mp.setattr(threads, "SERIAL_BELOW", 0)
        mp.setattr(threads, "idle_cores", threads.cores)
        mp.setattr(parallel, "rows_per_block", lambda *args: block)
        pool = numba.get_num_threads()
        numba.set_num_threads(n_threads)
        try:
            return fn()
        finally:
            numba.set_num_threads(pool)


@pytest.mark.parametrize("n_points", [1, 3, 37, 64])  # fewer points than threads, ragged
@pytest.mark.parametrize("block", [1, 4, 10, 100])  # a block over all the points
def test_balanced_kernels_equal_one_thread_bit_for_bit(n_points, block, rng, monkeypatch):
    wing, zw = _lattice(rng)
    zetas, mirrors = [wing.zeta_A, zw], [True, True]
    grids = ring_grids(zetas, mirrors, 1e-6)
    gam = [rng.normal(size=(5, 7)), rng.normal(size=(9, 7))]
    pts = np.concatenate([wing.zeta_A[1:, 1:].reshape(-1, 3), zw[2:, 2:].reshape(-1, 3)])
    pts = pts[rng.permutation(len(pts))[:n_points]] + 0.01 * rng.normal(size=(n_points, 3))
    nrm = rng.normal(size=(n_points, 3))
    n_cols = 35 + 63

    seg = Segments.concat([with_images(ring_segments(wing.zeta_A), True),
                           with_images(ring_segments(zw, offset=35), True)])  # fmt: skip
    g = rng.normal(size=len(seg.a))

    def all_kernels():
        out = np.full((n_points, n_cols), np.nan)
        return (
            grid_induced_velocity(pts, grids, gam),
            grid_normalwash_influence(pts, nrm, grids, n_cols),
            grid_normalwash_influence(pts, nrm, grids, n_cols, out=out),
            induced_velocity(pts, seg.a, seg.b, g, 1e-6),
            normalwash_influence(pts, nrm, seg.a, seg.b, seg.ring, seg.sign, n_cols, 1e-6),
        )

    serial = _run(all_kernels, 1, 10**9, monkeypatch)  # one thread, one block: the serial path
    for n_threads in sorted({1, min(2, POOL), min(3, POOL)}):
        got_all = _run(all_kernels, n_threads, block, monkeypatch)
        for ref, got in zip(serial, got_all, strict=True):
            assert np.array_equal(ref, got)
            assert np.isfinite(got).all()
