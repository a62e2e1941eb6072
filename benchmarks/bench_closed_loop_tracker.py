"""Closed-loop stability over speed through the open loop's tracker (control/closed_loop.py on
analysis/free_flight.py, issues 15 and 17; docs/control.md): the closed-loop sweep's time
(``closed_loop_stability(..., margins=False)``: roots, crossings, bisection; no margins) against
the dense nearest-root matcher it replaced, and its instabilities.

Cases (10 x 4 SFW, 8 modes, 4-chord wake, about the undeformed aircraft, as ``flexwing
control``): the scheduled LTR on the baseline (masses at 10 % span, 25:80:5) and the rate-weighted
LTR on q, az_cg on the 30 % mass case (25:80:1), controllers from ``flexwing control ... --out``.
Target: the dense matcher's CPU time on the same sweep (measured at load ~10 before the change,
commit be5d19c), ratio = this CPU / target (<= 1: no slower). Threads pinned to 1; minimum of
``--repeat`` runs; the load average is printed (wall time scales with it, CPU time much less).
Run: python benchmarks/bench_closed_loop_tracker.py LTR.npz ROBUST.npz [--repeat 3]
"""

from __future__ import annotations

import argparse
import os
import time

for _v in ("OMP_NUM_THREADS", "NUMBA_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import numpy as np  # noqa: E402

from flexwing.cases.sfw import sfw  # noqa: E402
from flexwing.control.closed_loop import closed_loop_stability  # noqa: E402
from flexwing.control.controller import load_controller  # noqa: E402
from flexwing.linear.assemble import coupled_model  # noqa: E402

# (label, mass span fraction, speeds, dense matcher's CPU s at be5d19c, its onset m/s)
CASES = [
    ("baseline, scheduled LTR", 0.1, np.arange(25.0, 80.1, 5.0), 3.4, None),
    ("30 % mass, rate-weighted LTR", 0.3, np.arange(25.0, 80.1, 1.0), 19.2, 43.91),
]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("ltr")
    ap.add_argument("robust")
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    for (label, frac, speeds, target, onset_before), path in zip(CASES, (a.ltr, a.robust),
                                                                 strict=True):  # fmt: skip
        ctrl = load_controller(path)
        ac = sfw(frac, n_elements=10, m_chordwise=4)
        model = coupled_model(ac, 8, 4.0, 0.01, 2)
        walls, cpus = [], []
        for _ in range(a.repeat):
            t0, c0 = time.perf_counter(), time.process_time()
            cl = closed_loop_stability(model, ac, ctrl, speeds, margins=False)
            walls.append(time.perf_counter() - t0)
            cpus.append(time.process_time() - c0)
        cpu = min(cpus)
        print(
            f"{label} ({len(speeds)} speeds, load {os.getloadavg()[0]:.1f}): closed loop "
            f"{cpu:.1f} s CPU, {min(walls):.1f} s wall (min of {a.repeat}); target {target} s "
            f"CPU (the dense matcher), ratio {cpu / target:.2f}; onset {cl.onset_ms} m/s "
            f"(dense matcher {onset_before}); dense solves {cl.parameters['n_dense_solves']}"
        )
        for i in cl.instabilities:
            print(
                f"   {i.onset} {i.speed_ms} {i.onset_bracket_ms} -> {i.restabilises_ms}: "
                f"{i.frequency_hz:.3f} Hz {i.kind}, {i.mechanism}"
            )


if __name__ == "__main__":
    main()
