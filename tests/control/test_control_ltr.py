"""LQG with loop transfer recovery and the speed-scheduled controller (control/design.py Eq. D2,
control/controller.py Eq. S1; issue 15): tiny SFW mesh (10 x 2, 6 modes, 2-chord wake)."""

from __future__ import annotations

import numpy as np
import pytest

from flexwing.cases.sfw import sfw
from flexwing.control.closed_loop import NEUTRAL_TOL, closed_loop_matrices, loop_margins_at
from flexwing.control.controller import Controller, load_controller
from flexwing.control.design import design_controller
from flexwing.control.plant import control_plant, parse_actuators
from flexwing.errors import CaseError
from flexwing.linear.assemble import coupled_model

SENSORS = ["q", "az_cg", "az_0.9", "az_left_0.9"]


@pytest.fixture(scope="module")
def tiny():
    ac = sfw(0.1, n_elements=10, m_chordwise=2)
    return ac, coupled_model(ac, 6, 2.0, 0.01, 2)


def _gain(k: float, dt: float) -> Controller:
    info = {"actuators": [{"name": "outboard", "surfaces": ["x"]}]}
    z = np.zeros((0, 0))
    return Controller(
        z, np.zeros((0, 1)), np.zeros((1, 0)), np.array([[k]]), dt, ["q"], ["c_x"], "t", info
    )


def test_scheduled_controller_blends_neighbours_and_round_trips(tmp_path):
    """Eq. S1: the point design at a design speed, the weighted blend between, the nearest
    outside; the file keeps the points and the schedule; re-sampling needs a speed first."""
    pts = [_gain(1.0, 0.01), _gain(3.0, 0.02)]
    c = Controller(pts[0].A, pts[0].B, pts[0].C, pts[0].D, 0.01, ["q"], ["c_x"], "t", {},
                   pts, [40.0, 60.0])  # fmt: skip
    assert c.at(40.0).D[0, 0] == 1.0 and c.at(60.0).D[0, 0] == 3.0
    assert c.at(45.0).D[0, 0] == pytest.approx(1.5)  # w = 1/4: 0.75 * 1 + 0.25 * 3
    assert c.at(20.0).D[0, 0] == 1.0 and c.at(90.0).D[0, 0] == 3.0
    with pytest.raises(CaseError, match="scheduled"):
        c.resampled(0.02)
    c.save(tmp_path / "s")
    back = load_controller(tmp_path / "s.npz")
    assert back.schedule_ms == [40.0, 60.0] and back.at(55.0).D[0, 0] == pytest.approx(2.5)


def test_ltr_recovers_the_lqr_loop_at_the_design_speed(tiny):
    """Filter-form LTR (Eq. D2): the loop broken at the plant input, on the full-order plant at
    the design speed, has the disk margins of the LQR loop on the design model (recovery plus
    the balanced truncation error: within 10 %), and the closed loop there is stable."""
    ac, m = tiny
    acts = parse_actuators(ac, None)
    ctrl, _ = design_controller(m, ac, "lqg-ltr", [45.0], acts, SENSORS)
    rec = ctrl.info["point_designs"][0]
    p = control_plant(m, ac, 45.0, 1.225, acts, SENSORS)
    with np.errstate(divide="ignore"):
        lam = np.log(np.linalg.eigvals(closed_loop_matrices(p, ctrl)[0]).astype(complex))
    lam = lam[np.isfinite(lam)] / p.dt
    assert lam[np.abs(lam) > NEUTRAL_TOL].real.max() < 0.0  # the neutral rigid roots aside
    lm = loop_margins_at(p, ctrl, acts)[0]
    assert lm.disk_gain_margin_db == pytest.approx(rec["lqr_disk_gain_db"], rel=0.1)
    assert lm.disk_phase_margin_deg == pytest.approx(rec["lqr_disk_phase_deg"], rel=0.1)


def test_ltr_design_over_speeds_is_scheduled_and_analysed_at_each_speed(tiny):
    """Several design speeds: a scheduled controller, taken at each analysis speed (order of
    the blend between design speeds: the sum of the two neighbours)."""
    ac, m = tiny
    acts = parse_actuators(ac, None)
    ctrl, dms = design_controller(m, ac, "lqg-ltr", [50.0, 45.0], acts, SENSORS)
    assert ctrl.scheduled and ctrl.schedule_ms == [45.0, 50.0]
    assert ctrl.info["schedule_variable"] == "speed_ms"
    assert ctrl.at(47.5).order == dms[0].ss.n_states + dms[1].ss.n_states
    assert ctrl.at(50.0).order == dms[1].ss.n_states


def test_rate_weighted_ltr_holds_the_command_and_rolls_off_at_high_frequency(tiny):
    """Eq. (D3): the controller holds its last command (order + 1), the closed loop at the
    design speed is stable, and the controller's gain at 25 Hz and above (the mass cases'
    wing modes) is below the plain LTR design's."""
    ac, m = tiny
    acts = parse_actuators(ac, None)
    w = {"control_weight": 1e5}  # the same R for both
    plain, _ = design_controller(m, ac, "lqg-ltr", [45.0], acts, SENSORS, **w)
    rated, _ = design_controller(m, ac, "lqg-ltr", [45.0], acts, SENSORS, rate_weight=1e7, **w)
    assert rated.order == plain.order + 1
    p = control_plant(m, ac, 45.0, 1.225, acts, SENSORS)
    with np.errstate(divide="ignore"):
        lam = np.log(np.linalg.eigvals(closed_loop_matrices(p, rated)[0]).astype(complex))
    lam = lam[np.isfinite(lam)] / p.dt
    assert lam[np.abs(lam) > NEUTRAL_TOL].real.max() < 0.0

    def gain(c: Controller, f_hz: float) -> float:
        z = np.exp(2j * np.pi * f_hz * c.dt)
        H = c.C @ np.linalg.solve(z * np.eye(c.order) - c.A, c.B) + c.D
        return float(np.abs(H).max())

    for f_hz in (25.0, 30.0):
        assert gain(rated, f_hz) < gain(plain, f_hz)


def test_rate_weight_is_refused_with_output_feedback_before_any_work():
    """--rate-weight belongs to the LQG designs (Eq. D1, D3): with output feedback it is
    refused, naming it."""
    from click.testing import CliRunner

    from flexwing.cli import main

    res = CliRunner().invoke(
        main, ["control", "sfw", "--design", "output-feedback", "--rate-weight", "1e5"]
    )
    assert res.exit_code == 2 and "--rate-weight" in res.output
