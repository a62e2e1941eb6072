"""Tailoring the Ricketts & Doggett plate: redistribute its thickness along the span at fixed
structural weight to raise the clamped flutter onset, with SciPy's SLSQP on exact gradients
(flexwing.analysis.sensitivity, docs/sensitivity.md).

Design: the thickness ratio tau_e = t_e / t of each element. Stiffness-to-mass scaling
(``--section``): thin-walled (a box of wall thickness t: every stiffness, the mass and the
inertia ~ t), or a solid plate (the default): GJ, EI2 ~ t^3; EA, GA2, GA3, EI3 ~ t; mass per
length ~ t; section inertia ~ t (its t^3 part, (t / c_n)^2 ~ 3e-4 of it, is neglected). Weight:
sum_e m_e L_e tau_e fixed. Bounds 0.7 <= tau_e <= 1.3. Each candidate's onset is solved by
Newton from the previous one (the same branch); the optimum is checked by a fresh flutter
analysis over the speed grid, and its KKT conditions printed (at an interior optimum dV/dtau_e /
(m_e L_e) is one multiplier for all e). The divergence speed is kept above the flutter onset
(V_D >= V_F, so that the first instability stays the flutter being raised; linear divergence of
analysis/divergence.py).

    python examples/tailor_rd_thickness.py [--sweep -15] [--n-elements 6] [--m-chordwise 4]
        [--wake-chords 5] [--groups G]

``--groups G`` ties the ratios of G contiguous groups of elements (np.array_split of the span,
root first): one ratio per group, d/dtau_g the sum of its elements' d/dtau_e.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np
from scipy.optimize import minimize

from flexwing.analysis import sensitivity as S
from flexwing.analysis.crossings import first_flutter
from flexwing.analysis.divergence import aero_stiffness
from flexwing.analysis.flutter import flutter_analysis
from flexwing.cases import get_case
from flexwing.errors import ConvergenceError

PLATE = {"EA": 1, "GA2": 1, "GA3": 1, "GJ": 3, "EI2": 3, "EI3": 1}  # solid plate: stiffness ~ t^k
THIN_WALLED = dict.fromkeys(PLATE, 1)  # thin-walled box of wall thickness t: EI, GJ, EA ~ t
POWER = dict(PLATE)  # the scaling in use (--section)
SPEEDS = np.arange(40.0, 121.0, 5.0)
LOW, HIGH = 0.7, 1.3  # thickness bounds (ratios)


def design(tau: np.ndarray) -> dict[str, float]:
    """Case paths and values of the thickness ratios tau (one per element)."""
    out = {}
    for e, t in enumerate(tau):
        for term, k in POWER.items():
            out[f"beams.0.stiffness.{term}[{e}]"] = float(t**k)
        out[f"beams.0.mass_per_length[{e}]"] = float(t)
        out[f"beams.0.inertia[{e}]"] = float(t)
    return out


class Onset:
    """V_F(tau) and dV_F/dtau, each candidate warm-started from the last onset."""

    def __init__(self, base, rho: float, wake_chords: float):
        self.base, self.rho, self.wake_chords = base, rho, wake_chords
        model = S.flutter_model(base, None, wake_chords)
        res = flutter_analysis(base, SPEEDS, rho, None, wake_chords, model=model)
        first = first_flutter(res.instabilities)
        self.last = S.solve_onset(model, rho, first.speed_ms, 2j * np.pi * first.frequency_hz)
        self.last_tau = np.ones(base.structure.n_elements)
        self.cache: dict[bytes, tuple[float, np.ndarray]] = {}

    def __call__(self, tau: np.ndarray) -> tuple[float, np.ndarray]:
        key = np.asarray(tau, float).tobytes()
        if key not in self.cache:
            aircraft, model, on = self._continued(np.asarray(tau, float))
            self.cache[key] = (on.speed_ms, self._gradient(aircraft, model, on, tau))
        return self.cache[key]

    def _continued(self, tau: np.ndarray, depth: int = 6):
        """The onset at tau by Newton from the last one; on failure, through the midpoint of
        the design step (continuation in the design)."""
        aircraft = S.apply_design(self.base, design(tau))
        model = S.flutter_model(aircraft, None, self.wake_chords)
        p = self.last.point
        try:
            on = S.solve_onset(model, self.rho, self.last.speed_ms, p.lam, p.v)
        except ConvergenceError:
            if depth == 0:
                raise
            self._continued(0.5 * (tau + self.last_tau), depth - 1)
            return self._continued(tau, depth - 1)
        self.last, self.last_tau = on, tau
        return aircraft, model, on

    @staticmethod
    def _gradient(aircraft, model, on, tau: np.ndarray) -> np.ndarray:
        variables = S.parse_variables(aircraft, list(design(np.ones(len(tau)))))
        return chain(variables, S.onset_gradient(model, aircraft, on, variables), tau)


def chain(variables, grads, tau: np.ndarray) -> np.ndarray:
    """d/dtau by the chain rule from the gradient in the scale factors of the design at tau
    (a scale s = (tau'/tau)^k relative to it: ds/dtau' = k / tau)."""
    g = {v.path: x for v, x in zip(variables, grads, strict=True)}
    out = np.zeros(len(tau))
    for e in range(len(tau)):
        out[e] = sum(k * g[f"beams.0.stiffness.{t}[{e}]"] for t, k in POWER.items())
        out[e] += g[f"beams.0.mass_per_length[{e}]"] + g[f"beams.0.inertia[{e}]"]
    return out / tau


class Divergence:
    """V_D(tau) = sqrt(2 q_D / rho) of the linear divergence (analysis/divergence.py) and its
    gradient; K_a does not depend on the design."""

    def __init__(self, base, rho: float):
        self.base, self.rho, self.K_a = base, rho, aero_stiffness(base)

    def __call__(self, tau: np.ndarray) -> tuple[float, np.ndarray]:
        aircraft = S.apply_design(self.base, design(tau))
        variables = S.parse_variables(aircraft, list(design(np.ones(len(tau)))))
        r = S.divergence_sensitivity(aircraft, variables, self.K_a)
        V_D = np.sqrt(2 * r.value / self.rho)
        dq = chain(variables, [r.gradient[v.path] for v in variables], tau)
        return V_D, dq / (self.rho * V_D)


def kkt(g_F: np.ndarray, weight: np.ndarray, g_in: np.ndarray | None, tau: np.ndarray) -> None:
    """KKT of max V_F s.t. weight @ (tau - 1) = 0, [V_D - V_F >= 0 when active], bounds:
    grad V_F + lam_w weight + lam_d grad(V_D - V_F) = 0 on the interior (least squares), with
    lam_d >= 0, and the residual pointing out of the box at each active bound."""
    rows = [weight] + ([] if g_in is None else [g_in])
    J = np.array(rows)
    free = (tau > LOW + 1e-6) & (tau < HIGH - 1e-6)
    lam = np.linalg.lstsq(J[:, free].T, -g_F[free], rcond=None)[0]
    r = g_F + J.T @ lam  # the reduced gradient: 0 inside, outward at the active bounds
    rel = np.abs(r[free]).max() / np.abs(g_F).max() if free.any() else 0.0
    out = np.where(tau >= HIGH - 1e-6, r >= 0, np.where(tau <= LOW + 1e-6, r <= 0, True))
    names = ["weight"] + ([] if g_in is None else ["V_D >= V_F"])
    print(f"KKT: multipliers {dict(zip(names, np.round(lam, 4).tolist(), strict=True))}; "
          f"interior {free.astype(int).tolist()}, |reduced gradient| on it {rel:.1e} of |grad|; "
          f"at the bounds pointing out: {bool(out.all())}")  # fmt: skip


class Grouped:
    """A function of the element ratios tau_e seen in the group ratios x (tau_e = x[group_e]):
    the value, and the gradient summed over each group's elements."""

    def __init__(self, f, group: np.ndarray):
        self.f, self.group = f, group

    def __call__(self, x: np.ndarray) -> tuple[float, np.ndarray]:
        value, g_e = self.f(np.asarray(x, float)[self.group])
        return value, np.bincount(self.group, weights=g_e, minlength=len(x))


def contiguous_groups(n_elements: int, n_groups: int) -> np.ndarray:
    """The group of each element: n_groups contiguous runs of the span, root first."""
    return np.concatenate([np.full(len(r), k) for k, r in
                           enumerate(np.array_split(np.arange(n_elements), n_groups))])  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sweep", type=float, default=0.0)
    ap.add_argument("--n-elements", type=int, default=6)
    ap.add_argument("--m-chordwise", type=int, default=4)
    ap.add_argument("--wake-chords", type=float, default=5.0)
    ap.add_argument(
        "--groups",
        type=int,
        default=None,
        help="contiguous groups of elements, one ratio each (default: one per element)",
    )
    ap.add_argument(
        "--section",
        choices=("plate", "thin-walled"),
        default="plate",
        help="stiffness-to-mass scaling: plate GJ, EI2 ~ t^3; thin-walled all ~ t",
    )
    a = ap.parse_args()
    groups = a.n_elements if a.groups is None else a.groups
    if not 1 <= groups <= a.n_elements:
        ap.error(f"--groups: {groups}, expected 1 to --n-elements ({a.n_elements})")
    if a.wake_chords <= 0:
        ap.error(f"--wake-chords: {a.wake_chords}, expected > 0")
    wall0, cpu0 = time.perf_counter(), time.process_time()
    POWER.update(PLATE if a.section == "plate" else THIN_WALLED)
    print(f"section: {a.section}, stiffness ~ t^k with k = {POWER}; mass, inertia ~ t")
    base = get_case("ricketts-doggett", {"n_elements": a.n_elements, "m_chordwise": a.m_chordwise,
                                         "sweep_deg": a.sweep})  # fmt: skip
    st = base.structure
    group = contiguous_groups(st.n_elements, groups)
    weight = np.bincount(group, weights=st.mass[:, 0, 0] * st.element_length)  # kg per unit tau
    tracked = Onset(base, base.rho, a.wake_chords)
    onset, div = Grouped(tracked, group), Grouped(Divergence(base, base.rho), group)
    n = groups
    V0, g0 = onset(np.ones(n))
    print(f"initial: V_F = {V0:.4f} m/s, dV_F/dtau = {np.round(g0, 3).tolist()}")
    res = minimize(
        lambda x: -onset(x)[0] / V0,
        np.ones(n),
        jac=lambda x: -onset(x)[1] / V0,
        method="SLSQP",
        bounds=[(LOW, HIGH)] * n,
        constraints=[
            {
                "type": "eq",
                "fun": lambda x: weight @ (x - 1.0) / weight.sum(),
                "jac": lambda x: weight / weight.sum(),
            },
            {
                "type": "ineq",
                "fun": lambda x: (div(x)[0] - onset(x)[0]) / V0,
                "jac": lambda x: (div(x)[1] - onset(x)[1]) / V0,
            },
        ],
        options={"ftol": 1e-10, "maxiter": 60},
    )
    tau = res.x
    V, g = onset(tau)
    print(f"SLSQP: {res.message} ({res.nit} iterations, {len(tracked.cache)} onsets)")
    print(f"tau = {np.round(tau, 4).tolist()}, weight change {weight @ (tau - 1):.2e} kg")
    print(f"tracked onset V_F = {V:.4f} m/s ({100 * (V / V0 - 1):+.2f} %)")
    V_D, g_D = div(tau)
    print(f"linear divergence V_D = {V_D:.4f} m/s (initial {div(np.ones(n))[0]:.4f}); "
          f"V_D >= V_F {'active' if V_D - V < 1e-3 * V else 'inactive'}")  # fmt: skip
    kkt(g, weight, g_D - g if V_D - V < 1e-3 * V else None, tau)
    check = flutter_analysis(S.apply_design(base, design(tau[group])), SPEEDS, base.rho, None,
                             a.wake_chords)  # fmt: skip
    first = first_flutter(check.instabilities)
    print(f"fresh flutter analysis of the optimum: first onset {first.speed_ms:.4f} m/s "
          f"({first.frequency_hz:.2f} Hz, {first.mechanism}); its divergence (z = 1) "
          f"{check.divergence_speed_ms:.2f} m/s")  # fmt: skip
    print(f"time: {time.process_time() - cpu0:.1f} CPU-s, {time.perf_counter() - wall0:.1f} s wall",
          file=sys.stderr)  # fmt: skip


if __name__ == "__main__":
    main()
