"""Cache the multi-model design points (baseline, 20 %, 30 %) as npz for offline optimisation."""

# ruff: noqa: E402  (the thread counts are set before numpy is imported)

import os
import time

for v in ("OMP_NUM_THREADS", "NUMBA_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(v, "1")
import numpy as np

from flexwing.cases.sfw import sfw
from flexwing.control.design import design_model, lqg_ltr
from flexwing.control.fixed_order import DesignPoint
from flexwing.control.loops import frequency_responses
from flexwing.control.plant import control_plant, parse_actuators
from flexwing.linear.assemble import coupled_model

t0, c0 = time.perf_counter(), time.process_time()
sens = ["q", "az_cg"]
out = {}
knots = [45, 55, 65, 80]
cases = [
    (0.1, "baseline", list(np.arange(25, 80.1, 2.5))),
    (0.2, "m20", list(np.arange(25, 62.6, 2.5))),
    (0.3, "m30", list(np.arange(25, 62.6, 2.5))),
]
i = 0
for frac, label, speeds in cases:
    ac = sfw(frac, n_elements=10, m_chordwise=4)
    acts = parse_actuators(ac, None)
    model = coupled_model(ac, 8, 4.0, 0.01, 2)
    for V in speeds:
        dm = design_model(control_plant(model, ac, V, 1.225, acts, sens), None)
        p = DesignPoint.of(dm.ss, V, acts[0].bandwidth_hz, f"{label}@{V:g}", label == "baseline")
        d = {
            k: getattr(p, k)
            for k in (
                "V",
                "dt",
                "A",
                "Bu",
                "C",
                "z",
                "Pyu",
                "Pyw",
                "servo_a",
                "omega_a",
                "margins_required",
            )
        }
        d["label"] = p.label
        if label == "baseline" and V in knots:
            Ak, Bk, Ck, Dk = lqg_ltr(dm, 1, rate_weight=1e6)[0]
            d["Kref"] = frequency_responses(Ak, Bk, Ck, p.z)[0] + Dk[0][:, None]
        for k, v in d.items():
            out[f"p{i}_{k}"] = np.asarray(v)
        i += 1
        print(p.label, dm.ss.n_states, flush=True)
out["n"] = np.array(i)
np.savez(os.path.join(os.path.dirname(os.path.abspath(__file__)), "points.npz"), **out)
print("wall", time.perf_counter() - t0, "cpu", time.process_time() - c0)
