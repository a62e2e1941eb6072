"""The free-flight step's shortcuts outside the kernels (issue 19, seventh session): the CG of
the history row from the inertial bodies' momenta, the lattice maps and deflection jumps kept
by time within a step; each equal to what it replaces."""

import numpy as np
import pytest

from flexwing.aero.mapping import aircraft_maps, grid_points
from flexwing.coupling.dynamic import (
    FrameFlow,
    MarchSettings,
    _spin_cross,
    air_options,
    coupled_run,
)
from flexwing.structure.assembly import BeamState, reference_state
from flexwing.structure.body_frame import BodyFrameState, attached_dofs_free, centre_of_mass_A
from flexwing.structure.inertia import inertia_bodies
from flexwing.structure.mass import mass_properties


def test_centre_of_mass_from_momenta_is_mass_properties(aircraft):
    """On a deformed state: the CG of mass_properties (Phi^T M Phi of the assembled mass
    matrix) to round-off (the same products summed in another order: 1e-13 of the span)."""
    s = aircraft.structure
    rng = np.random.default_rng(3)
    eta0 = reference_state(s)
    eta = BeamState(eta0.pos_A + 0.05 * rng.standard_normal(eta0.pos_A.shape),
                    eta0.psi + 0.1 * rng.standard_normal(eta0.psi.shape))  # fmt: skip
    cg = mass_properties(s, eta).cg_A
    span = float(np.ptp(s.node_pos_A[:, 1]))
    np.testing.assert_allclose(centre_of_mass_A(inertia_bodies(s), eta), cg, atol=1e-13 * span)


def test_maps_kept_by_time_within_a_step_and_renewed_by_the_next(aircraft, trimmed):
    """maps(t) asks the deflection histories once per t within a step and gives the maps of
    aircraft_maps at those deflections; a history changed between steps (a controller's next
    command) is read again after new_step."""
    calls: list[float] = []
    delta = {"value": float(np.radians(trimmed.elevon_deg))}

    def history(t):
        calls.append(t)
        return delta["value"]

    controls = {e: history for e in trimmed.elevons}
    ms = MarchSettings()

    def flow(p, t):  # a free stream of 30 m/s along x_A
        return np.broadcast_to([30.0, 0.0, 0.0], np.shape(p))

    free = attached_dofs_free(aircraft.structure, 0)
    lift = np.array([0.0, 0.0, 1.0])
    run = coupled_run(aircraft, flow, 0.01, air_options(None, 1.225), 30.0, lift, controls, free,
                      ms, {}, predictor="velocity")  # fmt: skip
    cp = run.cp
    cp.new_step()
    calls.clear()
    first = cp.maps(0.05)
    n = len(calls)
    assert cp.maps(0.05) is first and len(calls) == n == len(controls)
    want = aircraft_maps(aircraft, dict.fromkeys(controls, delta["value"]))
    for a, b in zip(first, want, strict=True):
        np.testing.assert_array_equal(a.offset_a, b.offset_a)
    delta["value"] += 0.01
    assert cp.maps(0.05) is first  # within the step: kept
    cp.new_step()
    moved = cp.maps(0.05)
    want = aircraft_maps(aircraft, dict.fromkeys(controls, delta["value"]))
    for a, b in zip(moved, want, strict=True):
        np.testing.assert_array_equal(a.offset_a, b.offset_a)
    assert not np.array_equal(moved[0].offset_a, first[0].offset_a)
    assert cp._jumps(0.05) == cp._deflection_jumps(0.05)


if __name__ == "__main__":
    pytest.main([__file__, "-q"])


def test_held_deflection_hinge_velocity_and_frame_flow_as_before(aircraft, trimmed):
    """A held deflection: the hinge velocity is the centred difference of the same points
    (exactly +0) without mapping them again, a moving one the difference itself; the frame
    flow's spin term is np.cross's bits."""
    delta = {"value": 0.01}
    controls = {e: (lambda t: delta["value"] * (1.0 + t)) for e in trimmed.elevons}
    free = attached_dofs_free(aircraft.structure, 0)
    run = coupled_run(aircraft, lambda p, t: np.broadcast_to([30.0, 0.0, 0.0], np.shape(p)),
                      0.01, air_options(None, 1.225), 30.0, np.array([0.0, 0.0, 1.0]),
                      controls, free, MarchSettings(), {}, predictor="velocity")  # fmt: skip
    cp, eta = run.cp, reference_state(aircraft.structure)
    t, h = 0.05, 1e-3 * cp.uvlm.dt
    zeta = grid_points(cp.maps(t)[0], eta)
    moving = cp._hinge_velocity(0, eta, t, False, zeta)
    old = (grid_points(cp.maps(t + h)[0], eta) - grid_points(cp.maps(t - h)[0], eta)) / (2 * h)
    np.testing.assert_array_equal(moving, old)
    assert np.abs(moving).max() > 0.0
    controls.update({e: (lambda t: 0.01) for e in trimmed.elevons})
    cp.new_step()
    zeta = grid_points(cp.maps(t)[0], eta)
    for jump in (False, True):
        held = cp._hinge_velocity(0, eta, t, jump, zeta)
        assert np.array_equal(held, np.zeros_like(zeta)) and not np.signbit(held).any()
    rng = np.random.default_rng(5)
    w, p = rng.standard_normal(3), rng.standard_normal((50, 3))
    np.testing.assert_array_equal(_spin_cross(w, p), np.cross(w, p))
    flow = FrameFlow(np.array([-30.0, 0.0, 0.0]))
    beta = np.concatenate([np.zeros(3), w])
    n = aircraft.structure.n_dof
    flow.set(0.0, BodyFrameState(eta, np.zeros(n), beta, np.array([1.0, 0, 0, 0])))
    np.testing.assert_array_equal(flow(p, 0.0), np.array([-30.0, 0, 0]) - np.cross(w, p))
