"""Nonlinear beam dynamics against published and exact results (benchmarks.md B4, B5).

Each test states its reference and tolerance. B4 uses the published mesh and step (10 elements
per leg, dt = 0.05) and the trapezoidal rule (alpha = 0) as Simo & Vu-Quoc (1988).
"""

import numpy as np
import pytest

from flexwing.model import (
    NodalLoad,
    beam_from_table,
    build_structure,
    sectional_mass,
    sectional_stiffness,
)
from flexwing.structure.dynamic import simulate_structure
from flexwing.structure.modal import modal_analysis


def elbow(n_per_leg: int = 10):
    """B4: clamped at the origin, leg1 along +y, leg2 along -x, out-of-plane z; 50 N at the
    elbow (scaled by the hat history)."""
    S = sectional_stiffness(1e6, 1e6, 1e6, 1e3, 1e3, 1e3)
    M = sectional_mass(1.0, inertia_cg_B=(20.0, 10.0, 10.0))
    leg1 = beam_from_table("leg1", (0, 0, 0), (0, 10, 0), n_per_leg, S, M, e2_hint_A=(1, 0, 0))
    leg2 = beam_from_table("leg2", (0, 10, 0), (-10, 10, 0), n_per_leg, S, M, e2_hint_A=(0, 1, 0))
    load = NodalLoad(n_per_leg, force_A=np.array([0.0, 0.0, 50.0]))
    return build_structure([leg1, leg2], clamped_nodes=[0], loads=[load])


def hat(t: float) -> float:
    """Load factor 0 -> 1 over t = 0..1, back to 0 at t = 2, then 0."""
    return t if t < 1.0 else (2.0 - t if t < 2.0 else 0.0)


@pytest.fixture(scope="module")
def elbow_run():
    s = elbow(10)
    return simulate_structure(
        s,
        30.0,
        0.05,
        load_history=hat,
        alpha=0.0,
        monitor_nodes={"tip": 20, "elbow": 10},
        progress=False,
    )


# (monitor, extremum, published value, published time): Simo & Vu-Quoc (1988), benchmarks B4
B4 = [("tip", "max", 8.24, 7.40), ("tip", "min", -9.75, 15.85), ("elbow", "min", -4.07, 10.85)]


@pytest.mark.parametrize("monitor, kind, value, when", B4)
def test_elbow_cantilever_extrema(elbow_run, monitor, kind, value, when):
    """B4: out-of-plane extrema within 2 % in value and in time."""
    t = elbow_run.time_s
    z = elbow_run.displacements[monitor][:, 2]
    k = int(np.argmax(z) if kind == "max" else np.argmin(z))
    assert z[k] == pytest.approx(value, rel=0.02)
    assert t[k] == pytest.approx(when, rel=0.02)
    assert max(elbow_run.iterations) <= 6
