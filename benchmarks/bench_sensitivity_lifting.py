"""Cost of the clamped flutter-onset gradient about the static aeroelastic equilibrium at an
incidence (``flexwing sensitivity --of flutter_speed --deformed --alpha``) against one flutter
analysis about the same reference (``flutter_analysis(..., deformed=True)``: an equilibrium and
a model at every speed it visits) and against central differences of re-solved analyses.

R&D 0 deg wing, n_elements = 10, m_chordwise = 4, wake 5 chords, rho = 1, alpha 3 deg, speeds
40:60:10, full order; 41 variables (GJ, EI2, mass per length and inertia per element, and the
whole-beam GJ). The gradient is the onset's refinement about the moving equilibrium
(``lifting_onset``: secant on the speed, the coupled tangent J, dq*/dV) plus
``lifting_onset_gradient`` (per variable: the fixed-reference part exact, dq*/dp by one solve
with J, and 2 model builds about the moved reference). CPU seconds (threads = 1), minimum of
``--repeat`` interleaved runs:

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 NUMBA_NUM_THREADS=1 \
        python benchmarks/bench_sensitivity_lifting.py
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from flexwing.analysis import sensitivity as S
from flexwing.analysis.crossings import first_flutter
from flexwing.analysis.flutter import flutter_analysis
from flexwing.cases import get_case

TARGET = 3.0  # issue 16: the gradient of one onset below 3 x one flutter analysis


def clock() -> tuple[float, float]:
    return time.process_time(), time.perf_counter()


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--n-elements", type=int, default=10)
    ap.add_argument("--alpha", type=float, default=3.0)
    args = ap.parse_args()
    rd = get_case("ricketts-doggett", {"n_elements": args.n_elements, "m_chordwise": 4})
    paths = [f"beams.0.{p}[*]" for p in ("stiffness.GJ", "stiffness.EI2", "mass_per_length",
                                          "inertia")] + ["beams.0.stiffness.GJ"]  # fmt: skip
    variables = S.parse_variables(rd, paths)
    speeds, best = [40.0, 50.0, 60.0], {}
    for _ in range(args.repeat):
        t0 = clock()
        res = flutter_analysis(rd, speeds, 1.0, None, 5.0, alpha_deg=args.alpha, deformed=True)
        t1 = clock()
        first = first_flutter(res.instabilities)
        on = S.lifting_onset(rd, 1.0, first.speed_ms, 2j * np.pi * first.frequency_hz,
                             args.alpha, 5.0)  # fmt: skip
        t2 = clock()
        S.lifting_onset_gradient(on, variables)
        t3 = clock()
        p = variables[0].path
        S.lifting_onset(S.apply_design(rd, {p: 1.0001}), 1.0, on.speed_ms, on.point.lam,
                        args.alpha, 5.0)  # fmt: skip
        t4 = clock()
        for name, (a, b) in {"analysis": (t0, t1), "onset": (t1, t2), "gradient": (t2, t3),
                             "fd_point": (t3, t4)}.items():  # fmt: skip
            step = np.subtract(b, a)
            best[name] = np.minimum(best.get(name, step), step)
    load = os.getloadavg()[0]
    n = on.reference.model.n
    print(f"load average {load:.1f}; R&D n_elements={args.n_elements}, {n} DOFs, alpha "
          f"{args.alpha:g} deg about the static equilibrium, V_F = {on.speed_ms:.6f} m/s, "
          f"{len(variables)} variables; min of {args.repeat}")  # fmt: skip
    for name, (cpu, wall) in best.items():
        print(f"  {name:<10} {cpu:8.3f} CPU-s {wall:8.3f} s wall")
    for k, what in ((0, "CPU"), (1, "wall")):
        r = (best["onset"][k] + best["gradient"][k]) / best["analysis"][k]
        ok = "met" if r < TARGET else "NOT met"
        print(
            f"  (onset + gradient) / flutter analysis = {r:.3f} {what} (target < {TARGET:g}: {ok})"
        )
    fd = 2 * len(variables) * best["fd_point"][0]
    print(
        f"  central differences: {2 * len(variables)} re-solved onsets = {fd:.1f} CPU-s warm-"
        f"started ({2 * len(variables) * best['analysis'][0]:.0f} CPU-s as flutter analyses)"
    )


if __name__ == "__main__":
    main()
