"""The controller at its own sample rate (issue 15, item 4): its command held over N plant /
run steps (zero-order hold) in the nonlinear loop (control/nonlinear.py) and the lifted linear
closed loop over one controller period (control/closed_loop.py, Eqs. L3-L4)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from flexwing.cases.sfw import sfw
from flexwing.control.closed_loop import (
    ClosedLoopModel,
    closed_loop_matrices,
    lifted_plant,
    plant_rate_roots,
)
from flexwing.control.controller import Controller
from flexwing.control.nonlinear import ControllerInTheLoop, loop_datasets
from flexwing.control.plant import parse_actuators
from flexwing.linear.statespace import DiscreteStateSpace
from flexwing.structure.assembly import reference_state

SENSORS = ["q", "az_cg", "az_0.9", "az_left_0.9"]


def toy_plant(As: np.ndarray, Bs: np.ndarray, Cs: np.ndarray, accel, dt: float):
    """A plant laid out as control_plant's: model + servo states x_s (the last one the servo),
    v_prev per accelerometer, sensors (accelerometers (C_s x - v_prev) / dt), then delta."""
    Ms, ns = len(As), len(Cs)
    ia = np.nonzero(accel)[0]
    M = Ms + len(ia)
    A, C = np.zeros((M, M)), np.zeros((ns + 1, M))
    A[:Ms, :Ms], A[Ms:, :Ms] = As, Cs[ia]
    B = np.zeros((M, Bs.shape[1]))
    B[:Ms] = Bs
    C[:ns, :Ms] = Cs
    C[ia, :Ms] /= dt
    C[ia, Ms + np.arange(len(ia))] = -1.0 / dt
    C[ns, Ms - 1] = 1.0
    info = {"n_model_states": Ms - 1, "actuators": [{}], "sensors": [f"s{i}" for i in range(ns)]}
    return DiscreteStateSpace(A, B, C, np.zeros((ns + 1, Bs.shape[1])), dt, info=info)


def toy(seed: int = 3):
    """A stable 5-state model + servo at dt, two sensors (the second an accelerometer), and a
    second-order controller at 2 dt, both seeded."""
    rng = np.random.default_rng(seed)
    As = 0.9 * np.linalg.qr(rng.standard_normal((6, 6)))[0]
    As[5] = 0.0
    As[5, 5] = 0.7  # the servo: delta' = a delta + (1 - a) c
    Bs = np.zeros((6, 2))
    Bs[:5] = 0.1 * rng.standard_normal((5, 2))
    Bs[5, 0] = 0.3
    Cs = np.hstack([rng.standard_normal((2, 5)), np.zeros((2, 1))])
    k = [rng.standard_normal(s) * 0.2 for s in ((2, 2), (2, 2), (1, 2), (1, 2))]
    ctrl = Controller(0.5 * k[0], *k[1:], 0.02, ["s0", "s1"], ["c"], "toy")
    return As, Bs, Cs, [False, True], ctrl


def test_lifted_loop_of_an_exactly_downsampled_plant_is_the_direct_loop():
    """Eq. (L4): the plant at dt / 2 lifted over two steps is the plant at dt whose model and
    servo are the exact two-step map (A^2, (I + A) B) and whose accelerometers difference over
    dt; its closed loop with the controller at dt is the direct loop to round-off, and
    z_lift^(1/2) squared is z_lift."""
    As, Bs, Cs, accel, ctrl = toy()
    fine = toy_plant(As, Bs, Cs, accel, 0.01)
    coarse = toy_plant(As @ As, (np.eye(6) + As) @ Bs, Cs, accel, 0.02)
    lift = lifted_plant(fine, 2)
    assert lift.dt == pytest.approx(0.02, rel=1e-15)
    for X, Y in ((lift.A, coarse.A), (lift.B, coarse.B), (lift.C, coarse.C)):
        np.testing.assert_allclose(X, Y, rtol=0, atol=1e-14)  # two products: round-off
    A_lift = closed_loop_matrices(lift, ctrl)[0]
    A_direct = closed_loop_matrices(coarse, ctrl)[0]
    np.testing.assert_allclose(A_lift, A_direct, rtol=0, atol=1e-14)
    z = np.sort_complex(np.linalg.eigvals(A_lift))
    np.testing.assert_allclose(np.sort_complex(plant_rate_roots(z, 2) ** 2), z, atol=1e-14)


@pytest.fixture(scope="module")
def tiny():
    from flexwing.linear.assemble import coupled_model

    ac = sfw(0.1, n_elements=10, m_chordwise=2)
    return ac, coupled_model(ac, 6, 2.0, 0.01, 2)


@pytest.fixture(scope="module")
def at_half_rate(tiny):
    """An LQG at 45 m/s of the tiny plant, re-sampled to twice the plant's step (Tustin): a
    controller whose dt is 2 plant steps."""
    from flexwing.control.design import design_model, lqg
    from flexwing.control.plant import control_plant

    ac, m = tiny
    acts = parse_actuators(ac, None)
    p = control_plant(m, ac, 45.0, 1.225, acts, SENSORS)
    A, B, C, D = lqg(design_model(p), 1)
    info = {"actuators": [a.to_dict() for a in acts]}
    c1 = Controller(A, B, C, D, p.dt, SENSORS, ["c_outboard"], "lqg", info)
    return Controller(*c1.resampled(2 * p.dt), 2 * p.dt, SENSORS, ["c_outboard"], "lqg", info)


def test_at_the_plants_step_the_loop_is_eq_l1(tiny, at_half_rate):
    """N = 1 (the controller's dt the plant's step): no lifting, A of the loop is Eq. (L1)'s."""
    from flexwing.control.plant import control_plant

    ac, m = tiny
    acts = parse_actuators(ac, None)
    V = 90.0
    c = Controller(*(getattr(at_half_rate, k) for k in "ABCD"), m.dt(V), SENSORS,
                   ["c_outboard"], "lqg", at_half_rate.info)  # fmt: skip
    loop = ClosedLoopModel(m, ac, c, acts, SENSORS)
    assert loop.ratio(V) == 1
    p = control_plant(m, ac, V, 1.225, acts, SENSORS)
    np.testing.assert_array_equal(loop.state_space(V, 1.225).A, closed_loop_matrices(p, c)[0])


def test_lifted_dynamic_matrix_is_singular_at_the_lifted_roots(tiny, at_half_rate):
    """Eq. (L3): T_cl(z) of the controller at its own rate (N = 2) is singular at the plant-rate
    root z_lift^(1/2) of every lightly damped eigenvalue of the lifted loop (Eq. L4), to the
    round-off of its largest singular value (seen ~1e-15); the loop's A holds those roots."""
    ac, m = tiny
    loop = ClosedLoopModel(m, ac, at_half_rate, parse_actuators(ac, None), SENSORS)
    V = 45.0
    assert loop.ratio(V) == 2
    emulated = ClosedLoopModel(m, ac, at_half_rate, parse_actuators(ac, None), SENSORS,
                               own_rate=False)  # fmt: skip
    assert emulated.ratio(V) == 1  # the Tustin emulation on request (the earlier figures)
    ss = loop.state_space(V, 1.225)
    assert ss.dt == m.dt(V)
    z = np.diag(ss.A)
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = np.log(z) / ss.dt
    pick = np.isfinite(lam) & (np.abs(lam) > 1e-3) & (np.abs(lam.real) < 20.0)
    assert pick.sum() >= 6
    for zi in z[pick]:
        sv = np.linalg.svd(loop.dynamic_matrix(zi, V, 1.225), compute_uv=False)
        assert sv[-1] < 1e-10 * sv[0]


def test_rate_ratio_and_the_schedules_own_rate():
    """dt_c = N dt to 1e-9 relative gives N, else None (the Tustin emulation); a schedule of
    points designed on one lattice (dt_i V_i the same) runs at ds / V between its points."""
    As, Bs, Cs, accel, ctrl = toy()
    assert ctrl.rate_ratio(0.01) == 2 and ctrl.rate_ratio(0.02) == 1
    assert ctrl.rate_ratio(0.02 / 3 * (1 + 1e-7)) is None and ctrl.rate_ratio(0.03) is None
    pts = [Controller(ctrl.A, ctrl.B, ctrl.C, ctrl.D, 0.9 / V, ctrl.input_names,
                      ctrl.output_names, "toy") for V in (45.0, 60.0)]  # fmt: skip
    sched = Controller(ctrl.A, ctrl.B, ctrl.C, ctrl.D, pts[0].dt, ctrl.input_names,
                       ctrl.output_names, "toy", {}, pts, [45.0, 60.0])  # fmt: skip
    assert sched.at(50.0).dt == pts[0].dt  # the blend at its lower point's step
    assert sched.own_rate_at(50.0).dt == pytest.approx(0.9 / 50.0, rel=1e-15)
    assert sched.own_rate_at(45.0) is pts[0]


def _controller(ac, dt_c: float) -> Controller:
    """A seeded first-order controller on SENSORS at ``dt_c``."""
    rng = np.random.default_rng(7)
    acts = parse_actuators(ac, None)
    info = {"actuators": [a.to_dict() for a in acts]}
    B, D = 0.1 * rng.standard_normal((1, 4)), 0.01 * rng.standard_normal((1, 4))
    return Controller(np.array([[0.6]]), B, np.array([[0.5]]), D, dt_c, SENSORS,
                      ["c_outboard"], "toy", info)  # fmt: skip


def _loop(ac, dt_c: float, dt: float) -> ControllerInTheLoop:
    """A loop with ``_controller`` at ``dt_c``, run step ``dt``."""
    return ControllerInTheLoop(ac, _controller(ac, dt_c), dt)


def test_nonlinear_loop_holds_the_command_between_controller_instants():
    """At dt_c = 2 dt the controller advances at t = k dt_c only, from its own (A, B, C, D),
    its command held over the step between; the servo moves every step; at N = 1 every step
    advances the controller (as before); a dt_c no integer multiple of dt is "re-sampled"."""
    ac = sfw(0.1, n_elements=10, m_chordwise=2)
    ys = [np.array([0.1 * k, -0.2, 0.3 * (-1) ** k, 0.05 * k * k]) for k in range(6)]
    for N in (1, 2):
        loop = _loop(ac, N * 0.01, 0.01)
        reads = iter(ys)
        loop.sensors = lambda state, reads=reads: next(reads)
        for k in range(6):
            loop.on_step(k, k * 0.01, None, None)
        A, B, C, D = loop.Ak, loop.Bk, loop.Ck, loop.Dk
        x, cs = np.zeros(1), []
        for k in range(6):
            if k % N == 0:
                y = ys[k // N]
                c = C @ x + D @ y
                x = A @ x + B @ y
            cs.append(c)
        np.testing.assert_array_equal(np.array(loop.history.commands), np.array(cs))
        d = np.array(loop.history.deflections)[:, 0]
        assert np.all(np.diff(d) != 0.0)  # the servo integrated every run step
        assert loop.controller_rate == "own" and loop.dt_c == N * 0.01
    assert _loop(ac, 0.025, 0.01).controller_rate == "re-sampled"
    sets = loop_datasets(_controller(ac, 0.02), loop.history.arrays())
    assert sets["commands"][1]["controller_rate"] == "own"
    assert sets["commands"][1]["controller_dt_s"] == 0.02


def test_nonlinear_accelerometer_differences_over_the_controller_interval():
    """An accelerometer at its own rate reads (v(t_k) - v(t_k - dt_c)) / dt_c: the lifted
    plant's row (Eq. L4), not the difference over the run's step."""
    ac = sfw(0.1, n_elements=10, m_chordwise=2)
    st = ac.structure
    eta = reference_state(st)
    loop = _loop(ac, 0.02, 0.01)
    for k, w in enumerate((0.0, 0.4, 1.0)):  # vertical velocity of A at t = 0, dt, 2 dt
        state = SimpleNamespace(eta=eta, beta=np.array([0, 0, w, 0, 0, 0.0]), C_GA=np.eye(3),
                                eta_dot=np.zeros(st.n_dof))  # fmt: skip
        loop.on_step(k, k * 0.01, state, None)
    az = np.array(loop.history.sensors)[:, 2]  # az_0.9: the node moves with A
    assert az[0] == 0.0 and az[1] == 0.0  # held between t = 0 and t = dt_c
    assert az[2] == pytest.approx(1.0 / 0.02, rel=1e-12)  # over dt_c, not (1 - 0.4) / dt


def trapezoidal_plant(dt: float):
    """A continuous plant (modes at 5 and 20 rad/s, a 20 Hz servo, a rate and an acceleration
    sensor) stepped by the trapezoidal rule at ``dt`` under the held command: O((omega dt)^2)."""
    Ac = np.zeros((5, 5))
    for i, (w, zeta) in enumerate(((5.0, 0.3), (20.0, 0.05))):
        Ac[2 * i, 2 * i + 1] = 1.0
        Ac[2 * i + 1, 2 * i : 2 * i + 2] = -(w**2), -2 * zeta * w
        Ac[2 * i + 1, 4] = w**2 * (1.0 if i == 0 else 0.5)  # the surface's force on the mode
    wa = 2 * np.pi * 20.0
    Ac[4, 4] = -wa
    Bc = np.zeros((5, 2))
    Bc[4, 0], Bc[1, 1], Bc[3, 1] = wa, 1.0, 2.0  # command (servo), gust
    L, R = np.eye(5) - 0.5 * dt * Ac, np.eye(5) + 0.5 * dt * Ac
    As, Bs = np.linalg.solve(L, R), np.linalg.solve(L, dt * Bc)
    Cs = np.array([[0, 1.0, 0, 0.5, 0], [0, 1.0, 0, 1.0, 0]])  # a rate; a velocity (az)
    return toy_plant(As, Bs, Cs, [False, True], dt)


def test_slow_roots_of_the_plant_at_half_the_step_are_those_at_the_step():
    """The same continuous plant at dt / 2 (lifted, N = 2) and at dt, closed with the same
    controller at dt: the closed-loop roots below 30 rad/s agree within the trapezoidal rule's
    error, |d lambda| / |lambda| ~ (|lambda| dt)^2 / 12 < 0.02 at |lambda| dt < 0.5 (seen 0.011)."""
    dt = 0.02
    ctrl = Controller(np.array([[0.5]]), np.array([[0.2, 0.0]]), np.array([[-0.3]]),
                      np.array([[-0.05, -0.002]]), dt, ["s0", "s1"], ["c"], "toy")  # fmt: skip

    def roots(p):
        with np.errstate(divide="ignore", invalid="ignore"):
            lam = np.log(np.linalg.eigvals(closed_loop_matrices(p, ctrl)[0]).astype(complex))
        lam = lam / p.dt
        return lam[np.isfinite(lam) & (np.abs(lam) < 30.0) & (np.abs(lam) > 1e-6)]

    coarse, fine = roots(trapezoidal_plant(dt)), roots(lifted_plant(trapezoidal_plant(dt / 2), 2))
    assert len(coarse) == len(fine) >= 4
    for lam in coarse:
        assert np.min(np.abs(fine - lam)) < 0.02 * abs(lam)


def test_nonlinear_run_with_the_controller_at_twice_the_step():
    """A run at dt with the controller at 2 dt (tiny mesh, 4 steps from the trim, a command
    pulse): the command changes at t = 0 and 2 dt only, the servo moves every step."""
    from flexwing.control.nonlinear import simulate_closed_loop

    ac = sfw(0.1, n_elements=10, m_chordwise=2)
    dt = 0.005
    _, h = simulate_closed_loop(ac, _controller(ac, 2 * dt), 40.0, 4 * dt, pulse_deg=2.0,
                                pulse_s=0.5 * dt, dt=dt)  # fmt: skip
    assert h["controller_rate"].item() == "own" and h["controller_dt_s"].item() == 2 * dt
    c, d = h["commands"][:, 0], h["deflections"][:, 0]
    assert c[1] == c[0] and c[3] == c[2] and c[2] != c[0]  # held; the pulse ended at 0.5 dt
    assert np.all(np.diff(d) != 0.0)


def test_lifted_loop_is_the_multirate_recursion(tiny, at_half_rate):
    """Eq. (L4) against the loop stepped as the nonlinear run does: the plant every step under
    the command held over two, the controller every second step from the sensors at that
    instant (an accelerometer the difference of its velocity row over dt_c): the states at the
    controller instants agree to round-off (20 periods from a seeded initial state)."""
    from flexwing.control.plant import control_plant

    ac, m = tiny
    acts = parse_actuators(ac, None)
    c, V = at_half_rate, 45.0
    p = control_plant(m, ac, V, 1.225, acts, SENSORS)
    Acl = closed_loop_matrices(lifted_plant(p, 2), c)[0]
    Ms = int(p.info["n_model_states"]) + len(acts)
    ns, n = len(SENSORS), p.n_states
    accel = np.any(p.C[:ns, Ms:] != 0.0, axis=1)
    Cv = p.C[:ns, :Ms] * np.where(accel, p.dt, 1.0)[:, None]  # the velocity (or sensor) rows
    x0 = np.random.default_rng(5).standard_normal(n + c.order) * 1e-3
    x, xk, v_prev = x0[:n].copy(), x0[n:].copy(), x0[Ms:n].copy()
    xl = x0.copy()
    for _ in range(20):
        y = Cv @ x[:Ms]
        y[accel] = (y[accel] - v_prev) / c.dt
        v_prev = (Cv @ x[:Ms])[accel]
        u = c.C @ xk + c.D @ y
        xk = c.A @ xk + c.B @ y
        for _ in range(2):
            x = p.A @ x + p.B[:, :1] @ u
        x[Ms:] = v_prev  # the lifted loop's v_prev: the velocity at the last controller instant
        xl = Acl @ xl
        scale = np.abs(xl).max()
        np.testing.assert_allclose(np.concatenate([x, xk]), xl, rtol=0, atol=1e-9 * scale)
