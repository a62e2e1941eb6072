"""Cost of the flutter-onset gradient against one flutter analysis and against finite differences.

R&D wing (full-order model, every free DOF), gradient with respect to GJ and EI2 per element and
the mass per length (2 n_elements + 1 variables). Prints the minimum over ``--repeat``
interleaved runs of: the model build, one flutter analysis (tracking and bisection), the Newton
refinement of the onset, the gradient (analysis/sensitivity.py Eq. O), and one central-difference
point (the changed case's model rebuilt and its onset solved warm from the design point's root);
the cost of central differences is 2 x (variables) such points. Run with threads = 1:

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 python benchmarks/bench_sensitivity.py

``--free``: the same for the SFW's first free-flight onset (10 x 4 mesh, 8 modes, wake 5
chords) with respect to 41 variables (GJ, EI2, mass per length and inertia per element of both
wings together, and the masses' span position): one ``free_flight_stability`` against
``free_onset_gradient`` with its default method ``exact`` (the re-trimmed model's two builds a
variable and the modes' change from them, 3 for the position), so its cost is ~2 x 41 builds,
printed against the target (3 x one analysis) and against finite differences of whole analyses (82).
CPU seconds include the analysis's worker processes (RUSAGE_CHILDREN).
"""

from __future__ import annotations

import argparse
import os
import resource
import time

import numpy as np

from flexwing.analysis import sensitivity as S
from flexwing.analysis.crossings import first_flutter
from flexwing.analysis.flutter import flutter_analysis
from flexwing.cases import get_case


def one_run(aircraft, variables, speeds, wake_chords: float) -> dict[str, float]:
    """Wall times (s) of every step of one gradient."""
    t = [time.perf_counter()]
    model = S.flutter_model(aircraft, None, wake_chords)
    t.append(time.perf_counter())
    res = flutter_analysis(aircraft, speeds, 1.0, None, wake_chords, model=model)
    t.append(time.perf_counter())
    first = first_flutter(res.instabilities)
    onset = S.solve_onset(model, 1.0, first.speed_ms, 2j * np.pi * first.frequency_hz)
    t.append(time.perf_counter())
    S.onset_gradient(model, aircraft, onset, variables)
    t.append(time.perf_counter())
    changed = S.apply_design(aircraft, {variables[0].path: 1.0001})
    m = S.flutter_model(changed, None, wake_chords)
    S.solve_onset(m, 1.0, onset.speed_ms, onset.point.lam, onset.point.v)
    t.append(time.perf_counter())
    names = ("model", "flutter_analysis", "onset_newton", "gradient", "fd_point")
    return dict(zip(names, np.diff(t), strict=True)) | {"V_F": onset.speed_ms, "n": model.n}


def _cpu() -> float:
    """CPU seconds of this process and its finished children."""
    ch = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.process_time() + ch.ru_utime + ch.ru_stime


def free_run(repeat: int) -> None:
    """The free-flight onset's gradient against one free-flight analysis (``--free``)."""
    from flexwing.analysis.free_flight import free_flight_stability

    aircraft = get_case("sfw", {"n_elements": 10, "m_chordwise": 4})
    paths = [f"beams.*.{w}[*]" for w in ("stiffness.GJ", "stiffness.EI2", "mass_per_length",
                                         "inertia")] + ["mass_span_fraction"]  # fmt: skip
    variables = S.parse_variables(aircraft, paths)
    speeds = np.array([38.0, 42.0])
    best: dict[str, list[float]] = {}
    for _ in range(repeat):
        c0, w0 = _cpu(), time.perf_counter()
        free_flight_stability(aircraft, speeds, 1.225, 8, 5.0, tol_ms=1e-7)
        c1, w1 = _cpu(), time.perf_counter()
        onset, _ = S.free_flight_onset(aircraft, 0, speeds, 1.225, 8, 5.0)
        c2, w2 = _cpu(), time.perf_counter()
        S.free_onset_gradient(aircraft, onset, variables, 1.225, 5.0)
        c3, w3 = _cpu(), time.perf_counter()
        for k, cw in (("analysis", (c1 - c0, w1 - w0)), ("gradient", (c3 - c2, w3 - w2))):
            best[k] = [min(a, b) for a, b in zip(best.get(k, cw), cw, strict=True)]
    n = len(variables)
    print(f"load average {os.getloadavg()[0]:.1f}; SFW free flight, {n} variables, "
          f"V_1 = {onset.speed_ms:.4f} m/s, {len(onset.v)} states")  # fmt: skip
    for k in ("analysis", "gradient"):
        print(f"  {k:18s} {best[k][0]:8.2f} CPU-s {best[k][1]:8.2f} s wall")
    ratio = best["gradient"][0] / best["analysis"][0]
    print(f"  gradient / free-flight analysis = {ratio:.2f} CPU (target < 3: "
          f"{'met' if ratio < 3 else 'NOT met'}); finite differences: {2 * n} analyses "
          f"= {2 * n * best['analysis'][0]:.0f} CPU-s")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--free", action="store_true", help="the SFW free-flight onset instead")
    ap.add_argument("--n-elements", type=int, default=20)
    ap.add_argument("--m-chordwise", type=int, default=4)
    ap.add_argument("--wake-chords", type=float, default=5.0)
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    if a.free:
        return free_run(a.repeat)
    aircraft = get_case(
        "ricketts-doggett", {"n_elements": a.n_elements, "m_chordwise": a.m_chordwise}
    )
    paths = ["beams.0.stiffness.GJ[*]", "beams.0.stiffness.EI2[*]", "beams.0.mass_per_length"]
    variables = S.parse_variables(aircraft, paths)
    speeds = np.arange(40.0, 101.0, 10.0)
    runs = [one_run(aircraft, variables, speeds, a.wake_chords) for _ in range(a.repeat)]
    best = {k: min(r[k] for r in runs) for k in runs[0]}
    n_var = len(variables)
    print(f"load average {os.getloadavg()[0]:.1f}; {n_var} variables, {best['n']} DOFs, "
          f"V_F = {best['V_F']:.4f} m/s")  # fmt: skip
    for k in ("model", "flutter_analysis", "onset_newton", "gradient", "fd_point"):
        print(f"  {k:18s} {best[k]:8.3f} s")
    grad = best["onset_newton"] + best["gradient"]
    print(f"  gradient / flutter analysis = {grad / best['flutter_analysis']:.3f} (target < 3)")
    fd = 2 * n_var * best["fd_point"]
    print(f"  central differences: {2 * n_var} points, {fd:.1f} s warm-started "
          f"({2 * n_var * best['flutter_analysis']:.0f} s as flutter analyses)")  # fmt: skip


if __name__ == "__main__":
    main()
