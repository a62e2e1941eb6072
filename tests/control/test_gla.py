"""Gust-load alleviation (control/gla.py, issue 15): the root_mx-weighted LQG cuts the linear
peak root bending moment of a 1-cos gust (tiny SFW mesh, 30 m/s, below the BFF)."""

from __future__ import annotations

import numpy as np
import pytest

from flexwing.cases.sfw import sfw
from flexwing.control.closed_loop import closed_loop_matrices
from flexwing.control.gla import GLA_SENSORS, gla_controller, gust_plant, gust_response
from flexwing.control.plant import parse_actuators
from flexwing.coupling.dynamic import GustSpec
from flexwing.errors import CaseError
from flexwing.linear.assemble import coupled_model


@pytest.fixture(scope="module")
def tiny():
    ac = sfw(0.1, n_elements=10, m_chordwise=2)
    return ac, coupled_model(ac, 6, 2.0, 0.01, 2)


def test_gla_lqg_cuts_the_peak_root_moment_of_a_gust(tiny):
    """The GLA design of examples/sfw_gla.py on the tiny mesh: closed loop stable but for the
    neutral rigid roots (on the unit circle open loop; the loop moves one by 6e-7 in |z|, a
    growth of 4e-5 1/s: bounded by 1e-3 1/s, a doubling time of 700 s beyond any gust) and the
    peak |root M_x| of a 6 m gust at least 30 % below the open loop's (the issue's figure)."""
    ac, m = tiny
    acts = parse_actuators(ac, None)
    ctrl = gla_controller(m, ac, 30.0, acts, mx_weight=1e2, rate_weight=1e4,
                          sensor_weights={"az_cg": 1e2})  # fmt: skip
    gp = gust_plant(m, ac, 30.0, acts, list(GLA_SENSORS))
    z = np.linalg.eigvals(closed_loop_matrices(gp.plant, ctrl)[0])
    assert np.log(np.abs(z).max()) / gp.plant.dt < 1e-3
    g, i = GustSpec("1-cos", 1.0, 6.0), list(GLA_SENSORS).index("root_mx")
    ol = np.abs(gust_response(gp, None, g, 1.0)["sensors"][:, i]).max()
    cl = np.abs(gust_response(gp, ctrl, g, 1.0)["sensors"][:, i]).max()
    print(f"peak root M_x per m/s: open {ol:.1f}, closed {cl:.1f} N m")
    assert cl < 0.7 * ol


def test_gla_needs_root_mx_and_a_positive_weight(tiny):
    ac, m = tiny
    acts = parse_actuators(ac, None)
    with pytest.raises(CaseError, match="root_mx"):
        gla_controller(m, ac, 30.0, acts, ["q", "az_cg"])
    with pytest.raises(CaseError, match="mx_weight"):
        gla_controller(m, ac, 30.0, acts, mx_weight=0.0)
