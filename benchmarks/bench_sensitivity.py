"""Cost of the flutter-onset gradient against one flutter analysis and against finite differences.

R&D wing (full-order model, every free DOF; ``--n-modes N`` the modal model, the modes' change
included), gradient with respect to GJ and EI2 per element and
the mass per length (2 n_elements + 1 variables). Prints the minimum over ``--repeat``
interleaved runs of: the model build, one flutter analysis (tracking and bisection), the Newton
refinement of the onset, the gradient (analysis/sensitivity.py Eq. O), and one central-difference
point (the changed case's model rebuilt and its onset solved warm from the design point's root);
the cost of central differences is 2 x (variables) such points. Run with threads = 1:

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 python benchmarks/bench_sensitivity.py

``--free``: the same for the SFW's first free-flight onset (10 x 4 mesh, 8 modes, wake 5
chords) with respect to 41 variables (GJ, EI2, mass per length and inertia per element of both
wings together, and the masses' span position): one ``free_flight_stability`` against
``free_onset_gradient`` with its default method ``exact`` (two model builds a variable about
the moved trim, 3 for the position), so its cost is ~2 x 41 builds, printed against the target
(3 x one analysis) and against finite differences of whole analyses (82). The analysis is timed
on two grids: ``--speeds`` (default 30:90:5, the 13 speeds of the docs' ``flutter --free`` runs:
the realistic one, the figure against the target) and the 2-speed bracket 38:42:4 the onset's
search uses (the cheapest analysis that finds it). The analysis runs serially (``workers=1``:
its default process pool lives on between calls, so its workers' CPU would not be counted);
CPU seconds of this process and finished children; minimum of ``--repeat`` interleaved runs;
the onset is found once.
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


def one_run(
    aircraft, variables, speeds, wake_chords: float, n_modes: int | None = None
) -> dict[str, tuple[float, float]]:
    """(CPU, wall) seconds of every step of one gradient (``n_modes``: the modal model, the
    modes' change included: its bordered systems and the full-order T_f in the gradient)."""
    t = [(time.process_time(), time.perf_counter())]
    model = S.flutter_model(aircraft, n_modes, wake_chords)
    t.append((time.process_time(), time.perf_counter()))
    res = flutter_analysis(aircraft, speeds, 1.0, n_modes, wake_chords, model=model)
    t.append((time.process_time(), time.perf_counter()))
    first = first_flutter(res.instabilities)
    onset = S.solve_onset(model, 1.0, first.speed_ms, 2j * np.pi * first.frequency_hz)
    t.append((time.process_time(), time.perf_counter()))
    change = None if n_modes is None else S.mode_change(model, aircraft, onset, 1.0, wake_chords,
                                                        0.01)  # fmt: skip
    S.onset_gradient(model, aircraft, onset, variables, 1.0, wake_chords, change)
    t.append((time.process_time(), time.perf_counter()))
    S.onset_gradient(model, aircraft, onset, variables, 1.0, wake_chords)
    t.append((time.process_time(), time.perf_counter()))
    changed = S.apply_design(aircraft, {variables[0].path: 1.0001})
    m = S.flutter_model(changed, n_modes, wake_chords)
    S.solve_onset(m, 1.0, onset.speed_ms, onset.point.lam, onset.point.v)
    t.append((time.process_time(), time.perf_counter()))
    names = ("model", "flutter_analysis", "onset_newton", "gradient", "gradient_frozen",
             "fd_point")  # fmt: skip
    steps = [tuple(np.subtract(b, a)) for a, b in zip(t[:-1], t[1:], strict=True)]
    tags = {"V_F": (onset.speed_ms,) * 2, "n": (model.n,) * 2}
    return dict(zip(names, steps, strict=True)) | tags


def _cpu() -> float:
    """CPU seconds of this process and its finished children."""
    ch = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.process_time() + ch.ru_utime + ch.ru_stime


def _grid(text: str) -> np.ndarray:
    """Speeds from ``lo:hi:step`` (hi included)."""
    lo, hi, step = (float(x) for x in text.split(":"))
    return np.arange(lo, hi + 0.5 * step, step)


def free_run(repeat: int, grid_text: str) -> None:
    """The free-flight onset's gradient against one free-flight analysis (``--free``)."""
    from flexwing.analysis.free_flight import free_flight_stability

    aircraft = get_case("sfw", {"n_elements": 10, "m_chordwise": 4})
    paths = [f"beams.*.{w}[*]" for w in ("stiffness.GJ", "stiffness.EI2", "mass_per_length",
                                         "inertia")] + ["mass_span_fraction"]  # fmt: skip
    variables = S.parse_variables(aircraft, paths)
    bracket, grid = np.array([38.0, 42.0]), _grid(grid_text)
    onset, _ = S.free_flight_onset(aircraft, 0, bracket, 1.225, 8, 5.0)
    best: dict[str, list[float]] = {}
    for _ in range(repeat):
        for k, speeds in (("analysis_grid", grid), ("analysis_2", bracket)):
            c0, w0 = _cpu(), time.perf_counter()
            free_flight_stability(aircraft, speeds, 1.225, 8, 5.0, tol_ms=1e-7, workers=1)
            cw = (_cpu() - c0, time.perf_counter() - w0)
            best[k] = [min(a, b) for a, b in zip(best.get(k, cw), cw, strict=True)]
        c0, w0 = _cpu(), time.perf_counter()
        S.free_onset_gradient(aircraft, onset, variables, 1.225, 5.0)
        cw = (_cpu() - c0, time.perf_counter() - w0)
        best["gradient"] = [min(a, b) for a, b in zip(best.get("gradient", cw), cw, strict=True)]
    n = len(variables)
    print(f"load average {os.getloadavg()[0]:.1f}; SFW free flight, {n} variables, "
          f"V_1 = {onset.speed_ms:.4f} m/s, {len(onset.v)} states; min of {repeat}")  # fmt: skip
    labels = {"analysis_grid": f"analysis {grid_text} ({len(grid)} speeds)",
              "analysis_2": "analysis 38:42:4 (2 speeds)", "gradient": "gradient"}  # fmt: skip
    for k, label in labels.items():
        print(f"  {label:32s} {best[k][0]:8.2f} CPU-s {best[k][1]:8.2f} s wall")
    for k in ("analysis_grid", "analysis_2"):
        cpu, wall = (best["gradient"][i] / best[k][i] for i in (0, 1))
        print(f"  gradient / {labels[k]} = {cpu:.2f} CPU, {wall:.2f} wall (target < 3: "
              f"{'met' if cpu < 3 else 'NOT met'})")  # fmt: skip
    print(f"  finite differences: {2 * n} analyses = {2 * n * best['analysis_grid'][0]:.0f} CPU-s "
          f"on {grid_text}, {2 * n * best['analysis_2'][0]:.0f} on the 2-speed grid")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--free", action="store_true", help="the SFW free-flight onset instead")
    ap.add_argument("--n-elements", type=int, default=20)
    ap.add_argument("--m-chordwise", type=int, default=4)
    ap.add_argument("--wake-chords", type=float, default=5.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--n-modes", type=int, default=None, help="the modal model [full order]")
    ap.add_argument("--speeds", default="30:90:5", help="--free: the analysis's grid lo:hi:step")
    a = ap.parse_args()
    if a.free:
        return free_run(a.repeat, a.speeds)
    aircraft = get_case(
        "ricketts-doggett", {"n_elements": a.n_elements, "m_chordwise": a.m_chordwise}
    )
    paths = ["beams.0.stiffness.GJ[*]", "beams.0.stiffness.EI2[*]", "beams.0.mass_per_length"]
    variables = S.parse_variables(aircraft, paths)
    speeds = np.arange(40.0, 101.0, 10.0)
    runs = [one_run(aircraft, variables, speeds, a.wake_chords, a.n_modes)
            for _ in range(a.repeat)]  # fmt: skip
    best = {k: tuple(min(r[k][i] for r in runs) for i in (0, 1)) for k in runs[0]}
    n_var = len(variables)
    kind = "full order" if a.n_modes is None else f"{a.n_modes} modes, their change exact"
    print(f"load average {os.getloadavg()[0]:.1f}; {kind}; {n_var} variables, {best['n'][0]} DOFs, "
          f"V_F = {best['V_F'][0]:.4f} m/s; min of {a.repeat}")  # fmt: skip
    for k in ("model", "flutter_analysis", "onset_newton", "gradient", "gradient_frozen",
              "fd_point"):  # fmt: skip
        print(f"  {k:18s} {best[k][0]:8.3f} CPU-s {best[k][1]:8.3f} s wall")
    for i, clock in ((0, "CPU"), (1, "wall")):
        r = (best["onset_newton"][i] + best["gradient"][i]) / best["flutter_analysis"][i]
        print(f"  gradient / flutter analysis = {r:.3f} {clock} (target < 3: "
              f"{'met' if r < 3 else 'NOT met'})")  # fmt: skip
    fd = 2 * n_var * best["fd_point"][0]
    print(f"  central differences: {2 * n_var} points, {fd:.1f} CPU-s warm-started "
          f"({2 * n_var * best['flutter_analysis'][0]:.0f} CPU-s as flutter analyses)")  # fmt: skip


if __name__ == "__main__":
    main()
