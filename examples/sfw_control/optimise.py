"""Optimise the order-6 scheduled output feedback on the cached design points (bff_of2.md)."""

import logging
import sys
import time

import points_io  # noqa: F401  # isort: skip  (sets the thread counts before numpy)
import numpy as np
from points_io import S, bscale, knots, load_points, x_from_json

import flexwing.control.fixed_order as fo
from flexwing.control.fixed_order import Targets, _Problem, constraints, optimise

logging.basicConfig(level=logging.INFO)

top = float(sys.argv[1])
rw = float(sys.argv[2])
tag = sys.argv[3]
it = int(sys.argv[4])
start = sys.argv[5] if len(sys.argv) > 5 else "json"
pts = load_points()
top30 = float(sys.argv[6]) if len(sys.argv) > 6 else top
sel = [
    p
    for p in pts
    if p.label.startswith("baseline")
    or (p.label.startswith("m20") and p.V <= top)
    or (p.label.startswith("m30") and p.V <= top30)
]
prob = _Problem(sel, S, knots, 3, bscale, Targets(rate_weight=rw))
x0 = x_from_json() if start == "json" else np.load(start)
t0 = time.process_time()
fo.BETAS = tuple(float(b) for b in (sys.argv[7].split(",") if len(sys.argv) > 7 else fo.BETAS))
x, rec = optimise(prob, x0, it)
print("cpu", time.process_time() - t0, rec)
np.save(f"x_{tag}.npy", x)
comp = prob.comp(x)
print("poles", comp.sigma, comp.omega)
for c in prob.consts:
    f = constraints(comp, c, prob.alpha, prob.t, False)
    print(c.p.label, {k: round(float(v.g.max()), 3) for k, v in f.items()})
