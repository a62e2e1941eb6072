"""Reconstruct the Swept Flying Wing's unstated section data from Table 5's rigid-body properties.

    python scripts/sfw_reconstruction.py [--n-elements 20] [--json FILE]

The paper (Simpson & Palacios 2015, Tables 4-5) gives the SFW's spanwise properties and, for the
three lumped-mass positions, m_total, CoG, I_roll, I_pitch and I_yaw; it does not give the
section centre of mass, the section inertias about e2 and e3, or in which axes the lumped
masses' offset and pitch inertia are meant. For each reading of those axes this script fits the
continuous unknowns to the rigid-body properties only:

- the beam root position (the nose apex at x = 0, the beam on a constant chord fraction),
- the section centre of mass xi = cg_const + cg_chord c aft of the beam,
- the section inertia ratio a of J = diag(I1, a I1, a I1) (J2 = J3 because Table 5 has
  I_yaw - I_roll - I_pitch = -(10 + the integral of I1) in all three cases),

to the CoG, I_pitch, I_roll and I_yaw of the three cases (12 numbers, 4 unknowns), then reports
the rigid-body residuals and the free-free frequencies against Table 5 (docs/sfw-reconstruction.md
discusses the result). The frequencies are never used in the fit.
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from flexwing.analysis.mass import mass_properties
from flexwing.cases.sfw import TABLE5_FREQ_HZ, TABLE5_RIGID, sfw
from flexwing.io.atomic import atomic_write_text
from flexwing.structure.modal import modal_analysis

READINGS = list(
    itertools.product(("section", "streamwise"), ("streamwise", "section"), ("pitch", "beam"))
)


def build(fraction: float, x: np.ndarray, reading: tuple[str, str, str], n: int):
    """The SFW at one mass position for unknowns x = (root_x, cg_const, cg_chord, a)."""
    cg_axis, offset_axis, inertia_axis = reading
    return sfw(
        mass_span_fraction=fraction,
        n_elements=n,
        root_x=x[0],
        ea_chord_fraction=x[0] / 1.15,
        cg_const=x[1],
        cg_chord=x[2],
        section_inertia_ratio=x[3],
        section_cg_axis=cg_axis,
        lumped_offset_axis=offset_axis,
        lumped_inertia_axis=inertia_axis,
    )


def rigid_errors(aircraft, fraction: float) -> np.ndarray:
    """(CoG - Table 5 in % root chord, I_roll, I_pitch, I_yaw errors in %)."""
    p = mass_properties(aircraft).to_dict()
    _, cg, i_roll, i_pitch, i_yaw = TABLE5_RIGID[fraction]
    return np.array(
        [
            p["cg_percent_root_chord"] - cg,
            100 * (p["I_roll_kgm2"] / i_roll - 1),
            100 * (p["I_pitch_kgm2"] / i_pitch - 1),
            100 * (p["I_yaw_kgm2"] / i_yaw - 1),
        ]
    )


def fit(reading: tuple[str, str, str], n: int, fit_ratio: bool = True) -> np.ndarray:
    """Least squares of the 12 rigid-body numbers (CoG in % chord, inertias in %) over x."""

    def residual(v: np.ndarray) -> np.ndarray:
        x = v if fit_ratio else np.r_[v, 0.0]
        return np.concatenate(
            [rigid_errors(build(f, x, reading, n), f) for f in sorted(TABLE5_RIGID)]
        )

    x0 = np.array([0.38, -0.21, 0.29, 1.0])[: 4 if fit_ratio else 3]
    lower = [-np.inf, -np.inf, -np.inf, 0.0][: len(x0)]
    sol = least_squares(residual, x0, bounds=(lower, np.inf), x_scale=0.1)
    return sol.x if fit_ratio else np.r_[sol.x, 0.0]


def evaluate(x: np.ndarray, reading: tuple[str, str, str], n: int) -> dict:
    out = {}
    for f in sorted(TABLE5_RIGID):
        a = build(f, x, reading, n)
        freq = modal_analysis(a.structure, n_modes=8).elastic_frequencies_hz
        out[f] = {
            "rigid_errors": rigid_errors(a, f).tolist(),
            "frequency_errors_percent": (100 * (freq / np.array(TABLE5_FREQ_HZ[f]) - 1)).tolist(),
        }
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n-elements", type=int, default=20, help="beam elements per wing")
    ap.add_argument("--json", help="write every reading's fit and errors to this JSON file")
    args = ap.parse_args(argv)
    rows = []
    print(
        "reading (section cg, lumped offset, lumped inertia), a fitted or 0: unknowns; "
        "max |rigid error| (CoG % chord, inertias %); max |frequency error| % per case; rms"
    )
    for reading, fit_ratio in itertools.product(READINGS, (True, False)):
        x = fit(reading, args.n_elements, fit_ratio)
        res = evaluate(x, reading, args.n_elements)
        fe = np.array([res[f]["frequency_errors_percent"] for f in sorted(res)])
        re = np.array([res[f]["rigid_errors"] for f in sorted(res)])
        rows.append({"reading": reading, "fit_ratio": fit_ratio, "x": x.tolist(), "cases": res})
        print(
            f"{'/'.join(reading):28s} a {'fit' if fit_ratio else '0  '}: "
            f"root_x {x[0]:.4f} cg {x[1]:+.4f}{x[2]:+.4f}c a {x[3]:.3f} | rigid "
            f"{np.max(np.abs(re)):.2f} | freq {' '.join(f'{v:4.1f}' for v in np.abs(fe).max(1))}"
            f" | rms {np.sqrt(np.mean(fe**2)):.2f}"
        )
    if args.json:
        blob = {"n_elements": args.n_elements, "readings": rows}
        atomic_write_text(Path(args.json), json.dumps(blob, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
