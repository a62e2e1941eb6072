"""Shared by optimise.py and export.py: the cached design points and the start."""

# ruff: noqa: E402  (the thread counts are set before numpy is imported)

import json
import os
import sys

for v in ("OMP_NUM_THREADS", "NUMBA_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(v, "1")
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import numpy as np

from flexwing.control.fixed_order import DesignPoint, selector

HERE = os.path.dirname(os.path.abspath(__file__))


def load_points(path: str | None = None):
    d = np.load(path or os.path.join(HERE, "points.npz"))
    pts = []
    for i in range(int(d["n"])):

        def g(k, i=i):
            return d[f"p{i}_{k}"]

        p = DesignPoint(
            float(g("V")),
            float(g("dt")),
            g("A"),
            g("Bu"),
            g("C"),
            g("z"),
            g("Pyu"),
            g("Pyw"),
            float(g("servo_a")),
            float(g("omega_a")),
            str(g("label")),
            bool(g("margins_required")),
        )
        pts.append(p)
    return pts


sens = ["q", "az_cg"]
S = selector(sens)
bscale = np.array([1e-2 / 1e-3, 1e-2 / 1e-2])
knots = [45, 55, 65, 80]


def x_from_json(path: str | None = None):
    with open(path or os.path.join(HERE, "bff_of.json")) as f:
        c = json.load(f)["controller"]["info"]["point_designs"][0]["compensator"]
    poles = np.array(c["poles_1_s"])
    B = np.array(c["B_knots"])
    return np.concatenate([poles[:, 0] / 10, poles[:, 1] / 10, (B / bscale[None, None, :]).ravel()])
