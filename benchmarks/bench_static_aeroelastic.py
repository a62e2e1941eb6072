"""Static aeroelasticity of the -15 deg Ricketts & Doggett wing at the converged mesh
(10 beam elements x 8 lattice strips each, 4 chordwise panels; tests/validation/test_rd_divergence):
wall time of one steady VLM load evaluation, of one static coupled solve (fixed point and Newton)
at q = 0.6 q_D, alpha = 1 deg, and of the whole divergence analysis (linear + DI, 12 points).

Then the issue-19 problem, SHARPy's Pazy static coupled case like for like
(tests/fixtures/sharpy/pazy, imported with refine=1: 64 beam elements, 65 nodes, a 16 x 64
lattice of 1024 rings; 50 m/s, alpha 7 deg, rho 1.225, gravity on): wall and CPU seconds
(time.process_time, one thread) of the fixed point and the quasi-Newton coupled solve, minimum
of --repeat interleaved runs, load iterations, the tip deflection against SHARPy's, the 1 s
target and the ratio to SHARPy 2.4's 11.1 s (measured on the Zen 3 machine of 23 Dec 2026, not
re-run on the Zen 5 of 24 Dec, where this solve is ~1.8x faster: docs/performance.md).

Run: python benchmarks/bench_static_aeroelastic.py [--blas-threads N] [--pazy-only]

OpenBLAS with several threads on a loaded machine makes the small dense LU of the VLM
(320 x 320) up to ~75x slower than one thread (measured 342 ms against 4.5 ms); the script
limits BLAS threads before numpy loads (default 1) and prints the setting.
"""

from __future__ import annotations

import argparse
import os
import sys
import time


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--blas-threads", default="1", help="OPENBLAS_NUM_THREADS ('' = unset)")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--pazy-only", action="store_true", help="only the 16 x 64 Pazy solve")
    args = parser.parse_args()
    if "numpy" in sys.modules:
        raise SystemExit("numpy already imported; run as a script")
    if args.blas_threads:
        for name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
            os.environ[name] = args.blas_threads
        os.environ.setdefault("NUMBA_NUM_THREADS", args.blas_threads)
    if not args.pazy_only:
        ricketts_doggett_wing(args.repeat)
    pazy(args.repeat)


def ricketts_doggett_wing(repeat: int) -> None:
    """The -15 deg R&D wing: loads, K_a, the coupled solves and the divergence analysis."""
    import numpy as np

    from flexwing.analysis.divergence import aero_stiffness, divergence, linear_divergence
    from flexwing.cases import ricketts_doggett
    from flexwing.coupling import Flow, aero_loads, aircraft_maps, static_aeroelastic
    from flexwing.structure.assembly import reference_state

    def best(fn, repeat):
        times = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            out = fn()
            times.append(time.perf_counter() - t0)
        return min(times), out

    wing = ricketts_doggett(-15, n_elements=10, m_chordwise=4, n_span_per_element=8)
    maps = aircraft_maps(wing)
    state = reference_state(wing.structure)
    aero_loads(wing, maps, state, Flow(50.0, 0.01, 1.0))  # compile the kernels
    print(f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', '(unset)')}")
    n_rings = sum(m.shape[0] - 1 for m in maps) * (maps[0].shape[1] - 1)
    print(f"-15 deg wing: {wing.structure.n_dof} beam DOFs, {n_rings} lattice rings")
    t, _ = best(lambda: aero_loads(wing, maps, state, Flow(50.0, 0.01, 1.0)), repeat)
    print(f"  steady VLM loads on the beam        {t * 1e3:9.1f} ms")
    t, K_a = best(lambda: aero_stiffness(wing), 1)
    print(f"  aero stiffness K_a (FD, {K_a.shape[1]} DOFs)   {t:9.2f} s")
    q_D = linear_divergence(wing, K_a).q_divergence_pa
    V = float(np.sqrt(2 * 0.6 * q_D))
    t, r = best(lambda: static_aeroelastic(wing, V, 1.0), repeat)
    print(f"  static coupled solve, fixed point    {t:9.2f} s  ({r.iterations} load iterations)")
    t, r = best(lambda: static_aeroelastic(wing, V, 1.0, method="newton"), 1)
    print(f"  static coupled solve, Newton (FD)    {t:9.2f} s  ({r.iterations} Newton iterations)")
    t, r = best(lambda: static_aeroelastic(wing, V, 1.0, method="newton", aero_stiffness=K_a), 1)
    print(f"  static coupled solve, Newton (K_a)   {t:9.2f} s  ({r.iterations} Newton iterations)")
    t, r = best(lambda: static_aeroelastic(wing, V, 1.0, method="quasi-newton"), repeat)
    print(f"  static coupled solve, quasi-Newton   {t:9.2f} s  ({r.iterations} load iterations)")
    t, d = best(lambda: divergence(wing), 1)
    print(f"  divergence analysis (linear + DI)    {t:9.2f} s  ({len(d.points)} static solutions)")
    print(f"  q_D DI {d.q_divergence_pa:.1f} Pa, linear {d.q_divergence_linear_pa:.1f} Pa")


SHARPY_PAZY_S = 11.1  # SHARPy 2.4 StaticCoupled, Pazy M16 N64, on the Zen 3 machine (issue 19)
SHARPY_PAZY_TIP_Z = 0.20343  # m, tests/fixtures/sharpy/README.md
TARGET_S = 1.0


def pazy(repeat: int) -> None:
    """The Pazy wing on SHARPy's discretisation: CPU and wall of the static coupled solve."""
    from pathlib import Path

    import numpy as np

    from flexwing.coupling import static_aeroelastic
    from flexwing.io.sharpy import import_case

    imported = import_case(Path(__file__).parents[1] / "tests/fixtures/sharpy/pazy", refine=1)
    f = imported.flight
    wing = imported.aircraft()
    rings = sum(s.m_chordwise * (len(s.nodes) - 1) for s in wing.surfaces)
    n_span = sum(len(s.nodes) - 1 for s in wing.surfaces)
    print(
        f"Pazy (SHARPy's case, refine=1): {len(wing.structure.elements)} elements, "
        f"{wing.surfaces[0].m_chordwise} x {n_span} lattice ({rings} rings), "
        f"{f.speed_ms:g} m/s, alpha {f.alpha_deg:.3g} deg, rho {f.rho:g}, gravity {f.gravity:g}"
    )

    def solve(method: str):
        return static_aeroelastic(
            wing, f.speed_ms, f.alpha_deg, f.rho, method=method, gravity_A=(0, 0, -f.gravity)
        )

    solve("quasi-newton")  # compile the kernels
    methods = ("fixed-point", "quasi-newton")
    times = {m: [] for m in methods}
    for _ in range(repeat):  # interleaved
        for m in methods:
            c0, w0 = time.process_time(), time.perf_counter()
            r = solve(m)
            times[m].append((time.process_time() - c0, time.perf_counter() - w0, r))
    print(f"  load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs; min of {repeat}")
    for m in methods:
        cpu = min(t[0] for t in times[m])
        wall = min(t[1] for t in times[m])
        r = times[m][-1][2]
        tip = r.tip_displacement_A[2]
        off = 100 * (tip / SHARPY_PAZY_TIP_Z - 1)
        print(
            f"  {m:13s} CPU {cpu:6.3f} s  wall {wall:6.3f} s  {r.iterations:3d} load iterations"
            f"  tip z {tip:.5f} m (SHARPy {SHARPY_PAZY_TIP_Z}, {off:+.1f} %)\n"
            f"  {'':13s} target {TARGET_S:g} s: CPU/target {cpu / TARGET_S:.2f}, wall/target "
            f"{wall / TARGET_S:.2f}; SHARPy {SHARPY_PAZY_S} s (Zen 3 machine) is "
            f"{SHARPY_PAZY_S / cpu:.1f}x the CPU, {SHARPY_PAZY_S / wall:.1f}x the wall"
        )
    a, b = (times[m][-1][2].state.as_vector(wing.structure) for m in methods)
    print(f"  the two answers differ by {np.abs(a - b).max() / np.abs(a).max():.1e} of max |q|")


if __name__ == "__main__":
    main()
