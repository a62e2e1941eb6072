"""Dynamic aeroelastic simulation: wall time per coupled step against the lattice size, the wake
length and the beam elements, and peak memory.

The Ricketts & Doggett 0 deg wing at 60 m/s, alpha = 1 deg, rho = 1, started from its static
equilibrium with a 1-cos gust (so the sub-iterations have work to do), dt = c / (M V):

- lattices M x N = 8 x 32 and 16 x 64 (rings chordwise x spanwise) with a 10-chord wake
  (10 M wake rows), 32 beam elements;
- the same 8 x 32 lattice with wakes of 5, 10 and 20 chords;
- the 8 x 32 lattice on 8, 16 and 32 beam elements (4, 2, 1 strips per element).

Per case: s per step (strong coupling), sub-iterations per step, ms per sub-iteration, the
weak-coupling s per step, the CPU/wall ratio (numba threads, BLAS) and the peak memory
(tracemalloc peak of Python/numpy allocations in a separate 2-step run: tracemalloc slows the
numpy-heavy steps severalfold, so the timed run goes without it; ru_maxrss of the process).
Timings exclude the first step (numba compilation, LU of the first lattice). The load average is
printed: on a shared machine the wall-clock figures scale with it; set OMP_NUM_THREADS=1
NUMBA_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 for one-thread figures.
The headline figure (issue 19): the 8 x 32 strong-coupling step, minimum of ``--repeat`` runs,
wall and CPU (time.process_time) per step against the 30 ms target, with the ratio. Then the
same case through the gust (GUST_STEPS steps, the gust past the wing and well into the wake;
the quasi-Newton secants of past steps take a few steps to build up, so the first 21 steps are
not a user's whole run): time per step, and the tip history's largest difference from that of
the code before the issue-19 clamped-step work (dynamic_aeroelastic_tip_baseline.json) against
the coupling tolerance (1e-6).
Profile of 24 Dec (the headline case, 60 steps, 2.55 passes a step, per-function
process_time, threads = 1, load 5.7: 56 ms CPU a step): UVLM step 44 (the wake's middle and
distant tiers 21.5, evaluated once a step and again at 0.3 of the later passes; the first row
and the tiers' front lines 3.2; their gradient bounds 2.5, built once a step; the bound rings'
velocity at the mid-points 6.1, 2.4 a pass of which 0.9 packs the grid; bound AIC and LU 3.75,
once a step: consecutive steps strain the lattice by 3e-4; Joukowski 1.7; system build 1.55),
beam Newton 7.5 and its load response 0.5, lattice on the beam 1.1, load transfer 0.75. The
passes: the second leaves 4e-7 to 2e-6 of the loads against the 1e-6 tolerance (hence 2.48
a step through the gust); a quadratic load predictor cuts the first pass's residual 1.5-3x but
not the second's. What is left is the kernels' rate over the wake once a step.
The headline and the gust run are printed for this process's thread configuration and then,
from a child process, for the other (thread variables unset: the user's, where the policy of
flexwing.threads runs the large kernel calls on the idle cores; or all 1); ``--one-config``
skips the child.
Run: python benchmarks/bench_dynamic_aeroelastic.py [--steps 5] [--quick] [--no-memory]
[--repeat 3] [--headline-only] [--one-config] [--mixed on|off] [--far-field on|off]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

import numba
import numpy as np

import flexwing
from flexwing.aero import unsteady
from flexwing.aero.unsteady import UVLMOptions
from flexwing.cases import ricketts_doggett
from flexwing.coupling.dynamic import GustSpec, simulate_aeroelastic

V, ALPHA, RHO, CHORD = 60.0, 1.0, 1.0, 0.127
TARGET_S = 0.030  # issue 19: the coupled clamped 8 x 32 step (from 0.120 s through simulate)
HEADLINE_STEPS = 20  # the headline run's steps (the run's set-up spread over them)
GUST_STEPS = 120  # the run through the gust, as the tip baseline
TIP_BASELINE = Path(__file__).with_name("dynamic_aeroelastic_tip_baseline.json")


def add_wake_options(ap: argparse.ArgumentParser, one_config_help: str) -> None:
    """The coupled-step benchmarks' distant-wake switches and --one-config."""
    for flag, name, what in (("--far-field", "FAR_FIELD", "the distant wake by aero.far_field"),
                             ("--mixed", "MIXED_PRECISION", "the distant wake's float32 terms "
                              "with their proven bound")):  # fmt: skip
        ap.add_argument(flag, choices=("on", "off"), default="on" if getattr(unsteady, name) else
                        "off", help=f"{what} (unsteady.{name})")  # fmt: skip
    ap.add_argument("--one-config", action="store_true", help=one_config_help)


def apply_wake_options(args: argparse.Namespace) -> None:
    """Set unsteady.FAR_FIELD and unsteady.MIXED_PRECISION from add_wake_options' flags."""
    unsteady.FAR_FIELD = args.far_field == "on"
    unsteady.MIXED_PRECISION = args.mixed == "on"


def one(m: int, n: int, elements: int, wake: float, steps: int, coupling: str,
        memory: bool = True) -> dict:  # fmt: skip
    """Time ``steps`` coupled steps (after one warm-up step) of an m x n lattice."""
    ac = ricketts_doggett(0.0, n_elements=elements, m_chordwise=m, n_span_per_element=n // elements)
    dt = CHORD / (m * V)
    kw = dict(
        alpha_deg=ALPHA,
        rho=RHO,
        dt=dt,
        gust=GustSpec("1-cos", 1.0, 5 * CHORD),
        coupling=coupling,
        initial="undeformed",
        progress=False,
        uvlm_options=UVLMOptions(rho=RHO, wake_length_chords=wake),
    )
    simulate_aeroelastic(ac, V, t_end=dt, **kw)  # warm-up: compile the kernels
    c0, t0 = time.process_time(), time.perf_counter()
    h = simulate_aeroelastic(ac, V, t_end=(steps + 1) * dt, **kw)
    tip = np.asarray(h.tip_displacement)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    peak = 0
    if memory:  # a separate 2-step run: the timed one goes without tracemalloc
        tracemalloc.start()
        simulate_aeroelastic(ac, V, t_end=2 * dt, **kw)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    subs = int(h.subiterations[1:].sum())
    return {
        "s_per_step": wall / (steps + 1),
        "cpu_per_step": cpu / (steps + 1),
        "subs": subs / (steps + 1),
        "ms_per_sub": 1e3 * wall / subs,
        "cpu_ratio": cpu / wall,
        "peak_mb": peak / 2**20,
        "wake_rows": int(round(wake * m)),
        "tip": tip,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="only the 8 x 32 lattice cases")
    ap.add_argument("--no-memory", action="store_true", help="skip the tracemalloc pass")
    ap.add_argument("--repeat", type=int, default=3, help="runs of the headline case (minimum)")
    ap.add_argument("--headline-only", action="store_true", help="only the 8 x 32 strong step")
    add_wake_options(ap, "only this process's thread configuration (else the headline is also "
                     "run with NUMBA_NUM_THREADS and the BLAS thread variables unset, the user's, "
                     "or set to 1)")  # fmt: skip
    args = ap.parse_args()
    apply_wake_options(args)
    print(
        f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs; {args.steps} steps; "
        f"far-field expansion of the distant wake (unsteady.FAR_FIELD) {args.far_field}; "
        f"float32 distant wake (unsteady.MIXED_PRECISION) {args.mixed}; {thread_config()}"
    )
    if not args.headline_only:
        table(args)
    steps = max(args.steps, HEADLINE_STEPS)
    runs = [one(8, 32, 32, 10.0, steps, "strong", False) for _ in range(args.repeat)]
    wall = min(r["s_per_step"] for r in runs)
    cpu = min(r["cpu_per_step"] for r in runs)
    print(
        f"coupled clamped step 8 x 32, 32 elements, 10-chord wake, strong, {steps + 1} steps "
        f"({runs[0]['subs']:.2f} sub-iterations a step), min of {args.repeat}: "
        f"{1e3 * wall:.1f} ms wall, {1e3 * cpu:.1f} ms CPU; target {1e3 * TARGET_S:.0f} ms; "
        f"ratio wall/target {wall / TARGET_S:.2f}, CPU/target {cpu / TARGET_S:.2f}; "
        f"load average {os.getloadavg()[0]:.2f}"
    )
    gust(args.repeat)
    if not args.one_config:
        other_config(args)


THREAD_VARS = ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def thread_config() -> str:
    """This process's thread variables and numba's threads (the repository's policy,
    flexwing.threads, picks among them per call), and the pools' wait settings in force
    (flexwing.THREAD_WAIT_DEFAULTS, where the user set none)."""
    env = ", ".join(f"{k}={os.environ[k]}" for k in THREAD_VARS if k in os.environ)
    waits = [k for name, (_, alt) in flexwing.THREAD_WAIT_DEFAULTS.items() for k in (name, *alt)]
    wait = ", ".join(f"{k}={os.environ[k]}" for k in waits if k in os.environ)
    return (f"numba threads {numba.config.NUMBA_NUM_THREADS} ({env or 'thread variables unset'}; "
            f"idle pools: {wait or 'library defaults'})")  # fmt: skip


def other_config(args) -> None:
    """The headline and gust runs again in a child process with the other thread configuration:
    the variables unset (the user's: flexwing.threads' policy on all cores) if they are set here,
    else all 1 (the figures of docs/performance.md)."""
    env = dict(os.environ)
    if any(k in env for k in THREAD_VARS):
        for k in THREAD_VARS:
            env.pop(k, None)
    else:
        env.update({k: "1" for k in THREAD_VARS})
    cmd = [sys.executable, __file__, "--headline-only", "--one-config", "--repeat",
           str(args.repeat), "--steps", str(args.steps), "--far-field", args.far_field,
           "--mixed", args.mixed]  # fmt: skip
    print("the other thread configuration:", flush=True)
    subprocess.run(cmd, env=env, check=True)


def gust(repeat: int) -> None:
    """The headline case through the gust: time per step and the tip history against the
    code before (TIP_BASELINE), min of ``repeat`` runs."""
    runs = [one(8, 32, 32, 10.0, GUST_STEPS - 1, "strong", False) for _ in range(repeat)]
    wall = min(r["s_per_step"] for r in runs)
    cpu = min(r["cpu_per_step"] for r in runs)
    ref = np.asarray(json.loads(TIP_BASELINE.read_text())["tip_displacement_m"])
    diff = float(np.abs(runs[0]["tip"] - ref).max()) / float(np.abs(ref).max())
    print(
        f"the same through the gust, {GUST_STEPS} steps ({runs[0]['subs']:.2f} sub-iterations "
        f"a step), min of {repeat}: {1e3 * wall:.1f} ms wall, {1e3 * cpu:.1f} ms CPU; ratio "
        f"CPU/target {cpu / TARGET_S:.2f}; tip history vs the code before: largest difference "
        f"{diff:.1e} of its amplitude (coupling tolerance 1e-6: "
        f"{'within' if diff <= 1e-6 else 'OUTSIDE'}); load average {os.getloadavg()[0]:.2f}"
    )


def table(args) -> None:
    """The per-case table (lattice, wake and beam studies)."""
    cases = [("lattice", 8, 32, 32, 10.0), ("lattice", 16, 64, 32, 10.0)]
    cases += [("wake", 8, 32, 32, w) for w in (5.0, 20.0)]
    cases += [("beam", 8, 32, e, 10.0) for e in (8, 16)]
    if args.quick:
        cases = [c for c in cases if c[1:3] == (8, 32)]
    head = (
        f"{'study':>8} {'M x N':>7} {'elem':>5} {'wake':>5} {'rows':>5} {'s/step':>8} "
        f"{'sub/st':>7} {'ms/sub':>8} {'weak s/st':>10} {'cpu/wall':>9} {'peak MB':>8}"
    )
    print(head)
    for study, m, n, e, w in cases:
        r = one(m, n, e, w, args.steps, "strong", not args.no_memory)
        rw = one(m, n, e, w, args.steps, "weak", not args.no_memory)
        print(
            f"{study:>8} {f'{m}x{n}':>7} {e:>5} {w:>5.0f} {r['wake_rows']:>5} "
            f"{r['s_per_step']:>8.3f} {r['subs']:>7.2f} {r['ms_per_sub']:>8.1f} "
            f"{rw['s_per_step']:>10.3f} {r['cpu_ratio']:>9.2f} {r['peak_mb']:>8.1f}"
        )
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"process peak resident memory (ru_maxrss): {rss:.0f} MB")


if __name__ == "__main__":
    main()
