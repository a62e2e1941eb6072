"""Static aeroelasticity of the -15 deg Ricketts & Doggett wing at the converged mesh
(10 beam elements x 8 lattice strips each, 4 chordwise panels; tests/validation/test_rd_divergence):
wall time of one steady VLM load evaluation, of one static coupled solve (fixed point and Newton)
at q = 0.6 q_D, alpha = 1 deg, and of the whole divergence analysis (linear + DI, 12 points).

Run: python benchmarks/bench_static_aeroelastic.py [--blas-threads N]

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
    args = parser.parse_args()
    if "numpy" in sys.modules:
        raise SystemExit("numpy already imported; run as a script")
    if args.blas_threads:
        os.environ["OPENBLAS_NUM_THREADS"] = args.blas_threads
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
    t, _ = best(lambda: aero_loads(wing, maps, state, Flow(50.0, 0.01, 1.0)), args.repeat)
    print(f"  steady VLM loads on the beam        {t * 1e3:9.1f} ms")
    t, K_a = best(lambda: aero_stiffness(wing), 1)
    print(f"  aero stiffness K_a (FD, {K_a.shape[1]} DOFs)   {t:9.2f} s")
    q_D = linear_divergence(wing, K_a).q_divergence_pa
    V = float(np.sqrt(2 * 0.6 * q_D))
    t, r = best(lambda: static_aeroelastic(wing, V, 1.0), args.repeat)
    print(f"  static coupled solve, fixed point    {t:9.2f} s  ({r.iterations} load iterations)")
    t, r = best(lambda: static_aeroelastic(wing, V, 1.0, method="newton"), 1)
    print(f"  static coupled solve, Newton (FD)    {t:9.2f} s  ({r.iterations} Newton iterations)")
    t, r = best(lambda: static_aeroelastic(wing, V, 1.0, method="newton", aero_stiffness=K_a), 1)
    print(f"  static coupled solve, Newton (K_a)   {t:9.2f} s  ({r.iterations} Newton iterations)")
    t, d = best(lambda: divergence(wing), 1)
    print(f"  divergence analysis (linear + DI)    {t:9.2f} s  ({len(d.points)} static solutions)")
    print(f"  q_D DI {d.q_divergence_pa:.1f} Pa, linear {d.q_divergence_linear_pa:.1f} Pa")


if __name__ == "__main__":
    main()
