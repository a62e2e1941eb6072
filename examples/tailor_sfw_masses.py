"""Swept Flying Wing: place and size the lumped masses at fixed total mass to raise the first
oscillatory free-flight instability (V_1: the body-freedom flutter at the start), with SciPy's
SLSQP on the onset's exact
derivative about the trim (analysis/sensitivity.py ``free_onset_gradient``, Eq. B;
docs/sensitivity.md), issue 16 item 5a.

Each wing's 40 kg mass is split into an inboard mass A (m_A at span fraction s_A) and an
outboard mass B (40 - m_A at s_B), the same on both wings (symmetric pairs
``lumped_masses.0,1`` and ``lumped_masses.2,3``): the total mass is fixed by construction and
the design is x = (m_A, s_A, s_B), 4 <= m_A <= 36 kg, 0.05 <= s <= ``--max-span`` (0.32: near
0.33 the body-freedom flutter stops crossing and the first instability jumps to another
branch near 80 m/s, a kink SLSQP cannot follow; docs/sensitivity.md). The start
(20 kg + 20 kg at 10 % span) is the sfw case itself. Each candidate's onset comes from a fresh
``free_flight_stability`` over the speed grid (bisected to 1e-7 m/s); the optimum is written as
a case file (the masses at nodes, as the lever rule placed them) which is loaded again and
analysed by ``flexwing flutter CASEFILE --free``. Test mesh: 10 elements a wing, 4 chordwise
panels, 8 modes, a 5-chord wake.

    python examples/tailor_sfw_masses.py --out /tmp/sfw_tailored

Its result is examples/sfw_tailored_masses.toml (V_1 40.537 -> 82.254 m/s, where the first
oscillatory crossing is the antisymmetric 1asT / rigid roll one: the BFF no longer crosses).
V_1 here counts oscillatory crossings only: at that design the phugoid merges with the short
period into a fast real (pitch) root, Re s > 1 /s from ~64 m/s, which V_1 does not see. The
bounded problem on growth rates (the BFF pair's first peak, the slow roots' level), which
counts that root, is examples/tailor_sfw_maxmin.py.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

from flexwing.analysis import sensitivity as S
from flexwing.cases import get_case
from flexwing.errors import CaseError
from flexwing.io.case_writer import ImportedCase, case_toml
from flexwing.model.casefile import load_case, read_case_document

MESH = {"n_elements": 10, "m_chordwise": 4}
RHO, N_MODES, WAKE = 1.225, 8, 5.0
SPEEDS = np.arange(30.0, 91.0, 5.0)
PAIR_A, PAIR_B = "lumped_masses.0,1", "lumped_masses.2,3"
PATHS = [f"{PAIR_A}.mass", f"{PAIR_A}.span_fraction", f"{PAIR_B}.span_fraction"]
EXAMPLES = Path(__file__).resolve().parent


def split_masses(aircraft):
    """Each lumped mass halved into two at its node: (A right, A left, B right, B left)."""
    st = aircraft.structure
    half = [dataclasses.replace(lm, mass=lm.mass / 2, inertia_A=np.asarray(lm.inertia_A) / 2)
            for lm in st.lumped_masses]  # fmt: skip
    return dataclasses.replace(aircraft, structure=dataclasses.replace(
        st, lumped_masses=tuple(half + [dataclasses.replace(m) for m in half])))  # fmt: skip


def design(x) -> dict[str, float]:
    """Design values (apply_design paths) of x = (m_A, s_A, s_B): pair totals 2 m_A, 2 m_B."""
    m_a, s_a, s_b = map(float, x)
    return {PATHS[0]: 2 * m_a, f"{PAIR_B}.mass": 2 * (40.0 - m_a), PATHS[1]: s_a, PATHS[2]: s_b}


class Problem:
    """The onset and its gradient in x, cached by x (SLSQP asks for both at each point)."""

    def __init__(self, base):
        self.base = base
        self.variables = S.parse_variables(base, PATHS + [f"{PAIR_B}.mass"])
        self.cache: dict[tuple, tuple[float, np.ndarray]] = {}
        self.last = 40.0  # m/s: the window of the next search is centred near it

    def __call__(self, x) -> tuple[float, np.ndarray]:
        key = tuple(np.round(x, 12))
        if key not in self.cache:
            d = design(x)
            candidate = S.apply_design(self.base, d)
            try:  # a window about the last onset, the whole grid where it does not bracket it
                window = np.arange(max(20.0, self.last - 8.0), self.last + 13.0, 4.0)
                onset, _ = S.free_flight_onset(candidate, 0, window, RHO, N_MODES, WAKE)
            except CaseError:
                onset, _ = S.free_flight_onset(candidate, 0, SPEEDS, RHO, N_MODES, WAKE)
            self.last = onset.speed_ms
            g, _, _ = S.free_onset_gradient(self.base, onset, self.variables, RHO, WAKE,
                                            design=d)  # fmt: skip
            # chain rule: d/dm_A = 2 (dV/dM_A - dV/dM_B); the positions one to one
            grad = np.array([2 * (g[0] - g[3]), g[1], g[2]])
            self.cache[key] = (onset.speed_ms, grad)
            print(f"  x = {np.round(x, 5).tolist()}: V = {onset.speed_ms:.5f} m/s, "
                  f"dV/dx = {np.round(grad, 4).tolist()}", flush=True)  # fmt: skip
        return self.cache[key]


def case_document(aircraft) -> dict:
    """examples/sfw.toml with this mesh: the sections per element and the flap stations of
    the built-in case at ``MESH``, and ``aircraft``'s lumped masses at their nodes."""
    doc = read_case_document(EXAMPLES / "sfw.toml")
    st = aircraft.structure
    n = MESH["n_elements"]
    for beam in doc["beams"]:
        elems = st.beam_elements[beam["name"]]
        beam["n_elements"] = n
        beam["sections"] = []
        for e in elems:
            m, xi, J = S._mass_parts(st.mass[e])
            K = np.diag(st.stiffness[e])
            beam["sections"].append({
                **{k: float(v) for k, v in zip(("EA", "GA2", "GA3", "GJ", "EI2", "EI3"), K,
                                               strict=True)},
                "mass_per_length": m, "cg": xi.tolist(), "inertia": np.diag(J).tolist(),
            })  # fmt: skip
    for spec, surf in zip(doc["surfaces"], aircraft.surfaces, strict=True):
        spec["m_chordwise"] = MESH["m_chordwise"]
        for cs, built in zip(spec["control_surfaces"], surf.control_surfaces, strict=True):
            cs["first_station"], cs["last_station"] = map(int, built.stations)
    doc["lumped_masses"] = []
    for lm in st.lumped_masses:
        names = [b for b, nodes in st.beam_nodes.items() if lm.node in nodes]
        name = max(names, key=lambda b: list(st.beam_nodes[b]).index(lm.node))  # root: either
        local = list(st.beam_nodes[name]).index(lm.node)
        doc["lumped_masses"].append({
            "beam": name, "span_fraction": local / n, "mass": float(lm.mass),
            "offset": np.asarray(lm.offset_A, float).tolist(),
            "inertia": np.diag(np.asarray(lm.inertia_A, float)).tolist(),
        })  # fmt: skip
    doc["description"] = "Swept Flying Wing, lumped masses placed by examples/tailor_sfw_masses.py"
    return doc


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="sfw_tailored", help="folder for the case file and JSON")
    ap.add_argument("--max-span", type=float, default=0.32, help="outboard bound of s_A, s_B")
    ap.add_argument("--maxiter", type=int, default=15)
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    base = split_masses(get_case("sfw", MESH))
    prob = Problem(base)
    x0 = np.array([20.0, 0.1, 0.1])
    V0, g0 = prob(x0)
    print(f"initial: V_1 = {V0:.5f} m/s, dV/d(m_A, s_A, s_B) = {np.round(g0, 4).tolist()}")
    bounds = [(4.0, 36.0), (0.05, args.max_span), (0.05, args.max_span)]
    scale = np.array([10.0, 0.1, 0.1])  # x = scale * y: the first step ~ 0.1 in s (dV/ds ~ 13)

    def f(y):
        V, g = prob(scale * y)
        return -V, -g * scale

    res = minimize(  # SLSQP's last iterate; the best point it evaluated is the one kept
        f,
        x0 / scale,
        jac=True,
        method="SLSQP",
        options={"maxiter": args.maxiter},
        bounds=[(lo / s, hi / s) for (lo, hi), s in zip(bounds, scale, strict=True)],
    )
    V_last = prob(scale * res.x)[0]
    key = max(prob.cache, key=lambda k: prob.cache[k][0])
    x = np.array(key)
    V, g = prob.cache[key]
    print(
        f"SLSQP: {res.message} ({res.nit} iterations, {len(prob.cache)} onsets); "
        f"last iterate {np.round(scale * res.x, 5).tolist()}: V = {V_last:.5f} m/s"
    )
    print(f"x = (m_A, s_A, s_B) = {np.round(x, 5).tolist()}; V_1 = {V:.5f} m/s "
          f"({100 * (V / V0 - 1):+.2f} %)")  # fmt: skip
    at_bound = [bool(min(abs(xi - lo), abs(xi - hi)) < 1e-6 * max(1.0, abs(hi)))
                for xi, (lo, hi) in zip(x, bounds, strict=True)]  # fmt: skip
    outward = [bool((gi > 0 and abs(xi - hi) < 1e-6) or (gi < 0 and abs(xi - lo) < 1e-6))
               for xi, gi, (lo, hi) in zip(x, g, bounds, strict=True)]  # fmt: skip
    free = [i for i in range(3) if not at_bound[i]]
    print(
        f"KKT: at a bound {at_bound}, gradient pointing out of the box there {outward}; "
        f"|dV/dx| on the free variables {np.round(np.abs(g[free]), 5).tolist()}"
    )
    optimum = S.apply_design(base, design(x))
    mass0 = sum(lm.mass for lm in base.structure.lumped_masses)
    mass1 = sum(lm.mass for lm in optimum.structure.lumped_masses)
    print(f"lumped mass {mass0:.6f} -> {mass1:.6f} kg")
    path = out / "sfw_tailored.toml"
    path.write_text(case_toml(ImportedCase(case_document(optimum), "tailor_sfw_masses.py")))
    again = load_case(path)
    check, _ = S.free_flight_onset(again, 0, SPEEDS, RHO, N_MODES, WAKE)
    print(f"from {path}: V_1 = {check.speed_ms:.5f} m/s (in memory {V:.5f})")
    summary = {"x": x.tolist(), "V_first_ms": V, "V_first_initial_ms": V0, "gradient": g.tolist(),
               "case_file_V_first_ms": check.speed_ms, "message": str(res.message),
               "iterations": int(res.nit), "onsets": len(prob.cache)}  # fmt: skip
    (out / "tailor_sfw_masses.json").write_text(json.dumps(summary, indent=2))
    print(
        f"check: flexwing flutter {path} --free --speeds 30:90:5 --n-modes {N_MODES} "
        f"--wake-chords {WAKE:g} --json"
    )


if __name__ == "__main__":
    main()
