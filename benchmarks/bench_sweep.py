"""Wall-clock time of a 6-point modes sweep on a LocalCluster of 1 and of 2 worker processes,
and the cost of the per-point state-space export of a flutter sweep.

    python benchmarks/bench_sweep.py [--elements 3000] [--modes 20] [--repeat 2]

Two figures per worker count: the whole ``run_sweep`` with its own LocalCluster (start-up is
part of what a user waits for) and the sweep on an already running, warmed-up cluster (the
compute part). Every run writes to a fresh directory, so no point is reused. The speed-up is
t(1 worker) / t(2 workers); on a machine with fewer than two free cores it stays near 1.
Then a 2-point flutter sweep in this process (ricketts-doggett, 10 elements x 4 chordwise
panels, 8 modes, 6-chord wake) with and without ``save_statespace``, and the bytes written
per point. The load average is printed before and after: other processes slow every figure.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

SWEEPS = [0, -6, -12, -18, -24, -30]


def sweep_s(n_elements: int, scheduler: str | None, n_workers: int, n_modes: int) -> float:
    """Time of ``run_sweep`` over the six sweep angles (fresh directory: nothing reused)."""
    from flexwing.sweep import run_sweep

    with tempfile.TemporaryDirectory() as out:
        t0 = time.perf_counter()
        r = run_sweep(
            "ricketts-doggett",
            "modes",
            {"sweep_deg": SWEEPS},
            out,
            sets={"n_elements": n_elements},
            options={"n_modes": n_modes},
            scheduler=scheduler,
            n_workers=n_workers,
        )
        elapsed = time.perf_counter() - t0
    assert r.n_computed == len(SWEEPS) and r.n_failed == 0
    return elapsed


def on_running_cluster_s(n_workers: int, n_elements: int, n_modes: int, repeat: int) -> float:
    """Best time of the sweep on an already running, warmed-up cluster (compute + overhead)."""
    from dask.distributed import LocalCluster

    with LocalCluster(n_workers=n_workers, threads_per_worker=1, dashboard_address=":0") as cluster:
        address = cluster.scheduler_address
        sweep_s(4, address, n_workers, 2)  # imports on every worker
        return min(sweep_s(n_elements, address, n_workers, n_modes) for _ in range(repeat))


def single_point_s(n_elements: int, n_modes: int) -> float:
    """Time of one point in this process (case build + modal analysis)."""
    from flexwing.cases import get_case
    from flexwing.sweep import modes_analysis

    t0 = time.perf_counter()
    wing = get_case("ricketts-doggett", {"n_elements": n_elements, "sweep_deg": -15})
    modes_analysis(wing, {"n_modes": n_modes})
    return time.perf_counter() - t0


FLUTTER_SETS = {"n_elements": 10, "m_chordwise": 4}
FLUTTER_OPTIONS = {"speeds": "50:130:5", "n_modes": 8, "wake_chords": 6}


def flutter_sweep_s(save_statespace: bool) -> tuple[float, float]:
    """(time of a 2-point inline flutter sweep, bytes of state-space files per point)."""
    from pathlib import Path

    from flexwing.sweep import run_sweep

    with tempfile.TemporaryDirectory() as out:
        t0 = time.perf_counter()
        r = run_sweep(
            "ricketts-doggett",
            "flutter",
            {"sweep_deg": [0, -15]},
            out,
            sets=FLUTTER_SETS,
            options=FLUTTER_OPTIONS,
            scheduler="inline",
            save_statespace=save_statespace,
        )
        elapsed = time.perf_counter() - t0
        size = sum(f.stat().st_size for f in Path(out, "points").glob("*/statespace.*"))
    assert r.n_computed == 2 and r.n_failed == 0
    return elapsed, size / 2


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--elements", type=int, default=3000, help="beam elements per point")
    parser.add_argument("--modes", type=int, default=20, help="modes per point")
    parser.add_argument("--repeat", type=int, default=2, help="best of N runs")
    args = parser.parse_args()
    print(f"load average (1 min) at the start:      {os.getloadavg()[0]:7.2f}")
    single_point_s(args.elements, args.modes)  # warm the imports and caches
    point = min(single_point_s(args.elements, args.modes) for _ in range(3))
    print(
        f"6-point modes sweep, ricketts-doggett, {args.elements} elements, {args.modes} modes, "
        f"{os.cpu_count()} CPUs"
    )
    print(f"  one point in-process:                 {point:7.2f} s (x 6 = {6 * point:.2f} s)")
    full, warm = {}, {}
    for n in (1, 2):
        full[n] = min(sweep_s(args.elements, None, n, args.modes) for _ in range(args.repeat))
        warm[n] = on_running_cluster_s(n, args.elements, args.modes, args.repeat)
        print(
            f"  {n} worker(s): with cluster start {full[n]:6.2f} s, "
            f"on a running cluster {warm[n]:6.2f} s"
        )
    print(f"  speed-up 2 vs 1 workers, with start:  {full[1] / full[2]:7.2f}")
    print(f"  speed-up 2 vs 1 workers, running:     {warm[1] / warm[2]:7.2f}")
    flutter_sweep_s(False)  # warm numba and the flutter imports
    without, _ = min(flutter_sweep_s(False) for _ in range(args.repeat))
    with_ss, size = min(flutter_sweep_s(True) for _ in range(args.repeat))
    print("2-point flutter sweep in-process, ricketts-doggett 10 x 4, 8 modes, 6-chord wake")
    print(f"  without the state space:              {without:7.2f} s")
    print(f"  with it (.npz + .mat per point):      {with_ss:7.2f} s ({size / 1e6:.2f} MB a point)")
    print(f"  load average (1 min):                 {os.getloadavg()[0]:7.2f}")


if __name__ == "__main__":
    main()
