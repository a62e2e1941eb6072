"""Moving body-fixed frame (structure.body_frame): Simpson & Palacios (2015) Eqs. (1)-(2).

Tangent against central differences of the step residual; Eq. (1)'s pieces against the
inertial-frame inertia forces; a near-rigid spinning beam; clamped structures in a prescribed
frame motion. The free-flight benchmark B5 (conservation, drift order, numerical damping and
agreement with the inertial-frame ``simulate_structure``) is at the end of
tests/validation/test_beam_dynamics.py, on that file's B5 beam and initial motion.
"""

import numpy as np
import pytest
import scipy.sparse as sp

from flexwing.errors import CaseError, ConvergenceError
from flexwing.model import (
    LumpedMass,
    NodalLoad,
    beam_from_table,
    build_structure,
    sectional_mass,
    sectional_stiffness,
)
from flexwing.structure import body_frame as bf
from flexwing.structure.assembly import BeamState, internal_forces, reference_state
from flexwing.structure.body_frame import simulate_structure
from flexwing.structure.inertia import (
    inertia_bodies,
    inertia_forces,
    inertia_mass,
    inertia_tangents,
)
from flexwing.structure.modal import modal_analysis, rigid_body_modes
from flexwing.structure.rotations import crv_to_rot, quat_from_crv


def offset_structure(clamped=(), loads=()):
    """A skewed beam with centre-of-mass offsets, full section inertia and a lumped mass."""
    S = sectional_stiffness(1e3, 1e3, 1e3, 10.0, 10.0, 10.0)
    M = sectional_mass(2.0, cg_B=(0.0, 0.1, 0.05), inertia_cg_B=(0.3, 0.1, 0.2))
    b = beam_from_table("b", (0, 0, 0), (1, 0.2, 0.1), 4, S, M, e2_hint_A=(0, 1, 0))
    lm = LumpedMass(2, 1.5, np.array([0.1, 0.2, 0.0]), np.diag([0.1, 0.2, 0.3]))
    return build_structure([b], lumped_masses=[lm], clamped_nodes=clamped, loads=loads)


def random_state(s, rng, ref=None):
    N = s.n_nodes
    pos = s.node_pos_A + 0.05 * rng.normal(size=(N, 3))
    psi = 0.5 * rng.normal(size=(N, 3))
    eta_dot = rng.normal(size=6 * N)
    if ref is not None:
        pos[ref], psi[ref] = s.node_pos_A[ref], 0.0
        eta_dot[6 * ref : 6 * ref + 6] = 0.0
    chi = quat_from_crv(rng.normal(size=3))
    return bf.BodyFrameState(
        BeamState(pos, psi), eta_dot, rng.normal(size=6), chi, rng.normal(size=3)
    )


def _trial_step(s, free, prescribed, rng):
    """A step problem with gravity and a trial state away from its start (fd_tangent_check's)."""
    prob = bf.make_frame_problem(s, free, alpha=0.05)
    grav = bf.FrameGravity(np.array([0.0, 0.0, -9.81]))
    ref = None if prescribed else int(np.setdiff1d(np.arange(s.n_nodes), free // 6)[0])
    start = random_state(s, rng, ref)
    mask = np.zeros(s.n_dof)
    mask[free] = 1.0
    a_rel, bd = rng.normal(size=s.n_dof) * mask, rng.normal(size=6)
    step = bf.make_frame_step(prob, grav, start, a_rel, bd, 0.01, mask, 0.0, prescribed)
    dz0 = np.zeros(s.n_dof + 6)
    dz0[bf._unknowns(prob, step)] = 0.05 * rng.normal(size=len(bf._unknowns(prob, step)))
    eta, beta = bf._apply(prob, step, start.eta, start.beta, dz0, 0.01)
    return prob, step, grav, eta, beta


def fd_tangent_check(s, free, prescribed, rng):
    """Analytic step tangent against central differences of the residual (step 1e-6)."""
    prob, step, grav, eta, beta = _trial_step(s, free, prescribed, rng)
    unk = bf._unknowns(prob, step)
    t1 = 0.01
    _, S, _ = bf.step_residual(prob, step, grav, eta, beta, t1)
    S = S.toarray()[np.ix_(unk, unk)]
    h = 1e-6
    fd = np.zeros_like(S)
    for k, j in enumerate(unk):
        e = np.zeros(s.n_dof + 6)
        e[j] = h
        rp = bf.step_residual(prob, step, grav, *bf._apply(prob, step, eta, beta, e, t1), t1, False)
        rm = bf.step_residual(
            prob, step, grav, *bf._apply(prob, step, eta, beta, -e, t1), t1, False
        )
        fd[:, k] = (rp[0] - rm[0])[unk] / (2 * h)
    err = np.abs(S - fd).max() / np.abs(S).max()
    print(f"tangent vs central differences: max error {err:.2e} of max |S|")
    assert err < 1e-6


def test_free_flight_tangent_against_finite_differences(rng):
    """Free flight with gravity, a follower load, offsets and alpha = 0.05: the closed-form
    tangent (structural and momentum-form rigid rows) equals central differences to 1e-6."""
    load = NodalLoad(4, force_A=np.array([0.0, 3.0, 5.0]), follower=True)
    s = offset_structure(loads=[load])
    free = np.setdiff1d(np.arange(s.n_dof), np.arange(6))  # A attached to node 0
    fd_tangent_check(s, free, None, rng)


def test_prescribed_frame_tangent_against_finite_differences(rng):
    """Clamped structure in a prescribed spinning, accelerating frame with gravity."""
    s = offset_structure(clamped=[0])

    def motion(t):
        return np.array([1.0, 0.5, 0.2, 0.3, -0.4, 1.2]), np.array([0.1, 0, 0, 0.5, 0.2, -0.3])

    fd_tangent_check(s, np.arange(6, s.n_dof), motion, rng)


def test_frame_at_rest_tangent_against_finite_differences(rng):
    """A clamped wing is frame A held at rest: the structural tangent (the rigid rows not
    solved) with a follower load, offsets and alpha = 0.05 equals central differences."""
    load = NodalLoad(4, np.array([0.0, 1.0, 2.0]), np.array([0.5, 0, 0]), follower=True)
    s = offset_structure(clamped=[0], loads=[load])
    fd_tangent_check(s, np.arange(6, s.n_dof), bf.frame_at_rest, rng)


@pytest.mark.parametrize("prescribed", [None, bf.frame_at_rest])
def test_tangent_on_the_node_pattern_is_the_sparse_algebras(rng, prescribed, monkeypatch):
    """The step tangent assembled on the node pattern's data (sums and block-diagonal
    products, the bordered rigid rows in one build) equals the general sparse algebra's to
    round-off (1e-13 of max |S|: the same sums in another order), free and clamped."""
    load = NodalLoad(4, np.array([0.0, 1.0, 2.0]), np.array([0.5, 0, 0]), follower=True)
    s = offset_structure(clamped=[] if prescribed is None else [0], loads=[load])
    free = np.arange(6, s.n_dof)
    prob, step, grav, eta, beta = _trial_step(s, free, prescribed, rng)
    S = bf.step_residual(prob, step, grav, eta, beta, 0.01)[1].toarray()
    assert prob.kept["pattern"] is not None  # the pattern's path was taken
    monkeypatch.setattr(bf, "_node_pattern", lambda prob, *mats: None)
    S_ref = bf.step_residual(prob, step, grav, eta, beta, 0.01)[1].toarray()
    assert np.abs(S - S_ref).max() <= 1e-13 * np.abs(S_ref).max()


def test_bordered_is_the_block_matrix(rng):
    """[[S, B], [C]] built in one CSR equals scipy's block assembly."""
    S = sp.random(9, 9, density=0.3, random_state=1, format="csr")
    B, C = rng.normal(size=(9, 2)), rng.normal(size=(2, 11))
    ref = sp.bmat([[S, sp.csr_matrix(B)], [sp.csr_matrix(C[:, :9]), C[:, 9:]]]).toarray()
    assert np.array_equal(bf._bordered(S, B, C).toarray(), ref)


def test_step_start_asks_the_loads_without_their_tangent(rng):
    """The step start's external impulse (F_G, M_G at t_n) needs the loads, not their
    tangent: a load model's ``forces`` is asked, never its (loads, tangent) call."""
    s = offset_structure()
    calls = []

    class Loads:
        def forces(self, t, state):
            calls.append("forces")
            return np.ones(s.n_dof)

        def __call__(self, t, state):
            calls.append("tangent")
            return np.ones(s.n_dof), sp.csr_matrix((s.n_dof, s.n_dof))

    prob = bf.make_frame_problem(s, np.arange(6, s.n_dof), alpha=0.05, forces=Loads())
    start = random_state(s, rng, 0)
    mask = np.ones(s.n_dof)
    mask[:6] = 0.0
    bf.make_frame_step(prob, bf.FrameGravity(None), start, np.zeros(s.n_dof), np.zeros(6),
                       0.01, mask, 0.0, None)  # fmt: skip
    assert calls == ["forces"]


def test_eq1_pieces_reproduce_inertial_forces(rng):
    """Eq. (1): M(eta) [eta_ddot; beta_dot] + Q_gyr equals the inertial-frame inertia forces of
    the absolute motion (and their rigid resultant); Q^R_stif = Phi^T Q_stif = 0 (Eq. (2))."""
    s = offset_structure()
    st = random_state(s, rng)
    bodies = inertia_bodies(s)
    eta_ddot, beta_dot = rng.normal(size=s.n_dof), rng.normal(size=6)
    Mt = bf.tangent_mass_matrix(s, bodies, st.eta)
    lhs = Mt @ np.concatenate([eta_ddot, beta_dot]) + bf.gyroscopic_forces(
        s, bodies, st.eta, st.eta_dot, st.beta
    )
    Phi = rigid_body_modes(s, st.eta)
    y = bf.absolute_velocity(Phi, st.eta_dot, st.beta)
    a = bf.absolute_acceleration(st.eta.pos_A, st.eta_dot, eta_ddot, st.beta, beta_dot)
    q = inertia_forces(bodies, st.eta.R, y, a)
    assert np.allclose(lhs, np.concatenate([q, Phi.T @ q]), rtol=0, atol=1e-10 * np.abs(q).max())
    q_st = internal_forces(s, st.eta)
    assert np.abs(Phi.T @ q_st).max() < 1e-10 * np.abs(q_st).max()


def test_momentum_spin_tangent_against_complex_step(rng):
    """d(P_A, H_A)/d theta in closed form equals Phi^T d(M(R) y)/d theta from the complex-step
    ``inertia_tangents`` (Q_in(R, 0, y) = M(R) y), offsets and a lumped mass included."""
    s = offset_structure()
    st = random_state(s, rng)
    bodies = inertia_bodies(s)
    y = rng.normal(size=s.n_dof)
    K0 = inertia_tangents(bodies, st.eta.R, np.zeros(s.n_dof), y)[1]
    ref = (K0.T @ rigid_body_modes(s, st.eta)).T
    J = bf.momentum_spin_tangent(bodies, st.eta.pos_A, st.eta.R, y)
    assert np.abs(J - ref).max() < 1e-12 * np.abs(ref).max()


def boost_change(s, rng):
    """Max change of the inertial forces under a uniform velocity boost (3, -1, 2) m/s, and
    their size, at random rotations, velocities and accelerations."""
    bodies = inertia_bodies(s)
    R = crv_to_rot(0.5 * rng.normal(size=(s.n_nodes, 3)))
    y, a = rng.normal(size=s.n_dof), rng.normal(size=s.n_dof)
    U = np.zeros((s.n_nodes, 6))
    U[:, :3] = [3.0, -1.0, 2.0]
    q = inertia_forces(bodies, R, y, a)
    return np.abs(inertia_forces(bodies, R, y + U.ravel(), a) - q).max(), np.abs(q).max()


def test_inertial_forces_galilean_without_section_offsets(rng):
    """y contains v_A, so the moving frame needs Q_in(R, y + U, a) = Q_in(R, y, a) for a
    uniform boost U: exact for centred sections with a lumped mass carrying an offset."""
    S = sectional_stiffness(1e3, 1e3, 1e3, 10.0, 10.0, 10.0)
    M = sectional_mass(2.0, inertia_cg_B=(0.3, 0.1, 0.2))
    b = beam_from_table("b", (0, 0, 0), (1, 0.2, 0.1), 4, S, M, e2_hint_A=(0, 1, 0))
    lm = LumpedMass(2, 1.5, np.array([0.1, 0.2, 0.0]), np.diag([0.1, 0.2, 0.3]))
    change, size = boost_change(build_structure([b], lumped_masses=[lm]), rng)
    assert change < 1e-13 * size


@pytest.mark.xfail(
    reason="measured: a 3.7 m/s boost changes the inertial forces by 0.106 against 3.26 with "
    "section centre-of-mass offsets, because inertia.py carries the offset with the mid-point "
    "triad spin A1 w1 + A2 w2 while the kinetic energy weights nodal spins with W (equal only "
    "for nodes not rotated relative to each other); the fix belongs in inertia.py",
    strict=True,
)
def test_inertial_forces_galilean_with_section_offsets(rng):
    """The same with section centre-of-mass offsets (the skewed offset beam)."""
    change, size = boost_change(offset_structure(), rng)
    assert change < 1e-13 * size


def test_frame_covariance_of_inertial_forces(rng):
    """The A-frame inertial forces, rotated to G, are the G-frame forces of the same motion:
    Q_G(C R, C y, d(C y)/dt) = C Q_A(R, y, a) with a = C^T d(C y)/dt (one source of truth)."""
    s = offset_structure()
    st = random_state(s, rng)
    bodies = inertia_bodies(s)
    C = crv_to_rot(rng.normal(size=3))
    y, a = rng.normal(size=(s.n_nodes, 6)), rng.normal(size=(s.n_nodes, 6))
    qA = inertia_forces(bodies, st.eta.R, y.ravel(), a.ravel()).reshape(-1, 6)
    RG = C @ st.eta.R
    qG = inertia_forces(
        bodies, RG, (y.reshape(-1, 2, 3) @ C.T).ravel(), (a.reshape(-1, 2, 3) @ C.T).ravel()
    )
    assert np.allclose(qG.reshape(-1, 2, 3), qA.reshape(-1, 2, 3) @ C.T, atol=1e-11)


# ---------------------------------------------------------------------------------------------
# free flight (the B5 runs themselves are in tests/validation/test_beam_dynamics.py)


def stiff_free_beam(n: int = 6):
    """A near-rigid free beam along x (stiffness 1e4 times that of the B5 beam)."""
    S = sectional_stiffness(1e8, 1e8, 1e8, 5e5, 5e5, 8e5)
    M = sectional_mass(1.0, inertia_cg_B=(0.02, 0.01, 0.01))
    b = beam_from_table("b", (-0.5, 0, 0), (0.5, 0, 0), n, S, M, e2_hint_A=(0, 1, 0))
    return build_structure([b])


def spin_about_z(s, rate: float = 2.0):
    """Inertial nodal velocities of a rigid spin about the principal axis z through A's origin."""
    w = np.array([0.0, 0.0, rate])
    y = np.zeros((s.n_nodes, 6))
    y[:, :3] = np.cross(w, s.node_pos_A)
    y[:, 3:] = w
    return y.ravel()


def test_initial_state_reproduces_inertial_velocities(rng):
    """initial_from_inertial: eta_dot + Phi beta equals the inertial velocities; the reference
    node has no relative motion."""
    s = offset_structure()
    y0 = rng.normal(size=s.n_dof)
    st = bf.initial_from_inertial(s, y0, reference_node=2)
    Phi = rigid_body_modes(s, st.eta)
    assert np.allclose(bf.absolute_velocity(Phi, st.eta_dot, st.beta), y0, atol=1e-14)
    assert np.all(st.eta_dot[12:18] == 0.0)


def test_stiff_spinning_beam_keeps_omega_and_energy():
    """(a) A near-rigid free beam spinning about its principal axis e3 at 2 rad/s: |omega_A| and
    the energy are kept to 1e-6 relative over 100 steps (one turn)."""
    s = stiff_free_beam()
    init = bf.initial_from_inertial(s, spin_about_z(s))
    dt = np.pi / 100
    r = bf.simulate_free_flight(s, 100 * dt, dt, init)
    wn = np.linalg.norm(r.beta[:, 3:], axis=1)
    E = r.total_energy
    dw, dE = np.abs(wn / wn[0] - 1).max(), np.abs(E / E[0] - 1).max()
    print(f"|omega| drift {dw:.2e}, energy drift {dE:.2e}")
    assert dw < 1e-6
    assert dE < 1e-6
    # half a turn about z at step 50: chi = (cos(pi/2), 0, 0, sin(pi/2)); a full turn: -1
    assert np.allclose(r.chi[50], [0, 0, 0, 1], atol=1e-6)
    assert np.allclose(r.chi[-1], [-1, 0, 0, 0], atol=1e-6)


def test_convergence_error_carries_residual_history():
    """A Newton budget of one iteration cannot converge: ConvergenceError with its residuals."""
    s = stiff_free_beam()
    with pytest.raises(ConvergenceError) as info:
        bf.simulate_free_flight(
            s,
            0.1,
            0.05,
            bf.initial_from_inertial(s, spin_about_z(s)),
            max_iterations=1,
            max_halvings=1,
        )
    assert len(info.value.residual_history) >= 2  # the step and its first half
    assert info.value.diagnostics["step"] == 1


# ---------------------------------------------------------------------------------------------
# clamped structures in a prescribed frame motion


def clamped_beam(n: int = 8):
    S = sectional_stiffness(1e6, 1e6, 1e6, 1e3, 1e3, 2e3)
    M = sectional_mass(1.0, inertia_cg_B=(2.0, 1.0, 1.0))
    b = beam_from_table("b", (0, 0, 0), (10, 0, 0), n, S, M, e2_hint_A=(0, 1, 0))
    load = NodalLoad(n, force_A=np.array([0.0, 20.0, 50.0]))
    return build_structure([b], clamped_nodes=[0], loads=[load])


def hat(t: float) -> float:
    return t if t < 1.0 else (2.0 - t if t < 2.0 else 0.0)


@pytest.fixture(scope="module")
def clamped_reference():
    s = clamped_beam()
    r = simulate_structure(s, 4.0, 0.05, load_history=hat, alpha=0.0, progress=False)
    return s, r


def test_frame_at_rest_reduces_to_clamped_dynamics(clamped_reference):
    """(d) A clamped beam under a tip-load pulse in a frame at rest (beta = 0) gives the tip
    history of ``simulate_structure`` to the Newton tolerance (1e-9 m on 8.7 m of motion)."""
    s, ref = clamped_reference

    def at_rest(t):
        return np.zeros(6), np.zeros(6)

    r = bf.simulate_prescribed_frame(s, 4.0, 0.05, at_rest, load_history=hat)
    err = np.abs(r.displacements_A["tip"] - ref.displacements["tip"]).max()
    peak = np.abs(ref.displacements["tip"]).max()
    print(f"frame at rest vs simulate_structure: {err:.2e} m, peak {peak:.3f} m")
    assert err < 1e-9
    assert np.allclose(r.positions_G["tip"], s.node_pos_A[-1] + ref.displacements["tip"], atol=1e-9)


def test_uniform_frame_translation_is_galilean(clamped_reference):
    """A frame in uniform translation (v_A constant, Galilean): the same relative response, the
    frame origin at v t in G."""
    s, ref = clamped_reference
    v = np.array([30.0, -5.0, 2.0])

    def cruise(t):
        return np.concatenate([v, np.zeros(3)]), np.zeros(6)

    r = bf.simulate_prescribed_frame(s, 4.0, 0.05, cruise, load_history=hat)
    assert np.abs(r.displacements_A["tip"] - ref.displacements["tip"]).max() < 1e-9
    assert np.allclose(r.frame_pos_G, r.time_s[:, None] * v, atol=1e-10)


def test_prescribed_rotation_replays_free_flight(rng):
    """(d) Prescribed frame rotation: a free flight with A attached to node 0 (spinning at
    2 rad/s and vibrating) records beta(t); the same beam clamped at node 0 in a frame that
    follows that beta(t) (large rotation, Coriolis and centripetal terms all active) repeats the
    relative motion, the attitude and the positions in G to 1e-9."""
    s_free, s_clamped = offset_structure(), offset_structure(clamped=[0])
    y0 = spin_about_z(s_free) + 0.2 * rng.normal(size=s_free.n_dof)
    y0[3:6] += [0.3, 0.5, 0.0]
    init = bf.initial_from_inertial(s_free, y0, reference_node=0)
    dt, n = 0.01, 50
    free = bf.simulate_free_flight(s_free, n * dt, dt, init, reference_node=0)

    def replay(t):
        k = int(round(t / dt))
        assert abs(t - k * dt) < 1e-12, "replay on the recorded steps only (no step halving)"
        return free.beta[k], free.beta_dot[k]

    r = bf.simulate_prescribed_frame(s_clamped, n * dt, dt, replay, initial=init)
    turned = np.linalg.norm(free.beta[:, 3:], axis=1).mean() * n * dt
    tip = np.abs(free.displacements_A["tip"]).max()
    print(f"frame turned {turned:.2f} rad; tip deflection {tip:.3f} m")
    assert turned > 1.0
    assert np.abs(r.displacements_A["tip"] - free.displacements_A["tip"]).max() < 1e-9
    assert np.abs(r.positions_G["tip"] - free.positions_G["tip"]).max() < 1e-9
    assert np.abs(r.chi - free.chi).max() < 1e-12


def test_free_fall_under_gravity(rng):
    """Gravity (equivalence principle): a spinning, vibrating free body falls with P_G gaining
    m g t exactly (momentum-form rigid rows, to 1e-12 relative) and a relative motion that
    approaches the one without gravity at second order in dt (the A-frame components of v_A
    rotate, which the Newmark relation for beta_dot integrates to O(dt^2)): difference falling
    by more than 3x when dt is halved, below 1 % of the tip motion at dt = 0.005 over 0.1 s.
    Centred sections and a lumped mass with offset: this inertia model is then exactly
    invariant under a uniform velocity boost (with offset sections it is not, see
    docs/body-frame.md)."""
    S = sectional_stiffness(1e3, 1e3, 1e3, 10.0, 10.0, 10.0)
    M = sectional_mass(2.0, inertia_cg_B=(0.3, 0.1, 0.2))
    b = beam_from_table("b", (0, 0, 0), (1, 0.2, 0.1), 4, S, M, e2_hint_A=(0, 1, 0))
    lm = LumpedMass(2, 1.5, np.array([0.1, 0.2, 0.0]), np.diag([0.1, 0.2, 0.3]))
    s = build_structure([b], lumped_masses=[lm])
    y0 = spin_about_z(s) + 0.2 * rng.normal(size=s.n_dof)
    init = bf.initial_from_inertial(s, y0, reference_node=0)
    g = np.array([0.0, 0.0, -9.81])
    mass = bf.tangent_mass_matrix(s, inertia_bodies(s), init.eta).toarray()[-6, -6]
    diff = []
    for dt in (0.01, 0.005):
        n = int(round(0.1 / dt))
        r0 = bf.simulate_free_flight(s, n * dt, dt, init, reference_node=0)
        rg = bf.simulate_free_flight(s, n * dt, dt, init, reference_node=0, gravity=g)
        t = r0.time_s[:, None]
        dP = rg.linear_momentum - r0.linear_momentum - mass * g * t
        assert np.abs(dP).max() < 1e-12 * mass * 9.81 * n * dt
        tip = np.abs(r0.displacements_A["tip"]).max()
        diff.append(np.abs(rg.displacements_A["tip"] - r0.displacements_A["tip"]).max() / tip)
    print(f"relative-motion change under gravity / tip motion: {diff}")
    assert diff[0] / diff[1] > 3.0
    assert diff[1] < 0.01


def test_rotating_cantilever_flap_frequency_southwell():
    """Prescribed frame rotation, physics check: a uniform cantilever (10 elements) clamped at
    the hub of a frame spinning at Omega = omega_0 about z (its first flapwise frequency, the
    flap motion along z) oscillates at omega^2 = omega_0^2 + K Omega^2 with Southwell's
    coefficient K = 1.193 for the first flap mode of a uniform cantilever with no hub offset
    (centrifugal stiffening from the omega x (omega x x) terms and the geometric stiffness).
    Zero crossings over 3 periods at dt = T/40: measured 0.55 % low, of which the trapezoidal
    period error (omega dt)^2 / 12 is 0.21 %; tolerance 1 %."""
    S = sectional_stiffness(1e5, 1e5, 1e5, 1e3, 1e3, 2e3)
    M = sectional_mass(1.0, inertia_cg_B=(1e-4, 5e-5, 5e-5))
    b = beam_from_table("b", (0, 0, 0), (10, 0, 0), 10, S, M, e2_hint_A=(0, 1, 0))
    s = build_structure([b], clamped_nodes=[0])
    modes = modal_analysis(s, n_modes=2)
    assert "flapwise" in modes.descriptions[0]
    w0 = 2 * np.pi * modes.frequencies_hz[0]
    shape = modes.shapes[:, 0] / np.abs(modes.shapes[2::6, 0]).max() * 1e-3
    eta0 = reference_state(s).updated(shape)
    spin = np.array([0, 0, 0, 0, 0, w0])
    init = bf.BodyFrameState(eta0, np.zeros(s.n_dof), spin, np.array([1.0, 0, 0, 0]))
    w_expected = np.sqrt(w0**2 + 1.193 * w0**2)
    period = 2 * np.pi / w_expected
    r = bf.simulate_prescribed_frame(
        s, 3 * period, period / 40, lambda t: (spin, np.zeros(6)), initial=init
    )
    z, t = r.displacements_A["tip"][:, 2], r.time_s
    k = np.nonzero(np.sign(z[:-1]) * np.sign(z[1:]) < 0)[0]
    crossings = t[k] - z[k] * (t[k + 1] - t[k]) / (z[k + 1] - z[k])
    f_sim = 0.5 / np.mean(np.diff(crossings))
    print(f"rotating flap: {f_sim:.5f} Hz, Southwell {w_expected / 2 / np.pi:.5f} Hz")
    assert f_sim == pytest.approx(w_expected / (2 * np.pi), rel=0.01)


def test_clamped_under_gravity_in_a_tilted_frame_at_rest():
    """Gravity in a frame at rest but tilted (chi of 0.7 rad about (1, 2, 0)): the response of
    the clamped beam equals ``simulate_structure`` with the gravity loads M(R) g_A, g_A =
    C^T g_G, as external loads (with their tangent), to 1e-9 m."""
    s = clamped_beam()
    bodies = inertia_bodies(s)
    C_axis = 0.7 * np.array([1.0, 2.0, 0.0]) / np.sqrt(5.0)
    chi = quat_from_crv(C_axis)
    g_G = np.array([0.0, 0.0, -9.81])
    g6 = bf.gravity_field(crv_to_rot(C_axis).T @ g_G, s.n_nodes)

    def weight(t, state):
        R = state.R
        return inertia_mass(bodies, R) @ g6, inertia_tangents(bodies, R, np.zeros(s.n_dof), g6)[1]

    ref = simulate_structure(
        s, 1.0, 0.05, load_history=lambda t: 0.0, extra_loads=weight, alpha=0.0, progress=False
    )
    init = bf.BodyFrameState(reference_state(s), np.zeros(s.n_dof), np.zeros(6), chi)
    r = bf.simulate_prescribed_frame(
        s,
        1.0,
        0.05,
        lambda t: (np.zeros(6), np.zeros(6)),
        initial=init,
        gravity=g_G,
        load_history=lambda t: 0.0,
    )
    err = np.abs(r.displacements_A["tip"] - ref.displacements["tip"]).max()
    sag = np.abs(ref.displacements["tip"]).max()
    print(f"tilted frame under gravity: {err:.2e} m, sag {sag:.3f} m")
    assert sag > 0.1
    assert err < 1e-9


def test_attached_node_must_start_at_rest():
    """A free-flight state whose reference node moves relative to A is a CaseError."""
    s = stiff_free_beam()
    init = bf.initial_from_inertial(s, spin_about_z(s))
    moving = bf.BodyFrameState(init.eta, init.eta_dot + 1.0, init.beta, init.chi)
    with pytest.raises(CaseError, match="attached to frame A"):
        bf.simulate_free_flight(s, 0.1, 0.05, moving)
