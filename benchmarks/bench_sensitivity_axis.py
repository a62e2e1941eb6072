"""The exact elastic-axis derivative (analysis/sensitivity_geometry.py) against the central
differences of the rebuilt model it replaced: cost and accuracy.

Cost (default): the R&D wing at ``--n-elements`` (default 20: 120 DOFs, m_chordwise 4, wake 5
chords), elastic axis at 0.45 chord; for frequency:2, divergence_q and flutter_speed the CPU
and wall seconds of the elastic-axis part of the gradient, exact (dK, dM by complex steps, the
load-transfer rate D) against the differences it replaced (the model rebuilt at x +- 1e-3:
2 x (K, M), 2 x aero_stiffness, 2 x coupled_model on the design point's basis), minimum over
``--repeat`` interleaved runs, threads = 1. Prints each figure, the target (exact / replaced
< 1) and the ratio:

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 NUMBA_NUM_THREADS=1 \
        python benchmarks/bench_sensitivity_axis.py

``--study``: the step study of docs/sensitivity.md, |FD / exact - 1| of central differences of
fresh analyses (``apply_design``, the model and the onset rebuilt) at h = 1e-2 .. 1e-5 chord, on
the 6-element R&D wing at 0 deg (axis 0.45) and -15 deg (0.55): frequency:1..3, divergence_q,
flutter_speed and the flutter root d lambda / dx at the onset speed (the root of the fresh
model at the same speed, by the tracker's Newton).
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from flexwing.analysis import sensitivity as S
from flexwing.analysis.divergence import aero_stiffness
from flexwing.analysis.sensitivity_geometry import (
    generalised_transfer_rate,
    node_shift_rate,
)
from flexwing.analysis.stability import solve_root
from flexwing.cases import get_case
from flexwing.linear.assemble import coupled_model
from flexwing.structure.assembly import free_dofs, mass_matrix, reference_state, tangent_stiffness

EA = "beams.0.elastic_axis"
H_OLD = 1e-3  # the replaced differences' step (the former EA_STEP)
WAKE = 5.0
SPEEDS = np.arange(40.0, 101.0, 10.0)


def wing(n_elements: int, sweep: float, x: float):
    base = get_case("ricketts-doggett", {"n_elements": n_elements, "m_chordwise": 4,
                                         "sweep_deg": sweep})  # fmt: skip
    ac = S.apply_design(base, {EA: x})
    return ac, S.parse_variables(ac, [EA])[0]


def _pair(ac, v):
    return [S._moved_axis(ac, v, v.value + s * H_OLD) for s in (1, -1)]


def replaced(ac, v, model, onset) -> dict[str, float]:
    """The former elastic-axis derivative pieces: differences of the rebuilt model."""
    t = {}
    c = time.process_time()
    a, b = (x.structure for x in _pair(ac, v))
    dK = tangent_stiffness(a, reference_state(a)) - tangent_stiffness(b, reference_state(b))
    dM = mass_matrix(a) - mass_matrix(b)
    t["frequency (dK, dM)"] = time.process_time() - c
    c = time.process_time()
    Kp, Km = (aero_stiffness(x) for x in _pair(ac, v))
    t["divergence (+ dK_a)"] = t["frequency (dK, dM)"] + time.process_time() - c
    c = time.process_time()
    lam, V = onset.point.lam, onset.speed_ms
    Tp, Tm = (S._T(coupled_model(x, None, WAKE, model.alpha, basis=model.beam), lam, V, 1.0)
              for x in _pair(ac, v))  # fmt: skip
    t["flutter (+ dT)"] = time.process_time() - c
    del dK, dM, Kp, Km, Tp, Tm
    return t


def exact(ac, v, model, onset, K_a) -> dict[str, float]:
    """The exact pieces (sensitivity_geometry)."""
    t = {}
    free = free_dofs(ac.structure)
    c = time.process_time()
    dK, dM = S.matrix_derivatives(ac, v)
    t["frequency (dK, dM)"] = time.process_time() - c
    c = time.process_time()
    S._aero_stiffness_rate(ac, v, K_a, free)
    t["divergence (+ dK_a)"] = t["frequency (dK, dM)"] + time.process_time() - c
    c = time.process_time()
    lam, V = onset.point.lam, onset.speed_ms
    dK, dM = S.matrix_derivatives(ac, v)
    S._dT_dp(model, lam, V, dK, dM)
    rate = node_shift_rate(ac, v.beams)
    generalised_transfer_rate(model, ac, rate, np.exp(lam * model.dt(V)), WAKE)
    t["flutter (+ dT)"] = time.process_time() - c
    return t


def cost(n_elements: int, repeat: int) -> None:
    ac, v = wing(n_elements, 0.0, 0.45)
    model = S.flutter_model(ac, None, WAKE)
    r = S.flutter_sensitivity(ac, [v], SPEEDS, 1.0, None, WAKE)
    onset = S.solve_onset(model, 1.0, r.value, 2j * np.pi * r.extra["frequency_hz"])
    K_a = aero_stiffness(ac)
    best_old, best_new, wall = {}, {}, {}
    for _ in range(repeat):  # interleaved
        w = time.perf_counter()
        for k, x in replaced(ac, v, model, onset).items():
            best_old[k] = min(best_old.get(k, np.inf), x)
        wall["old"] = min(wall.get("old", np.inf), time.perf_counter() - w)
        w = time.perf_counter()
        for k, x in exact(ac, v, model, onset, K_a).items():
            best_new[k] = min(best_new.get(k, np.inf), x)
        wall["new"] = min(wall.get("new", np.inf), time.perf_counter() - w)
    print(f"load average {os.getloadavg()[0]:.1f}; R&D n_elements={n_elements}, {model.n} DOFs, "
          f"V_F = {r.value:.4f} m/s; elastic-axis part of the gradient, CPU s "
          f"(min of {repeat})")  # fmt: skip
    for k in best_old:
        ratio = best_new[k] / best_old[k]
        print(f"  {k:22s} exact {best_new[k]:8.4f}  replaced differences {best_old[k]:8.4f}  "
              f"ratio {ratio:.3f} (target < 1: {'met' if ratio < 1 else 'NOT met'})")  # fmt: skip
    print(f"  wall, all three: exact {wall['new']:.3f} s, replaced {wall['old']:.3f} s")


def _root(ac, V, lam, v0):
    m = S.flutter_model(ac, None, WAKE)
    return solve_root(m, V, 1.0, lam, v0, tol=1e-12).lam


def study() -> None:
    steps = (1e-2, 1e-3, 1e-4, 1e-5)
    print("|FD / exact - 1| of central differences of fresh analyses, h in chord fractions")
    print(f"{'case':8s} {'output':14s} {'exact':>14s} " + " ".join(f"{h:>8.0e}" for h in steps))
    for sweep, x in ((0.0, 0.45), (-15.0, 0.55)):
        ac, v = wing(6, sweep, x)
        outs = {f"frequency:{n}": {} for n in (1, 2, 3)} | {
            "divergence_q": {},
            "flutter_speed": {"speeds_ms": SPEEDS, "wake_chords": WAKE},
        }
        for of, o in outs.items():
            g = S.sensitivity(ac, of, [EA], **o).gradient[EA]
            rel = []
            for h in steps:
                f = [S.sensitivity(S.apply_design(ac, {EA: x + s * h}), of, ["beams.0.inertia"],
                                   **o).value for s in (1, -1)]  # fmt: skip
                rel.append((f[0] - f[1]) / (2 * h) / g - 1)
            print(f"RD {sweep:3.0f}   {of:14s} {g:14.7g} " + " ".join(f"{e:8.1e}" for e in rel))
        # the flutter root's derivative at the onset speed, Eq. (O)'s d lambda / dx
        model = S.flutter_model(ac, None, WAKE)
        r = S.flutter_sensitivity(ac, [v], SPEEDS, 1.0, None, WAKE)
        on = S.solve_onset(model, 1.0, r.value, 2j * np.pi * r.extra["frequency_hz"])
        dK, dM = S.matrix_derivatives(ac, v)
        lam, V = on.point.lam, on.speed_ms
        rate = node_shift_rate(ac, v.beams)
        dT = S._dT_dp(model, lam, V, dK, dM) - V * V * generalised_transfer_rate(
            model, ac, rate, np.exp(lam * model.dt(V)), WAKE
        )
        dlam = -np.vdot(on.left, dT @ on.point.v) / np.vdot(on.left, on.dT_dlam_v)
        rel = []
        for h in steps:
            lp, lm = (_root(S.apply_design(ac, {EA: x + s * h}), V, lam, on.point.v)
                      for s in (1, -1))  # fmt: skip
            rel.append(abs((lp - lm) / (2 * h) / dlam - 1))
        print(
            f"RD {sweep:3.0f}   {'d lambda/dx':14s} {dlam:14.6g} "
            + " ".join(f"{e:8.1e}" for e in rel)
        )


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n-elements", type=int, default=20)
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--study", action="store_true")
    a = p.parse_args()
    study() if a.study else cost(a.n_elements, a.repeat)
