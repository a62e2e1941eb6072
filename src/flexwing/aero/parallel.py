"""Load-balanced compiled loops: threads claim blocks of rows from a shared counter.

A ``prange`` splits its rows into one equal share a thread (numba's static schedule under the
OpenMP layer), so a thread whose core another process holds keeps the others waiting at the
end. Here each thread instead claims the next block of rows with an atomic add on a shared
counter (``claim``) until none is left: a thread on a busy core takes fewer blocks, and the
row's arithmetic is the same as a plain loop's (same results, bit for bit). Blocks hold about
BLOCK_COST evaluations: a claim costs ~20 ns, a block ~0.1 ms, and the last block is the
most a thread can wait for another.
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
