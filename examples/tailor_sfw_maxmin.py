"""Swept Flying Wing: place the lumped masses at fixed total mass to raise the first free-flight
instability, as the bounded (max-min) problem

    maximise t   subject to   t <= V_j(x)  for every onset j in the speed range,

V_j the oscillatory crossings and the real-root divergences of ``free_onset_set``
(analysis/sensitivity.py; docs/sensitivity.md), with SciPy's SLSQP on the onsets' exact
derivatives about the trim (``free_onset_gradient``, Eq. B), issue 16 item 5a. The design x =
(m_A, s_A, s_B) of examples/tailor_sfw_masses.py (each wing's 40 kg split into m_A at s_A and
40 - m_A at s_B, the same on both wings, so the total is fixed by construction). The onsets are
sorted, V_(1) <= .. <= V_(K), K = ``--slots``, padded with the top of the grid (zero gradient):
the constraints are continuous where the order of two onsets changes. An onset more than
``--window`` m/s above the lowest is far from active: its gradient is not computed (zero in the
Jacobian), the value is. At the end: the KKT conditions (multipliers of the active onsets,
sum 1 from the t row; stationarity residual in x with the bound multipliers), the optimum
written as a case file, loaded again and its onsets recomputed; check it with the printed
``flexwing flutter CASEFILE --free`` command.

    python examples/tailor_sfw_maxmin.py --out /tmp/sfw_maxmin
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from scipy.optimize import minimize, nnls
from tailor_sfw_masses import MESH, N_MODES, PATHS, RHO, WAKE, case_document, design, split_masses

from flexwing.analysis import sensitivity as S
from flexwing.cases import get_case
from flexwing.io.case_writer import ImportedCase, case_toml
from flexwing.model.casefile import load_case

SPEEDS = np.arange(50.0, 91.0, 5.0)
PAIR_B_MASS = "lumped_masses.2,3.mass"
BOUNDS = [(4.0, 36.0), (0.05, 0.40), (0.05, 0.40)]
SCALE = np.array([10.0, 0.1, 0.1, 10.0])  # (x, t) = SCALE * y


class Onsets:
    """Every onset at x and the gradients of those near the lowest, cached by x."""

    def __init__(self, base, slots: int, window: float):
        self.base, self.slots, self.window = base, slots, window
        self.variables = S.parse_variables(base, PATHS + [PAIR_B_MASS])
        self.cache: dict[tuple, tuple[np.ndarray, np.ndarray, list[str]]] = {}

    def __call__(self, x) -> tuple[np.ndarray, np.ndarray, list[str]]:
        key = tuple(np.round(np.asarray(x, float), 10))
        if key in self.cache:
            return self.cache[key]
        t0 = time.perf_counter()
        d = design(x)
        found = S.free_onset_set(S.apply_design(self.base, d), SPEEDS, RHO, N_MODES, WAKE)
        V = np.full(self.slots, float(SPEEDS[-1]))
        G = np.zeros((self.slots, 3))
        names = ["(none: top of the grid)"] * self.slots
        for j, (v, onset, kind) in enumerate(zip(found.speeds_ms, found.onsets, found.kinds,
                                                 strict=True)):  # fmt: skip
            if j >= self.slots or v > SPEEDS[-1]:
                break
            V[j] = v
            names[j] = f"{kind} {onset.instability.branch_name}"
            if v - found.speeds_ms[0] <= self.window:
                g, _, _ = S.free_onset_gradient(self.base, onset, self.variables, RHO, WAKE,
                                                design=d)  # fmt: skip
                G[j] = [2 * (g[0] - g[3]), g[1], g[2]]  # chain rule: d/dm_A = 2 (dV/dM_A - dV/dM_B)
        self.cache[key] = (V, G, names)
        print(f"  x = {np.round(x, 5).tolist()}: V = {np.round(V, 4).tolist()} "
              f"({', '.join(names)}); dV/dx = {np.round(G, 3).tolist()}  "
              f"[{time.perf_counter() - t0:.0f} s]", flush=True)  # fmt: skip
        return self.cache[key]


def kkt(V, G, x, t, tol_ms: float = 0.05) -> dict:
    """Multipliers of max t s.t. V_j - t >= 0 and the bounds: grad t + sum mu_j grad(V_j - t)
    + bound terms = 0, mu >= 0 by NNLS on the active set (|V_j - t| < tol_ms)."""
    active = [j for j in range(len(V)) if V[j] - t < tol_ms]
    cols, labels = [], []
    for j in active:  # d(V_j - t)/d(x, t)
        cols.append(np.concatenate([G[j], [-1.0]]))
        labels.append(f"t <= V_({j + 1})")
    for i, (lo, hi) in enumerate(BOUNDS):  # a bound x_i <= hi or x_i >= lo, as c >= 0
        if abs(x[i] - hi) < 1e-6:
            cols.append(-np.eye(4)[i])
            labels.append(f"x{i} <= {hi}")
        elif abs(x[i] - lo) < 1e-6:
            cols.append(np.eye(4)[i])
            labels.append(f"x{i} >= {lo}")
    grad_f = np.eye(4)[3]
    if not cols:
        return {"active": [], "multipliers": {}, "stationarity_residual": 1.0}
    A = np.array(cols).T * SCALE[:, None]  # in the scaled variables y (as SLSQP sees them)
    mu, res = nnls(A, -grad_f * SCALE)  # grad f + A mu = 0  <=>  A mu = -grad f
    return {
        "active": labels,
        "multipliers": dict(zip(labels, mu.tolist(), strict=True)),
        "stationarity_residual": float(res),
        "of": float(np.linalg.norm(grad_f * SCALE)),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="sfw_maxmin", help="folder for the case file and JSON")
    ap.add_argument("--start", type=float, nargs=3, default=[20.0, 0.1, 0.1], help="m_A s_A s_B")
    ap.add_argument("--slots", type=int, default=3)
    ap.add_argument("--window", type=float, default=10.0)
    ap.add_argument("--maxiter", type=int, default=12)
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    base = split_masses(get_case("sfw", MESH))
    on = Onsets(base, args.slots, args.window)
    x0 = np.array(args.start)
    V0, _, names0 = on(x0)
    print(f"initial: V_(j) = {np.round(V0, 5).tolist()} ({', '.join(names0)})")

    def cons(y):
        V, _, _ = on(SCALE[:3] * y[:3])
        return V - SCALE[3] * y[3]

    def cons_jac(y):
        _, G, _ = on(SCALE[:3] * y[:3])
        return np.hstack([G * SCALE[:3], -SCALE[3] * np.ones((len(G), 1))])

    y0 = np.concatenate([x0, [V0[0]]]) / SCALE
    res = minimize(
        lambda y: -y[3], y0, jac=lambda y: -np.eye(4)[3], method="SLSQP",
        constraints=[{"type": "ineq", "fun": cons, "jac": cons_jac}],
        bounds=[(lo / s, hi / s) for (lo, hi), s in zip(BOUNDS + [(0, 200)], SCALE, strict=True)],
        options={"maxiter": args.maxiter, "ftol": 1e-6},
    )  # fmt: skip
    x, t = SCALE[:3] * res.x[:3], SCALE[3] * res.x[3]
    V, G, names = on(x)
    print(f"SLSQP: {res.message} ({res.nit} iterations, {len(on.cache)} onset sets)")
    print(f"x = (m_A, s_A, s_B) = {np.round(x, 5).tolist()}; t = {t:.5f} m/s; "
          f"V_(j) = {np.round(V, 5).tolist()} ({', '.join(names)})")  # fmt: skip
    print(f"first instability {V0[0]:.5f} -> {V[0]:.5f} m/s ({V[0] - V0[0]:+.3f} m/s, "
          f"{100 * (V[0] / V0[0] - 1):+.2f} %)")  # fmt: skip
    k = kkt(V, G, x, t)
    r, of = k["stationarity_residual"], k.get("of", 1.0)
    print(f"KKT: active {k['active']}; multipliers {k['multipliers']}; stationarity "
          f"residual {r:.2e} (|grad t| {of:.1f}, scaled)")  # fmt: skip
    optimum = S.apply_design(base, design(x))
    mass = [sum(lm.mass for lm in a.structure.lumped_masses) for a in (base, optimum)]
    print(f"lumped mass {mass[0]:.6f} -> {mass[1]:.6f} kg")
    path = out / "sfw_maxmin.toml"
    path.write_text(case_toml(ImportedCase(case_document(optimum), "tailor_sfw_maxmin.py")))
    again = S.free_onset_set(load_case(path), SPEEDS, RHO, N_MODES, WAKE)
    print(f"from {path}: onsets {np.round(again.speeds_ms, 5).tolist()} ({', '.join(again.kinds)})")
    summary = {"x": x.tolist(), "t": t, "V_sorted_ms": V.tolist(), "names": names,
               "V_initial_ms": V0.tolist(), "gradient": G.tolist(), "kkt": k,
               "case_file_onsets_ms": again.speeds_ms, "message": str(res.message),
               "iterations": int(res.nit), "evaluations": len(on.cache)}  # fmt: skip
    (out / "tailor_sfw_maxmin.json").write_text(json.dumps(summary, indent=2))
    print(
        f"check: flexwing flutter {path} --free --speeds 50:90:5 --n-modes {N_MODES} "
        f"--wake-chords {WAKE:g} --json"
    )


if __name__ == "__main__":
    main()
