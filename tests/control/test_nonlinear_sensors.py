"""Sensors read from the nonlinear state against the linear plant's rows (control/nonlinear.py
against control/plant.py, issue 15): the wing-root bending moment ``root_mx`` (tiny SFW mesh)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from flexwing.cases.sfw import sfw
from flexwing.control.controller import Controller
from flexwing.control.nonlinear import ControllerInTheLoop, check_loop_sensors
from flexwing.control.plant import parse_actuators, sensor_rows
from flexwing.errors import CaseError
from flexwing.linear.assemble import coupled_model
from flexwing.structure.assembly import reference_state


@pytest.fixture(scope="module")
def tiny():
    ac = sfw(0.1, n_elements=10, m_chordwise=2)
    return ac, coupled_model(ac, 6, 2.0, 0.01, 2)


def zero_on(ac, sensors: list[str]) -> Controller:
    """c = 0 from ``sensors`` (the outboard elevons)."""
    acts = parse_actuators(ac, None)
    n = len(sensors)
    return Controller(np.zeros((0, 0)), np.zeros((0, n)), np.zeros((1, 0)), np.zeros((1, n)),
                      0.01, sensors, ["c_outboard"], "zero",
                      {"actuators": [a.to_dict() for a in acts]})  # fmt: skip


def reader(ac, sensors: list[str]) -> ControllerInTheLoop:
    """A loop with a zero controller on ``sensors``, to read them from states."""
    return ControllerInTheLoop(ac, zero_on(ac, sensors), 0.01)


def at_rest(structure, eta) -> SimpleNamespace:
    """A free-flight state at rest in A with the beam at ``eta``."""
    return SimpleNamespace(eta=eta, beta=np.zeros(6), C_GA=np.eye(3),
                           eta_dot=np.zeros(structure.n_dof))  # fmt: skip


def _row_and_loop(tiny, name: str):
    """The structure, the plant's linearisation state, the plant's ``name`` row C_q and the
    nonlinear loop's reader of it; the reader reads 0 at that state (the trim in a run)."""
    ac, m = tiny
    st = ac.structure
    ref = m.state if m.state is not None else reference_state(st)
    loop = reader(ac, [name])
    assert loop.sensors(at_rest(st, ref))[0] == 0.0
    return st, ref, sensor_rows(m, ac, [name]).Cq[0], loop


def test_root_mx_of_the_beam_state_is_the_plant_row_at_small_amplitude(tiny):
    """The nonlinear root M_x of the beam bent by eps Phi_j (elastic mode j, from the plant's
    linearisation state) less its value there is eps C_q[j] of the plant's root_mx row: the
    row is the derivative of the same internal force, so they differ by O(eps^2 |Phi_j|^2)
    (eps = 1e-4: measured relative error <= 3e-3 on the smallest modal contributions,
    4e-7 on the largest); the first state read is the zero (the trim in a run)."""
    m = tiny[1]
    st, ref, Cq, loop = _row_and_loop(tiny, "root_mx")
    eps, big = 1e-4, np.abs(Cq).max()
    for j in range(6, m.beam.Phi.shape[1]):  # the elastic modes (six rigid ones first)
        y = loop.sensors(at_rest(st, ref.updated(eps * m.beam.Phi[:, j])))[0]
        assert y == pytest.approx(eps * Cq[j], rel=1e-2, abs=1e-6 * eps * big)
    bent = loop.sensors(at_rest(st, ref.updated(eps * m.beam.Phi[:, 8])))[0]
    assert abs(bent) > 0.1 * eps * big  # a bending mode loads the root


def test_every_plant_sensor_is_read_in_the_nonlinear_loop(tiny):
    """root_mx, az_cg and tip_uz are nonlinear-loop sensors; an unknown one is refused naming it."""
    ac, _ = tiny
    check_loop_sensors(zero_on(ac, ["q", "az_cg", "root_mx", "tip_uz", "az_0.9"]))
    with pytest.raises(CaseError, match="tip_ux"):
        check_loop_sensors(zero_on(ac, ["tip_ux"]))


def test_tip_uz_of_the_beam_state_is_the_plant_row_at_small_amplitude(tiny):
    """The nonlinear tip_uz of the beam moved by eps Phi_j (every mode j, rigid ones included)
    is eps C_q[j] of the plant's tip_uz row: the elastic modes' tip z, the rigid modes'
    zero (their mass-weighted rigid part is removed). The increment read back is the one
    applied (translations added, spins recovered from R R_ref^T) and the projection is
    linear, so they agree to round-off (measured 4e-16 of the largest entry; bound 1e-9)."""
    m = tiny[1]
    st, ref, Cq, loop = _row_and_loop(tiny, "tip_uz")
    eps, big = 1e-4, np.abs(Cq).max()
    for j in range(m.beam.Phi.shape[1]):
        y = loop.sensors(at_rest(st, ref.updated(eps * m.beam.Phi[:, j])))[0]
        assert abs(y - eps * Cq[j]) <= 1e-9 * eps * big, j
    assert abs(Cq[6:]).max() > 0.1 * big  # an elastic mode moves the tip


def test_az_cg_velocity_is_the_plant_row(tiny):
    """The centre-of-mass velocity the nonlinear az_cg differentiates, at the linearisation
    state with the beam moving at Phi qd, is the plant's az_cg velocity row times qd (both
    first order: the momentum of the mass matrix on the rigid translations; the elastic modes
    carry none, being mass-orthogonal to them); the reading is its backward difference."""
    ac, m = tiny
    st = ac.structure
    Cv = sensor_rows(m, ac, ["az_cg"]).Cv[0]
    ref = m.state if m.state is not None else reference_state(st)
    loop = reader(ac, ["az_cg"])
    rng = np.random.default_rng(0)
    state = at_rest(st, ref)
    assert loop.sensors(state)[0] == 0.0
    for _ in range(3):
        qd = rng.standard_normal(m.beam.Phi.shape[1])
        state.eta_dot = m.beam.Phi @ qd
        v = loop.cg_velocity_A(state)[2]
        assert v == pytest.approx(Cv @ qd, rel=1e-9, abs=1e-12 * np.abs(Cv).sum())
    loop2 = reader(ac, ["az_cg"])
    loop2.sensors(at_rest(st, ref))
    assert loop2.sensors(state)[0] == pytest.approx(v / loop2.dt, rel=1e-12)


@pytest.mark.parametrize("sensor", ["root_mx", "tip_uz"])
def test_sensors_of_a_small_gust_follow_the_linear_plant(tiny, sensor):
    """A 0.01 m/s, 6 m 1-cos gust at 30 m/s, open loop, 0.3 s (20 steps at the plant's ds/V,
    a 40-chord wake): the nonlinear root M_x / tip deflection less the same run without the
    gust (the trim's slow drift) peaks within 3 % of the linear plant's convected-gust response
    (Eq. G1 of control/gla.py); measured root_mx -0.2 %, tip_uz -1.8 % (shape within 2.5 and
    1.9 % of the peak), the rest the linearisation about the undeformed wing."""
    from flexwing.aero.unsteady import UVLMOptions
    from flexwing.control.gla import gust_plant, gust_response
    from flexwing.control.nonlinear import simulate_closed_loop
    from flexwing.coupling.dynamic import GustSpec
    from flexwing.coupling.trim import trim

    ac, m = tiny
    V, T = 30.0, 0.3
    zero = zero_on(ac, [sensor])
    lin = gust_response(gust_plant(m, ac, V, parse_actuators(ac, None), [sensor]), None,
                        GustSpec("1-cos", 0.01, 6.0), T)["sensors"][:, 0]  # fmt: skip
    tr, opts = trim(ac, V), UVLMOptions(wake_length_chords=40.0)
    runs = [simulate_closed_loop(ac, zero, V, T, dt=m.dt(V), trim_result=tr, gust=g,
                                 uvlm_options=opts)[1]["sensors"][:, 0]
            for g in (GustSpec("1-cos", 0.01, 6.0), None)]  # fmt: skip
    y = runs[0] - runs[1]
    n = min(len(y), len(lin))
    assert np.abs(y).max() == pytest.approx(np.abs(lin).max(), rel=0.03)
    assert np.abs(y[:n] - lin[:n]).max() < 0.1 * np.abs(lin).max()  # the shape too
