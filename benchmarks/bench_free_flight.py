"""Free flight of the Swept Flying Wing in the moving body frame: time per coupled step.

The SFW trimmed at 30 m/s (rho = 1.225), a 1-deg elevon step on top of the trim held for the run
(so the sub-iterations have work to do), strong coupling, dt = c_root / (M V),
``coupling.body_frame_dynamic.simulate_free_flight_aeroelastic``. The two lattices of issue 19:

- HALE-sized: the lattice and beam of SHARPy's free-flying HALE run (112 bound + 560 wake
  panels, 16 elements): the SFW with 8 elements per wing, M = 7 chordwise rings and a 5-chord
  wake (35 wake rows x 16 spanwise), the lumped masses at 25 % span (8 elements need a mass
  fraction that is a multiple of 1/8; the case has no HALE of its own, and the SFW is the
  free-flying aircraft flexwing has, so this is the like-for-like size on the same physics);
- SFW default mesh: 20 elements per wing, M = 8, 10-chord wake (320 bound + 3200 wake panels).

Per lattice: the minimum over 3 interleaved runs of the CPU (time.process_time, run with
OMP/NUMBA/OPENBLAS threads = 1) and wall seconds per step, against the 50 ms target and SHARPy's
0.32 s per step of its HALE (SHARPy 2.4 on the Zen 3 machine of 23 Dec 2026, not re-run on the
Zen 5 of 24 Dec, where flexwing's own step is 2.4-2.6x faster; on the one machine the ratio was
5.7-6.5x for the SFW step and 17.8x for the HALE-sized one, docs/performance.md); sub-iterations
and Newton iterations per step. ``--mesh-study`` adds the older table: elements per wing 10,
20, 40 on M = 8 and M = 4, 8, 16 on 20 elements, with the peak memory (tracemalloc, a separate
2-step run: it slows Python severalfold). Numba compiles in a one-step warm-up run first. The
load average is printed: on a shared machine the wall-clock figures scale with it.
Where the time goes (CPU ms a step, threads = 1, load 6-12, per-function process_time; before
-> after the moving-frame kernels of structure.frame_kernels and the carried tangent):
- HALE-sized, 74 -> 35: beam Newton 48 -> 15 (10 residuals a step 4.0 -> 0.5 ms each: the
  momenta 0.8 ms, the rigid-body modes, frame attitude and accelerations 0.2-0.4 ms each, the
  load transfer 0.5 ms, all per-call numpy; the tangent 16 -> 8.5 ms, formed 1.1 -> 0.75 times a
  step), UVLM step 14 (far-wake velocity 3, bound LU 2, the rest near-wake velocity, Joukowski
  loads and the system build), lattice on the beam 3, history row 2, step start 1.3;
- SFW default, 137 -> 95: UVLM step 78 -> 71 (far-wake velocity 44-52: recomputed 2.5 times a
  step, the lattice moving 3e-7 to 4e-6 m between sub-iterations, above FAR_WAKE_RTOL's
  estimate; bound LU 7-10), beam Newton 47 -> 16, lattice 3;
- SFW default, with the wake reused under its Biot-Savart bound (aero.unsteady: the rows within
  3 chords and the distant rows, each with its bound, the sum against FAR_WAKE_RTOL of the
  wind; the bound admits the sub-iterations' largest motion, 4.7e-6 m, for the distant rows at
  2e-6 m/s against 3e-6, not for the rows within 3 chords; per-function process_time, load 4-6,
  minimum of 3, the code before -> after): UVLM step 66 -> 63 (wake velocity ~35 -> ~30: the
  rows within 3 chords 5 ms at 3 of the 3.7 passes a step, the distant rows 13 once a step;
  bound velocity at the mid-points 12-13 -> 9, summed directly on a factor's first use; bound
  AIC and LU 8; Joukowski loads 2.2; system build 1.9), beam Newton 15-17. The whole step,
  interleaved minimum of 3 at load 5.3-5.6: SFW default 76 -> 72 ms CPU, HALE-sized 27 -> 31
  (its 35-row wake: the tiers' extra kernel calls cost more than they save). What is left is
  the kernel's rate (3.3e8 evaluations/s) over the near rows at every pass, and the 3.6 passes.
Profile of 24 Dec (SFW default, 20 steps after the first, per-function process_time, threads
= 1, load 4; 76 ms a step, 3.19 passes, 9.1 Newton iterations): UVLM step 52 (wake velocity
32, 10 a pass; bound AIC and LU 8: refactorised at 2.6-3.3 of the passes, the two wings being
two surfaces, whose relative motion over the shortest panel side, 1e-5 to 2e-4, is tested
against BOUND_RTOL = 1e-6 where the strain alone is 1e-8 to 1e-5; bound velocity at the
mid-points 6.6; Joukowski 2.2), beam Newton 15 (residuals 0.5-0.64 ms, 9 a step; the tangent
8.4 ms at 0.65 a step: scipy's per-operation overhead, two complex-step inertia tangents 1.2
each, the momentum spin tangent 0.9, the load-transfer tangent 0.7; its factor 1.2-1.4; the
first pass of a step starts from the velocity predictor, 10-100 N off at the wing tips, and
the carried tangent stalls at 1e-3 (ratio 0.5), so 65 % of the steps refactorise), lattice on
the beam 2.8, history row 1.6, step start 1.35 (0.7 of it a load tangent nobody used), load
transfer 1.1 and its tangent 1.2, secant least squares 0.9. The passes: the linear load
predictor leaves 5e-4 to 6e-3 of the loads; IQN-ILS takes 3 passes a step until 20 steps of
secants are kept, then 2-3 (2.7 over 40 steps; 6 steps after the first: 3.6). After the node-
pattern tangent, the impulse without its tangent and the compiled momentum spin tangent
(also the weight's: one complex-step inertia tangent less): the tangent 9.2-11.5 -> 5.8 ms
(load 12, interleaved), the step start 0.7 ms less; whole step (CPU ms, the minimum of two
runs of this script's interleaved minimum of 3, load 8.6-12), before -> after: 6 steps HALE-
sized 32 -> 30, SFW default 80 -> 71; 40 steps 36 -> 28, 70 -> 70 (within the noise at this
load: the beam is 15 of the SFW step's ~72 ms).
Second profile of 24 Dec (SFW default, 20 steps, 3.19 passes, threads = 1, load 9: 83 ms CPU a
step): UVLM 57 (wake 26 at 4.2 tier evaluations a step: the middle tier is evaluated again at
every later pass, the lattice moving 5e-8 to 1e-6 m between them and its rows within half a
chord alone bounding 2e-5 to 5e-4 m/s against FAR_WAKE_RTOL of the wind, 3e-6; bound AIC and
LU 9.9 at 3.48 factorisations a step, 2.71 since the shape change is measured less the
lattice's rigid motion and between the wings by their corners' relative motion; mid-point
bound velocity 5.9; first row 3.9; bounds 3.3; Joukowski 2.3), beam Newton 14.3 and its load
response 1.1, lattice 3.4. Tiers split at 0.5, 1 and 2 chords halved the rows evaluated again
but their extra kernel calls ate the gain (not kept).
The lattice table is printed for this process's thread configuration and then, from a child
process, for the other (thread variables unset: the repository's policy, flexwing.threads, on
the idle cores; or all 1), 6 steps; ``--one-config`` skips the child. ``--mixed on|off``: the
distant wake's float32 terms (unsteady.MIXED_PRECISION).
Run: OMP_NUM_THREADS=1 NUMBA_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 \
     python benchmarks/bench_free_flight.py [--steps 6] [--mesh-study] [--one-config]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np
from bench_dynamic_aeroelastic import (
    THREAD_VARS,
    add_wake_options,
    apply_wake_options,
    thread_config,
)
from numpy.typing import NDArray

from flexwing.aero.unsteady import UVLMOptions
from flexwing.cases import sfw
from flexwing.coupling.body_frame_dynamic import simulate_free_flight_aeroelastic
from flexwing.coupling.trim import trim

SPEED, RHO = 30.0, 1.225
TARGET_S = 0.050  # issue 19: under 50 ms a free-flight step
SHARPY_HALE_S = 0.32  # SHARPy 2.4, free-flying HALE (112 + 560 panels, 16 elements), Zen 3 machine
# name -> (lumped-mass span fraction, elements per wing, chordwise rings, wake length in chords)
HISTORY_STEPS = 40  # the run of the state history compared with the code before (BASELINE)
BASELINE = Path(__file__).with_name("free_flight_history_baseline.json")
HISTORY = ("beta", "chi", "tip_displacement_A", "cg_pos_G")  # the states compared, per lattice
LATTICES = {
    "HALE-sized": (0.25, 8, 7, 5.0),  # 5 M = 35 wake rows (SHARPy's 560 wake panels)
    "SFW default": (0.1, 20, 8, 10.0),  # 10 M = 80 rows (aero.unsteady.wake_rows)
}


def free_flight_case(mass_fraction: float, n_elements: int, m: int, wake_chords: float):
    """The aircraft and the run's keywords: trim at 30 m/s, the elevons 1 deg past the trim."""
    ac = sfw(mass_fraction, n_elements=n_elements, m_chordwise=m)
    tr = trim(ac, SPEED, RHO)
    delta = float(np.radians(tr.elevon_deg + 1.0))
    kw = dict(
        speed=SPEED,
        rho=RHO,
        trim_result=tr,
        control_history={e: (lambda t: delta) for e in tr.elevons},
        uvlm_options=UVLMOptions(rho=RHO, wake_length_chords=wake_chords),
    )
    return ac, kw


def timed_run(ac, kw, steps: int, dt: float) -> tuple[float, float, object]:
    """(CPU s, wall s, result) of a run of ``steps`` steps (the set-up included, one step's worth
    subtracted by the caller's warm-up run of one step)."""
    c0, w0 = time.process_time(), time.perf_counter()
    r = simulate_free_flight_aeroelastic(ac, steps * dt, **kw)
    return time.process_time() - c0, time.perf_counter() - w0, r


def per_step(ac, kw, steps: int, dt: float) -> tuple[float, float, object]:
    """CPU and wall s per step: (run of steps + 1) - (run of 1 step), so the set-up cancels."""
    c1, w1, _ = timed_run(ac, kw, 1, dt)
    cn, wn, r = timed_run(ac, kw, steps + 1, dt)
    return (cn - c1) / steps, (wn - w1) / steps, r


def lattice_table(steps: int, repeats: int = 3) -> None:
    """The two lattices of issue 19, interleaved, minimum of ``repeats`` runs of ``steps`` steps
    after the first (the first steps: the quasi-Newton secants of past steps still building
    up, SECANT_STEPS = 20 of them; ``--long-steps``, 40: nearer a user's run)."""
    cases = {name: free_flight_case(*p) for name, p in LATTICES.items()}
    dts = {}
    for name, (ac, kw) in cases.items():  # warm-up: numba compiles, the first LU
        dts[name] = simulate_free_flight_aeroelastic(ac, 1e-9, **kw).dt
    best = {name: [np.inf, np.inf, None] for name in cases}
    for _ in range(repeats):
        for name, (ac, kw) in cases.items():
            cpu, wall, r = per_step(ac, kw, steps, dts[name])
            b = best[name]
            b[0], b[1], b[2] = min(b[0], cpu), min(b[1], wall), r
    print(f"{'lattice':>12} {'bound':>6} {'wake':>5} {'elem':>5} {'CPU s/step':>10} "
          f"{'wall s/step':>11} {'sub/step':>8} {'Newton/step':>11} {'CPU/target':>13} "
          f"{'SHARPy 0.32 s / CPU, / wall':>27}")  # fmt: skip
    for name, (cpu, wall, r) in best.items():
        ac = cases[name][0]
        uv = r.final_uvlm
        bound = sum(int(np.prod(g.shape)) for g in uv.grids)
        wake = sum(w.gamma.size for w in uv.wakes)
        ok = f"{cpu / TARGET_S:.2f} " + ("met" if cpu < TARGET_S else "no")
        print(
            f"{name:>12} {bound:>6} {wake:>5} {len(ac.structure.elements):>5} {cpu:10.3f} "
            f"{wall:11.3f} {r.subiterations[1:].mean():8.2f} "
            f"{r.newton_iterations[1:].mean():11.2f} "
            f"{ok:>13} {SHARPY_HALE_S / cpu:15.1f}x, {SHARPY_HALE_S / wall:.1f}x"
        )
    print(
        f"{steps} steps after the first; target: under {TARGET_S * 1e3:.0f} ms a step (CPU; "
        "CPU/target the ratio, < 1 met); "
        f"SHARPy's free-flying HALE took {SHARPY_HALE_S} s a step on the Zen 3 machine (not "
        "re-run on this one): the ratios are that over flexwing's CPU and wall s per step "
        "here (> 1: flexwing is faster; the wall ratio stretches with the load; on one machine "
        "they were 5.7-6.5x SFW, 17.8x HALE-sized)"
    )


TIGHT_TOL = 1e-8  # the reference run: the coupling converged 100 times tighter than the runs'


def state_history(name: str, tol_coupling: float = 1e-6) -> dict[str, NDArray]:
    """The states HISTORY of a HISTORY_STEPS-step run on lattice ``name``."""
    ac, kw = free_flight_case(*LATTICES[name])
    dt = simulate_free_flight_aeroelastic(ac, 1e-9, **kw).dt
    r = simulate_free_flight_aeroelastic(ac, HISTORY_STEPS * dt, tol_coupling=tol_coupling, **kw)
    return {k: np.asarray(getattr(r, k)) for k in HISTORY}


def write_baseline() -> None:
    """Store the state histories of both lattices (the code as it is) in BASELINE, at the
    runs' coupling tolerance and at TIGHT_TOL (what the tolerance admits is their difference)."""
    out = {
        "what": f"free-flight state histories of bench_free_flight.py's lattices, strong "
        f"coupling, {HISTORY_STEPS} steps, computed by the code before the issue-19 free-flight "
        f"step work of 24 Dec 2026 (425dc16), at the coupling tolerance 1e-6 and, as "
        f"'tight', at {TIGHT_TOL:g}",
        "steps": HISTORY_STEPS,
    }
    for name in LATTICES:
        out[name] = {k: v.tolist() for k, v in state_history(name).items()}
        tight = state_history(name, TIGHT_TOL)
        out[name]["tight"] = {k: v.tolist() for k, v in tight.items()}
    BASELINE.write_text(json.dumps(out, indent=0))
    print(f"wrote {BASELINE}")


def _difference(a: dict, b: dict, ref: dict) -> float:
    """max over the states HISTORY of |a - b| over the run, each relative to its motion in
    ``ref`` (the largest change of any of its components from the start: a quantity whose
    components barely move, as the lateral ones of this symmetric case, is measured on the
    scale of the one that does)."""
    worst = 0.0
    for k in HISTORY:
        r = np.asarray(ref[k])
        motion = max(float(np.abs(r - r[0]).max()), 1e-300)
        worst = max(worst, float(np.abs(np.asarray(a[k]) - np.asarray(b[k])).max()) / motion)
    return worst


def compare_baseline() -> None:
    """Per lattice: the state history's difference from the code before (BASELINE) against
    what the coupling tolerance admits, and the two codes' TIGHT_TOL answers against each
    other. The code before at 1e-6 differs from its TIGHT_TOL run by ``band`` (of the motion);
    two runs that each converge the loads to 1e-6 are within 2 band of each other (a reordered
    sum alone moves a 40-step history by about band: the sub-iteration and Newton counts
    change with the last bits), so that is the test at 1e-6; at TIGHT_TOL the two codes must
    give the same converged answer."""
    for name in LATTICES:
        ref = json.loads(BASELINE.read_text())[name]
        now = state_history(name)
        now_tight = state_history(name, TIGHT_TOL)
        change = _difference(now, ref, ref)
        band = _difference(ref, ref["tight"], ref)
        tight = _difference(now_tight, ref["tight"], ref)
        verdict = "within" if change <= 2.0 * band else "OUTSIDE"
        print(
            f"{name}: state history ({', '.join(HISTORY)}; {HISTORY_STEPS} steps) vs the code "
            f"before, at the coupling tolerance 1e-6: largest difference {change:.1e} of its "
            f"motion; the tolerance admits {band:.1e} a run (the code before against its "
            f"{TIGHT_TOL:g} run), 2x between two runs: {verdict}; at {TIGHT_TOL:g} the two "
            f"codes differ by {tight:.1e}"
        )


def one(n_elements: int, m: int, steps: int) -> dict:
    """Time ``steps`` free-flight steps (after one warm-up step) of one SFW mesh (10-chord wake)."""
    ac, kw = free_flight_case(0.1, n_elements, m, 10.0)
    dt = simulate_free_flight_aeroelastic(ac, 1e-9, **kw).dt  # one step: compile, first LU
    cpu, wall, r = per_step(ac, kw, steps, dt)
    tracemalloc.start()
    simulate_free_flight_aeroelastic(ac, 2 * dt, **kw)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    subs = float(r.subiterations[1:].mean())
    return {
        "elements": n_elements,
        "m": m,
        "rings": 2 * n_elements * m,
        "s_step": cpu,
        "wall": wall,
        "subs": subs,
        "newton": float(r.newton_iterations[1:].mean()),
        "ms_sub": 1e3 * cpu / subs,
        "peak_MB": peak / 2**20,
    }


def mesh_study(steps: int) -> None:
    """CPU s per step against beam elements and chordwise rings (10-chord wake)."""
    head = f"{'elem/wing':>9} {'M':>3} {'rings':>6} {'CPU s/step':>10} {'wall':>7} {'sub/step':>8} "
    print(head + f"{'Newton/step':>11} {'ms/sub':>8} {'peak MB':>8}")
    rows = []
    for n, m in [(10, 8), (20, 8), (40, 8), (20, 4), (20, 16)]:
        r = one(n, m, steps)
        rows.append(r)
        print(
            f"{r['elements']:>9} {r['m']:>3} {r['rings']:>6} {r['s_step']:10.3f} {r['wall']:7.3f} "
            f"{r['subs']:8.2f} {r['newton']:11.2f} {r['ms_sub']:8.1f} {r['peak_MB']:8.1f}"
        )
    base = next(r for r in rows if r["elements"] == 20 and r["m"] == 8)
    for r in rows:
        if r is not base:
            print(
                f"  {r['elements']} elements, M = {r['m']}: {r['s_step'] / base['s_step']:.2f}x "
                "the time per step of the default mesh (20 elements, M = 8)"
            )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=6, help="steps a timed run (after the first)")
    ap.add_argument("--long-steps", type=int, default=40, help="the second table's (0: none)")
    ap.add_argument("--mesh-study", action="store_true", help="also the mesh-size table")
    ap.add_argument("--write-baseline", action="store_true", help="store the state histories")
    ap.add_argument("--no-history", action="store_true", help="skip the history comparison")
    add_wake_options(ap, "only this process's thread configuration (else the lattice table is "
                     "also run with the thread variables unset, the repository's policy, or set "
                     "to 1)")  # fmt: skip
    args = ap.parse_args()
    apply_wake_options(args)
    if args.write_baseline:
        write_baseline()
        return
    print(
        f"load average {os.getloadavg()[0]:.2f} (2 cores); {args.steps} steps a run; "
        f"{thread_config()}; far-field expansion of the distant wake (unsteady.FAR_FIELD) "
        f"{args.far_field}; float32 distant wake (unsteady.MIXED_PRECISION) {args.mixed}"
    )
    lattice_table(args.steps)
    if args.long_steps:
        lattice_table(args.long_steps)
    if not args.no_history:
        compare_baseline()
    if args.mesh_study:
        mesh_study(args.steps)
    if not args.one_config:
        other_config(args)
    print(f"load average at the end {os.getloadavg()[0]:.2f}")


def other_config(args) -> None:
    """The lattice table again (``args.steps`` steps) in a child process with the other thread
    configuration: the variables unset (the repository's policy on all cores) if they are set
    here, else all 1 (the figures of docs/performance.md)."""
    env = {k: v for k, v in os.environ.items() if k not in THREAD_VARS}
    if not any(k in os.environ for k in THREAD_VARS):
        env.update(dict.fromkeys(THREAD_VARS, "1"))
    cmd = [sys.executable, __file__, "--one-config", "--no-history", "--long-steps", "0",
           "--steps", str(args.steps), "--far-field", args.far_field,
           "--mixed", args.mixed]  # fmt: skip
    print("the other thread configuration:", flush=True)
    subprocess.run(cmd, env=env, check=True)


if __name__ == "__main__":
    main()
