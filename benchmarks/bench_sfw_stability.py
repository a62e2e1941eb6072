"""Time of the baseline Swept Flying Wing stability study (issue 7: trim + linearisation +
eigenvalues over 60 speeds; issue 19: under 5 s on 2 cores, from 55 s).

    python benchmarks/bench_sfw_stability.py [--about trim|undeformed] [--wake-chords 4]
                                             [--individual-trim] [--no-trim] [--workers N]
                                             [--repeat 3] [--busy]

Baseline (masses at 10 % span), coarse mesh (10 elements per wing, 4 chordwise panels), 16
elastic + 6 rigid modes, rho = 1.225, speeds 24:142:2 (60 speeds).

``--about trim`` (default, as ``free_flight_stability``): the study is one call, linearised about
the trim at every speed; its "model" time is the trims and the models of the speed grid, built
on ``--workers`` processes (default one per core: analysis/trimmed.py ``prebuilt``; this
process builds a shorter run, then follows the roots while taking the workers' models as they
are written); the crossings' first probes (regula falsi, crossings.secant_probes) are trimmed and
modelled together, every other one on the worker (free_flight._prefetch_probes); the rigid roots
are searched by shift-invert Arnoldi (free_flight._nearest_eigenvalues; "dense eigenvalue
solves" below counts these searches).

``--about undeformed``: one model about the undeformed lattice; the trims do not enter the roots
and are timed as a separate step (``trim_sweep``, or one ``trim`` per speed with
``--individual-trim``; ``--no-trim`` skips them).

Printed per run (``--repeat``: the first run in a process starts the worker pool, forked before
numba starts its threads (trimmed.py ``start_workers``), the next ones reuse it): wall time, CPU
seconds of this process and of its workers, the worker run's speeds this process built instead of
waiting (trimmed.py ``_Prebuild.steal``) and the balance (how long this process waited for the
worker's models, and how long before the end of the tracking the worker's run ended: the time it
stood idle while this process tracked), the 5 s target and the ratio, with the load and the
idle cores the thread policy reads (threads.idle_cores); ``--busy``: each run once more with a
second process busy on one core, interleaved, then the minimum of each and their ratio (issue
19: within 1.5x); whether the later runs' results are the first's bit for bit; the
instabilities are checked against today's (``sfw_stability_baseline.json``, the serial study before
issue 19: same branches, speeds within the bisection tolerance). On a shared machine the wall time
is not the cost.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from flexwing import threads
from flexwing.analysis.free_flight import free_flight_stability
from flexwing.cases.sfw import sfw
from flexwing.coupling.trim import trim, trim_sweep


def _time_trims(ac, speeds: np.ndarray, individual: bool) -> float:
    """Trim at every speed (trim_sweep, or trim() per speed); prints and returns the wall time."""
    t0, c0 = time.perf_counter(), time.process_time()
    if individual:
        failed = []
        for V in speeds:
            try:
                trim(ac, float(V), 1.225)
            except Exception as exc:  # report, keep timing
                failed.append((float(V), type(exc).__name__))
    else:
        trims = trim_sweep(ac, speeds, 1.225)
        failed = [r.speed_ms for r in trims if r.equilibrium.method != "trim-continuation"]
    t = time.perf_counter() - t0
    how = "trim() per speed" if individual else "trim_sweep"
    what = "failures" if individual else "fallbacks to trim()"
    print(f"  trim at {len(speeds)} speeds ({how}): {t:.1f} s (CPU "
          f"{time.process_time() - c0:.1f} s), {what}: {failed or 'none'}")  # fmt: skip
    return t


TARGET_S = 5.0  # issue 19: the trimmed SFW study on 2 cores
BASELINE = Path(__file__).with_name("sfw_stability_baseline.json")


def _descendants_cpu() -> float:
    """CPU seconds (user + system) of every live descendant process (the worker pool and its
    forkserver), from /proc."""
    tick = os.sysconf("SC_CLK_TCK")
    stats = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                f = (d / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            stats[int(d.name)] = (int(f[1]), (int(f[11]) + int(f[12])) / tick)
    total, todo = 0.0, [os.getpid()]
    while todo:
        parent = todo.pop()
        for pid, (ppid, cpu) in stats.items():
            if ppid == parent and pid not in _BUSY:
                total += cpu
                todo.append(pid)
    return total


def _same_as_baseline(r) -> str:
    """'same as today' or what differs: the branches that go unstable and, within the bisection
    tolerance, their onset and restabilisation speeds."""
    base = json.loads(BASELINE.read_text())
    tol = base["tol_ms"] + 1e-9
    key = lambda i: i["branch_name"]  # noqa: E731
    old = sorted(base["instabilities"], key=key)
    new = sorted((i.to_dict() for i in r.instabilities), key=key)
    if [key(i) for i in old] != [key(i) for i in new]:
        return f"DIFFERENT branches: {[key(i) for i in new]} (today {[key(i) for i in old]})"

    def close(a, b) -> bool:
        return (a is None) == (b is None) and (a is None or abs(a - b) <= tol)

    bad = [key(n) for o, n in zip(old, new, strict=True)
           if not (close(o["speed_ms"], n["speed_ms"])
                   and close(o["restabilises_ms"], n["restabilises_ms"]))]  # fmt: skip
    return f"DIFFERENT speeds: {bad}" if bad else f"same as today (within {base['tol_ms']} m/s)"


def _result_file(r) -> str:
    """The study's JSON as ``--json`` writes it, its timings apart (a rerun's file the same
    bit for bit: the trims independent of the split between processes, analysis/trimmed.py)."""
    d = r.to_dict()
    d.pop("timings_s", None)
    return json.dumps(d, indent=1)


BUSY_RATIO = 1.5  # issue 19: every figure at load near 2 within 1.5x of its idle figure


def _busy_process() -> subprocess.Popen:
    """A second process busy on one core (the load-2 condition of issue 19), not counted as a
    worker (``_BUSY``)."""
    p = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    _BUSY.add(p.pid)
    return p


_BUSY: set[int] = set()


def _study(ac, speeds: np.ndarray, args, run: int, t_trim: float, tag: str):
    """One study, timed and printed; returns the result and its wall time."""
    idle = threads.idle_cores()  # the thread policy's reading of the machine (/proc/stat)
    t0, c0, w0 = time.perf_counter(), time.process_time(), _descendants_cpu()
    r = free_flight_stability(ac, speeds, 1.225, n_modes=16, wake_chords=args.wake_chords,
                              about=args.about, workers=args.workers)  # fmt: skip
    t_end = time.perf_counter()
    t_stab, c_stab = t_end - t0, time.process_time() - c0
    c_work = _descendants_cpu() - w0
    t = r.timings_s
    n = r.parameters["n_states"]
    serial = args.workers == 1 or args.about != "trim"
    pool = "serial" if serial else "starts the pool" if run == 0 else "pool running"
    coming = getattr(r.model, "coming", None)
    built = getattr(coming, "stolen", None)
    stolen = "" if built is None else f", {built} worker speeds built here"
    if getattr(coming, "ended", None):  # the balance: who waited for whom
        tail = t0 + t["model"] + t["tracking"] - coming.ended[0]
        stolen += (f"; this process waited {coming.waited_s:.1f} s for the worker, whose "
                   f"run ended {tail:.1f} s before the tracking")  # fmt: skip
    label = f"{tag}, " if tag else ""
    print(f"  run {run + 1} ({label}{pool}), load {os.getloadavg()[0]:.1f}, idle cores {idle} "
          f"(threads.idle_cores, before the run): stability ({n} "
          f"states) {t_stab:.1f} s wall, CPU {c_stab:.1f} s here + {c_work:.1f} s workers "
          f"(model {t['model']:.1f}, roots + tracking {t['tracking']:.1f}, bisection "
          f"{t['refinement']:.1f} s wall{stolen})")  # fmt: skip
    total = t_trim + t_stab
    print(f"  total {total:.1f} s   target < {TARGET_S:g} s   ratio {total / TARGET_S:.2f}")
    return r, t_stab


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--wake-chords", type=float, default=4.0)
    ap.add_argument("--no-trim", action="store_true")
    ap.add_argument("--individual-trim", action="store_true", help="trim() at every speed")
    ap.add_argument("--about", choices=("trim", "undeformed"), default="trim")
    ap.add_argument("--json", help="write the result's JSON here (to compare two versions)")
    ap.add_argument("--workers", type=int, default=None, help="processes (default: the cores)")
    ap.add_argument("--repeat", type=int, default=3, help="studies in this process")
    ap.add_argument(
        "--busy",
        action="store_true",
        help="each run again with a second process busy on one core, interleaved",
    )
    args = ap.parse_args()
    ac = sfw(0.1, n_elements=10, m_chordwise=4)
    speeds = np.arange(24.0, 142.0 + 1e-9, 2.0)
    print(f"cores {os.cpu_count()}, load {os.getloadavg()[0]:.1f}, {len(speeds)} speeds, "
          f"linearised about {args.about}")  # fmt: skip
    t_trim = 0.0
    if args.about == "undeformed" and not args.no_trim:
        t_trim = _time_trims(ac, speeds, args.individual_trim)
    walls: dict[str, list[float]] = {"idle": [], "busy": []}
    results: list[str] = []  # each run's result file, timings apart
    for run in range(args.repeat * (2 if args.busy else 1)):
        busy = _busy_process() if args.busy and run % 2 else None
        try:
            r, t_stab = _study(ac, speeds, args, run, t_trim, "busy" if busy else "")
        finally:
            if busy is not None:
                busy.kill()
                busy.wait()
        walls["busy" if busy else "idle"].append(t_trim + t_stab)
        results.append(_result_file(r))
    if len(results) > 1:
        same = sum(f == results[0] for f in results[1:])
        print(f"  result files (JSON, timings apart): {same} of the {len(results) - 1} later runs "
              f"the same as run 1 bit for bit")  # fmt: skip
    if args.busy:
        idle, loaded = min(walls["idle"]), min(walls["busy"])
        print(f"  min of {args.repeat}, interleaved: idle {idle:.1f} s, with a busy process "
              f"{loaded:.1f} s   ratio {loaded / idle:.2f}   target < {BUSY_RATIO:g}")  # fmt: skip
    if args.about == "trim" and args.wake_chords == 4.0:
        print(f"  instabilities: {_same_as_baseline(r)}")
    print(f"  dense eigenvalue solves {r.parameters.get('n_dense_solves', 'every speed')}")
    for i in r.instabilities:
        re = "-" if i.restabilises_ms is None else f"{i.restabilises_ms:.1f}"
        on = f"{i.speed_ms:7.1f}" if i.speed_ms is not None else f"<{i.onset_bracket_ms[1]:6.1f}"
        print(f"    {on} m/s {i.frequency_hz:6.2f} Hz restab {re:>6s} min zeta "
              f"{100 * i.min_damping_ratio:6.2f} %  {i.branch_name}: {i.mechanism}")  # fmt: skip
    if args.json:
        with open(args.json, "w") as f:
            json.dump(r.to_dict(), f, indent=1)


if __name__ == "__main__":
    main()
