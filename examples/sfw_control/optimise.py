"""Optimise the order-6 scheduled output feedback on the cached design points (bff_of2.md,
bff_of3.md) with the public API of control/fixed_order.py; writes comp_TAG.json (the
compensator and the record) and prints each model's worst constraint value."""

import argparse
import json
import logging
import time

import points_io  # noqa: F401  # isort: skip  (sets the thread counts before numpy)
import numpy as np
from points_io import (
    S,
    bscale,
    knots,
    load_points,
    x_from_compensator,
    x_from_controller,
    x_from_json,
)

import flexwing.control.fixed_order as fo
from flexwing.control.fixed_order import Problem, Targets, constraints, optimise, select_points

logging.basicConfig(level=logging.INFO)
ap = argparse.ArgumentParser()
ap.add_argument("tag")
ap.add_argument("--points", default=None, help="points.npz of build_points.py")
ap.add_argument(
    "--start", default="json", help="'json' (bff_of.json), x.npy, comp_*.json or a controller .npz"
)
ap.add_argument("--top", default="m20=60,m30=42.5", help="case=top speed (m/s) of its models")
ap.add_argument("--per-model", action="store_true", help="Eq. F4: mean of each model's max")
ap.add_argument("--washout", default="", help="channels with zero DC gain (Eq. F5): q,az_cg")
ap.add_argument("--rate-cap", type=float, default=100.0, help="deg/s per m/s of gust")
ap.add_argument("--rate-weight", type=float, default=0.25)
ap.add_argument("--phase", type=float, default=47.0, help="disk phase margin (deg)")
ap.add_argument("--iter", type=int, default=100, help="L-BFGS-B iterations per beta")
ap.add_argument("--betas", default=",".join(map(str, fo.BETAS)))
ap.add_argument("--decay-floor", type=float, default=0.0, help="1/s, fixed_order.DECAY_FLOOR")
a = ap.parse_args()

fo.DECAY_FLOOR = a.decay_floor
top = {k: float(v) for k, v in (kv.split("=") for kv in a.top.split(",") if kv)}
sel = select_points(load_points(a.points), top)
wash = tuple(points_io.sens.index(c) for c in a.washout.split(",") if c)
t = Targets(a.phase, a.rate_cap, rate_weight=a.rate_weight)
prob = Problem(sel, S, knots, 3, bscale, t, per_model=a.per_model, washout=wash)
if a.start == "json":
    x0 = x_from_json()
elif a.start.endswith(".json"):
    x0 = x_from_compensator(a.start)
elif a.start.endswith(".npz"):
    x0 = x_from_controller(a.start)
else:
    x0 = np.load(a.start)
t0 = time.process_time()
fo.BETAS = tuple(float(b) for b in a.betas.split(","))
x, rec = optimise(prob, x0, a.iter)
comp = prob.comp(x)
print("cpu", time.process_time() - t0, rec)
print("poles", comp.sigma, comp.omega)
per = {}
for c in prob.consts:
    f = constraints(comp, c, prob.alpha, prob.t, False)
    per[c.p.label] = {k: round(float(v.g.max()), 3) for k, v in f.items()}
    print(c.p.label, per[c.p.label])
out = {"args": vars(a), "record": rec, "compensator": comp.to_dict(), "per_model": per}
with open(f"comp_{a.tag}.json", "w") as fh:
    json.dump(out, fh, indent=1, default=float)
