"""x (npy) -> scheduled controller files like design._fixed_order: point i = Tustin of Eq. (F1)
at knot i's plant step, info from bff_of.npz (same sensors, actuator, knots, model)."""

import os
import sys

import points_io  # noqa: F401  # isort: skip  (sets the thread counts before numpy)
import numpy as np
from points_io import HERE, S, bscale, knots, load_points

from flexwing.control.controller import Controller, load_controller
from flexwing.control.fixed_order import Targets, _Problem, point_record

x = np.load(sys.argv[1])
out = sys.argv[2]
old = load_controller(os.path.join(HERE, "bff_of.npz"))
pts = load_points()
prob = _Problem(pts, S, knots, 3, bscale, Targets())
comp = prob.comp(x)
info = dict(old.info)
info["point_designs"] = [
    {
        "compensator": comp.to_dict(),
        "made_by": " ".join(sys.argv),
        "figures": [point_record(comp, p) for p in pts],
    }
]
mats = []
for V, p in zip(knots, old.points, strict=True):
    mats.append(comp.discrete(V, p.dt) + (p.dt,))
names = (list(old.input_names), list(old.output_names), old.design, info)
cps = [Controller(*m, *names) for m in mats]
c0 = cps[0]
ctrl = Controller(c0.A, c0.B, c0.C, c0.D, c0.dt, *names, cps, list(map(float, knots)))
print(ctrl.save(out))
