"""Time of the baseline Swept Flying Wing stability study (issue 7: trim + linearisation +
eigenvalues over 60 speeds, target < 60 s on 2 cores).

    python benchmarks/bench_sfw_stability.py [--wake-chords 4] [--no-trim] [--individual-trim]

Baseline (masses at 10 % span), coarse mesh (10 elements per wing, 4 chordwise panels), 16
elastic + 6 rigid modes, rho = 1.225, speeds 24:142:2 (60 speeds). Steps timed separately:
trim at every speed (coupling/trim.py: ``trim_sweep``, continuation from speed to speed; with
``--individual-trim`` one ``trim`` call per speed, as before; the linear model is about the
undeformed lattice with zero reference circulation, so the trim does not enter the roots: it is
timed because the issue's study includes it), the build of the speed-independent coupled
model, and the dense eigenvalues of the full discrete model at every speed with the branch
tracking and bisection of every crossing (analysis/free_flight.py). Wall and CPU times are
printed with the load: on a shared machine the wall time is not the cost.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from flexwing.analysis.free_flight import free_flight_stability
from flexwing.cases.sfw import sfw
from flexwing.coupling.trim import trim, trim_sweep


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--wake-chords", type=float, default=4.0)
    ap.add_argument("--no-trim", action="store_true")
    ap.add_argument("--individual-trim", action="store_true", help="trim() at every speed")
    args = ap.parse_args()
    ac = sfw(0.1, n_elements=10, m_chordwise=4)
    speeds = np.arange(24.0, 142.0 + 1e-9, 2.0)
    print(f"cores {os.cpu_count()}, load {os.getloadavg()[0]:.1f}, {len(speeds)} speeds")
    t_trim, failed = 0.0, []
    if not args.no_trim:
        t0, c0 = time.perf_counter(), time.process_time()
        if args.individual_trim:
            for V in speeds:
                try:
                    trim(ac, float(V), 1.225)
                except Exception as exc:  # report, keep timing
                    failed.append((float(V), type(exc).__name__))
        else:
            trims = trim_sweep(ac, speeds, 1.225)
            failed = [r.speed_ms for r in trims if r.equilibrium.method != "trim-continuation"]
        t_trim = time.perf_counter() - t0
        how = "trim() per speed" if args.individual_trim else "trim_sweep"
        what = "failures" if args.individual_trim else "fallbacks to trim()"
        print(f"  trim at {len(speeds)} speeds ({how}): {t_trim:.1f} s (CPU "
              f"{time.process_time() - c0:.1f} s), {what}: {failed or 'none'}")  # fmt: skip
    t0 = time.perf_counter()
    r = free_flight_stability(ac, speeds, 1.225, n_modes=16, wake_chords=args.wake_chords)
    t_stab = time.perf_counter() - t0
    t = r.timings_s
    n = r.parameters["n_states"]
    print(f"  stability ({n} states, dense eigenvalues): {t_stab:.1f} s (model "
          f"{t['model']:.1f}, eigenvalues + tracking {t['tracking']:.1f}, bisection "
          f"{t['refinement']:.1f})")  # fmt: skip
    print(f"  total {t_trim + t_stab:.1f} s   target < 60 s")
    for i in r.instabilities:
        re = "-" if i.restabilises_ms is None else f"{i.restabilises_ms:.1f}"
        print(f"    {i.speed_ms:7.1f} m/s {i.frequency_hz:6.2f} Hz restab {re:>6s} "
              f"min zeta {100 * i.min_damping_ratio:6.2f} %  {i.mechanism}")  # fmt: skip


if __name__ == "__main__":
    main()
