"""Nonlinear beam dynamics: wall time per Newmark step against the number of elements.

The elbow cantilever of benchmarks.md B4 (dt = 0.05, alpha = 0.01) meshed with 10 to 1000
elements, run over the loading ramp (large motion, 3 Newton iterations a step); prints the time
per step, per Newton iteration, the ratio to the previous mesh and the growth exponent p of a
least-squares fit t ~ n^p. Run: python benchmarks/bench_beam_dynamics.py [--steps 10]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from flexwing.model import (
    NodalLoad,
    beam_from_table,
    build_structure,
    sectional_mass,
    sectional_stiffness,
)
from flexwing.structure.body_frame import simulate_structure


def elbow(n_elements: int):
    """B4 elbow with n_elements / 2 elements per leg."""
    n = max(n_elements // 2, 1)
    S = sectional_stiffness(1e6, 1e6, 1e6, 1e3, 1e3, 1e3)
    M = sectional_mass(1.0, inertia_cg_B=(20.0, 10.0, 10.0))
    leg1 = beam_from_table("leg1", (0, 0, 0), (0, 10, 0), n, S, M, e2_hint_A=(1, 0, 0))
    leg2 = beam_from_table("leg2", (0, 10, 0), (-10, 10, 0), n, S, M, e2_hint_A=(0, 1, 0))
    load = NodalLoad(n, force_A=np.array([0.0, 0.0, 50.0]))
    return build_structure([leg1, leg2], clamped_nodes=[0], loads=[load])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=10)
    ap.add_argument("--sizes", type=int, nargs="+", default=[10, 30, 100, 300, 1000])
    args = ap.parse_args()
    print(f"{'elements':>9} {'DOFs':>7} {'s/step':>9} {'ms/iter':>9} {'ratio':>7}")
    times = []
    for n in args.sizes:
        s = elbow(n)
        t0 = time.perf_counter()
        r = simulate_structure(s, args.steps * 0.05, 0.05, load_history=lambda t: t, progress=False)
        wall = time.perf_counter() - t0
        per_step = wall / args.steps
        per_iter = wall / sum(r.iterations)
        ratio = per_step / times[-1] if times else float("nan")
        times.append(per_step)
        print(
            f"{s.n_elements:>9} {s.n_dof:>7} {per_step:>9.4f} {1e3 * per_iter:>9.2f} {ratio:>7.2f}"
        )
    p = np.polyfit(np.log(args.sizes), np.log(times), 1)[0]
    print(f"growth exponent p (t ~ n^p): {p:.2f}")


if __name__ == "__main__":
    main()
