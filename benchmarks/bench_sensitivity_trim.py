"""Free-flight onset gradient by method: today's differences of the re-trimmed model ("fd")
against the trim's sensitivity by the implicit function theorem ("ift": the models about the
moved trim, modes rebuilt, no re-trim) and "exact" (the fixed-trim structure and its modes' change
exact, the trim's part by the model about the moved trim).

SFW 10 x 4 mesh, 8 modes, wake 5 chords, speeds 38:42:4, the 41 variables of
``bench_sensitivity.py --free`` (GJ, EI2, mass per length, inertia per element of both wings,
mass_span_fraction). The onset is found once; then each method's gradient is timed, CPU
seconds (time.process_time, this process: the gradient runs no worker), minimum of
``--repeat`` interleaved runs; the ratio to "fd" is printed with the target (< 1) and the largest
relative difference of each method's gradient from "fd-polished" (fd with every rebuilt model's
modes refined to round-off; target 1e-6: at the default re-trim tolerance 1e-9 its per-element
trim rate is ~1e-10 / h off, 3.8e-3 of mass_per_length[7]; ``--retrim-tol 1e-12`` where the
trims converge there, e.g. ``--variables three``). Run with threads = 1:

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 NUMBA_NUM_THREADS=1 \
        python benchmarks/bench_sensitivity_trim.py [--variables three] [--verbose]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from flexwing.analysis import sensitivity as S
from flexwing.cases import get_case


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--variables", default="all", choices=("all", "three"))
    ap.add_argument("--verbose", action="store_true", help="every variable's three derivatives")
    ap.add_argument("--retrim-tol", type=float, default=S.RETRIM_TOL,
                    help="the re-trims' tolerance (1e-12: fd's per-element trim rate right, "
                    "but some designs' trims do not converge there)")  # fmt: skip
    a = ap.parse_args()
    S.RETRIM_TOL = a.retrim_tol
    aircraft = get_case("sfw", {"n_elements": 10, "m_chordwise": 4})
    paths = ([f"beams.*.{w}[*]" for w in ("stiffness.GJ", "stiffness.EI2", "mass_per_length",
                                          "inertia")] + ["mass_span_fraction"]
             if a.variables == "all" else
             ["mass_span_fraction", "lumped_masses.*.mass", "beams.*.stiffness.GJ"])  # fmt: skip
    variables = S.parse_variables(aircraft, paths)
    onset, _ = S.free_flight_onset(aircraft, 0, np.array([38.0, 42.0]), 1.225, 8, 5.0)
    best: dict[str, float] = {}
    grads: dict[str, np.ndarray] = {}
    runs = [(m, m, None) for m in S.FREE_METHODS] + [("fd-polished", "fd", True)]
    for _ in range(a.repeat):
        for label, m, polish in runs:
            t = time.process_time()
            g = S.free_onset_gradient(aircraft, onset, variables, 1.225, 5.0, method=m,
                                      polish=polish)[0]  # fmt: skip
            best[label] = min(best.get(label, np.inf), time.process_time() - t)
            grads[label] = np.asarray(g)
    print(f"load average {os.getloadavg()[0]:.1f}; SFW free flight, {len(variables)} variables, "
          f"V_1 = {onset.speed_ms:.4f} m/s, {len(onset.v)} states; gradient CPU s (min of "
          f"{a.repeat}); accuracy against fd-polished (re-trimmed differences, every model's "
          "modes refined to round-off)")  # fmt: skip
    ref = grads["fd-polished"]
    scale = np.maximum(np.abs(ref), 1e-3 * np.abs(ref).max())
    for label, *_ in runs:
        r = best[label] / best["fd"]
        rel = np.abs(grads[label] - ref) / scale
        k = int(np.argmax(rel))
        print(f"  {label:11s} {best[label]:8.2f} CPU-s  ratio to fd {r:.3f} (target < 1: "
              f"{'met' if r < 1 else 'NOT met'})  max |g - g_ref| / |g_ref| {rel[k]:.1e} at "
              f"{variables[k].path} ({grads[label][k]:.8g} vs {ref[k]:.8g}; target 1e-6: "
              f"{'met' if rel[k] <= 1e-6 else 'NOT met'})")  # fmt: skip
    if a.verbose:
        for i, v in enumerate(variables):
            each = "  ".join(f"{m} {grads[m][i]: .10g}" for m, *_ in runs)
            print(f"    {v.path:36s} {each}")


if __name__ == "__main__":
    main()
