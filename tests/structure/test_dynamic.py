"""Inertia forces and their tangents (structure.inertia); structural runs (simulate_structure).

Tangents are checked against central finite differences of the residual they linearise
(relative 1e-6 with steps 1e-6); energy and momentum rates of the semi-discrete inertia forces
against finite differences in time along the motion.
"""

import json

import numpy as np
import pytest

from flexwing.errors import ConvergenceError
from flexwing.model import (
    LumpedMass,
    NodalLoad,
    beam_from_table,
    build_structure,
    sectional_mass,
    sectional_stiffness,
)
from flexwing.structure.assembly import BeamState, mass_matrix, reference_state
from flexwing.structure.body_frame import simulate_structure
from flexwing.structure.inertia import (
    inertia_bodies,
    inertia_forces,
    inertia_mass,
    inertia_tangents,
    kinetic_energy,
    momenta,
)
from flexwing.structure.rotations import crv_to_rot


def offset_structure(clamped=()):
    """A skewed beam with centre-of-mass offsets, full section inertia and a lumped mass."""
    S = sectional_stiffness(1e3, 1e3, 1e3, 10.0, 10.0, 10.0)
    M = sectional_mass(2.0, cg_B=(0.0, 0.1, 0.05), inertia_cg_B=(0.3, 0.1, 0.2))
    b = beam_from_table("b", (0, 0, 0), (1, 0.2, 0.1), 4, S, M, e2_hint_A=(0, 1, 0))
    lm = LumpedMass(2, 1.5, np.array([0.1, 0.2, 0.0]), np.diag([0.1, 0.2, 0.3]))
    return build_structure([b], lumped_masses=[lm], clamped_nodes=clamped)


@pytest.fixture
def deformed(rng):
    s = offset_structure()
    N = s.n_nodes
    state = BeamState(s.node_pos_A + 0.1 * rng.normal(size=(N, 3)), 0.7 * rng.normal(size=(N, 3)))
    return s, state, rng.normal(size=6 * N), rng.normal(size=6 * N)


def test_inertia_mass_is_the_assembly_mass_matrix(deformed):
    s, state, _, _ = deformed
    M = inertia_mass(inertia_bodies(s), state.R).toarray()
    assert np.allclose(M, mass_matrix(s, state).toarray(), rtol=0, atol=1e-14)


def test_inertia_tangents_against_finite_differences(deformed):
    """C_gyr = dQ/dy and K_in = dQ/dq (spins) vs central differences, relative 1e-6."""
    s, state, y, yd = deformed
    bodies = inertia_bodies(s)
    R = state.R
    C, K = inertia_tangents(bodies, R, y, yd)
    n, h = s.n_dof, 1e-6
    Cfd, Kfd = np.zeros((n, n)), np.zeros((n, n))
    for j in range(n):
        e = np.zeros(n)
        e[j] = h
        Cfd[:, j] = (
            inertia_forces(bodies, R, y + e, yd) - inertia_forces(bodies, R, y - e, yd)
        ) / (2 * h)
        if j % 6 >= 3:
            d = np.zeros((s.n_nodes, 3))
            d[j // 6, j % 6 - 3] = h
            fp = inertia_forces(bodies, crv_to_rot(d) @ R, y, yd)
            fm = inertia_forces(bodies, crv_to_rot(-d) @ R, y, yd)
            Kfd[:, j] = (fp - fm) / (2 * h)
    assert np.abs(C.toarray() - Cfd).max() <= 1e-6 * np.abs(Cfd).max()
    assert np.abs(K.toarray() - Kfd).max() <= 1e-6 * np.abs(Kfd).max()


def test_inertia_forces_are_rates_of_energy_and_momenta(deformed):
    """y . Q_inertia = dT/dt, sum f_x = dP/dt, sum (x x f_x + f_theta) = dL/dt along the motion
    dx/dt = v, dR/dt = w^ R, dy/dt = ydot (central differences, relative 1e-7)."""
    s, state, y, yd = deformed
    bodies = inertia_bodies(s)
    R, x = state.R, state.pos_A
    F = inertia_forces(bodies, R, y, yd)
    y6 = y.reshape(-1, 6)
    h = 1e-6
    Rp, Rm = crv_to_rot(h * y6[:, 3:]) @ R, crv_to_rot(-h * y6[:, 3:]) @ R
    xp, xm = x + h * y6[:, :3], x - h * y6[:, :3]
    dT = (kinetic_energy(bodies, Rp, y + h * yd) - kinetic_energy(bodies, Rm, y - h * yd)) / (2 * h)
    Pp, Lp = momenta(bodies, xp, Rp, y + h * yd)
    Pm, Lm = momenta(bodies, xm, Rm, y - h * yd)
    F6 = F.reshape(-1, 6)
    assert y @ F == pytest.approx(dT, rel=1e-7)
    assert np.allclose((Pp - Pm) / (2 * h), F6[:, :3].sum(0), rtol=1e-7, atol=1e-9)
    L_rate = (np.cross(x, F6[:, :3]) + F6[:, 3:]).sum(0)
    assert np.allclose((Lp - Lm) / (2 * h), L_rate, rtol=1e-7, atol=1e-9)


def test_rigid_section_gyroscopic_term():
    """One lumped rigid body, no offset: Q = J_A dw/dt + w x (J_A w)."""
    s = build_structure(
        [
            beam_from_table(
                "b", (0, 0, 0), (1, 0, 0), 1, np.eye(6), np.zeros((6, 6)), e2_hint_A=(0, 1, 0)
            )
        ],
        lumped_masses=[LumpedMass(1, 2.0, np.zeros(3), np.diag([1.0, 2.0, 3.0]))],
    )
    R = crv_to_rot(np.array([[0.0, 0.0, 0.0], [0.3, -0.4, 0.5]]))
    w, wd = np.array([0.7, -0.2, 0.4]), np.array([0.1, 0.2, -0.3])
    y, yd = np.zeros(12), np.zeros(12)
    y[9:], yd[9:] = w, wd
    F = inertia_forces(inertia_bodies(s), R, y, yd)
    J = R[1] @ np.diag([1.0, 2.0, 3.0]) @ R[1].T
    assert np.allclose(F[9:], J @ wd + np.cross(w, J @ w), atol=1e-14)


def small_cantilever(n=4):
    S = sectional_stiffness(1e4, 1e4, 1e4, 10.0, 10.0, 10.0)
    M = sectional_mass(1.0, inertia_cg_B=(0.02, 0.01, 0.01))
    b = beam_from_table("b", (0, 0, 0), (1, 0, 0), n, S, M, e2_hint_A=(0, 1, 0))
    return build_structure([b], clamped_nodes=[0], loads=[NodalLoad(n, np.array([0, 0, 1.0]))])


def test_simulate_result_and_json(capsys):
    s = small_cantilever()
    r = simulate_structure(
        s,
        0.05,
        0.01,
        load_history=lambda t: min(t / 0.05, 1.0),
        monitor_nodes={"tip": 4, "mid": 2},
        progress=True,
    )
    assert r.time_s.shape == (6,) and r.displacements["tip"].shape == (6, 3)
    assert r.displacements["tip"][-1, 2] > 0
    assert all(1 <= it <= 6 for it in r.iterations)
    d = r.to_dict()
    assert set(d) >= {"time_s", "tip_displacement", "mid_displacement"}
    d2 = r.to_dict(["tip_displacement", "elbow_displacement"])
    assert len(d2["elbow_displacement"][0]) == 3
    json.dumps(d2)
    assert "simulate" in capsys.readouterr().err  # the progress bar goes to stderr


def test_extra_time_dependent_loads_equal_the_case_loads():
    """A (t, state) -> (f, K) load equal to the case's dead load gives the same history."""
    s = small_cantilever()
    s0 = build_structure(
        [
            beam_from_table(
                "b", (0, 0, 0), (1, 0, 0), 4, s.stiffness[0], s.mass[0], e2_hint_A=(0, 1, 0)
            )
        ],
        clamped_nodes=[0],
    )

    def extra(t, state):
        f = np.zeros(s0.n_dof)
        f[6 * 4 + 2] = min(t / 0.05, 1.0)
        return f, None

    kw = dict(t_end=0.1, dt=0.01, progress=False)
    r1 = simulate_structure(s, load_history=lambda t: min(t / 0.05, 1.0), **kw)
    r2 = simulate_structure(s0, extra_loads=extra, **kw)
    assert np.allclose(r1.displacements["tip"], r2.displacements["tip"], atol=1e-12)


def test_failed_step_raises_with_step_history_and_state():
    s = small_cantilever()
    with pytest.raises(ConvergenceError) as err:
        simulate_structure(
            s,
            0.05,
            0.01,
            load_history=lambda t: 1e6 * t,
            max_iterations=1,
            max_halvings=1,
            progress=False,
        )
    e = err.value
    assert e.diagnostics["step"] == 1
    assert isinstance(e.diagnostics["state"], BeamState)
    assert len(e.residual_history) >= 2  # the step and its first half


def test_free_rigid_spin_about_a_principal_axis_quaternion():
    """A free stiff beam spinning about its principal axis z: the mean-axes quaternion follows
    (cos(w t/2), 0, 0, sin(w t/2)) to the integrator's accuracy (1e-4 at w dt = 0.02)."""
    S = sectional_stiffness(1e6, 1e6, 1e6, 1e3, 1e3, 1e3)
    M = sectional_mass(1.0, inertia_cg_B=(0.02, 0.01, 0.01))
    s = build_structure(
        [beam_from_table("b", (-0.5, 0, 0), (0.5, 0, 0), 4, S, M, e2_hint_A=(0, 1, 0))]
    )
    w = 1.0
    y = np.zeros((s.n_nodes, 6))
    y[:, :3] = np.cross([0, 0, w], s.node_pos_A)
    y[:, 5] = w
    r = simulate_structure(s, 1.0, 0.02, alpha=0.0, initial_velocity=y.ravel(), progress=False)
    t = r.time_s
    exact = np.stack([np.cos(w * t / 2), 0 * t, 0 * t, np.sin(w * t / 2)], axis=1)
    assert np.abs(r.quaternion - exact).max() < 1e-4
    # the unstretched start sets off an axial (centrifugal) vibration: omega varies by ~2e-4
    assert np.allclose(r.rigid_velocity[:, 5], w, rtol=1e-3)
    assert np.allclose(r.final_state.displacement(s)[:, 2], 0.0, atol=1e-12)


def test_reference_state_at_rest_stays_at_rest():
    s = small_cantilever()
    s = build_structure(
        [
            beam_from_table(
                "b", (0, 0, 0), (1, 0, 0), 4, s.stiffness[0], s.mass[0], e2_hint_A=(0, 1, 0)
            )
        ],
        clamped_nodes=[0],
    )
    r = simulate_structure(s, 0.05, 0.01, progress=False, initial_state=reference_state(s))
    assert np.abs(r.displacements["tip"]).max() == 0.0
