"""The free-flight step's shortcuts outside the kernels (issue 19, seventh session): the CG of
the history row from the inertial bodies' momenta, the lattice maps and deflection jumps kept
by time within a step; each equal to what it replaces."""

import numpy as np
import pytest

from flexwing.aero.mapping import aircraft_maps
from flexwing.coupling.dynamic import MarchSettings, air_options, coupled_run
from flexwing.structure.assembly import BeamState, reference_state
from flexwing.structure.body_frame import attached_dofs_free, centre_of_mass_A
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
