"""Active control of the Swept Flying Wing (control/, docs/control.md): design time, closed-loop
sweep time and the figures (open-loop BFF, closed-loop first instability, worst disk margins).

The SFW (masses at 10 % span) on the 10 x 4 mesh, 8 elastic modes, 4-chord wake, about the
undeformed aircraft (the model of ``flexwing control``); symmetric outboard elevons (20 Hz servo),
sensors q, az_cg, az_0.9, az_left_0.9. Designs: LQG at 75 m/s, output feedback over 30..70 m/s.
Threads pinned to 1; the load average is printed (wall time scales with it).
Run: python benchmarks/bench_control.py [--speeds 25:80:2.5] [--quick]
"""

from __future__ import annotations

import argparse
import os
import time

for _v in ("OMP_NUM_THREADS", "NUMBA_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import numpy as np  # noqa: E402

from flexwing.analysis.free_flight import free_flight_stability  # noqa: E402
from flexwing.cases.sfw import sfw  # noqa: E402
from flexwing.checks import parse_speeds  # noqa: E402
from flexwing.control.closed_loop import closed_loop_stability  # noqa: E402
from flexwing.control.design import design_controller  # noqa: E402
from flexwing.control.plant import DEFAULT_SENSORS, parse_actuators  # noqa: E402
from flexwing.linear.assemble import coupled_model  # noqa: E402

DESIGNS = {
    "lqg": [75.0],
    "lqg-ltr": [45.0, 50.0, 55.0, 60.0, 65.0, 70.0, 75.0, 80.0],  # scheduled, docs/control.md
    "output-feedback": [30.0, 40.0, 50.0, 60.0, 70.0],
}
GOAL = "onset >= 60 m/s, disk margins >= 6 dB and >= 45 deg from 25 m/s to the onset"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--speeds", default="25:80:2.5")
    ap.add_argument("--quick", action="store_true", help="the 10 x 2 mesh, 6 modes, 3 speeds")
    a = ap.parse_args()
    mesh, n_modes, wake = ((10, 2), 6, 2.0) if a.quick else ((10, 4), 8, 4.0)
    print(f"goal (issue 15): {GOAL}")
    speeds = parse_speeds("36:52:8" if a.quick else a.speeds)
    ac = sfw(0.1, n_elements=mesh[0], m_chordwise=mesh[1])
    model = coupled_model(ac, n_modes, wake, 0.01, 2)
    acts, sens = parse_actuators(ac, None), list(DEFAULT_SENSORS)
    print(f"load {os.getloadavg()[0]:.1f}; mesh {mesh}, {n_modes} modes, {len(speeds)} speeds")
    t0 = time.perf_counter()
    ol = free_flight_stability(ac, speeds, n_modes=n_modes, wake_chords=wake, model=model)
    print(f"open loop: BFF {ol.flutter_speed_ms} m/s ({time.perf_counter() - t0:.1f} s)")
    for design, dv in DESIGNS.items():
        t0, c0 = time.perf_counter(), time.process_time()
        ctrl, dms = design_controller(model, ac, design, dv, acts, sens)
        t1, c1 = time.perf_counter(), time.process_time()
        cl = closed_loop_stability(model, ac, ctrl, speeds)
        t2, c2 = time.perf_counter(), time.process_time()
        m = cl.margins_dict()
        onset = cl.onset_ms if cl.onset_ms is not None else float(speeds[-1]) + 1
        below = [x for x in m if 25.0 <= x["speed_ms"] < onset]
        gm = min((x["gain_db"] or np.inf) for x in below) if below else None
        pm = min((x["phase_deg"] or 90.0) for x in below) if below else None
        print(
            f"{design}: order {cl.controller_order}, design {t1 - t0:.1f} s wall"
            f" ({c1 - c0:.1f} s CPU), closed loop {t2 - t1:.1f} s wall ({c2 - c1:.1f} s CPU);"
            f" first closed-loop instability {cl.onset_ms} m/s; worst disk margins 25 m/s to"
            f" it: {gm} dB, {pm} deg (ratio to the goal {_ratio(gm, 6.0)}, {_ratio(pm, 45.0)});"
            f" design model {dms[0].to_dict()}"
        )
        for i in cl.instabilities:
            print(
                f"   {i.onset} {i.speed_ms} {i.onset_bracket_ms} {i.frequency_hz:.2f} Hz "
                f"{i.mechanism} restabilises {i.restabilises_ms}"
            )


def _ratio(value, goal: float) -> str:
    return "-" if value is None else f"{value / goal:.2f}"


if __name__ == "__main__":
    main()
