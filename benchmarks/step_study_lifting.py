"""Step study of the clamped flutter onset's gradient about the static aeroelastic equilibrium
(docs/sensitivity.md "About a lifting reference"): dq*/dp against re-solved equilibria and
dV_F/dp against central differences of re-solved analyses (equilibrium + onset) at p (1 +- h),
h = 1e-2 ... 1e-6. R&D 0 deg wing, n_elements = 6, m_chordwise = 4, wake 5 chords, rho = 1.

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 python benchmarks/step_study_lifting.py 3
"""

from __future__ import annotations

import sys
import time

import numpy as np

from flexwing.analysis.sensitivity import (
    apply_design,
    lifting_flutter_sensitivity,
    lifting_onset,
    lifting_onset_gradient,
    lifting_reference,
    parse_variables,
)
from flexwing.cases import get_case

STEPS = (1e-2, 1e-3, 1e-4, 1e-5, 1e-6)


def main() -> None:
    A = float(sys.argv[1]) if len(sys.argv) > 1 else 3.0
    rd = get_case("ricketts-doggett", {"n_elements": 6, "m_chordwise": 4})
    paths = ["beams.0.stiffness.GJ", "beams.0.stiffness.EI2", "beams.0.mass_per_length"]
    vs = parse_variables(rd, paths)
    t = time.process_time()
    sens = lifting_flutter_sensitivity(rd, vs, [40, 50, 60], A, 1.0, 5.0)
    f0 = sens.extra["frequency_hz"]
    print(f"alpha {A:g} deg: V_F {sens.value:.9f} m/s, {f0:.6f} Hz, "
          f"{time.process_time() - t:.2f} CPU-s with the analysis")  # fmt: skip
    V0 = sens.value
    on = lifting_onset(rd, 1.0, V0, 2j * np.pi * f0, A, 5.0)
    g, _ = lifting_onset_gradient(on, vs)
    ref = on.reference
    for v in vs[:2]:
        plus, minus = (apply_design(rd, {v.path: 1 + s * 1e-3}) for s in (1, -1))
        ex = ref.design_rate(plus, minus, 1e-3).reshape(-1, 6)[:, :3]
        errs = []
        for h in STEPS[:4]:
            sp_, sm_ = (lifting_reference(apply_design(rd, {v.path: 1 + s * h}), V0, A, 1.0,
                                          5.0).state for s in (1, -1))  # fmt: skip
            fd = (sp_.pos_A - sm_.pos_A) / (2 * h)
            errs.append(np.abs(fd - ex).max() / np.abs(ex).max())
        print(f"  dq*/d{v.path}: max|fd - exact| / max|exact| at h = 1e-2..1e-5: "
              + ", ".join(f"{e:.2e}" for e in errs))  # fmt: skip
    print("| variable | exact | " + " | ".join(f"h = {h:.0e}" for h in STEPS) + " | best |")
    for v, gi in zip(vs, g, strict=True):
        row = []
        for h in STEPS:
            Vp, Vm = (lifting_onset(apply_design(rd, {v.path: 1 + s * h}), 1.0, V0, on.point.lam,
                                    A, 5.0).speed_ms for s in (1, -1))  # fmt: skip
            row.append((Vp - Vm) / (2 * h))
        err = min(abs(r / gi - 1) for r in row)
        print(f"| `{v.path}` | {gi:.7g} | " + " | ".join(f"{r:.7g}" for r in row)
              + f" | {err:.1e} |", flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
