"""Time of the baseline Swept Flying Wing stability study (issue 7: trim + linearisation +
eigenvalues over 60 speeds, target < 60 s on 2 cores).

    python benchmarks/bench_sfw_stability.py [--about trim|undeformed] [--wake-chords 4]
                                             [--individual-trim] [--no-trim]

Baseline (masses at 10 % span), coarse mesh (10 elements per wing, 4 chordwise panels), 16
elastic + 6 rigid modes, rho = 1.225, speeds 24:142:2 (60 speeds).

``--about trim`` (default, as ``free_flight_stability``): the study is one call, linearised about
the trim at every speed; its "model" time includes the trims (``trim_sweep``, continuation from
speed to speed) and the basis, the models themselves are built speed by speed during the
tracking and the bisection (which trims its intermediate speeds too).

``--about undeformed``: one model about the undeformed lattice; the trims do not enter the roots
and are timed as a separate step (``trim_sweep``, or one ``trim`` per speed with
``--individual-trim``; ``--no-trim`` skips them). Wall and CPU times are printed with the load:
on a shared machine the wall time is not the cost.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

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


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--wake-chords", type=float, default=4.0)
    ap.add_argument("--no-trim", action="store_true")
    ap.add_argument("--individual-trim", action="store_true", help="trim() at every speed")
    ap.add_argument("--about", choices=("trim", "undeformed"), default="trim")
    ap.add_argument("--json", help="write the result's JSON here (to compare two versions)")
    args = ap.parse_args()
    ac = sfw(0.1, n_elements=10, m_chordwise=4)
    speeds = np.arange(24.0, 142.0 + 1e-9, 2.0)
    print(f"cores {os.cpu_count()}, load {os.getloadavg()[0]:.1f}, {len(speeds)} speeds, "
          f"linearised about {args.about}")  # fmt: skip
    t_trim = 0.0
    if args.about == "undeformed" and not args.no_trim:
        t_trim = _time_trims(ac, speeds, args.individual_trim)
    t0, c0 = time.perf_counter(), time.process_time()
    r = free_flight_stability(
        ac, speeds, 1.225, n_modes=16, wake_chords=args.wake_chords, about=args.about
    )
    t_stab, c_stab = time.perf_counter() - t0, time.process_time() - c0
    t = r.timings_s
    n = r.parameters["n_states"]
    print(f"  stability ({n} states): {t_stab:.1f} s, CPU {c_stab:.1f} s (model "
          f"{t['model']:.1f}, roots + tracking {t['tracking']:.1f}, bisection "
          f"{t['refinement']:.1f})")  # fmt: skip
    print(f"  total {t_trim + t_stab:.1f} s   target < 60 s")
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
