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


def test_the_trim_gust_plant_samples_the_gust_on_the_trimmed_lattice_in_its_stream(tiny):
    """The linear prediction of a run from the trim (gla.trim_gust_plant): the gust is sampled
    at the model's own collocation points (the trimmed, bent lattice with the trim elevons,
    those of its UVLM to round-off) in the stream of the trim incidence, so a 1-cos gust
    reaches each point at its distance along that stream; the undeformed plant's are the
    flat lattice along x."""
    from flexwing.control.gla import trim_gust_plant
    from flexwing.coupling.trim import trim

    ac, m = tiny
    acts = parse_actuators(ac, None)
    tr = trim(ac, 30.0)
    gp = trim_gust_plant(ac, tr, 6, 2.0, acts, ["root_mx"])
    a = np.radians(tr.alpha_deg)
    assert gp.V_dir_A == pytest.approx([np.cos(a), 0.0, np.sin(a)], abs=1e-12)
    flat = gust_plant(m, ac, 30.0, acts, ["root_mx"])
    assert flat.V_dir_A == pytest.approx([1.0, 0.0, 0.0])
    assert np.allclose(flat.colloc_A, np.asarray(m.uvlm.system.colloc_A).reshape(-1, 3))
    lift = np.abs(gp.colloc_A[:, 2] - flat.colloc_A[:, 2]).max()
    assert lift > 1e-3  # the trim bends the wing: a different lattice
    # the front (at the most upstream point at t = 0) reaches each point at its distance along
    # the stream over V: the gust there is half its amplitude at a quarter period later
    g = GustSpec("1-cos", 1.0, 6.0)
    flow = g.flow(30.0 * gp.V_dir_A, gp.grids)
    s = gp.colloc_A @ gp.V_dir_A - min(float((gr.zeta_A @ gp.V_dir_A).min()) for gr in gp.grids)
    w = (flow(gp.colloc_A, (s + 1.5) / 30.0) - 30.0 * gp.V_dir_A)[:, 2]
    assert w == pytest.approx(0.5, abs=1e-9)
