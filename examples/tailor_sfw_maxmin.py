"""Swept Flying Wing: place the lumped masses at fixed total mass to raise the first free-flight
instability, as the bounded (max-min) problem on growth rates that do not vanish

    maximise t   subject to   g_B(x, t) = first peak over V in [V_lo, t] of Re s_B(V; x) <= 0
                              g_R(x, t) = max over the slow roots of Re s(t; x)       <= LEVEL

s_B the body-freedom-flutter pair (1sfb / short period, ~1 Hz at V_lo = 50 m/s), found there
and followed in V about the trim (analysis/free_damping.py ``branch_peak``): while the pair
crosses and rises, g_B = Re s_B(t) (dg/dt = Re ds/dV) and g_B <= 0 is t <= V_BFF; past the
fold of its crossings (the pair peaks below 0, then meets the phugoid pair) g_B is the peak,
an interior maximum whose derivative is Re ds/dx there (envelope theorem, dg/dt = 0), smooth
where the onset constraint t <= V_BFF vanishes. g_R: the least stable rigid-body root at t
(dense spectrum, below 2 Hz: ``fastest_slow_root``), past the meeting the pair the BFF root and
the phugoid form; the phugoid is unstable at every speed, so this instability is a growth-rate
level, LEVEL = sensitivity.REAL_ROOT_LEVEL (1 /s, time to double 0.69 s; docs/sensitivity.md
says why; its multiplier gives dt*/dLEVEL). Gradients by Eq. B (``free_onset_gradient``'s
ds/dp, ds/dV).

The design x = (m_A, s_A, s_B) of examples/tailor_sfw_masses.py (each wing's 40 kg split into
m_A at s_A and 40 - m_A at s_B, the same on both wings, so the total is fixed by construction).
SLSQP on (x, t); at the end the KKT conditions (active constraints, multipliers, stationarity
residual relative to |grad t|, feasibility), the optimum written as a case file, loaded again
and its growth rates recomputed; check it with the printed ``flexwing flutter CASEFILE --free``
command (a 1 m/s grid about the optimum: on 5 m/s steps the tracker loses the BFF pair where it
meets the phugoid between two grid speeds).

    python examples/tailor_sfw_maxmin.py --out /tmp/sfw_maxmin --start 20 0.3196 0.3196 --t0 63

Its result is examples/sfw_maxmin_masses.toml (t* = 63.892 m/s, both constraints active;
docs/sensitivity.md). ``--slots`` and ``--window`` of the onset formulation are accepted and
unused (the two growth-rate constraints replace the sorted onsets).
"""

from __future__ import annotations

import argparse
import json
import pickle
import time
from pathlib import Path

import numpy as np
import scipy.linalg
from scipy.optimize import minimize, nnls
from tailor_sfw_masses import MESH, N_MODES, PATHS, RHO, WAKE, case_document, design, split_masses

from flexwing.analysis import free_damping as D
from flexwing.analysis import sensitivity as S
from flexwing.cases import get_case
from flexwing.io.case_writer import ImportedCase, case_toml
from flexwing.linear.beam import linear_beam
from flexwing.model.casefile import load_case
from flexwing.structure.assembly import reference_state

SPEED_LO = 50.0  # m/s: the range's start, where the two roots are found
LEVEL = S.REAL_ROOT_LEVEL  # 1/s: the phugoid's allowed growth rate
RATE = 0.25  # 1/s per m/s: a constraint g / RATE reads in m/s (~dRe s_B/dV at the crossing)
PAIR_B_MASS = "lumped_masses.2,3.mass"
BOUNDS = [(4.0, 36.0), (0.05, 0.40), (0.05, 0.40)]
SCALE = np.array([10.0, 0.005, 0.005, 1.0])  # (x, t) = SCALE * y: unit steps 0.005, 1 m/s
METHOD = "fd"  # the gradients' dA/dp (--method; sensitivity.FREE_METHODS)
POLISH = False  # every model's modes refined to round-off (--polish; free_damping.TrimCache)
PAIRS = 1  # BFF candidates tracked (--pairs): 2 for a start whose BFF mode changes (below)


def names() -> list[str]:
    """The constraints' names: one g_BFF per tracked pair, then g_slow."""
    pairs = ["g_BFF <= 0"] if PAIRS == 1 else [f"g_BFF{k + 1} <= 0" for k in range(PAIRS)]
    return [*pairs, f"g_slow <= {LEVEL:g} /s"]


BFF_BAND_HZ = (0.3, 2.0)  # where the start design's BFF pair is looked for (the case's: 3.6 Hz)


def identify_bff(cache: D.TrimCache, near: tuple[complex, ...] | None = None) -> tuple:
    """(s_BFF,) at SPEED_LO from the dense spectrum: of the complex roots in BFF_BAND_HZ the
    least damped, or the one nearest ``near`` (the nearest design's). With PAIRS = 2 the two
    least damped there, by frequency, for every design afresh: the short-period pair and the
    first wing bending, whose interaction is the BFF (with the masses at 10 % span the bending
    root crosses at 40.5 m/s, 3.6 Hz; at 32 % the short-period one near 63 m/s, 0.6 Hz;
    between, their roots meet and trade paths, so neither alone is the BFF root everywhere)."""
    A, dt, _ = cache.model(SPEED_LO)
    s = np.log(scipy.linalg.eigvals(A).astype(complex)) / dt
    f = s.imag / (2 * np.pi)
    if near is not None and PAIRS == 1:  # the nearest complex root (it may leave the band)
        bff = s[(f > 1e-3) & (np.abs(s) > 1e-3)]
        return (complex(bff[np.argmin(np.abs(bff - near[0]))]),)
    bff = s[(f > BFF_BAND_HZ[0]) & (f < BFF_BAND_HZ[1])]
    least = bff[np.argsort(-bff.real)[:PAIRS]]
    return tuple(complex(r) for r in sorted(least, key=lambda r: r.imag))


def track_speeds(t: float) -> np.ndarray:
    """SPEED_LO to t: 1 m/s steps, 0.25 m/s over the last 3 m/s (where the BFF pair meets the
    phugoid the roots move fast: the linear predictor needs the short steps)."""
    knee = max(SPEED_LO, t - 3.0)
    coarse = np.arange(SPEED_LO, knee, 1.0)
    return np.concatenate(
        [coarse, np.linspace(knee, t, max(2, int(np.ceil((t - knee) / 0.25)) + 1))]
    )


def constraint_roots(
    cache: D.TrimCache, s_bff: tuple[complex, ...], t: float
) -> list[tuple[float, object, bool]]:
    """(level, root, at_end) of the constraints at (x, t): each BFF candidate's first peak over
    [SPEED_LO, t] <= 0, and the fastest slow root at t (the pair the BFF and the phugoid
    form past their meeting; the dense spectrum) <= LEVEL; and the first candidate's peak."""
    peaks = [D.branch_peak(cache, s0, track_speeds(t)) for s0 in s_bff]
    return [
        *((0.0, p.root, p.at_end) for p in peaks),
        (LEVEL, D.fastest_slow_root(cache, float(t)), True),
    ], peaks[0]


class Constraints:
    """c(x, t) = ((0 - g_B) / RATE, (LEVEL - g_P) / RATE) >= 0 and their gradients in (x, t),
    cached by (x, t); each design's trims seeded from the nearest design evaluated (and a pickle
    in ``trims``: a trim from scratch costs ~30 CPU-s, continued ~0.2)."""

    def __init__(self, base, x0, trims: Path | None = None):
        self.base, self.trims_path = base, trims
        self.variables = S.parse_variables(base, PATHS + [PAIR_B_MASS])
        self.cache: dict[tuple, dict] = {}
        self.designs: list[tuple[np.ndarray, dict, complex]] = []
        seed = pickle.loads(trims.read_bytes()) if trims and trims.exists() else {}
        tc = self.trim_cache(np.asarray(x0, float), seed)
        self.designs.append((np.asarray(x0, float), tc.trims, identify_bff(tc)))

    def trim_cache(self, x, seed) -> D.TrimCache:
        ac = S.apply_design(self.base, design(x))
        basis = linear_beam(ac.structure, reference_state(ac.structure), N_MODES)
        return D.TrimCache(ac, RHO, basis, WAKE, seed=seed, polish=POLISH)

    def __call__(self, x, t) -> dict:
        x = np.asarray(x, float)
        key = tuple(np.round(np.concatenate([x, [t]]), 10))
        if key in self.cache:
            return self.cache[key]
        t0, c0 = time.perf_counter(), time.process_time()
        near = min(self.designs, key=lambda d: np.linalg.norm((d[0] - x) / SCALE[:3]))
        tc = self.trim_cache(x, near[1])
        starts = identify_bff(tc, near[2])
        roots, peak = constraint_roots(tc, starts, t)
        self.designs.append((x, tc.trims, starts))
        d = design(x)
        c, J, info = [], [], []
        for level, root, at_end in roots:
            g, g_t, re_ds_dV = D.peak_gradient(self.base, root, at_end, self.variables, RHO, WAKE,
                                               design=d, method=METHOD)  # fmt: skip
            g_x = np.array([2 * (g[0] - g[3]), g[1], g[2]])  # d/dm_A = 2 (d/dM_A - d/dM_B)
            c.append((level - root.s.real) / RATE)
            J.append(-np.concatenate([g_x, [g_t]]) / RATE)
            info.append({"g_per_s": root.s.real, "at_ms": root.speed_ms, "at_end": at_end,
                         "frequency_hz": root.s.imag / (2 * np.pi), "re_ds_dV": re_ds_dV,
                         "dg_dx": g_x.tolist(), "dg_dt": g_t})  # fmt: skip
        tracks = [(V, s.real, s.imag / (2 * np.pi)) for V, s in peak.track]
        out = {"c": np.array(c), "J": np.array(J), "info": info, "tracks": tracks}
        self.cache[key] = out
        if self.trims_path is not None:
            self.trims_path.write_bytes(pickle.dumps(dict(sorted(tc.trims.items()))))
        print(f"  x = {np.round(x, 6).tolist()}, t = {t:.4f}: g = "
              f"{[round(i['g_per_s'], 5) for i in info]} /s at "
              f"{[round(i['at_ms'], 3) for i in info]} m/s; c = {np.round(c, 4).tolist()}  "
              f"[{time.process_time() - c0:.0f} CPU-s, {time.perf_counter() - t0:.0f} s]",
              flush=True)  # fmt: skip
        return out


def kkt(c: np.ndarray, J: np.ndarray, x, tol: float = 0.02) -> dict:
    """Multipliers of max t s.t. c_j(x, t) >= 0 and the bounds: grad t + sum mu_j grad c_j
    + bound terms = 0, mu >= 0 by NNLS on the active set (|c_j| < tol m/s), in the scaled
    variables y as SLSQP sees them; feasibility min c_j."""
    cols, labels = [], []
    for j in range(len(c)):
        if abs(c[j]) < tol:
            cols.append(J[j])
            labels.append(names()[j])
    for i, (lo, hi) in enumerate(BOUNDS):  # a bound x_i <= hi or x_i >= lo, as c >= 0
        if abs(x[i] - hi) < 1e-6:
            cols.append(-np.eye(4)[i])
            labels.append(f"x{i} <= {hi}")
        elif abs(x[i] - lo) < 1e-6:
            cols.append(np.eye(4)[i])
            labels.append(f"x{i} >= {lo}")
    grad_f = np.eye(4)[3] * SCALE
    of = float(np.linalg.norm(grad_f))
    if not cols:
        return {"active": [], "multipliers": {}, "stationarity_residual": of, "of": of,
                "feasibility_min_c": float(np.min(c))}  # fmt: skip
    A = np.array(cols).T * SCALE[:, None]
    mu, res = nnls(A, -grad_f)  # grad f + A mu = 0  <=>  A mu = -grad f
    return {"active": labels, "multipliers": dict(zip(labels, mu.tolist(), strict=True)),
            "stationarity_residual": float(res), "of": of,
            "feasibility_min_c": float(np.min(c))}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="sfw_maxmin", help="folder for the case file and JSON")
    ap.add_argument("--start", type=float, nargs=3, default=[20.0, 0.1, 0.1], help="m_A s_A s_B")
    ap.add_argument("--t0", type=float, default=None, help="start of t (default: feasible)")
    ap.add_argument("--slots", type=int, default=2, help="(kept; unused: two constraints)")
    ap.add_argument("--window", type=float, default=10.0, help="(kept; unused)")
    ap.add_argument("--maxiter", type=int, default=12)
    global SPEED_LO, BFF_BAND_HZ, PAIRS, METHOD, POLISH
    ap.add_argument(
        "--speed-lo",
        type=float,
        default=SPEED_LO,
        help="m/s, the range's start: below the start design's BFF onset",
    )
    ap.add_argument(
        "--bff-band",
        type=float,
        nargs=2,
        default=BFF_BAND_HZ,
        help="Hz, the start design's BFF pair at --speed-lo (the case: 0.3 5)",
    )
    ap.add_argument(
        "--pairs",
        type=int,
        default=PAIRS,
        choices=(1, 2),
        help="BFF candidates tracked from --speed-lo (2: from the case's start)",
    )
    ap.add_argument(
        "--span-scale",
        type=float,
        default=SCALE[1],
        help="span fraction per scaled unit (0.05 from the case's start)",
    )
    ap.add_argument("--method", default=METHOD, help="the gradients' dA/dp: fd, ift or exact")
    ap.add_argument("--polish", action="store_true", help="every model's modes refined")
    args = ap.parse_args()
    SPEED_LO, BFF_BAND_HZ, PAIRS = args.speed_lo, tuple(args.bff_band), args.pairs
    METHOD, POLISH = args.method, args.polish
    SCALE[1:3] = args.span_scale
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    base = split_masses(get_case("sfw", MESH))
    x0 = np.array(args.start)
    con = Constraints(base, x0, out / "trims.pickle")
    t0 = args.t0 if args.t0 is not None else SPEED_LO + 2.0
    first = con(x0, t0)
    print(f"initial: x = {x0.tolist()}, t = {t0}: c = {np.round(first['c'], 4).tolist()}")

    def split(y):
        return SCALE[:3] * y[:3], SCALE[3] * y[3]

    res = minimize(
        lambda y: -y[3], np.concatenate([x0, [t0]]) / SCALE, jac=lambda y: -np.eye(4)[3],
        method="SLSQP",
        constraints=[{"type": "ineq", "fun": lambda y: con(*split(y))["c"],
                      "jac": lambda y: con(*split(y))["J"] * SCALE}],
        bounds=[(lo / s, hi / s) for (lo, hi), s in zip(BOUNDS + [(SPEED_LO + 1, 90)], SCALE,
                                                         strict=True)],
        options={"maxiter": args.maxiter, "ftol": 1e-7},
    )  # fmt: skip
    x, t = split(res.x)
    r = con(x, t)
    print(f"SLSQP: {res.message} ({res.nit} iterations, {len(con.cache)} evaluations)")
    print(f"x = (m_A, s_A, s_B) = {np.round(x, 6).tolist()}; t = {t:.5f} m/s")
    for name, i, c in zip(names(), r["info"], r["c"], strict=True):
        print(f"  {name}: peak {i['g_per_s']:+.3e} /s at {i['at_ms']:.4f} m/s "
              f"({'end t' if i['at_end'] else 'interior'}, {i['frequency_hz']:.3f} Hz, "
              f"Re ds/dV {i['re_ds_dV']:+.3e}); c = {c:+.2e} m/s")  # fmt: skip
    k = kkt(r["c"], r["J"] * SCALE, x)
    print(f"KKT: active {k['active']}; multipliers {k['multipliers']}; stationarity residual "
          f"{k['stationarity_residual']:.2e} of |grad t| {k['of']:.1f} (scaled, "
          f"{k['stationarity_residual'] / k['of']:.1e}); feasibility min c = "
          f"{k['feasibility_min_c']:+.1e} m/s")  # fmt: skip
    optimum = S.apply_design(base, design(x))
    mass = [sum(lm.mass for lm in a.structure.lumped_masses) for a in (base, optimum)]
    print(f"lumped mass {mass[0]:.6f} -> {mass[1]:.6f} kg")
    path = out / "sfw_maxmin.toml"
    path.write_text(case_toml(ImportedCase(case_document(optimum), "tailor_sfw_maxmin.py")))
    loaded = load_case(path)
    seed = con.designs[-1][1]
    tc = D.TrimCache(loaded, RHO, linear_beam(loaded.structure, reference_state(loaded.structure),
                                              N_MODES), WAKE, seed=seed)  # fmt: skip
    g_file = [root.s.real for _, root, _ in constraint_roots(tc, con.designs[-1][2], t)[0]]
    print(f"from {path}: g = {np.round(g_file, 7).tolist()} /s (optimiser: "
          f"{np.round([i['g_per_s'] for i in r['info']], 7).tolist()})")  # fmt: skip
    summary = {"x": x.tolist(), "t": t, "constraints_ms": r["c"].tolist(), "info": r["info"],
               "kkt": k, "case_file_g_per_s": g_file,
               "message": str(res.message), "iterations": int(res.nit),
               "evaluations": len(con.cache), "level_per_s": LEVEL}  # fmt: skip
    (out / "tailor_sfw_maxmin.json").write_text(json.dumps(summary, indent=2))
    lo, hi = int(np.floor(t)) - 8, int(np.floor(t)) + 4
    print(f"check: flexwing flutter {path} --free --speeds {lo}:{hi}:1 --n-modes {N_MODES} "
          f"--wake-chords {WAKE:g} --json")  # fmt: skip


if __name__ == "__main__":
    main()
