"""Robustness of a saved controller to the SFW mass cases (issue 15, "Robustness"; docs/control.md):
closed-loop instabilities, worst disk margins, the classical margins (control.stability_margins:
the gain margin negative where it is a gain-reduction margin, above the open-loop BFF) and gust
demand on the case with the lumped masses at MASS_SPAN_FRACTION (10 x 4 mesh, 8 modes, 4-chord
wake, about the undeformed aircraft, as ``flexwing control``), with the wall and CPU time.
The plant options close the same controller on models it was not designed on (a longer wake,
more modes, a finer chordwise lattice: the controller at its own rate, the lifted loop of
control/closed_loop.py, where its dt is an integer multiple of that plant's dt = ds / V, else
re-sampled to it by Tustin).
Goal: stable to at least 55 m/s (mass cases); disk margins >= 6 dB / 45 deg (baseline).
Run: python benchmarks/control_robustness.py CONTROLLER.npz MASS_SPAN_FRACTION [SPEEDS]
     [--n-modes 8] [--wake-chords 4] [--m-chordwise 4] [--resampled]
"""

from __future__ import annotations

import argparse
import os
import time

for _v in ("OMP_NUM_THREADS", "NUMBA_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

from flexwing.analysis.free_flight import free_flight_stability  # noqa: E402
from flexwing.cases.sfw import sfw  # noqa: E402
from flexwing.checks import parse_speeds  # noqa: E402
from flexwing.control.closed_loop import closed_loop_stability, controller_at_rate  # noqa: E402
from flexwing.control.controller import load_controller  # noqa: E402
from flexwing.linear.assemble import coupled_model  # noqa: E402

GOAL_MS = 55.0
GAIN_GOAL_DB, PHASE_GOAL_DEG = 6.0, 45.0  # issue 15: per loop, 25 m/s to the onset


def arguments() -> argparse.Namespace:
    """The controller, the mass case, the speeds and the plant's modes, wake and lattice."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("controller")
    p.add_argument("mass_span_fraction", type=float)
    p.add_argument("speeds", nargs="?", default="25:80:5")
    p.add_argument("--n-modes", type=int, default=8)
    p.add_argument("--wake-chords", type=float, default=4.0)
    p.add_argument("--m-chordwise", type=int, default=4)
    p.add_argument(
        "--resampled", action="store_true", help="the Tustin emulation, not the lifted loop"
    )
    return p.parse_args()


def main() -> None:
    t0, c0 = time.perf_counter(), time.process_time()
    args = arguments()
    ctrl = load_controller(args.controller)
    frac = args.mass_span_fraction
    speeds = parse_speeds(args.speeds)
    ac = sfw(frac, n_elements=10, m_chordwise=args.m_chordwise)
    model = coupled_model(ac, args.n_modes, args.wake_chords, 0.01, 2)
    ol = free_flight_stability(ac, speeds, 1.225, args.n_modes, args.wake_chords, model=model)
    cl = closed_loop_stability(model, ac, ctrl, speeds, own_rate=not args.resampled)
    print(
        f"load {os.getloadavg()[0]:.1f}; masses at {frac:g} span; 10 x {args.m_chordwise}, "
        f"{args.n_modes} modes, {args.wake_chords:g}-chord wake"
    )
    print(f"open-loop first instability {ol.flutter_speed_ms} m/s")
    N = {controller_at_rate(ctrl, V, model.dt(V), not args.resampled)[1] for V in speeds}
    rate = f"its own rate (lifted loop, N = {sorted(N)} plant steps)"
    if max(N) == 1:
        rate = "the plant's step (re-sampled by Tustin where its dt differs)"
    print(f"controller at {rate}")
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
    inf = float("inf")  # None: no finite margin at that speed
    gm = min((inf if m["gain_db"] is None else m["gain_db"]) for m in cl.margins_dict())
    pm = min((90.0 if m["phase_deg"] is None else m["phase_deg"]) for m in cl.margins_dict())
    print(
        f"worst disk margins {gm:.2f} dB / {pm:.1f} deg (goal {GAIN_GOAL_DB:g} dB / "
        f"{PHASE_GOAL_DEG:g} deg, ratios {gm / GAIN_GOAL_DB:.2f} / {pm / PHASE_GOAL_DEG:.2f}; "
        "meaningful only where the closed loop is stable)"
    )
    print(f"wall {time.perf_counter() - t0:.0f} s, CPU {time.process_time() - c0:.0f} s")


if __name__ == "__main__":
    main()
