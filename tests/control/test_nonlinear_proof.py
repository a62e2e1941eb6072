"""The BFF suppression proven in nonlinear free flight, the short version of
examples/sfw_bff_nonlinear_proof.py (issue 15, "Proven nonlinear"): tiny SFW mesh (10 x 2, 6
modes, 2-chord linear wake; open-loop BFF near 40 m/s), the rate-weighted LQG designed at
45 m/s, a 0.5 deg pulse, 45 m/s, a 40-chord wake in the run."""

from __future__ import annotations

import numpy as np
import pytest

from flexwing.aero.unsteady import UVLMOptions
from flexwing.analysis.identify import dominant_oscillation
from flexwing.cases.sfw import sfw
from flexwing.control.design import design_controller
from flexwing.control.nonlinear import linear_closed_loop_roots, simulate_closed_loop, zero_like
from flexwing.control.plant import parse_actuators, parse_sensors
from flexwing.linear.assemble import coupled_model


@pytest.mark.slow
def test_lqg_holds_the_bff_in_nonlinear_flight_as_the_linear_loop_predicts():
    """Open loop: |q| grows past 0.5 rad/s within 0.6 s; closed loop: bounded over 2 s, back to
    trim (last 0.1 s below 2 % of its peak), and the matrix pencil's dominant pole of q within
    10 % of the nearest linear closed-loop root in decay and frequency (the issue's figure;
    measured 0.8 % and 4 %, the open loop's growth 17 %: its record is 3 periods). ~35 s
    wall at load 8 (10 s CPU)."""
    ac = sfw(0.1, n_elements=10, m_chordwise=2)
    m = coupled_model(ac, 6, 2.0, 0.01, 2)
    sensors = parse_sensors("q,az_cg,az_0.9,az_left_0.9")
    ctrl, _ = design_controller(m, ac, "lqg", [45.0], parse_actuators(ac, None), sensors,
                                rate_weight=1e5)  # fmt: skip
    V, opts = 45.0, UVLMOptions(wake_length_chords=40.0)
    run = {
        name: simulate_closed_loop(ac, c, V, T, pulse_deg=0.5, pulse_s=0.05, dt=m.dt(V),
                                   uvlm_options=opts)[1]
        for name, c, T in (("closed", ctrl, 2.0), ("open", zero_like(ctrl), 0.6))
    }  # fmt: skip
    q_open = run["open"]["sensors"][:, 0]
    assert np.abs(q_open).max() > 0.5 and np.abs(q_open[-10:]).max() > 5 * np.abs(q_open[:20]).max()
    t, q = run["closed"]["time_s"], run["closed"]["sensors"][:, 0]
    assert np.abs(q).max() < 0.2
    assert np.abs(q[t > t[-1] - 0.1]).max() < 0.02 * np.abs(q).max()
    lam, _, _, _ = dominant_oscillation(t, q, 0.25, 8, 0.5)
    lin = linear_closed_loop_roots(m, ac, ctrl, V)
    near = complex(lin[np.argmin(np.abs(lin - lam))])
    assert lam.real == pytest.approx(near.real, rel=0.1)
    assert lam.imag == pytest.approx(near.imag, rel=0.1)
