"""The low-speed fade of a scheduled controller (control/design.py Eq. D4, ``--fade``)."""

from __future__ import annotations

import numpy as np
import pytest

from flexwing.control.controller import Controller, load_controller
from flexwing.control.design import faded_schedule
from flexwing.errors import CaseError

DS = 0.1125  # m: the lattice step ds = V dt of every point (10 x 8 SFW)


def _point(k: float, V: float) -> Controller:
    """A first-order point design at speed V (a pole at z = 0.5: Tustin round trips are exact)."""
    return Controller(np.array([[0.5]]), np.array([[1.0]]), np.array([[k]]), np.array([[0.1 * k]]),
                      DS / V, ["q"], ["c_x"], "lqg-ltr", {})  # fmt: skip


def _schedule() -> Controller:
    pts = [_point(1.0, 45.0), _point(2.0, 60.0)]
    return Controller(pts[0].A, pts[0].B, pts[0].C, pts[0].D, pts[0].dt, ["q"], ["c_x"],
                      "lqg-ltr", {}, pts, [45.0, 60.0])  # fmt: skip


def _gain(c: Controller, z: complex) -> complex:
    """K(z) = C (zI - A)^-1 B + D of a single-input, single-output controller."""
    n = c.order
    return complex((c.C @ np.linalg.solve(z * np.eye(n) - c.A, c.B) + c.D)[0, 0])


def test_fade_holds_the_lowest_design_at_gain_w_and_blends_up_to_it(tmp_path):
    """Eq. D4: at the fade speed w K_1 (on the lattice step ds / V), at the lowest design speed
    K_1, between them the blend of Eq. S1 = (w + (1 - w) s) K_1 at the same step, s the
    fraction of the way; the file keeps the fade points and the record."""
    faded = faded_schedule(_schedule(), {25.0: 0.3})
    assert faded.schedule_ms == [25.0, 45.0, 60.0]
    assert [p.dt * V for p, V in zip(faded.points, faded.schedule_ms, strict=True)] == (
        pytest.approx([DS] * 3, rel=1e-12)
    )
    k1 = faded.points[1]
    for V, scale in ((25.0, 0.3), (35.0, 0.65), (45.0, 1.0)):
        c = faded.own_rate_at(V)
        assert c.dt == pytest.approx(DS / V, rel=1e-12)
        A, B, C, D = k1.resampled(DS / V)
        ref = Controller(A, B, C, D, DS / V, ["q"], ["c_x"], "t")
        for z in (np.exp(0.3j), np.exp(2.0j), -0.99):  # the Tustin maps compose exactly
            assert _gain(c, z) == pytest.approx(scale * _gain(ref, z), rel=1e-9)
    assert faded.at(60.0).C[0, 0] == 2.0  # above the fade: the design unchanged
    faded.save(tmp_path / "f")
    back = load_controller(tmp_path / "f.npz")
    assert back.schedule_ms == [25.0, 45.0, 60.0]
    assert back.info["low_speed_fade"] == {"25": 0.3}


@pytest.mark.parametrize("fades", [{50.0: 0.3}, {25.0: 1.5}, {25.0: -0.1}])
def test_fade_refuses_speeds_inside_the_schedule_and_gains_outside_0_1(fades):
    """A fade speed at or above the lowest design speed, or w outside [0, 1]: one-line error."""
    with pytest.raises(CaseError, match="--fade"):
        faded_schedule(_schedule(), fades)


def test_fade_refuses_an_unscheduled_controller():
    with pytest.raises(CaseError, match="scheduled"):
        faded_schedule(_point(1.0, 45.0), {25.0: 0.3})


@pytest.mark.parametrize(
    "args",
    [
        ["--design", "lqg", "--fade", "25=0.3"],
        ["--design", "lqg-ltr", "--design-speeds", "45,50", "--fade", "50=0.3"],
        ["--design", "lqg-ltr", "--design-speeds", "45,50", "--fade", "25:0.3"],
    ],
)
def test_control_fade_is_checked_before_any_work(args):
    """--fade: lqg-ltr with a schedule, V=W pairs below the lowest design speed (exit 2)."""
    from click.testing import CliRunner

    from flexwing.cli import main

    r = CliRunner().invoke(main, ["control", "sfw", *args])
    assert r.exit_code == 2 and "--fade" in r.output


def test_the_shipped_10_by_8_controller_is_the_faded_schedule():
    """examples/sfw_control/ltr8.npz: the 10 x 8 LTR of 45-80 m/s, at 25 m/s its 45 m/s design
    at gain 0.3 on the 10 x 8 step there (docs/control.md, "on other plants")."""
    from pathlib import Path

    ltr8 = load_controller(Path(__file__).parents[2] / "examples/sfw_control/ltr8.npz")
    assert ltr8.schedule_ms == [25.0, 45.0, 50.0, 55.0, 60.0, 65.0, 70.0, 75.0, 80.0]
    assert ltr8.info["low_speed_fade"] == {"25": 0.3}
    low, k45 = ltr8.points[0], ltr8.points[1]
    assert low.dt * 25.0 == pytest.approx(k45.dt * 45.0, rel=1e-12)  # one lattice step ds
    A, B, C, D = k45.resampled(low.dt)
    assert np.allclose(low.B, 0.3 * B) and np.allclose(low.D, 0.3 * D) and np.allclose(low.A, A)
