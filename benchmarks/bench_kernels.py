"""Segment-point evaluations per second of the Biot-Savart kernels, and the steady VLM solve.

    python benchmarks/bench_kernels.py [--points 4000] [--segments 40000]

Prints, per kernel, on one thread and on two, the best of three wall times, evaluations/s,
evaluations per CPU-second and the ratio to the issue-19 target (1.5e9 evaluations/s on 2
cores); the geometric jacobian on the SFW reference-loading
sizes; the steady solve of a 2048-panel wing (target < 0.1 s warm). Asserts nothing: run with
``NUMBA_NUM_THREADS`` / ``OPENBLAS_NUM_THREADS`` set, and read the load it prints.
``--compile-only``: the kernels' compile times from an empty numba cache (a clean clone's first
run). ``--mixed-only``: the distant wake rows' velocity in float64 against float32 terms with
their proven error bound (``grid_induced_velocity_mixed``).
"""

from __future__ import annotations

import argparse
import os
import time

import numba
import numpy as np
import scipy.linalg
from numba import njit, prange

from flexwing import threads
from flexwing.aero import rectangular_wing
from flexwing.aero.biot_savart import (
    grid_induced_velocity,
    grid_induced_velocity_mixed,
    grid_normalwash_influence,
    induced_velocity,
    normalwash_influence,
    ring_grids,
    segment_factor,
    split_xyz,
    velocity_geometry_jacobian,
)
from flexwing.aero.lattice import ring_segments, with_images
from flexwing.aero.steady import solve_steady, steady_rigid, steady_wakes
from flexwing.aero.system import Wake, bound_aic, build_system, wake_aic_on_te, wake_segments

TARGET = 1.5e9  # segment-point evaluations per second on 2 cores (issue 19)


@njit(parallel=True, fastmath={"contract", "arcp", "nsz"})  # _normalwash_influence's flags
def scatter_normalwash(px, py, pz, nx, ny, nz, ax, ay, az, bx, by, bz, ring, sign, core2, out):
    """The segment-list normal wash as it was before its runs (``biot_savart._ring_runs``):
    each point's washes scattered into its row of ``out`` one entry at a time, in segment
    order; the reference the kernel must equal bit for bit."""
    for i in prange(px.shape[0]):
        out[i, :] = 0.0
        w = np.empty(ax.shape[0])
        for s in range(ax.shape[0]):
            k, cx, cy, cz = segment_factor(
                px[i], py[i], pz[i], ax[s], ay[s], az[s], bx[s], by[s], bz[s], core2
            )
            w[s] = k * (cx * nx[i] + cy * ny[i] + cz * nz[i])
        for s in range(ax.shape[0]):
            out[i, ring[s, 0]] += sign[s, 0] * w[s]
            out[i, ring[s, 1]] += sign[s, 1] * w[s]
    return out


def bits_equal(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal bit for bit (signed zeros and NaN payloads included)."""
    return a.shape == b.shape and np.array_equal(a.view(np.int64), b.view(np.int64))


def best_of(fn, repeat=3) -> float:
    """Best wall time of ``repeat`` calls (and, in CPU_S, the best process CPU time: the cost
    when the machine is shared and the wall time is not)."""
    best, cpu = np.inf, np.inf
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        best, cpu = min(best, time.perf_counter() - t0), min(cpu, time.process_time() - c0)
    CPU_S[0] = cpu
    return best


CPU_S = [np.nan]  # CPU seconds of the last best_of


def kernels(n_points: int, n_segments: int) -> None:
    rng = np.random.default_rng(0)
    p, n = rng.normal(size=(n_points, 3)), rng.normal(size=(n_points, 3))
    a, b = rng.normal(size=(n_segments, 3)), rng.normal(size=(n_segments, 3))
    g = rng.normal(size=n_segments)
    ring = rng.integers(0, 1000, size=(n_segments, 2))
    sign = np.ones((n_segments, 2))
    induced_velocity(p[:10], a[:10], b[:10], g[:10], 1e-6)  # compile / load the cache
    normalwash_influence(p[:10], n[:10], a[:10], b[:10], ring[:10], sign[:10], 1000, 1e-6)
    evals = n_points * n_segments
    for name, fn in (
        ("induced_velocity", lambda: induced_velocity(p, a, b, g, 1e-6)),
        ("normalwash_influence", lambda: normalwash_influence(p, n, a, b, ring, sign, 1000, 1e-6)),
    ):
        t = best_of(fn)
        rate = evals / t
        print(f"  {name:28s} {1e3 * t:8.1f} ms  {rate:.3g} evals/s  ratio to target "
              f"{rate / TARGET:.2f}; {evals / CPU_S[0]:.3g} per CPU-s")  # fmt: skip


def lattice_kernels(m=16, n=64, wake_rows=160) -> None:
    """Segment list against vertex-shared grids on one lattice: a mirrored m x n wing and a
    wake_rows x n wake (10 chords at 16 rows a chord), targets the collocation points, on one
    thread and on two. Evaluations counted as the segment-list kernel does (points x segments,
    images included). The wake's normal wash also into a reused ``out`` buffer (a caller that
    builds it step after step: no fresh 84 MB to fault in)."""
    rng = np.random.default_rng(2)
    grid = rectangular_wing(8.0, 1.0, m, n)
    system = build_system([grid])
    zw = grid.zeta_A[-1][None] + (np.arange(wake_rows + 1) / m)[:, None, None] * [1.0, 0, 0]
    zw[1:, :, 2] += 0.01 * rng.normal(size=zw[1:, :, 2].shape)
    wakes = [Wake(zw, rng.normal(size=(wake_rows, n)), grid.mirror)]
    gamma = rng.normal(size=system.n_rings)
    bs, (ws, wg) = system.segments_all, wake_segments(wakes)
    a, b = np.concatenate([bs.a, ws.a]), np.concatenate([bs.b, ws.b])
    g = np.concatenate([bs.strengths(gamma), wg])
    wn = with_images(ring_segments(zw), grid.mirror)
    pts, nrm, rc = system.colloc_A, system.normal_A, 1e-6
    grids = ring_grids([grid.zeta_A, zw], [grid.mirror] * 2, rc)
    wake_grid = ring_grids([zw], [grid.mirror], rc)
    gam = [gamma.reshape(m, n), wakes[0].gamma]
    nw = wakes[0].gamma.size
    buf = np.empty((len(pts), nw))
    print(f"  lattice {m} x {n}{' mirrored' if grid.mirror else ''} + wake {wake_rows} x {n}: "
          f"{len(pts)} points, "
          f"{len(a)} segments (wake {len(wn)}); target {TARGET:.2g} evaluations/s on 2 "
          "threads")  # fmt: skip
    cases = (
        ("induced_velocity (segments)", len(pts) * len(a),
         lambda: induced_velocity(pts, a, b, g, rc)),
        ("induced_velocity (grid)", len(pts) * grids.n_plain,
         lambda: grid_induced_velocity(pts, grids, gam)),
        ("normalwash wake (segments)", len(pts) * len(wn),
         lambda: normalwash_influence(pts, nrm, wn.a, wn.b, wn.ring, wn.sign, nw, rc)),
        ("normalwash wake (segments, out=)", len(pts) * len(wn),
         lambda: normalwash_influence(pts, nrm, wn.a, wn.b, wn.ring, wn.sign, nw, rc, out=buf)),
        ("normalwash wake (grid)", len(pts) * wake_grid.n_plain,
         lambda: grid_normalwash_influence(pts, nrm, wake_grid, nw)),
        ("normalwash wake (grid, out=)", len(pts) * wake_grid.n_plain,
         lambda: grid_normalwash_influence(pts, nrm, wake_grid, nw, out=buf)),
    )  # fmt: skip
    wake_args = (*split_xyz(pts), *split_xyz(nrm), *split_xyz(wn.a), *split_xyz(wn.b),
                 wn.ring.astype(np.int64), wn.sign.astype(np.float64), rc**2)  # fmt: skip
    pool = numba.get_num_threads()
    one_thread = {}  # each case's result on one thread
    for n_threads in sorted({1, min(2, pool)}):
        numba.set_num_threads(n_threads)
        used = min(n_threads, threads.idle_cores())
        print(f"  {n_threads} thread{'s' if n_threads > 1 else ''} ({used} used by the policy "
              f"at load {os.getloadavg()[0]:.2f}):")  # fmt: skip
        for name, evals, fn in cases:
            result = fn().copy()
            t = best_of(fn)
            rate = evals / t
            same = one_thread.setdefault(name, result)
            bits = "" if same is result else (", bit-identical to 1 thread"
                                              if bits_equal(result, same)
                                              else ", NOT bit-identical to 1 thread")  # fmt: skip
            print(f"    {name:30s} {1e3 * t:8.1f} ms  {rate:.3g} evals/s  {evals / CPU_S[0]:.3g} "
                  f"per CPU-s  ratio to target {rate / TARGET:.2f}{bits}")  # fmt: skip
            if name == "normalwash wake (segments)":
                fresh = lambda: scatter_normalwash(*wake_args, np.empty_like(buf))  # noqa: E731
                old, t_old = fresh(), best_of(fresh)  # a fresh output, as the kernel's
                gap = "bit-identical" if bits_equal(result, old) else (
                    f"NOT bit-identical: {np.abs(result - old).max():.1e} at most")  # fmt: skip
                print(f"    {'':30s} the scatter before its runs: {1e3 * t_old:.1f} ms "
                      f"({evals / t_old:.3g} evals/s, {evals / CPU_S[0]:.3g} per CPU-s); "
                      f"{gap}")  # fmt: skip
            if name.endswith("(segments)"):
                ref = result
            else:  # the segment list is the law as it was: the grid must equal it to round-off
                gap = np.abs(result - ref).max() / np.abs(ref).max()
                print(f"    {'':30s} against the segment list: {gap:.1e} of its largest entry")
    numba.set_num_threads(pool)


def mixed_precision(m=16, n=64, wake_rows=160, first=48) -> None:
    """The distant rows' velocity (wake rows ``first``.. of the lattice benchmark's, 3 chords
    behind the trailing edge on) at the collocation points: the float64 grid kernel against
    float32 terms (``grid_induced_velocity_mixed``, its proven bound per point), one thread."""
    rng = np.random.default_rng(2)
    grid = rectangular_wing(8.0, 1.0, m, n)
    pts = build_system([grid]).colloc_A
    zw = grid.zeta_A[-1][None] + (np.arange(wake_rows + 1) / m)[:, None, None] * [1.0, 0, 0]
    zw[1:, :, 2] += 0.01 * rng.normal(size=zw[1:, :, 2].shape)
    gam = [0.1 * rng.normal(size=(wake_rows - first, n))]
    grids = ring_grids([zw[first:]], [grid.mirror], 1e-6)
    evals = len(pts) * grids.n_plain
    pool = numba.get_num_threads()
    numba.set_num_threads(1)
    ref = grid_induced_velocity(pts, grids, gam)
    t64 = best_of(lambda: grid_induced_velocity(pts, grids, gam))
    c64 = CPU_S[0]
    v, bound = grid_induced_velocity_mixed(pts, grids, gam, np.inf)
    t32 = best_of(lambda: grid_induced_velocity_mixed(pts, grids, gam, np.inf))
    c32 = CPU_S[0]
    numba.set_num_threads(pool)
    err = np.linalg.norm(v - ref, axis=1)
    print(f"  distant rows {first}..{wake_rows} x {n} at {len(pts)} points, 1 thread: float64 "
          f"{1e3 * t64:.1f} ms ({evals / c64:.3g} per CPU-s), float32 terms {1e3 * t32:.1f} ms "
          f"({evals / c32:.3g} per CPU-s), {c64 / c32:.2f}x CPU; error {err.max():.1e} m/s, "
          f"its bound {bound.max():.1e} (float32 at {np.mean(bound > 0):.0%} of the points; "
          f"|v| {np.abs(ref).max():.2g} m/s)")  # fmt: skip


def geometry_jacobian(n_points=188, n_segments=880, n_cols=920) -> None:
    """The SFW reference-loading call (188 bound mid-points, 880 segments, 4-chord wake)."""
    rng = np.random.default_rng(1)
    p = rng.normal(size=(n_points, 3))
    X = rng.normal(size=(n_cols, 3))
    ia, ib = rng.integers(0, n_cols, n_segments), rng.integers(0, n_cols, n_segments)
    g = rng.normal(size=n_segments)
    velocity_geometry_jacobian(p[:2], X[ia][:2], X[ib][:2], g[:2], ia[:2], ib[:2], n_cols)
    t = best_of(lambda: velocity_geometry_jacobian(p, X[ia], X[ib], g, ia, ib, n_cols))
    evals = n_points * n_segments
    print(f"  {'velocity_geometry_jacobian':28s} {1e3 * t:8.1f} ms  {evals / t:.3g} evals/s "
          f"({n_points} points x {n_segments} segments, {n_cols} columns); CPU "
          f"{1e3 * CPU_S[0]:.1f} ms")  # fmt: skip


COMPILE_PROBE = """
import time
import numpy as np
from flexwing.aero import biot_savart as bs
from flexwing.aero import rectangular_wing
from flexwing.aero.system import build_system

grid = rectangular_wing(3.0, 1.0, 3, 5, mirror=True)
system = build_system([grid])
pts, nrm, s = system.colloc_A, system.normal_A, system.segments_all
g = bs.ring_grids([grid.zeta_A], [True], 1e-6)
for name, fn in (
    ("grid_induced_velocity", lambda: bs.grid_induced_velocity(pts, g, [np.ones((3, 5))])),
    ("grid_normalwash_influence", lambda: bs.grid_normalwash_influence(pts, nrm, g, 15)),
    ("induced_velocity", lambda: bs.induced_velocity(pts, s.a, s.b, np.ones(len(s.a)), 1e-6)),
    ("normalwash_influence",
     lambda: bs.normalwash_influence(pts, nrm, s.a, s.b, s.ring, s.sign, 15, 1e-6)),
):
    c, w = time.process_time(), time.perf_counter()
    fn()
    cpu, wall = time.process_time() - c, time.perf_counter() - w
    print(f"  compile {name:28s} {cpu:6.1f} CPU-s {wall:6.1f} s")
"""


def compile_times() -> None:
    """CPU seconds numba takes to compile each kernel on its first call from a clean clone: a
    child process with an empty NUMBA_CACHE_DIR (a warm cache loads them in milliseconds)."""
    import subprocess
    import sys
    import tempfile

    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        print(f"  compile times, empty NUMBA_CACHE_DIR, load {os.getloadavg()[0]:.2f}:", flush=True)
        subprocess.run([sys.executable, "-c", COMPILE_PROBE], env=env, check=True)


STEADY_TARGET_S = 0.1  # the warm 2048-panel steady solve (issue 19)
PTERA_STEADY_S = 1.63  # PteraSoftware 5.1 steady, the same 2048-panel wing, Zen 3 machine


def steady(m=16, n=128) -> None:
    """The 2048-panel steady solve (GMRES above 1024 rings) against the LU of the same AIC,
    the same into a reused ``aic_out`` (a caller solving again and again), and the whole
    ``steady_rigid`` (the solve plus the Joukowski loads and the Trefftz drag)."""
    grid = rectangular_wing(8.0, 1.0, m, n)
    system = build_system([grid])
    V = np.array([10.0, 0.0, 0.7])
    wakes = steady_wakes(system, V, 40.0)
    gamma = solve_steady(system, wakes, V, 1e-6)  # warm
    t = best_of(lambda: solve_steady(system, wakes, V, 1e-6))
    cpu = CPU_S[0]
    buf = np.empty((system.n_rings, system.n_rings))
    t_out = best_of(lambda: solve_steady(system, wakes, V, 1e-6, aic_out=buf))
    print(f"  steady VLM solve {m * n} panels into a reused aic_out: {t_out:.3f} s warm "
          f"(CPU {CPU_S[0]:.3f} s), ratio to {STEADY_TARGET_S} s "
          f"{t_out / STEADY_TARGET_S:.2f}")  # fmt: skip
    A = bound_aic(system, 1e-6) + wake_aic_on_te(system, wakes, 1e-6)
    rhs = -np.einsum("ri,ri->r", V[None, :] - system.colloc_vel_A, system.normal_A)
    direct = scipy.linalg.solve(A, rhs)
    err = np.abs(gamma - direct).max() / np.abs(direct).max()
    print(f"  steady VLM solve {m * n} panels ({m} x {n}): {t:.3f} s warm (CPU {cpu:.3f} s), "
          f"target < {STEADY_TARGET_S} s: ratio {t / STEADY_TARGET_S:.2f} (CPU "
          f"{cpu / STEADY_TARGET_S:.2f}); PteraSoftware {PTERA_STEADY_S} s (Zen 3 machine) / this "
          f"{PTERA_STEADY_S / t:.0f}x; Gamma against the LU of the same AIC: {err:.1e} "
          "of its largest")  # fmt: skip
    alpha = np.arctan2(V[2], V[0])
    steady_rigid(grid, 10.0, alpha, wake_length=40.0)
    t = best_of(lambda: steady_rigid(grid, 10.0, alpha, wake_length=40.0))
    print(f"  steady_rigid (solve + loads) {m * n} panels: {t:.3f} s warm (CPU {CPU_S[0]:.3f} s), "
          f"ratio to {STEADY_TARGET_S} s {t / STEADY_TARGET_S:.2f}")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--points", type=int, default=4000)
    ap.add_argument("--segments", type=int, default=40000)
    ap.add_argument("--all-cores", action="store_true", help="kernels on every thread numba has "
                    "whatever the load (the policy leaves a busy core alone)")  # fmt: skip
    ap.add_argument("--lattice-only", action="store_true")
    ap.add_argument("--steady-only", action="store_true", help="only the 2048-panel steady solve")
    ap.add_argument("--compile-only", action="store_true", help="only the kernels' compile "
                    "times from an empty numba cache (a clean clone's first run)")  # fmt: skip
    ap.add_argument("--mixed-only", action="store_true", help="only the distant rows' float64 "
                    "against float32 terms")  # fmt: skip
    args = ap.parse_args()
    if args.all_cores:
        threads.idle_cores = threads.cores
    print(f"cores {len(os.sched_getaffinity(0))}, numba threads {numba.get_num_threads()}, "
          f"load {os.getloadavg()[0]:.2f}")  # fmt: skip
    if args.steady_only:
        steady()
        return
    if args.compile_only:
        compile_times()
        return
    if args.mixed_only:
        mixed_precision()
        return
    lattice_kernels()
    mixed_precision()
    if args.lattice_only:
        return
    kernels(args.points, args.segments)
    geometry_jacobian()
    steady()


if __name__ == "__main__":
    main()
