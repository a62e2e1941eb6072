"""Reconstruct the Swept Flying Wing's unstated section data from Table 5's rigid-body properties.

    python scripts/sfw_reconstruction.py [--n-elements 20] [--json FILE]

The paper (Simpson & Palacios 2015, Tables 4-5) gives the SFW's spanwise properties and, for the
three lumped-mass positions, m_total, CoG, I_roll, I_pitch and I_yaw; it does not give the
section centre of mass, the section inertias about e2 and e3, or in which axes the lumped
masses' offset and pitch inertia are meant. Table 5 has I_yaw - I_roll - I_pitch = -(10 + the
integral of I1) in all three cases, so J2 = J3; a cross-section has J1 = J2 + J3, so the section
inertia is J = diag(I1, a I1, a I1) with a = 0.5 (the default of ``--ratio``).

For each reading of those axes this script fits, to the rigid-body properties only,

- the beam root position (the nose apex at x = 0, the beam on a constant chord fraction) and
  the section centre of mass xi = cg_const + cg_chord c aft of the beam, to the CoG and I_pitch
  of the three cases, with a held (``--ratio``; I_roll and I_yaw stay independent checks);
- and, for comparison, the same with a free as well, to all of CoG, I_roll, I_pitch, I_yaw
  (12 numbers; a then absorbs the I_roll / I_yaw misfit and need not be physical),

then reports the rigid-body errors and the free-free frequencies against Table 5 (position by
position, as Table 5 lists them in ascending order). The frequencies are never used in a fit.
docs/sfw-reconstruction.md discusses the result.
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from flexwing.cases.sfw import ROOT, TABLE5_FREQ_HZ, TABLE5_RIGID, sfw
from flexwing.io.atomic import atomic_write_text
from flexwing.structure.mass import mass_properties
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
        ea_chord_fraction=x[0] / ROOT["chord"],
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


def fit(reading: tuple[str, str, str], n: int, ratio: float | None = 0.5) -> np.ndarray:
    """Least squares over x = (root_x, cg_const, cg_chord[, a]): CoG (% chord) and I_pitch (%)
    of the three cases with a = ``ratio`` held, or all four properties with a free (None)."""

    def residual(v: np.ndarray) -> np.ndarray:
        x = v if ratio is None else np.r_[v, ratio]
        errs = [rigid_errors(build(f, x, reading, n), f) for f in sorted(TABLE5_RIGID)]
        return np.concatenate([e if ratio is None else e[[0, 2]] for e in errs])

    x0 = np.array([0.38, -0.25, 0.34, 0.5])[: 4 if ratio is None else 3]
    lower = [-np.inf, -np.inf, -np.inf, 0.0][: len(x0)]
    sol = least_squares(residual, x0, bounds=(lower, np.inf), x_scale=0.1, xtol=1e-12)
    return sol.x if ratio is None else np.r_[sol.x, ratio]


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
    ap.add_argument("--n-elements", type=int, default=20, help="beam elements per wing (x10)")
    ap.add_argument("--ratio", type=float, default=0.5, help="section inertia ratio a held")
    ap.add_argument("--json", help="write every reading's fit and errors to this JSON file")
    args = ap.parse_args(argv)
    if args.n_elements < 10 or args.n_elements % 10:
        ap.error(f"--n-elements: got {args.n_elements}; expected a multiple of 10")
    rows = []
    print(
        "reading (section cg / lumped offset / lumped inertia), a held or fitted: unknowns; "
        "max |rigid error| (CoG % chord, inertias %); max |frequency error| % per case; rms"
    )
    for reading, ratio in itertools.product(READINGS, (args.ratio, 0.0, None)):
        x = fit(reading, args.n_elements, ratio)
        res = evaluate(x, reading, args.n_elements)
        fe = np.array([res[f]["frequency_errors_percent"] for f in sorted(res)])
        re = np.array([res[f]["rigid_errors"] for f in sorted(res)])
        tag = "fit" if ratio is None else f"{ratio:g}"
        worst = " ".join(f"{v:4.1f}" for v in np.abs(fe).max(1))
        rows.append({"reading": reading, "ratio": tag, "x": x.tolist(), "cases": res})
        print(
            f"{'/'.join(reading):28s} a {tag:4s}: root_x {x[0]:.4f} cg {x[1]:+.4f}{x[2]:+.4f}c "
            f"a {x[3]:.3f} | rigid {np.max(np.abs(re)):.2f} | freq "
            f"{worst} | rms {np.sqrt(np.mean(fe**2)):.2f}"
        )
    if args.json:
        blob = {"n_elements": args.n_elements, "readings": rows}
        atomic_write_text(Path(args.json), json.dumps(blob, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
