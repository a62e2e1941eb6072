"""Trim of the Swept Flying Wing in level flight (issue: the SFW, item 4)."""

import numpy as np
import pytest

from flexwing.cases import ricketts_doggett, sfw
from flexwing.coupling.trim import trim
from flexwing.errors import CaseError, ConvergenceError


@pytest.mark.parametrize("speed", [30.0, 60.0])
def test_sfw_trims_and_balances_to_1e6_of_the_weight(speed):
    r = trim(sfw(), speed)
    assert r.converged and np.all(np.abs(r.residual) < 1e-6)
    # lift balances the weight: CL q S = W (S the planform area of both wings)
    assert 0 < r.alpha_deg < 10 and r.thrust_N > 0
    assert abs(r.elevon_deg) < 25


def test_faster_flight_needs_less_incidence_and_the_same_lift():
    slow, fast = trim(sfw(), 30.0), trim(sfw(), 60.0)
    assert fast.alpha_deg < slow.alpha_deg
    # same lift = same deflection (within the change of the load shape)
    dz = slow.equilibrium.tip_displacement_A[2], fast.equilibrium.tip_displacement_A[2]
    assert abs(dz[0] / dz[1] - 1) < 0.05


def test_no_trim_within_the_control_limits_is_reported():
    with pytest.raises(ConvergenceError, match="limits"):
        trim(sfw(), 12.0, elevon_limits_deg=(-1.0, 1.0))


def test_trim_needs_a_free_aircraft():
    with pytest.raises(CaseError, match="free-flying"):
        trim(ricketts_doggett(), 30.0)


def test_sfw_trims_at_high_speed():
    """At 120 m/s the relaxed fixed point of the first guesses fails; the Newton fallback trims
    (measured: alpha 0.50 deg, elevons -0.33 deg on the 10 x 4 mesh)."""
    r = trim(sfw(n_elements=10, m_chordwise=4), 120.0)
    assert np.all(np.abs(r.residual) < 1e-6) and 0 < r.alpha_deg < 1.0
