"""Moving-frame free flight: wall time per Newmark step against the number of beam elements.

The free beam of benchmarks.md B5 (spin about a non-principal axis plus two elastic modal
velocities) meshed with 10 to 1000 elements, dt = T1/40, alpha = 0, integrated with
``body_frame.simulate_free_flight`` and, for comparison, with ``dynamic.simulate_structure``
(the inertial-frame integrator until issue 17; now the same moving-frame integrator through the
public entry point, with its history rows and 1e-9 Newton tolerance); prints the time per step
and per Newton iteration of both and the growth exponent p of a least-squares fit t ~ n^p. Run:
python benchmarks/bench_body_frame.py [--steps 10] [--sizes 10 30 100 300 1000]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from flexwing.model import beam_from_table, build_structure, sectional_mass, sectional_stiffness
from flexwing.structure.body_frame import (
    initial_from_inertial,
    simulate_free_flight,
    simulate_structure,
)
from flexwing.structure.modal import modal_analysis


def free_beam(n_elements: int):
    """B5 beam: unit length, EA = GA = 1e4, EI = 50, GJ = 80, m = 1 kg/m."""
    S = sectional_stiffness(1e4, 1e4, 1e4, 50.0, 50.0, 80.0)
    M = sectional_mass(1.0, inertia_cg_B=(0.02, 0.01, 0.01))
    b = beam_from_table("b", (-0.5, 0, 0), (0.5, 0, 0), n_elements, S, M, e2_hint_A=(0, 1, 0))
    return build_structure([b])


def b5_motion(s):
    """Inertial nodal velocities of B5 and the first elastic period."""
    modes = modal_analysis(s, n_modes=2)
    omega = np.array([0.3, 0.5, 2.0])
    y = np.zeros((s.n_nodes, 6))
    y[:, :3] = np.array([0.1, -0.2, 0.05]) + np.cross(omega, s.node_pos_A)
    y[:, 3:] = omega
    y0 = y.ravel() + 0.5 * modes.shapes[:, 6] + 0.3 * modes.shapes[:, 7]
    return y0, 1.0 / modes.frequencies_hz[6]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=10)
    ap.add_argument("--sizes", type=int, nargs="+", default=[10, 30, 100, 300, 1000])
    args = ap.parse_args()
    print(
        f"{'elements':>9} {'DOFs':>7} {'frame s/step':>13} {'ms/iter':>9} "
        f"{'inertial s/step':>16} {'ms/iter':>9}"
    )
    times = []
    for n in args.sizes:
        s = free_beam(n)
        y0, period = b5_motion(s)
        dt = period / 40
        t0 = time.perf_counter()
        r = simulate_free_flight(s, args.steps * dt, dt, initial_from_inertial(s, y0))
        wall = time.perf_counter() - t0
        t0 = time.perf_counter()
        ri = simulate_structure(
            s, args.steps * dt, dt, alpha=0.0, initial_velocity=y0, progress=False
        )
        wall_i = time.perf_counter() - t0
        times.append(wall / args.steps)
        print(
            f"{n:>9} {s.n_dof + 6:>7} {wall / args.steps:>13.4f} "
            f"{1e3 * wall / sum(r.iterations):>9.2f} {wall_i / args.steps:>16.4f} "
            f"{1e3 * wall_i / sum(ri.iterations):>9.2f}"
        )
    if len(times) > 1:
        p = np.polyfit(np.log(args.sizes), np.log(times), 1)[0]
        print(f"growth exponent of the moving-frame step time: {p:.2f}")


if __name__ == "__main__":
    main()
