"""Free flight of the Swept Flying Wing in the moving body frame: wall time per coupled step.

The SFW trimmed at 30 m/s (rho = 1.225), a 1-deg elevon step on top of the trim held for the run
(so the sub-iterations have work to do), strong coupling, dt = c_root / (M V), 10-chord wake,
``coupling.body_frame_dynamic.simulate_free_flight_aeroelastic``. Cases: beam elements per
wing 10, 20, 40 on the 8-chordwise lattice, and chordwise rings 4, 8, 16 on 20 elements.
Per case: s per step, sub-iterations and Newton iterations per step, ms per sub-iteration,
and the peak memory (tracemalloc peak of a separate 2-step run). Numba compiles in a warm-up
run first. The load average is printed: on a shared machine the wall-clock figures scale with
it. Measured (load 1.3): 0.23 s a step on the default 20-element, 8 x 20 x 2-ring SFW.
Run: python benchmarks/bench_free_flight.py [--steps 6] [--quick]
"""

from __future__ import annotations

import argparse
import os
import time
import tracemalloc

import numpy as np

from flexwing.cases import sfw
from flexwing.coupling.body_frame_dynamic import simulate_free_flight_aeroelastic
from flexwing.coupling.trim import trim

SPEED, RHO = 30.0, 1.225


def one(n_elements: int, m: int, steps: int) -> dict:
    """Time ``steps`` free-flight steps (after one warm-up step) of one SFW mesh."""
    ac = sfw(0.1, n_elements=n_elements, m_chordwise=m)
    tr = trim(ac, SPEED, RHO)
    delta = float(np.radians(tr.elevon_deg + 1.0))
    step = {e: (lambda t: delta) for e in tr.elevons}
    kw = dict(speed=SPEED, rho=RHO, trim_result=tr, control_history=step)
    r1 = simulate_free_flight_aeroelastic(ac, 1e-9, **kw)  # one step: compile, first LU
    dt = r1.dt
    t0 = time.perf_counter()
    r = simulate_free_flight_aeroelastic(ac, (steps + 1) * dt, **kw)
    wall = time.perf_counter() - t0
    tracemalloc.start()  # a separate 2-step run: tracemalloc slows Python down severalfold
    simulate_free_flight_aeroelastic(ac, 2 * dt, **kw)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    per_first = wall / (steps + 1)
    subs = float(r.subiterations[1:].mean())
    return {
        "elements": n_elements,
        "m": m,
        "rings": 2 * n_elements * m,
        "s_step": per_first,
        "subs": subs,
        "newton": float(r.newton_iterations[1:].mean()),
        "ms_sub": 1e3 * per_first / subs,
        "peak_MB": peak / 2**20,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=6)
    ap.add_argument("--quick", action="store_true", help="two cases only")
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f} (2 cores); {args.steps} steps a case")
    cases = [(10, 8), (20, 8), (40, 8), (20, 4), (20, 16)]
    if args.quick:
        cases = [(10, 8), (20, 8)]
    head = f"{'elem/wing':>9} {'M':>3} {'rings':>6} {'s/step':>8} {'sub/step':>8} "
    print(head + f"{'Newton/step':>11} {'ms/sub':>8} {'peak MB':>8}")
    rows = []
    for n, m in cases:
        r = one(n, m, args.steps)
        rows.append(r)
        print(
            f"{r['elements']:>9} {r['m']:>3} {r['rings']:>6} {r['s_step']:8.3f} "
            f"{r['subs']:8.2f} {r['newton']:11.2f} {r['ms_sub']:8.1f} {r['peak_MB']:8.1f}"
        )
    base = next(r for r in rows if r["elements"] == 20 and r["m"] == 8)
    for r in rows:
        if r is not base:
            print(
                f"  {r['elements']} elements, M = {r['m']}: {r['s_step'] / base['s_step']:.2f}x "
                "the time per step of the default mesh (20 elements, M = 8)"
            )


if __name__ == "__main__":
    main()
