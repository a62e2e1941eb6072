"""Where two numba threads pay: the calibration of flexwing.threads.SERIAL_BELOW.

    python benchmarks/bench_threads.py [--repeat 7] [--gap-ms 2]

The fastest kernel per evaluation the coupled steps call (``grid_induced_velocity``: the R&D
clamped case's 8 x 32 lattice and its 80-row wake, 5784 plain segments) at a ladder of point
counts, on one thread and on two, interleaved, the best of ``--repeat`` wall times; after each
call the main thread works ``--gap-ms`` alone (as a coupled step does between kernel calls), so
a pool that spins after a parallel region shows it in the CPU column. Prints the smallest cost
from which two threads cut the wall time by at least a quarter at every larger cost (PAYS):
SERIAL_BELOW is that cost measured on two idle cores (a slower kernel per evaluation pays
sooner, so the fastest one sets it). Run it idle, with the thread variables unset; the load is
printed. Asserts nothing.
"""

from __future__ import annotations

import argparse
import os
import time

import numba
import numpy as np
from bench_dynamic_aeroelastic import thread_config

from flexwing import threads
from flexwing.aero import rectangular_wing
from flexwing.aero.biot_savart import grid_induced_velocity, ring_grids

PAYS = 0.75  # two threads' wall time at most this of one thread's: they pay for the second core
POINTS = (8, 16, 32, 64, 128, 256, 512, 1024, 2048, 4096)


def lattice(m: int = 8, n: int = 32, wake_rows: int = 80):
    """Ring grids of a mirrored m x n wing and its wake_rows x n wake, their strengths, points."""
    rng = np.random.default_rng(2)
    grid = rectangular_wing(8.0, 1.0, m, n)
    zw = grid.zeta_A[-1][None] + (np.arange(wake_rows + 1) / m)[:, None, None] * [1.0, 0, 0]
    zw[1:, :, 2] += 0.01 * rng.normal(size=zw[1:, :, 2].shape)
    grids = ring_grids([grid.zeta_A, zw], [grid.mirror] * 2, 1e-6)
    gamma = [rng.normal(size=(m, n)), rng.normal(size=(wake_rows, n))]
    points = rng.normal(size=(max(POINTS), 3)) * [1.0, 4.0, 0.2]
    return grids, gamma, points


def serial_work(seconds: float) -> None:
    """The main thread alone for ``seconds`` of its CPU time."""
    end = time.thread_time() + seconds
    while time.thread_time() < end:
        pass


def ladder(repeat: int, gap_s: float) -> list[tuple[int, float, float, float, float]]:
    """(cost, wall 1 thread, wall 2 threads, CPU 1, CPU 2) per point count, best of repeat."""
    grids, gamma, points = lattice()
    grid_induced_velocity(points[:8], grids, gamma)  # compile / load the cache
    pool = numba.get_num_threads()
    rows = []
    for n_points in POINTS:
        best = {1: [np.inf, np.inf], 2: [np.inf, np.inf]}
        for _ in range(repeat):
            for k in best:
                numba.set_num_threads(k)
                c0, t0 = time.process_time(), time.perf_counter()
                grid_induced_velocity(points[:n_points], grids, gamma)
                wall = time.perf_counter() - t0
                serial_work(gap_s)
                cpu = time.process_time() - c0 - gap_s  # the call's and the pool's after it
                best[k] = [min(best[k][0], wall), min(best[k][1], cpu)]
        numba.set_num_threads(pool)
        rows.append((n_points * grids.n_plain, best[1][0], best[2][0], best[1][1], best[2][1]))
    return rows


def pays_from(rows) -> float:
    """The smallest cost from which every larger one runs two threads within PAYS of one."""
    cost = np.inf
    for c, w1, w2, _, _ in reversed(rows):
        if w2 > PAYS * w1:
            break
        cost = c
    return cost


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--gap-ms", type=float, default=2.0)
    args = ap.parse_args()
    if numba.get_num_threads() < 2:
        raise SystemExit("numba runs one thread: unset NUMBA_NUM_THREADS / OMP_NUM_THREADS")
    serial_below = threads.SERIAL_BELOW
    threads.SERIAL_BELOW = 0  # every call on the threads set here, whatever its cost or the load
    threads.idle_cores = threads.cores
    rows = ladder(args.repeat, args.gap_ms / 1e3)
    print(f"load {os.getloadavg()[0]:.2f}; numba layer {numba.threading_layer()}, "
          f"{thread_config()}; serial work {args.gap_ms} ms after each call; best of "
          f"{args.repeat}")  # fmt: skip
    print(f"{'cost':>10} {'1 thread ms':>12} {'2 threads ms':>13} {'2/1':>5} {'CPU 1':>7} "
          f"{'CPU 2 (+ pool after)':>21}")  # fmt: skip
    for c, w1, w2, c1, c2 in rows:
        print(f"{c:10.3g} {1e3 * w1:12.3f} {1e3 * w2:13.3f} {w2 / w1:5.2f} {1e3 * c1:7.3f} "
              f"{1e3 * c2:21.3f}")  # fmt: skip
    print(f"two threads within {PAYS} of one from cost {pays_from(rows):.3g} on (SERIAL_BELOW "
          f"{serial_below:.3g} in flexwing.threads); load {os.getloadavg()[0]:.2f}")  # fmt: skip


if __name__ == "__main__":
    main()
