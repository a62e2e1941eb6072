"""examples/sfw_ltr_gust.py reads the servo's rates from a history as the servo of
control/nonlinear.py moves: the peak hinge rate of each step is its trajectory's rate at the
step's start, the steps it clips are the rate-limited ones."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from flexwing.cases.sfw import sfw
from flexwing.control.controller import Controller
from flexwing.control.nonlinear import ControllerInTheLoop
from flexwing.control.plant import parse_actuators

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "sfw_ltr_gust.py"


def example():
    spec = importlib.util.spec_from_file_location("sfw_ltr_gust", EXAMPLE)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_servo_rates_are_the_servo_trajectory_rates_and_its_limited_steps():
    ac = sfw(0.1, n_elements=10, m_chordwise=2)
    acts = parse_actuators(ac, None)
    info = {"actuators": [a.to_dict() for a in acts]}
    ctrl = Controller(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.zeros((1, 1)),
                      0.005, ["q"], ["c_outboard"], "zero", info)  # fmt: skip
    dt = 0.005
    cmds = np.radians([0.1, 0.3, 5.0, 5.0, -0.2, 0.0])  # the third asks > 100 deg/s: clipped
    loop = ControllerInTheLoop(ac, ctrl, dt, lambda t: np.array([cmds[round(t / dt)]]))
    loop.sensors = lambda state: np.zeros(1)
    for k in range(len(cmds)):
        loop.on_step(k, k * dt, None, None)
    h = loop.history
    run = {
        "delta": np.array(h.deflections)[:, 0],
        "command": np.array(h.commands)[:, 0],
        "params": {"dt_s": dt},
    }
    act = acts[0]
    mean, peak, limited = example().servo_rates(run, act.bandwidth_hz, act.max_rate_deg_s)
    exact = np.array([s.exact[0] for s in loop.segments])
    np.testing.assert_array_equal(limited, ~exact)
    assert limited[2] and not limited[0]
    eps = 1e-6 * dt  # one-sided difference at the step start: error ~ w eps = 6e-7 relative
    starts = [(loop.deflection(0, k * dt + eps) - loop.deflection(0, k * dt)) / eps
              for k in range(len(cmds))]  # fmt: skip
    np.testing.assert_allclose(peak, np.abs(starts), rtol=1e-4)
    assert np.degrees(np.abs(mean[limited])) == pytest.approx(act.max_rate_deg_s, rel=1e-12)
