"""comp_TAG.json of optimise.py (or an x.npy of the older runs) -> scheduled controller files
like design._fixed_order: point i = Tustin of Eq. (F1) at knot i's plant step, info from
bff_of.npz (same sensors, actuator, knots, model).
Run: python export.py comp_TAG.json OUT [points.npz]"""

import json
import os
import sys

import points_io  # noqa: F401  # isort: skip  (sets the thread counts before numpy)
import numpy as np
from points_io import HERE, S, bscale, knots, load_points

from flexwing.control.controller import Controller, load_controller
from flexwing.control.fixed_order import Compensator, Problem, Targets, point_record

src, out = sys.argv[1], sys.argv[2]
pts = load_points(sys.argv[3] if len(sys.argv) > 3 else None)
if src.endswith(".json"):
    with open(src) as f:
        made = json.load(f)
    comp = Compensator.from_dict(made["compensator"])
else:  # an x of the first runs (no washout)
    made = {}
    comp = Problem(pts, S, knots, 3, bscale, Targets()).comp(np.load(src))
old = load_controller(os.path.join(HERE, "bff_of.npz"))
info = dict(old.info)
info["point_designs"] = [
    {
        "compensator": comp.to_dict(),
        "made_by": " ".join(sys.argv),
        "optimise_args": made.get("args"),
        "figures": [point_record(comp, p) for p in pts],
    }
]
mats = [comp.discrete(V, p.dt) + (p.dt,) for V, p in zip(knots, old.points, strict=True)]
names = (list(old.input_names), list(old.output_names), old.design, info)
cps = [Controller(*m, *names) for m in mats]
c0 = cps[0]
ctrl = Controller(c0.A, c0.B, c0.C, c0.D, c0.dt, *names, cps, list(map(float, knots)))
print(ctrl.save(out))
