"""Active control on the free-flight linear model (control/, issue 15): plant signals, design
model, controller files, LQG and output-feedback designs, the closed loop through the shared
crossing stage, and the CLI (tiny SFW mesh: 10 elements per wing, 2 chordwise panels, 6 modes,
2-chord wake; the open-loop BFF of this mesh is near 40 m/s)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import scipy.io
from click.testing import CliRunner

from flexwing.analysis.free_flight import free_flight_stability
from flexwing.cases.sfw import sfw
from flexwing.cli import main
from flexwing.control.closed_loop import (
    NEUTRAL_TOL,
    closed_loop_matrices,
    closed_loop_stability,
)
from flexwing.control.controller import Controller, load_controller
from flexwing.control.design import design_controller, design_model, lqg
from flexwing.control.nonlinear import simulate_closed_loop
from flexwing.control.plant import control_plant, parse_actuators, parse_sensors
from flexwing.errors import CaseError
from flexwing.linear.assemble import coupled_model

TINY = {"n_elements": 10, "m_chordwise": 2}
TINY_FLAGS = [
    "--set",
    "n_elements=10",
    "--set",
    "m_chordwise=2",
    "--n-modes",
    "6",
    "--wake-chords",
    "2",
]
SENSORS = ["q", "az_cg", "az_0.9", "az_left_0.9"]


@pytest.fixture(scope="module")
def tiny():
    ac = sfw(0.1, **TINY)
    return ac, coupled_model(ac, 6, 2.0, 0.01, 2)


def zero_controller(acts, dt: float) -> Controller:
    """c = 0: the closed loop is the open loop (with the servo states)."""
    z = np.zeros((len(acts), len(SENSORS)))
    info = {"actuators": [a.to_dict() for a in acts]}
    return Controller(
        np.zeros((0, 0)),
        np.zeros((0, 4)),
        np.zeros((1, 0)),
        z,
        dt,
        SENSORS,
        ["c_outboard"],
        "output-feedback",
        info,
    )


def test_bad_signals_are_refused_naming_the_field(tiny):
    ac, _ = tiny
    with pytest.raises(CaseError, match="--sensors"):
        parse_sensors("q,az_1.5")
    with pytest.raises(CaseError, match="--sensors"):
        parse_sensors("pitch")
    with pytest.raises(CaseError, match="--actuators"):
        parse_actuators(ac, "right_outboard2+nose_flap")


def test_servo_and_accelerometer_rows(tiny):
    """Eq. P1: a held unit command gives delta_k = 1 - a^k exactly (the servo state does not
    depend on the aircraft); an accelerometer reads (v_k - v_{k-1}) / dt of its rate row."""
    ac, m = tiny
    acts = parse_actuators(ac, "outboard")
    p = control_plant(m, ac, 40.0, 1.225, acts, SENSORS)
    assert p.input_names == ["c_outboard", "w_gust"]
    assert p.output_names == SENSORS + ["delta_outboard"]
    i = p.state_names.index("delta_outboard")
    a = np.exp(-2 * np.pi * acts[0].bandwidth_hz * p.dt)
    x = np.zeros(p.n_states)
    for k in range(1, 6):
        x = p.A @ x + p.B[:, 0]
        assert x[i] == pytest.approx(1 - a**k, rel=1e-12)  # exact recursion, round-off only
    j = p.state_names.index("az_cg_vprev")
    row = p.A[j]  # v_{k-1}' = C_v x: the accelerometer's output is its difference over dt
    x2 = p.A @ x + p.B[:, 0]
    assert x2[j] == pytest.approx(row @ x, rel=1e-12)  # the rate row one step back
    assert p.C[1] @ x2 == pytest.approx((row @ x2 - x2[j]) / p.dt, rel=1e-9)


def test_design_model_keeps_the_unstable_roots(tiny):
    """Above the BFF the unstable pair is kept exactly (Schur split), the rest balanced with
    its bound stated."""
    ac, m = tiny
    p = control_plant(m, ac, 50.0, 1.225, parse_actuators(ac, None), SENSORS)
    dm = design_model(p)
    z_full, z_red = np.linalg.eigvals(p.A), np.linalg.eigvals(dm.ss.A)
    unstable = np.sort_complex(z_full[np.abs(z_full) > 1 + 1e-9])
    assert len(unstable) == 2
    kept = np.sort_complex(z_red[np.abs(z_red) > 1 + 1e-9])
    np.testing.assert_allclose(kept, unstable, rtol=1e-8)  # a similarity: round-off only
    assert dm.ss.n_states < p.n_states // 5 and dm.error_bound > 0


def test_controller_files_round_trip(tmp_path, tiny):
    """.npz (no pickle) and .mat hold the same matrices and names; Tustin re-sampling to
    another step and back returns the controller (the bilinear maps compose exactly)."""
    ac, m = tiny
    acts = parse_actuators(ac, None)
    p = control_plant(m, ac, 50.0, 1.225, acts, SENSORS)
    A, B, C, D = lqg(design_model(p), 1)
    ctrl = Controller(
        A, B, C, D, p.dt, SENSORS, ["c_outboard"], "lqg", {"actuators": [a.to_dict() for a in acts]}
    )
    files = ctrl.save(tmp_path / "k")
    back = load_controller(files[0])
    np.testing.assert_array_equal(back.A, ctrl.A)
    assert back.input_names == SENSORS and back.info == ctrl.info
    mat = scipy.io.loadmat(files[1])
    np.testing.assert_array_equal(mat["B"], ctrl.B)
    twice = Controller(*ctrl.resampled(2 * p.dt), 2 * p.dt, SENSORS, ["c_outboard"], "lqg")
    np.testing.assert_allclose(twice.resampled(p.dt)[0], ctrl.A, atol=1e-9)


def test_lqg_stabilises_its_design_plant(tiny):
    """At 50 m/s (open loop unstable: BFF) the LQG loop on the full plant is stable (the
    neutral rigid roots, which the loop neither sees nor moves, stay at z = 1)."""
    ac, m = tiny
    acts = parse_actuators(ac, None)
    ctrl, dms = design_controller(m, ac, "lqg", [50.0], acts, SENSORS)
    assert ctrl.order == dms[0].ss.n_states
    p = control_plant(m, ac, 50.0, 1.225, acts, SENSORS)
    assert np.max(np.abs(np.linalg.eigvals(p.A))) > 1.0
    with np.errstate(divide="ignore", invalid="ignore"):  # z = 0: the wake's shift states
        lam = np.log(np.linalg.eigvals(closed_loop_matrices(p, ctrl)[0]).astype(complex)) / p.dt
    lam = lam[np.isfinite(lam) & (np.abs(lam) > NEUTRAL_TOL)]  # the neutral rigid roots z = 1
    assert lam.real.max() < 0


def test_zero_controller_finds_the_open_loop_bff(tiny):
    """With c = 0 the closed-loop tracker (shared crossing stage) finds the open-loop BFF of
    free_flight_stability: both bisect to 0.1 m/s on the same roots."""
    ac, m = tiny
    acts = parse_actuators(ac, None)
    speeds = np.array([36.0, 44.0])
    ol = free_flight_stability(ac, speeds, n_modes=6, model=m)
    cl = closed_loop_stability(m, ac, zero_controller(acts, m.dt(40.0)), speeds, n_freq=20)
    assert ol.flutter_speed_ms is not None
    assert cl.onset_ms == pytest.approx(ol.flutter_speed_ms, abs=0.2)  # 2 x the bisection tol
    assert "1sfb" in cl.instabilities[0].mechanism


def test_output_feedback_is_a_static_gain_over_the_design_speeds(tiny):
    """Order 0, one gain from every sensor to the command, found at two design speeds (a few
    Nelder-Mead steps: the plumbing, not the optimum)."""
    ac, m = tiny
    acts = parse_actuators(ac, None)
    ctrl, dms = design_controller(
        m, ac, "output-feedback", [36.0, 44.0], acts, SENSORS, max_iter=10
    )
    assert ctrl.order == 0 and ctrl.D.shape == (1, 4) and len(dms) == 2
    assert ctrl.info["design_speeds_ms"] == [36.0, 44.0]


def test_control_cli_json_keys_and_flutter_controller(tmp_path):
    runner = CliRunner()
    out = tmp_path / "run"
    r = runner.invoke(
        main,
        [
            "control",
            "sfw",
            *TINY_FLAGS,
            "--speeds",
            "36:44:8",
            "--design",
            "lqg",
            "--design-speeds",
            "44",
            "--out",
            str(out),
            "--json",
        ],
    )
    assert r.exit_code == 0, r.output
    d = json.loads(r.output)
    for key in ("open_loop_bff_ms", "closed_loop_onset_ms", "margins", "controller_order"):
        assert key in d
    assert set(d["margins"][0]) >= {"speed_ms", "gain_db", "phase_deg"}
    assert (out / "controller.npz").is_file() and (out / "vg.png").is_file()
    r2 = runner.invoke(
        main,
        [
            "flutter",
            "sfw",
            "--free",
            *TINY_FLAGS,
            "--speeds",
            "36:44:8",
            "--controller",
            str(out / "controller.npz"),
        ],
    )
    assert r2.exit_code == 0, r2.output
    assert "open loop" in r2.output and "closed-loop first instability" in r2.output
    bad = runner.invoke(main, ["control", "sfw", "--sensors", "pitch"])
    assert bad.exit_code == 2 and "--sensors" in bad.output


def test_controller_flag_needs_free_flight_and_a_controller_file(tmp_path):
    """Refused before any work, one line naming the flag (exit status 2)."""
    runner = CliRunner()
    r = runner.invoke(main, ["flutter", "sfw", *TINY_FLAGS, "--controller", "x.npz"])
    assert r.exit_code == 2 and "--controller" in r.output
    with pytest.raises(CaseError, match="--controller"):
        load_controller(tmp_path / "missing.npz")


def test_controller_in_the_nonlinear_loop_reads_zero_at_trim_and_keeps_limits(tiny):
    """From the trim every sensor reads 0 and a zero-input controller commands 0; a 30-deg
    command pulse is held within the servo's position and rate limits (3 steps, tiny mesh)."""
    ac, m = tiny
    acts = parse_actuators(ac, None)
    S = ["q", "az_0.9", "az_left_0.9"]
    info = {"actuators": [a.to_dict() for a in acts]}
    zero = Controller(
        np.zeros((0, 0)),
        np.zeros((0, 3)),
        np.zeros((1, 0)),
        np.zeros((1, 3)),
        m.dt(40.0),
        S,
        ["c_outboard"],
        "zero",
        info,
    )
    dt = 0.01
    _, h = simulate_closed_loop(ac, zero, 40.0, 3 * dt, pulse_deg=30.0, pulse_s=1.0, dt=dt)
    assert h["sensors"][0] == pytest.approx(np.zeros(3), abs=1e-6)  # the trim: at rest in A
    rate = np.diff(np.concatenate([[0.0], h["deflections"][:, 0]])) / dt
    assert np.all(np.abs(rate) <= np.radians(100.0) * (1 + 1e-12))
    assert np.all(np.abs(h["deflections"]) <= np.radians(10.0))
    with pytest.raises(CaseError, match="controller sensor"):
        simulate_closed_loop(
            ac,
            Controller(
                np.zeros((0, 0)),
                np.zeros((0, 1)),
                np.zeros((1, 0)),
                np.zeros((1, 1)),
                dt,
                ["tip_ux"],  # not a sensor of the loop (tip_uz is read since issue 15)
                ["c_outboard"],
                "zero",
                info,
            ),
            40.0,
            dt,
            dt=dt,
        )


def test_servo_history_is_the_servo_trajectory_with_its_rate(tiny):
    """The deflection the run reads is a function of time: the servo's exponential within the
    step (Eq. P1) and its end rate omega_a a (c - delta_k) (Eq. P2), not the latest value at
    every time (which gave the run's hinge-rate check a zero rate, unlike the linear plant)."""
    from flexwing.control.nonlinear import ControllerInTheLoop

    ac, m = tiny
    acts = parse_actuators(ac, None)
    info = {"actuators": [a.to_dict() for a in acts]}
    ctrl = Controller(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.zeros((1, 1)),
                      0.01, ["q"], ["c_outboard"], "zero", info)  # fmt: skip
    dt, c = 0.01, np.radians(0.5)
    loop = ControllerInTheLoop(ac, ctrl, dt, lambda t: np.array([c]))
    loop.sensors = lambda state: np.zeros(1)
    delta = loop.control_history(("right_outboard1",), 0.0)["right_outboard1"]
    loop.on_step(0, 0.0, None, None)
    w = 2 * np.pi * acts[0].bandwidth_hz
    a = np.exp(-w * dt)
    assert delta(dt) == pytest.approx((1 - a) * c, rel=1e-12)  # Eq. P1 at the step's end
    assert delta(0.5 * dt) == pytest.approx(c * (1 - np.exp(-0.5 * w * dt)), rel=1e-12)
    h = 1e-3 * dt  # the run's centred difference; O(h^2) error on the exponential
    rate = (delta(dt + h) - delta(dt - h)) / (2 * h)
    assert rate == pytest.approx(w * a * c, rel=1e-5)  # Eq. P2


def test_rate_weight_removes_the_controller_gain_at_nyquist(tiny):
    """Penalising the command change (Eq. D1) cuts the LQG's gain at z = -1 (the chatter
    that saturated the servo's rate in the nonlinear run) by orders of magnitude."""
    from flexwing.control.loops import frequency_responses

    ac, m = tiny
    acts = parse_actuators(ac, None)
    S = ["q", "az_0.9", "az_left_0.9"]
    gains = []
    for w in ({}, {"rate_weight": 1e5}):
        ctrl, _ = design_controller(m, ac, "lqg", [45.0], acts, S, **w)
        K = frequency_responses(ctrl.A, ctrl.B, ctrl.C, np.array([-1.0 + 0j]))[:, :, 0]
        gains.append(np.abs(K).max())
    assert gains[1] < 1e-2 * gains[0]


@pytest.fixture(scope="module")
def lqg75(tiny):
    """The LQG designed at 75 m/s on the tiny mesh: its closed loop chatters (z < -1) at 25 m/s
    and restabilises near 60 m/s, has the BFF from ~40 to ~65 m/s (dense eigenvalues)."""
    ac, m = tiny
    acts = parse_actuators(ac, None)
    return design_controller(m, ac, "lqg", [75.0], acts, SENSORS)[0]


def test_closed_loop_dynamic_matrix_is_singular_at_the_closed_loop_roots(tiny, lqg75):
    """Eq. (L2): T_cl(z) of ClosedLoopModel is singular at every eigenvalue of A_cl (Eq. L1)
    with a structural part (the lightly damped ones, the chattering z < 0 root among them),
    to round-off of its largest singular value; T(z) of the open loop is not."""
    from flexwing.control.closed_loop import ClosedLoopModel

    ac, m = tiny
    acts = parse_actuators(ac, None)
    loop = ClosedLoopModel(m, ac, lqg75, acts, SENSORS)
    V = 45.0
    ss = loop.state_space(V, 1.225)
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.linalg.eigvals(ss.A).astype(complex)
        lam = np.log(z) / ss.dt
    pick = np.isfinite(lam) & (np.abs(lam) > NEUTRAL_TOL) & (np.abs(lam.real) < 30.0)
    assert pick.sum() >= 8 and (z[pick].real < 0).any()
    for zi in z[pick]:
        sv = np.linalg.svd(loop.dynamic_matrix(zi, V, 1.225), compute_uv=False)
        assert sv[-1] < 1e-10 * sv[0]  # exact elimination: round-off only (seen ~1e-15)
    worst = max(np.linalg.svd(m.dynamic_matrix(zi, V, 1.225), compute_uv=False)[-1] /
                np.linalg.norm(m.dynamic_matrix(zi, V, 1.225), 2) for zi in z[pick])  # fmt: skip
    assert worst > 1e-6  # the controller moved the roots: not those of the open loop


def test_closed_loop_model_refuses_a_lifting_reference(lqg75):
    """Eq. (L2)'s flap forces h(z) have no reference-loading terms: a model about a lifting
    reference is refused on one line before any root is sought."""
    from flexwing.control.closed_loop import ClosedLoopModel

    ac = sfw(0.1, **TINY)
    V_dir = (np.cos(np.radians(3.0)), 0.0, np.sin(np.radians(3.0)))  # 3 deg: lifting
    loaded = coupled_model(ac, 6, 2.0, 0.01, 2, V_dir_A=V_dir, reference_loading=True)
    with pytest.raises(CaseError, match="closed-loop model"):
        ClosedLoopModel(loaded, ac, lqg75, parse_actuators(ac, None), SENSORS)


def test_closed_loop_runs_through_the_shared_tracker(tiny, lqg75):
    """The closed loop is followed by free_flight_stability's tracker: the crossings are
    FreeInstability records (mechanism names of the open loop), the chattering root's
    restabilisation and the BFF onset bisected to 0.1 m/s where the dense eigenvalues of
    Eq. (L1) change sign."""
    from flexwing.analysis.free_flight import FreeInstability

    ac, m = tiny
    acts = parse_actuators(ac, None)
    cl = closed_loop_stability(m, ac, lqg75, [35.0, 40.0, 55.0, 60.0], margins=False)
    assert all(isinstance(i, FreeInstability) for i in cl.instabilities)

    def growth(V: float, f_lo: float, f_hi: float) -> float:
        p = control_plant(m, ac, V, 1.225, acts, SENSORS)
        with np.errstate(divide="ignore", invalid="ignore"):  # z = 0: the wake's shift states
            z = np.linalg.eigvals(closed_loop_matrices(p, lqg75)[0]).astype(complex)
            lam = np.log(z) / p.dt
        f = np.abs(lam.imag) / (2 * np.pi)
        return float(lam.real[np.isfinite(lam) & (f > f_lo) & (f < f_hi)].max())

    chatter = [i for i in cl.instabilities if i.restabilises_ms and i.frequency_hz > 20.0]
    assert len(chatter) == 1 and 55.0 < chatter[0].restabilises_ms < 60.0
    V_off = chatter[0].restabilises_ms
    band = (0.45 * V_off / m.ds, 0.55 * V_off / m.ds)  # Hz about Nyquist: the root's z < 0
    assert growth(V_off - 0.1, *band) > 0 > growth(V_off + 0.1, *band)  # 0.1: bisection tol
    bff = [i for i in cl.instabilities if i.speed_ms and 2.0 < i.frequency_hz < 6.0]
    assert len(bff) == 1 and "1sfb" in bff[0].mechanism
    V_on = bff[0].speed_ms
    assert growth(V_on - 0.1, 2.0, 6.0) < 0 < growth(V_on + 0.1, 2.0, 6.0)


def test_simulate_controller_writes_the_loop_histories(tmp_path, tiny):
    """``simulate --controller``: the loop runs in the free flight from trim; sensors, commands
    and deflections go to history.h5 under /control with their units, and control.png (tiny
    mesh, 2 steps); a clamped run or a missing file is refused naming the flag."""
    import h5py

    ac, m = tiny
    acts = parse_actuators(ac, None)
    info = {"actuators": [a.to_dict() for a in acts], "sensor_units": ["rad/s"]}
    k = Controller(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.full((1, 1), -0.1),
                   0.01, ["q"], ["c_outboard"], "output-feedback", info)  # fmt: skip
    k.save(tmp_path / "k")
    runner = CliRunner()
    args = ["simulate", "sfw", *TINY_FLAGS[:4], "--speed", "45", "--time", "0.02", "--dt", "0.01"]
    out = tmp_path / "run"
    r = runner.invoke(
        main, [*args, "--controller", str(tmp_path / "k.npz"), "--out", str(out), "--no-progress"]
    )
    assert r.exit_code == 0, r.output
    with h5py.File(out / "history.h5") as f:
        g = f["control"]
        assert g["sensors"].shape == (3, 1) and g["commands"].shape == (3, 1)
        assert json.loads(g["sensors"].attrs["units"]) == ["rad/s"]
        assert g["deflections"].attrs["units"] == "rad"
        assert np.allclose(g["time_s"][:], f["time_s"][:])  # one row per step of the run
    assert (out / "control.png").is_file()
    missing = runner.invoke(main, [*args, "--controller", str(tmp_path / "none.npz")])
    assert missing.exit_code == 2 and "--controller" in missing.output
    clamped = ["simulate", "ricketts-doggett", "--speed", "20", "--time", "0.01"]
    clamped = runner.invoke(main, [*clamped, "--controller", str(tmp_path / "k.npz")])
    assert clamped.exit_code == 2 and "--controller" in clamped.output


def test_simulate_says_when_the_controller_is_re_sampled(tmp_path, tiny):
    """A run step that does not divide the controller's (0.01 s against 0.004 s) runs it
    re-sampled by Tustin, and the command line says so; a dividing one (0.005 s) does not."""
    ac, _ = tiny
    info = {"actuators": [a.to_dict() for a in parse_actuators(ac, None)],
            "sensor_units": ["rad/s"]}  # fmt: skip
    k = Controller(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.full((1, 1), -0.1),
                   0.01, ["q"], ["c_outboard"], "output-feedback", info)  # fmt: skip
    k.save(tmp_path / "k")
    base = ["simulate", "sfw", *TINY_FLAGS[:4], "--speed", "45", "--controller",
            str(tmp_path / "k.npz"), "--no-progress"]  # fmt: skip
    odd = CliRunner().invoke(main, [*base, "--dt", "0.004", "--time", "0.008"])
    assert odd.exit_code == 0, odd.output
    assert "re-sampled" in odd.output
    even = CliRunner().invoke(main, [*base, "--dt", "0.005", "--time", "0.01"])
    assert even.exit_code == 0 and "re-sampled" not in even.output, even.output


def test_control_rate_weight_is_checked_before_any_work():
    r = CliRunner().invoke(main, ["control", "sfw", "--design", "lqg", "--rate-weight", "-1"])
    assert r.exit_code == 2 and "--rate-weight" in r.output


def test_an_eigenvalue_newton_runs_off_from_is_kept():
    """The rigid-body search keeps an eigenvalue of A where Newton on T ran to another root
    (a closed loop's ill-conditioned root near a controller pole: the scheduled LTR's 9 Hz
    root at 40 m/s on the 10 x 4 SFW went to the 1sfb branch and was dropped), and Newton's
    polish where it stayed."""
    from flexwing.analysis.free_flight import _refined
    from flexwing.analysis.stability import BranchPoint

    q = np.ones(3, complex)
    lam = np.array([-9.6 + 56.7j, -2.0 + 0.0j])
    ran_off = BranchPoint(-6.2 + 23.3j, q, 25, True)
    polished = BranchPoint(-2.0 + 1e-12j, q, 2, True)
    out = _refined([ran_off, polished], lam, [q, q])
    assert out[0].lam == lam[0] and out[0].converged and out[1] is polished


def test_closed_loop_dynamic_matrix_at_a_controller_pole_is_nan_not_an_error(tiny):
    """At z on a pole of the controller (an unobservable controller state: a root of Eq. L1
    with no structural part) T_cl(z) is NaN, which the tracker skips, not a singular solve."""
    from flexwing.control.closed_loop import ClosedLoopModel

    ac, m = tiny
    acts = parse_actuators(ac, None)
    info = {"actuators": [a.to_dict() for a in acts]}
    dt = m.dt(40.0)
    ctrl = Controller(np.array([[0.5]]), np.zeros((1, 4)), np.zeros((1, 1)), np.zeros((1, 4)),
                      dt, SENSORS, ["c_outboard"], "lqg", info)  # fmt: skip
    loop = ClosedLoopModel(m, ac, ctrl, acts, SENSORS)
    assert np.isnan(loop.dynamic_matrix(0.5 + 0j, 40.0, 1.225)).all()
    assert np.isfinite(loop.dynamic_matrix(0.5 + 0.1j, 40.0, 1.225)).all()


def test_the_margins_come_from_the_tracker_s_plant_once_a_speed(tiny, lqg75, monkeypatch):
    """closed_loop_stability builds the control plant once per grid speed (the tracker's
    state_space gives the margins too), and the margins are those of a plant built alone."""
    import flexwing.control.closed_loop as cl_mod

    ac, m = tiny
    acts = parse_actuators(ac, None)
    built = []
    real = cl_mod.control_plant

    def counting(model, aircraft, V, *a, **k):
        built.append(float(V))
        return real(model, aircraft, V, *a, **k)

    monkeypatch.setattr(cl_mod, "control_plant", counting)
    speeds = [30.0, 45.0]
    cl = closed_loop_stability(m, ac, lqg75, speeds)
    for V in speeds:
        assert built.count(V) == 1  # was 2: the tracker's plant and the margins' plant
        alone = cl_mod.loop_margins_at(real(m, ac, V, 1.225, acts, SENSORS), lqg75, acts)
        got = cl.margins[speeds.index(V)][0]
        assert got.disk_gain_margin_db == pytest.approx(alone[0].disk_gain_margin_db, rel=1e-12)
        rate = alone[0].peak_rate_deg_s_per_ms
        assert got.peak_rate_deg_s_per_ms == pytest.approx(rate, rel=1e-12)
