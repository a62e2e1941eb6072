"""Shared by optimise.py and export.py: the cached design points and the start."""

# ruff: noqa: E402  (the thread counts are set before numpy is imported)

import json
import os
import sys

for v in ("OMP_NUM_THREADS", "NUMBA_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(v, "1")
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import numpy as np

from flexwing.control.fixed_order import Compensator, DesignPoint, selector

HERE = os.path.dirname(os.path.abspath(__file__))
FIELDS = ("V", "dt", "A", "Bu", "C", "z", "Pyu", "Pyw", "servo_a", "omega_a", "label")


def load_points(path: str | None = None) -> list[DesignPoint]:
    """The design points of build_points.py (default: points.npz beside this file)."""
    d = np.load(path or os.path.join(HERE, "points.npz"))
    pts = []
    for i in range(int(d["n"])):
        v = [d[f"p{i}_{k}"] for k in FIELDS]
        for j in (0, 1, 8, 9):
            v[j] = float(v[j])
        v[10] = str(v[10])
        pts.append(DesignPoint(*v, bool(d[f"p{i}_margins_required"])))
    return pts


sens = ["q", "az_cg"]
S = selector(sens)
bscale = np.array([1e-2 / 1e-3, 1e-2 / 1e-2])
knots = [45, 55, 65, 80]


def x_of(comp: Compensator) -> np.ndarray:
    """The optimiser's parameter vector of a compensator (Problem's scaling)."""
    B = comp.B_knots / bscale[None, None, :]
    return np.concatenate([comp.sigma / 10, comp.omega / 10, B.ravel()])


def x_from_json(path: str | None = None) -> np.ndarray:
    """The start: the compensator of bff_of.json (a control.json of flexwing control)."""
    with open(path or os.path.join(HERE, "bff_of.json")) as f:
        c = json.load(f)["controller"]["info"]["point_designs"][0]["compensator"]
    return x_of(Compensator.from_dict(c))


def x_from_compensator(path: str) -> np.ndarray:
    """The start: the compensator of optimise.py's comp_TAG.json."""
    with open(path) as f:
        return x_of(Compensator.from_dict(json.load(f)["compensator"]))


def x_from_controller(path: str) -> np.ndarray:
    """The start: the compensator recorded in a saved controller (bff_of2.npz, export.py's)."""
    from flexwing.control.controller import load_controller

    info = load_controller(path).info
    return x_of(Compensator.from_dict(info["point_designs"][0]["compensator"]))
