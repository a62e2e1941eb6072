"""Nonlinear beam dynamics against published and exact results (docs/references.md B4, B5).

Each test states its reference and tolerance. B4 uses the published mesh and step (10 elements
per leg, dt = 0.05) and the trapezoidal rule (alpha = 0) as Simo & Vu-Quoc (1988).
"""

import numpy as np
import pytest

from flexwing.model import (
    NodalLoad,
    beam_from_table,
    build_structure,
    sectional_mass,
    sectional_stiffness,
)
from flexwing.structure.body_frame import simulate_structure
from flexwing.structure.modal import modal_analysis


def elbow(n_per_leg: int = 10):
    """B4: clamped at the origin, leg1 along +y, leg2 along -x, out-of-plane z; 50 N at the
    elbow (scaled by the hat history)."""
    S = sectional_stiffness(1e6, 1e6, 1e6, 1e3, 1e3, 1e3)
    M = sectional_mass(1.0, inertia_cg_B=(20.0, 10.0, 10.0))
    leg1 = beam_from_table("leg1", (0, 0, 0), (0, 10, 0), n_per_leg, S, M, e2_hint_A=(1, 0, 0))
    leg2 = beam_from_table("leg2", (0, 10, 0), (-10, 10, 0), n_per_leg, S, M, e2_hint_A=(0, 1, 0))
    load = NodalLoad(n_per_leg, force_A=np.array([0.0, 0.0, 50.0]))
    return build_structure([leg1, leg2], clamped_nodes=[0], loads=[load])


def hat(t: float) -> float:
    """Load factor 0 -> 1 over t = 0..1, back to 0 at t = 2, then 0."""
    return t if t < 1.0 else (2.0 - t if t < 2.0 else 0.0)


@pytest.fixture(scope="module")
def elbow_run():
    s = elbow(10)
    return simulate_structure(
        s,
        30.0,
        0.05,
        load_history=hat,
        alpha=0.0,
        monitor_nodes={"tip": 20, "elbow": 10},
        progress=False,
    )


# (monitor, extremum, published value, published time): Simo & Vu-Quoc (1988), benchmarks B4
B4 = [("tip", "max", 8.24, 7.40), ("tip", "min", -9.75, 15.85), ("elbow", "min", -4.07, 10.85)]


@pytest.mark.parametrize("monitor, kind, value, when", B4)
def test_elbow_cantilever_extrema(elbow_run, monitor, kind, value, when):
    """B4: out-of-plane extrema within 2 % in value and in time."""
    t = elbow_run.time_s
    z = elbow_run.displacements[monitor][:, 2]
    k = int(np.argmax(z) if kind == "max" else np.argmin(z))
    assert z[k] == pytest.approx(value, rel=0.02)
    assert t[k] == pytest.approx(when, rel=0.02)
    assert max(elbow_run.iterations) <= 6


# ---------------------------------------------------------------------------------------------
# B5: free flight with no external force (no clamp): the beam and its initial motion


def free_beam(n: int = 10):
    S = sectional_stiffness(1e4, 1e4, 1e4, 50.0, 50.0, 80.0)
    M = sectional_mass(1.0, inertia_cg_B=(0.02, 0.01, 0.01))
    b = beam_from_table("b", (-0.5, 0, 0), (0.5, 0, 0), n, S, M, e2_hint_A=(0, 1, 0))
    return build_structure([b])


def spin_and_vibration(s):
    """Rigid translation + spin about a non-principal axis + two elastic modal velocities."""
    modes = modal_analysis(s, n_modes=2)
    omega = np.array([0.3, 0.5, 2.0])
    v0 = np.array([0.1, -0.2, 0.05])
    y = np.zeros((s.n_nodes, 6))
    y[:, :3] = v0 + np.cross(omega, s.node_pos_A)
    y[:, 3:] = omega
    period = 1.0 / modes.frequencies_hz[6]
    return y.ravel() + 0.5 * modes.shapes[:, 6] + 0.3 * modes.shapes[:, 7], period


def drifts(r, n_samples: int | None = None):
    """Largest relative drifts (P, L, E) over the first ``n_samples`` samples (all by default)."""
    n = n_samples
    E, P, L = r.total_energy[:n], r.linear_momentum[:n], r.angular_momentum[:n]
    return (
        float(np.max(np.linalg.norm(P - P[0], axis=1)) / np.linalg.norm(P[0])),
        float(np.max(np.linalg.norm(L - L[0], axis=1)) / np.linalg.norm(L[0])),
        float(np.max(np.abs(E - E[0])) / E[0]),
    )


@pytest.fixture(scope="module")
def free_setup():
    s = free_beam(10)
    y0, period = spin_and_vibration(s)
    return s, y0, period


# ---------------------------------------------------------------------------------------------
# small-amplitude clamped response against the modal analysis


def clamped_beam(n: int = 10):
    S = sectional_stiffness(1e6, 1e6, 1e6, 1e3, 1e3, 2e3)
    M = sectional_mass(1.0, inertia_cg_B=(2.0, 1.0, 1.0))
    b = beam_from_table("b", (0, 0, 0), (10, 0, 0), n, S, M, e2_hint_A=(0, 1, 0))
    return build_structure([b], clamped_nodes=[0])


def zero_crossing_frequency(t, z):
    """Mean frequency from linearly interpolated zero crossings of z(t)."""
    k = np.nonzero(np.sign(z[:-1]) * np.sign(z[1:]) < 0)[0]
    tc = t[k] - z[k] * (t[k + 1] - t[k]) / (z[k + 1] - z[k])
    return 0.5 / np.mean(np.diff(tc))


@pytest.mark.parametrize("mode", [0, 1, 3])
def test_small_amplitude_frequencies_match_modal(mode):
    """A bending mode (1st flap, 1st in-plane, 2nd flap) released from a small displacement
    (peak 1e-4 of the length) oscillates at
    the modal frequency within 0.5 % (zero crossings over 4 periods, alpha = 0, dt = T/80;
    the trapezoidal rule's period error (w dt)^2/12 is 0.05 %)."""
    from flexwing.structure.assembly import reference_state

    s = clamped_beam(10)
    m = modal_analysis(s, n_modes=4)
    f = m.frequencies_hz[mode]
    shape = m.shapes[:, mode]
    shape = shape / np.abs(shape.reshape(-1, 6)[:, :3]).max() * 1e-3
    state0 = reference_state(s).updated(shape)
    dof = int(np.argmax(np.abs(shape)))
    node, comp = divmod(dof, 6)
    dt = 1.0 / f / 80
    r = simulate_structure(
        s,
        4.0 / f,
        dt,
        alpha=0.0,
        initial_state=state0,
        monitor_nodes={"n": node},
        progress=False,
    )
    if comp < 3:
        z = r.displacements["n"][:, comp]
    else:
        pytest.skip("dominant DOF is a rotation")
    f_sim = zero_crossing_frequency(r.time_s, z)
    print(f"mode {mode}: modal {f:.6f} Hz, time history {f_sim:.6f} Hz")
    assert f_sim == pytest.approx(f, rel=0.005)


# ---------------------------------------------------------------------------------------------
# B5 in the moving body-fixed frame (structure.body_frame: beta, chi and eta relative to A;
# momenta in G from beta, chi and eta), on the same beam and initial motion as above


_BODY_FRAME: dict[tuple, object] = {}


def body_frame_run(free_setup, n_periods: float, steps_per_period: int, alpha: float = 0.0):
    """B5 in the moving frame, dt = T1 / steps_per_period (cached: tests share their runs)."""
    from flexwing.structure.body_frame import initial_from_inertial, simulate_free_flight

    key = (n_periods, steps_per_period, alpha)
    if key not in _BODY_FRAME:
        s, y0, period = free_setup
        dt = period / steps_per_period
        init = initial_from_inertial(s, y0)
        _BODY_FRAME[key] = simulate_free_flight(s, n_periods * period, dt, init, alpha=alpha)
    return _BODY_FRAME[key]


def body_frame_first(free_setup, n_periods: float, steps_per_period: int):
    """(run, samples): B5's first ``n_periods`` at dt = T1 / steps_per_period, alpha = 0, read
    from a longer cached run at that step when there is one (the 1000-step run): a step does not
    depend on the end time, so its first samples are those of a run stopped there, bit for bit
    (measured: 5 and 1 periods at T1/40 against the 25-period run's first 201 and 41)."""
    n_samples = round(n_periods * steps_per_period) + 1
    longer = [r for (p, s, a), r in _BODY_FRAME.items()
              if (s, a) == (steps_per_period, 0.0) and p >= n_periods]  # fmt: skip
    r = longer[0] if longer else body_frame_run(free_setup, n_periods, steps_per_period)
    assert len(r.time_s) >= n_samples
    return r, n_samples


@pytest.fixture(scope="module")
def body_frame_1000(free_setup):
    """B5, moving frame: alpha = 0, dt = T1/40, 1000 steps (25 elastic periods)."""
    return body_frame_run(free_setup, 25, 40)


@pytest.mark.slow
def test_body_frame_free_flight_1000_steps(body_frame_1000):
    """B5, moving frame: linear momentum to 1e-8 relative over 1000 steps; angular momentum and
    energy drift below 1e-4 relative (measured 1e-12, 1e-13, 4.4e-5); unit quaternion."""
    r = body_frame_1000
    dP, dL, dE = drifts(r)
    print(f"moving frame, 1000 steps: dP {dP:.2e}, dL {dL:.2e}, dE {dE:.2e}")
    assert len(r.time_s) == 1001
    assert dP < 1e-8
    assert dL < 1e-4
    assert dE < 1e-4
    assert np.allclose(np.linalg.norm(r.chi, axis=1), 1.0, atol=1e-14)
    assert max(r.iterations) <= 4


@pytest.mark.slow
def test_body_frame_free_flight_drift_order(free_setup):
    """B5, moving frame, 5 elastic periods at dt = T1/20, T1/40, T1/80: the energy drift falls at
    the trapezoidal rule's order (observed order within [1.7, 2.5]); linear and angular momentum
    are conserved by the momentum-form rigid rows at every step size (below 1e-10), so they
    have no rate to show."""
    res = np.array([drifts(*body_frame_first(free_setup, 5, 20 * 2**k)) for k in range(3)])
    order = np.log2(res[:-1, 2] / res[1:, 2])
    print("moving frame drifts (P, L, E) per dt halving:\n", res, "\nenergy orders:", order)
    assert np.all(res[:, :2] < 1e-10)
    assert np.all(order > 1.7) and np.all(order < 2.5)


@pytest.mark.parametrize("alpha", [0.01, 0.05])
def test_body_frame_numerical_damping_never_grows(free_setup, alpha):
    """B5, moving frame, dt = T1/20, 200 steps: no step gains
    energy (to round-off), the energy has decayed by the end, linear momentum to 1e-8."""
    r = body_frame_run(free_setup, 10, 20, alpha=alpha)
    E = r.total_energy
    dP, _, _ = drifts(r)
    gain = np.diff(E).max() / E[0]
    print(f"alpha {alpha}: largest step change {gain:.2e} E0, end {E[-1] / E[0]:.4f}")
    assert np.all(np.diff(E) <= 1e-12 * E[0])
    assert E[-1] < 0.95 * E[0]
    assert dP < 1e-8


def test_simulate_structure_free_is_the_moving_frame_run(free_setup):
    """B5 through the public ``simulate_structure`` (one integrator: a free structure flies in
    its frame A attached at the node nearest the origin): one elastic period at dt = T1/40
    gives the tip positions in G of ``simulate_free_flight`` to the Newton tolerances (1e-9
    against 1e-10 relative residual: below 1e-8 m on a 1 m beam), linear momentum to 1e-8 and
    a unit attitude quaternion."""
    s, y0, period = free_setup
    r, n = body_frame_first(free_setup, 1, 40)
    rs = simulate_structure(s, period, period / 40, alpha=0.0, initial_velocity=y0, progress=False)
    assert len(rs.time_s) == n
    diff = float(np.abs(rs.positions_G["tip"] - r.positions_G["tip"][:n]).max())
    dP, _, _ = drifts(rs)
    print(f"simulate_structure vs simulate_free_flight: tip {diff:.2e} m, dP {dP:.2e}")
    assert diff < 1e-8
    assert dP < 1e-8
    assert np.allclose(np.linalg.norm(rs.quaternion, axis=1), 1.0, atol=1e-12)


def test_body_frame_uniform_boost_depends_on_where_A_is_attached(free_setup):
    """B5 in the moving frame with a uniform 30 m/s boost added to v_A (the same physics seen
    from a translating inertial frame), one elastic period at dt = T1/40: with A at the middle
    node (next to the centre of mass, the default) the angular velocity history changes by
    2.7e-5 of its size (measured 5.6e-5 rad/s of 2.0), with A at an end node by 1.4e-3 of it
    (6.3e-3 rad/s of 4.4): the Newmark relations of the rigid variables in A components
    integrate the boost's turning A components only approximately, with an error that grows
    with |v_A| and with the distance of A from the centre of mass. This is the cause of the
    earth-fixed against trim-translating frame difference of the free SFW, attached at its
    root (tests/coupling/test_body_frame_dynamic.py, strict xfail)."""
    from dataclasses import replace

    from flexwing.structure.body_frame import initial_from_inertial, simulate_free_flight

    s, y0, period = free_setup
    U = np.array([30.0, 0.0, 0.0])
    change = {}
    for ref in (5, 0):
        init = initial_from_inertial(s, y0, reference_node=ref)
        boosted = replace(init, beta=init.beta + np.concatenate([init.C_GA.T @ U, np.zeros(3)]))
        runs = [simulate_free_flight(s, period, period / 40, st, alpha=0.0, reference_node=ref)
                for st in (init, boosted)]  # fmt: skip
        size = np.abs(runs[0].beta[:, 3:]).max()
        change[ref] = np.abs(runs[1].beta[:, 3:] - runs[0].beta[:, 3:]).max() / size
    print(f"relative change of omega under a 30 m/s boost: A at the middle {change[5]:.2e}, "
          f"at an end {change[0]:.2e}")  # fmt: skip
    assert change[5] < 1e-4
