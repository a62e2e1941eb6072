"""Trim of the Swept Flying Wing in level flight (issue: the SFW, item 4)."""

import sys

import numpy as np
import pytest

from flexwing.cases import ricketts_doggett, sfw
from flexwing.coupling.trim import trim, trim_sweep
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


@pytest.fixture(scope="module")
def coarse_sfw():
    return sfw(n_elements=10, m_chordwise=4)


@pytest.fixture(scope="module")
def coarse_sweep(coarse_sfw):
    return trim_sweep(coarse_sfw, [30.0, 32.0, 60.0])


@pytest.mark.parametrize("k", [0, 2])
def test_trim_sweep_equals_individual_trims_within_the_tolerance(coarse_sfw, coarse_sweep, k):
    """Continuation + Newton on all unknowns (Eq. 2) lands on trim()'s answer (measured:
    alpha and elevons within 3e-6 deg, thrust within 1e-6 W, tip within 2e-8 m)."""
    s = coarse_sweep[k]
    t = trim(coarse_sfw, s.speed_ms)
    assert np.all(np.abs(s.residual) < 1e-6) and s.converged
    assert s.equilibrium.method == "trim-continuation"
    assert abs(s.alpha_deg - t.alpha_deg) < 1e-4 and abs(s.elevon_deg - t.elevon_deg) < 1e-4
    assert abs(s.thrust_N - t.thrust_N) < 1e-5 * t.weight_N
    dtip = s.equilibrium.tip_displacement_A - t.equilibrium.tip_displacement_A
    assert np.abs(dtip).max() < 1e-6
    assert s.equilibrium.CL == pytest.approx(t.equilibrium.CL, rel=1e-5)
    np.testing.assert_allclose(
        s.equilibrium.root_force_A, t.equilibrium.root_force_A, atol=1e-5 * t.weight_N
    )


def test_trim_sweep_continues_in_few_iterations(coarse_sweep):
    assert [r.speed_ms for r in coarse_sweep] == [30.0, 32.0, 60.0]
    assert coarse_sweep[1].iterations <= 5


def test_trim_sweep_falls_back_to_trim(coarse_sfw, monkeypatch):
    monkeypatch.setattr(sys.modules["flexwing.coupling.trim"], "SWEEP_ITERATIONS", 1)
    (r,) = trim_sweep(coarse_sfw, [30.0])
    assert r.equilibrium.method != "trim-continuation" and np.all(np.abs(r.residual) < 1e-6)


def test_trim_sweep_checks_its_inputs():
    with pytest.raises(CaseError, match="free-flying"):
        trim_sweep(ricketts_doggett(), [30.0])
    with pytest.raises(CaseError, match="speed"):
        trim_sweep(sfw(n_elements=10, m_chordwise=4), [30.0, -1.0])


def test_trim_sweep_reports_a_trim_outside_the_limits(coarse_sfw):
    with pytest.raises(ConvergenceError, match="elevon limits"):
        trim_sweep(coarse_sfw, [30.0], elevon_limits_deg=(-1.0, 1.0))


def test_trim_sweep_from_a_converged_trim(coarse_sfw, coarse_sweep, monkeypatch):
    """Started from the 32 m/s trim, 34 m/s trims by continuation to trim()'s answer, reusing
    the start's aerodynamic stiffness (measured 0.05 s, against 1 s for a new tangent)."""

    def no_tangent(*args, **kwargs):
        raise AssertionError("the aerodynamic tangent of the start is reused")

    monkeypatch.setattr(sys.modules["flexwing.coupling.trim"], "aero_tangent", no_tangent)
    (r,) = trim_sweep(coarse_sfw, [34.0], start=coarse_sweep[1])
    monkeypatch.undo()
    assert r.equilibrium.method == "trim-continuation" and r.iterations <= 4
    assert abs(r.alpha_deg - trim(coarse_sfw, 34.0).alpha_deg) < 1e-4
