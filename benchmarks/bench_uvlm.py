"""UVLM speed and memory: kernel throughput, influence-matrix build and solve, unsteady steps.

Run: ``python benchmarks/bench_uvlm.py [--quick]``. Prints figures and their ratios to the
issue-3 targets; asserts nothing.
"""

from __future__ import annotations

import argparse
import os
import resource
import time
import tracemalloc

import numba
import numpy as np
import scipy.linalg

from flexwing.aero import rectangular_wing
from flexwing.aero.biot_savart import induced_velocity, normalwash_influence
from flexwing.aero.gust import free_stream
from flexwing.aero.system import bound_aic, build_system
from flexwing.aero.unsteady import UVLM, UVLMOptions

KERNEL_TARGET = 5e8  # segment-point evaluations per second on 2 cores


def best_of(fn, repeat=3):
    """Best wall time of ``repeat`` calls, and the process CPU time of that call."""
    best = (np.inf, np.inf)
    for _ in range(repeat):
        c0, t0 = time.process_time(), time.perf_counter()
        fn()
        t, c = time.perf_counter() - t0, time.process_time() - c0
        best = min(best, (t, c))
    return best


def kernel_throughput(n_points=4000, n_segments=40000):
    rng = np.random.default_rng(0)
    p = rng.normal(size=(n_points, 3))
    a, b = rng.normal(size=(n_segments, 3)), rng.normal(size=(n_segments, 3))
    g = rng.normal(size=n_segments)
    n = rng.normal(size=(n_points, 3))
    ring = rng.integers(0, 1000, size=(n_segments, 2))
    sign = np.ones((n_segments, 2))
    induced_velocity(p[:10], a[:10], b[:10], g[:10], 1e-6)  # compile / load cache
    normalwash_influence(p[:10], n[:10], a[:10], b[:10], ring[:10], sign[:10], 1000, 1e-6)
    evals = n_points * n_segments
    t_iv = best_of(lambda: induced_velocity(p, a, b, g, 1e-6))
    t_nw = best_of(lambda: normalwash_influence(p, n, a, b, ring, sign, 1000, 1e-6))
    threads = numba.get_num_threads()
    print(f"kernel: {n_points} points x {n_segments} segments, {threads} threads")
    for name, (t, c) in (("induced_velocity", t_iv), ("normalwash_influence", t_nw)):
        rate = evals / t
        cpu_rate = threads * evals / c  # as if the threads had the cores to themselves
        print(f"  {name:22s} {t * 1e3:8.1f} ms  {rate:.3g} evals/s (wall), ratio to target "
              f"{rate / KERNEL_TARGET:.2f}; {cpu_rate:.3g} per {threads} CPU-s")  # fmt: skip


def matrix_scaling(sizes):
    print("influence matrix build + LU factorisation + solve (bound rings, AR = 8):")
    rows = []
    bound_aic(build_system([rectangular_wing(8.0, 1.0, 8, 64)]), 1e-6)  # start the thread pool
    for n_panels in sizes:
        m = 8 if n_panels <= 1024 else 16
        n = n_panels // m
        grid = rectangular_wing(8.0, 1.0, m, n)
        system = build_system([grid])
        t0 = time.perf_counter()
        A = bound_aic(system, 1e-6)
        t1 = time.perf_counter()
        lu = scipy.linalg.lu_factor(A, overwrite_a=True)
        t2 = time.perf_counter()
        scipy.linalg.lu_solve(lu, np.ones(system.n_rings))
        t3 = time.perf_counter()
        rows.append((n_panels, t1 - t0, t2 - t1, t3 - t2))
        print(f"  {n_panels:6d} panels ({m} x {n}): build {t1 - t0:8.3f} s, "
              f"LU {t2 - t1:8.3f} s, solve {1e3 * (t3 - t2):7.2f} ms")  # fmt: skip
        del A, lu
    r = np.array(rows)
    if len(r) >= 3:
        big = r[:, 0] >= 1024
        sel = big if big.sum() >= 2 else slice(None)
        for k, name in ((1, "build"), (2, "LU")):
            slope = np.polyfit(np.log(r[sel, 0]), np.log(r[sel, k]), 1)[0]
            print(f"  growth exponent ({name}, >= 1024 panels): {slope:.2f}")


def unsteady_steps(shapes, n_steps=5):
    print("time per unsteady step, 10-chord wake (dt = c / (M V)), AR = 8 wing at 4 deg:")
    for m, n in shapes:
        grid = rectangular_wing(8.0, 1.0, m, n)
        for free in (False, True):
            opts = UVLMOptions(wake_length_chords=10.0, free_wake=free, core_radius=0.01)
            uv = UVLM(grid, free_stream(10.0, np.radians(4.0)), options=opts)
            st = uv.initial_state("steady")
            st, _ = uv.step(st)  # factorise the bound matrix, warm the kernels
            t0 = time.perf_counter()
            for _ in range(n_steps):
                st, _ = uv.step(st)
            t = (time.perf_counter() - t0) / n_steps
            kind = "free" if free else "prescribed"
            print(f"  {m:3d} x {n:3d} bound, {uv.n_wake[0]:4d} x {n} wake, {kind:10s}: "
                  f"{1e3 * t:9.1f} ms/step")  # fmt: skip


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="smaller sizes")
    args = ap.parse_args()
    print(f"cores: {os.cpu_count()}, numba threads: {numba.get_num_threads()}, "
          f"load average {os.getloadavg()[0]:.2f} (figures are only fair near 0)")  # fmt: skip
    tracemalloc.start()
    kernel_throughput(2000 if args.quick else 4000, 20000 if args.quick else 40000)
    sizes = [256, 512, 1024, 2048] if args.quick else [256, 512, 1024, 2048, 4096, 8192]
    matrix_scaling(sizes)
    unsteady_steps([(8, 32)] if args.quick else [(8, 32), (16, 64)])
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak memory: {peak / 2**20:.0f} MiB traced (numpy), {rss:.0f} MiB max RSS")


if __name__ == "__main__":
    main()
