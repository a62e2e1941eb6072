"""Beam solver scaling: assembly, static Newton solve and modal solve against the element count.

Prints the wall time of each for 100 to 10,000 elements and the growth exponent p of a
least-squares fit t ~ n^p (assembly should be linear, p ~ 1). Run: python benchmarks/bench_beam.py
"""

from __future__ import annotations

import argparse
import resource
import time

import numpy as np

from flexwing.model import (
    NodalLoad,
    beam_from_table,
    build_structure,
    sectional_mass,
    sectional_stiffness,
)
from flexwing.structure.assembly import internal_forces, reference_state, tangent_stiffness
from flexwing.structure.modal import modal_analysis
from flexwing.structure.static import solve_static


def cantilever(n: int):
    S = sectional_stiffness(1e8, 1e8, 1e8, 1.0, 1.0, 1.0)
    M = sectional_mass(1.0, inertia_cg_B=(1e-3, 1e-3, 1e-3))
    b = beam_from_table("b", (0, 0, 0), (1, 0, 0), n, S, M, e2_hint_A=(0, 1, 0))
    return build_structure([b], clamped_nodes=[0], loads=[NodalLoad(n, np.array([0, 0, -2.0]))])


def best_of(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--sizes", default="100,300,1000,3000,10000")
    args = ap.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    rows = []
    print(f"{'elements':>9} {'assembly s':>11} {'static s':>9} {'iters':>6} {'modal s':>9}")
    for n in sizes:
        s = cantilever(n)
        st = reference_state(s)
        t_asm = best_of(lambda s=s, st=st: (internal_forces(s, st), tangent_stiffness(s, st)), 3)
        t0 = time.perf_counter()
        r = solve_static(s)
        t_static = time.perf_counter() - t0
        t0 = time.perf_counter()
        modal_analysis(s, n_modes=10)
        t_modal = time.perf_counter() - t0
        rows.append((n, t_asm, t_static, t_modal))
        print(f"{n:9d} {t_asm:11.4f} {t_static:9.3f} {r.iterations:6d} {t_modal:9.3f}")
    a = np.array(rows)
    for j, name in ((1, "assembly"), (2, "static solve"), (3, "modal solve")):
        p = np.polyfit(np.log(a[:, 0]), np.log(a[:, j]), 1)[0]
        print(f"growth exponent of {name:13s}: {p:.2f}")
    per = a[-1, 1] / a[-1, 0] * 1e6
    print(f"assembly cost at {int(a[-1, 0])} elements: {per:.1f} us per element (forces + tangent)")
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak resident memory: {rss:.0f} MiB")


if __name__ == "__main__":
    main()
