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
    velocity_influence,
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
            velocity_influence(pts, seg.a, seg.b, seg.ring, seg.sign, n_cols, 1e-6),
        )

    serial = _run(all_kernels, 1, 10**9, monkeypatch)  # one thread, one block: the serial path
    for n_threads in sorted({1, min(2, POOL), min(3, POOL)}):
        got_all = _run(all_kernels, n_threads, block, monkeypatch)
        for ref, got in zip(serial, got_all, strict=True):
            assert np.array_equal(ref, got)
            assert np.isfinite(got).all()


def _row_pages(address, first, end, row_bytes, page):
    """The pages rows [first, end) of a matrix at address cover."""
    lo = (address + first * row_bytes) // page
    hi = (address + end * row_bytes - 1) // page
    return set(range(lo, hi + 1)) if end > first else set()


@pytest.mark.parametrize("address", [0, 8, 4096, 2**21 - 16, 2**21 + 8176, 123_456_792])
@pytest.mark.parametrize("n_rows", [0, 1, 25, 26, 1001])
@pytest.mark.parametrize("row_bytes", [8, 784, 81_920, 2**21, 3 * 2**20 + 8])  # ragged rows
@pytest.mark.parametrize("rows", [1, 12, 40])
def test_page_blocks_hold_whole_huge_pages(address, n_rows, row_bytes, rows):
    edges = parallel.page_edges(address, n_rows, row_bytes, rows)
    page = parallel.HUGE_PAGE
    assert edges[0] == 0 and edges[-1] == n_rows and (np.diff(edges) > 0).all() | (n_rows == 0)
    seen = set()
    for k, (first, end) in enumerate(zip(edges[:-1], edges[1:], strict=True)):
        if k > 0:  # a block starts at the first row at or after a huge-page boundary
            assert (address + first * row_bytes) % page < row_bytes or row_bytes >= page
            assert (address + first * row_bytes) // page > (
                address + (first - 1) * row_bytes
            ) // page
        if 0 < k < len(edges) - 2:
            assert end - first >= rows  # a middle block: at least rows rows
        pages = _row_pages(address, first, end - 1, row_bytes, page)  # its last row aside
        assert not pages & seen  # no page written by two blocks but by a row across a boundary
        seen |= pages
        last = _row_pages(address, end - 1, end, row_bytes, page)
        assert max(last) <= (address + end * row_bytes) // page  # into the next block's page


def test_output_claims_pages_only_with_8_blocks_a_thread(monkeypatch):
    out = np.empty((1024, 10240))  # the wake matrix of bench_kernels.py: 40 huge pages
    slots, edges, counter = parallel.output_claims(out, 41_408, fresh=True)
    assert np.array_equal(edges, parallel.page_edges(out.ctypes.data, 1024, 81_920, 6))
    assert counter[0] == 0
    rows = parallel.rows_per_block(1024, 41_408, slots)
    reused = parallel.output_claims(out, 41_408, fresh=False)[1]  # a caller's buffer
    assert np.array_equal(reused, parallel.block_edges(1024, rows))
    small = np.empty((64, 10240))  # 2.5 pages: rows_per_block's blocks
    rows = parallel.rows_per_block(64, 41_408, slots)
    got = parallel.output_claims(small, 41_408, fresh=True)[1]
    assert np.array_equal(got, parallel.block_edges(64, rows))


def _no_fallback(*args):
    raise AssertionError("rows_per_block's blocks where page blocks were due")


@pytest.mark.parametrize("page", [1000, 2048, 3000])  # pages of a few ragged rows (784 bytes)
@pytest.mark.parametrize("block", [1, 3])
def test_normalwash_in_page_blocks_equals_one_thread(page, block, rng, monkeypatch):
    wing, zw = _lattice(rng)
    grids = ring_grids([wing.zeta_A, zw], [True, True], 1e-6)
    pts, nrm = rng.normal(size=(200, 3)), rng.normal(size=(200, 3))

    def fresh():
        return grid_normalwash_influence(pts, nrm, grids, 35 + 63)

    serial = _run(fresh, 1, 10**9, monkeypatch)
    with monkeypatch.context() as mp:
        mp.setattr(parallel, "HUGE_PAGE", page)  # 38-157 page blocks: at least 8 a thread
        mp.setattr(parallel, "block_edges", _no_fallback)
        for n_threads in sorted({1, min(2, POOL), min(3, POOL)}):
            assert np.array_equal(serial, _run(fresh, n_threads, block, monkeypatch))
