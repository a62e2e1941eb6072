"""Load-balanced compiled loops: threads claim blocks of rows from a shared counter.

A ``prange`` splits its rows into one equal share a thread (numba's static schedule under the
OpenMP layer), so a thread whose core another process holds keeps the others waiting at the
end. Here each thread instead claims the next block of rows with an atomic add on a shared
counter (``claim``) until none is left: a thread on a busy core takes fewer blocks, and the
row's arithmetic is the same as a plain loop's (same results, bit for bit). Blocks hold about
BLOCK_COST evaluations: a claim costs ~20 ns, a block ~0.1 ms, and the last block is the
most a thread can wait for another.

A fresh output (numpy's large arrays are advised huge pages) is faulted in 2 MiB at a time by
the thread that first writes a page: two threads writing into one page at once both clear a
page and one is thrown away. Its rows are claimed in blocks of whole huge pages instead
(``page_edges``), so a page is written by one block, the row across its boundary aside.
"""

from __future__ import annotations

import numba
import numpy as np
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic
from numpy.typing import NDArray

BLOCK_COST = 250_000  # evaluations a claimed block holds (~0.1 ms on a core)
LINE = 8  # float64 values a 64-byte cache line holds
HUGE_PAGE = 2 << 20  # bytes of a transparent huge page (x86-64)


def rows_per_block(n_rows: int, cost_per_row: float, n_threads: int) -> int:
    """Rows a claim takes: about BLOCK_COST evaluations, at least one, and at most an eighth
    of a thread's share (so a thread slowed by another process hands most of its share on)."""
    by_cost = int(BLOCK_COST // max(float(cost_per_row), 1.0))
    share = n_rows // (8 * max(int(n_threads), 1))
    return max(1, min(by_cost, share) if share >= 1 else 1)


def claims(n_rows: int, cost_per_row: float) -> tuple[int, int, NDArray[np.int64]]:
    """(slots: the threads numba runs now, rows a claim takes, a fresh counter): the last
    arguments of a kernel whose rows are claimed (``rows_per_block``)."""
    slots = numba.get_num_threads()
    return slots, rows_per_block(n_rows, cost_per_row, slots), new_counter()


def block_edges(n_rows: int, rows: int) -> NDArray[np.int64]:
    """First row of each block of ``rows`` rows, then n_rows."""
    return np.append(np.arange(0, n_rows, max(int(rows), 1), dtype=np.int64), n_rows)


def page_edges(address: int, n_rows: int, row_bytes: int, rows: int) -> NDArray[np.int64]:
    """First row of each block of a C-contiguous matrix at ``address``, then n_rows: a block
    starts at the first row after a huge-page boundary and holds whole pages, at least ``rows``
    rows' worth; the first block holds the rows before the first boundary."""
    pages = max(1, -(-int(rows) * int(row_bytes) // HUGE_PAGE))  # pages a block, rounded up
    first_boundary = -int(address) % HUGE_PAGE  # bytes from the matrix's start
    step = pages * HUGE_PAGE
    bounds = np.arange(first_boundary, max(n_rows * row_bytes, 1), step, dtype=np.int64)
    starts = -(-bounds // row_bytes)  # first row starting at or after each boundary
    return np.unique(np.concatenate([[0], starts[starts < n_rows], [n_rows]])).astype(np.int64)


def output_claims(
    out: NDArray, cost_per_row: float, fresh: bool
) -> tuple[int, NDArray[np.int64], NDArray[np.int64]]:
    """(slots, the first row of each block then the row count, a fresh counter): the last
    arguments of a kernel filling the rows of ``out`` in claimed blocks (``claim_block``).
    ``rows_per_block`` rows a block; if ``out`` is ``fresh`` (its pages not yet faulted in),
    whole huge pages of it (``page_edges``) when that leaves at least 8 blocks a thread (as
    ``rows_per_block``'s share)."""
    slots = numba.get_num_threads()
    n_rows = out.shape[0]
    rows = rows_per_block(n_rows, cost_per_row, slots)
    if fresh and out.nbytes >= (8 * slots - 2) * HUGE_PAGE:  # smaller: never 8 blocks a thread
        row_bytes = out.strides[0] if out.ndim > 1 else out.itemsize
        edges = page_edges(out.ctypes.data, n_rows, row_bytes, rows)
        if len(edges) - 1 >= 8 * slots:
            return slots, edges, new_counter()
    return slots, block_edges(n_rows, rows), new_counter()


def new_counter() -> NDArray[np.int64]:
    """A zeroed claim counter (element 0), a cache line of its own."""
    return np.zeros(LINE, np.int64)


@intrinsic
def fetch_add(typingctx, counter, value):
    """Atomically add ``value`` to counter[0] (a 1-d int64 array) and return its old value."""
    if not (isinstance(counter, types.Array) and counter.dtype == types.int64):
        return None
    sig = types.int64(counter, types.int64)

    def codegen(context, builder, signature, args):
        ary = context.make_array(signature.args[0])(context, builder, args[0])
        ptr = cgutils.get_item_pointer(
            context, builder, signature.args[0], ary, [context.get_constant(types.intp, 0)]
        )
        return builder.atomic_rmw("add", ptr, args[1], "seq_cst")

    return sig, codegen


@njit(inline="always")
def claim(counter, block, n_rows):
    """(first, end) of the next block of rows, first >= n_rows when none is left."""
    first = fetch_add(counter, block)
    return first, min(first + block, n_rows)


@njit(inline="always")
def claim_block(counter, edges):
    """(first, end) rows of the next block of ``edges`` (``output_claims``), first equal to
    the row count when none is left."""
    k = min(fetch_add(counter, 1), edges.shape[0] - 1)
    return edges[k], edges[min(k + 1, edges.shape[0] - 1)]
