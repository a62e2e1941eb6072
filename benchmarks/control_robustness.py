"""Robustness of a saved controller to the SFW mass cases (issue 15, "Robustness"; docs/control.md):
closed-loop instabilities, worst disk margins, the classical margins (control.stability_margins:
the gain margin negative where it is a gain-reduction margin, above the open-loop BFF) and gust
demand on the case with the lumped masses at MASS_SPAN_FRACTION (10 x 4 mesh, 8 modes, 4-chord
wake, about the undeformed aircraft, as ``flexwing control``), with the wall and CPU time.
Goal: stable to at least 55 m/s.
Run: python benchmarks/control_robustness.py CONTROLLER.npz MASS_SPAN_FRACTION [SPEEDS]
"""

from __future__ import annotations

import os
import sys
import time

for _v in ("OMP_NUM_THREADS", "NUMBA_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

from flexwing.analysis.free_flight import free_flight_stability  # noqa: E402
from flexwing.cases.sfw import sfw  # noqa: E402
from flexwing.checks import parse_speeds  # noqa: E402
from flexwing.control.closed_loop import closed_loop_stability  # noqa: E402
from flexwing.control.controller import load_controller  # noqa: E402
from flexwing.linear.assemble import coupled_model  # noqa: E402

GOAL_MS = 55.0


def main() -> None:
    t0, c0 = time.perf_counter(), time.process_time()
    ctrl = load_controller(sys.argv[1])
    frac = float(sys.argv[2])
    speeds = parse_speeds(sys.argv[3] if len(sys.argv) > 3 else "25:80:5")
    ac = sfw(frac, n_elements=10, m_chordwise=4)
    model = coupled_model(ac, 8, 4.0, 0.01, 2)
    ol = free_flight_stability(ac, speeds, 1.225, 8, 4.0, model=model)
    cl = closed_loop_stability(model, ac, ctrl, speeds)
    print(f"load {os.getloadavg()[0]:.1f}; masses at {frac:g} span")
    print(f"open-loop first instability {ol.flutter_speed_ms} m/s")
    onset = cl.onset_ms
    ratio = "-" if onset is None else f"{onset / GOAL_MS:.2f}"
    print(f"closed-loop onset {onset} m/s (goal >= {GOAL_MS:g} m/s, ratio {ratio})")
    for i in cl.instabilities:
        print(f"  {i.speed_ms} {i.onset_bracket_ms} {i.frequency_hz:.2f} Hz {i.mechanism}")
    for m in cl.margins_dict():
        lp = m["loops"][0]
        print(
            f"  {m['speed_ms']:5.1f} m/s: disk {m['gain_db']} dB {m['phase_deg']} deg; "
            f"classical {lp['gain_margin_db']} dB {lp['phase_margin_deg']} deg; "
            f"{lp['peak_deflection_deg_per_ms']:.2f} deg, {lp['peak_rate_deg_s_per_ms']:.0f} "
            "deg/s per m/s"
        )
    print(f"wall {time.perf_counter() - t0:.0f} s, CPU {time.process_time() - c0:.0f} s")


if __name__ == "__main__":
    main()
