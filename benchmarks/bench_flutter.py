"""Speed and memory of the flutter search and of the full-order model assembly (issue 5).

    python benchmarks/bench_flutter.py

Cases: the 0 deg Ricketts & Doggett wing at its converged mesh (40 elements, 16 x 40 rings,
10-chord wake, 20 modes) and a 16 x 32 lattice with a 10-chord wake (~6,600 aerodynamic states).
For each: the full search over 41 speeds (60:140:2) with bisection of every crossing (target
< 10 s on 2 cores), split into model build / tracking / refinement; then the assembly of the
full-order dense discrete model at one speed (time, size, peak memory of the process).
"""

from __future__ import annotations

import os
import resource
import time
import tracemalloc

import numpy as np

from flexwing.analysis.flutter import flutter_analysis
from flexwing.cases import ricketts_doggett


def rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def bench(label: str, n_elements: int, m_chordwise: int, wake_chords: float = 10.0) -> None:
    ac = ricketts_doggett(0.0, n_elements=n_elements, m_chordwise=m_chordwise)
    speeds = np.arange(60.0, 140.0 + 1e-9, 2.0)
    t0 = time.perf_counter()
    r = flutter_analysis(ac, speeds, rho=1.0, n_modes=20, wake_chords=wake_chords)
    total = time.perf_counter() - t0
    m = r.model
    R, W = m.uvlm.n_rings, m.uvlm.n_wake
    n_aero = 2 * R + W + (R if m.uvlm.gamma_dot_order == 2 else 0)
    print(f"\n{label}: {R} bound rings, {W} wake rings, {n_aero} aerodynamic states "
          f"(Gamma, Gamma*, Gamma_dot, Gamma_prev), {m.n} modes")  # fmt: skip
    t = r.timings_s
    print(f"  flutter search, {len(speeds)} speeds + refinement: {total:.2f} s (model "
          f"{t['model']:.2f}, tracking {t['tracking']:.2f}, refinement {t['refinement']:.2f})"
          f"  target < 10 s")  # fmt: skip
    for i in r.instabilities:
        re = "-" if i.restabilises_ms is None else f"{i.restabilises_ms:.2f}"
        print(f"    {i.kind:10s} {i.speed_ms:8.2f} m/s {i.frequency_hz:7.2f} Hz  restab {re:>7s}"
              f"  min zeta {100 * i.min_damping_ratio:6.2f} %  {i.mechanism}")  # fmt: skip
    tracemalloc.start()
    t0 = time.perf_counter()
    ss = m.state_space(110.0, 1.0)
    dt_asm = time.perf_counter() - t0
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    print(f"  full-order model assembly: {ss.n_states} states, {dt_asm:.2f} s, "
          f"A {ss.A.nbytes / 1e6:.0f} MB, peak traced {peak / 1e6:.0f} MB, "
          f"process max RSS {rss_mb():.0f} MB")  # fmt: skip
    del ss


if __name__ == "__main__":
    print(
        f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores (timings are wall clock)"
    )
    bench("R&D 0 deg, converged mesh 40 el x 16 chordwise", 40, 16)
    bench("16 x 32 lattice, 10-chord wake", 32, 16)
