"""Long free-flight runs in the body frame (coupling.body_frame_dynamic): histories streamed to
HDF5, atomic checkpoints and an exact resume, a failed step that saves the last good state, a
named gust frozen in the air, and the ``flexwing simulate`` free-flight branch."""

import json

import numpy as np
import pytest
from click.testing import CliRunner

from flexwing.cli import main
from flexwing.coupling.body_frame_dynamic import gust_wind_G, simulate_free_flight_aeroelastic
from flexwing.coupling.dynamic import AeroelasticHistory, GustSpec
from flexwing.errors import CaseError, ConvergenceError
from flexwing.io.history import read_checkpoint, read_history

SPEED, RHO, DT = 30.0, 1.225, 0.01
SMALL = ["--set", "n_elements=10", "--set", "m_chordwise=3"]


def run(aircraft, trimmed, n_steps, **kw):
    pulse = {e: (lambda t: np.radians(trimmed.elevon_deg + (1.0 if t < 0.02 else 0.0)))
             for e in trimmed.elevons}  # fmt: skip
    return simulate_free_flight_aeroelastic(
        aircraft, n_steps * DT, dt=DT, trim_result=trimmed, control_history=pulse, **kw
    )


def test_resume_reproduces_an_uninterrupted_run_exactly(aircraft, trimmed, tmp_path):
    """8 steps in one go against 4 steps, then resume to 8: identical histories, final states
    and history files; other physics on resume is refused."""
    a = run(aircraft, trimmed, 8, out_h5=tmp_path / "a.h5", checkpoint_every=3)
    run(aircraft, trimmed, 4, out_h5=tmp_path / "b.h5", checkpoint_every=2)
    assert read_checkpoint(tmp_path / "b.h5.checkpoint.h5", {})["step"] == 4
    # resume needs no trim: its values come from the checkpoint
    b = run(aircraft, trimmed, 8, out_h5=tmp_path / "b.h5", resume=True)
    for f in ("time_s", "beta", "chi", "euler_deg", "cg_pos_G", "tip_displacement_A", "CL",
              "root_loads_B", "subiterations"):  # fmt: skip
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)
    np.testing.assert_array_equal(a.final.eta.pos_A, b.final.eta.pos_A)
    np.testing.assert_array_equal(a.final_uvlm.gamma, b.final_uvlm.gamma)
    fa, fb = read_history(tmp_path / "a.h5"), read_history(tmp_path / "b.h5")
    assert len(fa["time_s"]) == 9 and fa["parameters"]["formulation"] == "body-frame"
    for key in ("time_s", "beta", "euler_deg", "monitors/tip", "CL"):
        np.testing.assert_array_equal(fa[key], fb[key], err_msg=key)
    with pytest.raises(CaseError, match="dt_s"):
        simulate_free_flight_aeroelastic(
            aircraft, 0.1, dt=DT / 2, out_h5=tmp_path / "b.h5", resume=True
        )


def test_free_flight_result_is_the_coupled_history_plus_the_flight_rows(aircraft, trimmed):
    """One history result for every coupled run (issue 17): the free-flight one is an
    AeroelasticHistory with its rigid-body and trim rows added; its own names (beta, chi,
    tip_displacement_A) are the coupled run's arrays and its JSON the coupled keys plus the
    flight ones (was: a parallel dataclass with the same rows under other names)."""
    r = run(aircraft, trimmed, 2)
    assert isinstance(r, AeroelasticHistory)
    assert r.beta is r.rigid_velocity and r.chi is r.quaternion
    assert r.tip_displacement_A is r.tip_displacement and r.final_state is r.final.eta
    assert r.final_velocity.shape == (aircraft.structure.n_dof,) and r.wall_time_s > 0
    coupled = {"time_s", "tip_displacement_m", "root_loads_B", "CL", "subiterations", "speed_ms",
               "dt_s", "coupling", "message", *r.monitors}  # fmt: skip
    flight = {"beta", "quaternion", "euler_deg", "cg_pos_G_m", "altitude_m", "airspeed_ms",
              "force_G_N", "formulation", "inertial_frame", "trim"}  # fmt: skip
    assert set(r.to_dict()) == coupled | flight


def test_failed_step_raises_with_history_and_checkpoint(aircraft, trimmed, tmp_path):
    out = tmp_path / "f.h5"
    with pytest.raises(ConvergenceError) as err:
        run(aircraft, trimmed, 3, out_h5=out, max_subiterations=1, tol_coupling=1e-14)
    e = err.value
    assert e.diagnostics["step"] == 1 and len(e.residual_history) == 1
    ck = read_checkpoint(e.diagnostics["checkpoint"], {})
    assert ck["failed_step"] == 1 and ck["step"] == 0
    assert ck["residual_history"] == e.residual_history
    assert len(read_history(out)["time_s"]) == 1  # the initial state, flushed


def test_gust_frozen_in_the_air_meets_the_leading_edge_at_t0():
    """gust_wind_G: zero ahead of the front, the 1-cos profile behind it; the front moves with
    the air (trim frame, air at +V x_G) or stands in the earth (earth frame)."""
    spec = GustSpec("1-cos", amplitude=2.0, length=6.0)
    pts = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    # the nose at t = 0.1 s: fixed in G (trim frame) or flown 3 m along -x_G (earth frame)
    for v_frame, nose in (([-SPEED, 0.0, 0.0], [0.0, 0.0, 0.0]), ([0.0] * 3, [-3.0, 0.0, 0.0])):
        wind = gust_wind_G(spec, pts, np.array(v_frame))
        assert np.allclose(wind(pts, 0.0), 0.0)
        w = wind(np.array([nose]), 0.1)  # 3 m into the 6-m gust: its peak
        np.testing.assert_allclose(w[0], [0.0, 0.0, 2.0], atol=1e-12)


def test_upward_gust_lifts_the_trimmed_aircraft(aircraft, trimmed):
    """A 1-cos gust of 1 m/s over 6 m at 30 m/s: the lift rises above the weight within the
    gust's 0.2 s and the aircraft climbs, relative to the same run without gust."""
    gust = GustSpec("1-cos", amplitude=1.0, length=6.0)
    g = simulate_free_flight_aeroelastic(aircraft, 0.12, dt=DT, trim_result=trimmed, gust=gust)
    c = simulate_free_flight_aeroelastic(aircraft, 0.12, dt=DT, trim_result=trimmed)
    dL = g.force_G[:, 2] - c.force_G[:, 2]
    print(f"peak lift increment {dL.max():.1f} N at t = {g.time_s[np.argmax(dL)]:.2f} s")
    assert abs(dL[0]) < 1e-9 * abs(c.force_G[0, 2])
    assert dL.max() > 50.0  # quasi-steady estimate ~ 0.5 rho V S CLa w: a few hundred N
    assert g.altitude_m[-1] > c.altitude_m[-1]


def test_cli_free_flight_json_out_and_resume(tmp_path):
    """flexwing simulate sfw --speed V --time T --control elevons=... --json --out DIR
    [--resume]: trims, flies in the body frame, writes HDF5, PNG and a VTK series."""
    args = ["simulate", "sfw", *SMALL, "--speed", "30", "--dt", str(DT), "--out", str(tmp_path),
            "--control", "elevons=0:1,0.02:1,0.021:0", "--json"]  # fmt: skip
    r = CliRunner().invoke(main, [*args, "--time", str(3 * DT)])
    assert r.exit_code == 0, r.output
    d = json.loads(r.output)
    assert len(d["time_s"]) == 4 and np.shape(d["tip_displacement"]) == (4, 3)
    assert d["formulation"] == "body-frame" and d["trim"]["elevon_deg"] != 0
    assert np.shape(d["euler_deg"]) == (4, 3) and np.shape(d["beta"]) == (4, 6)
    r = CliRunner().invoke(main, [*args, "--time", str(5 * DT), "--resume"])
    assert r.exit_code == 0, r.output
    d2 = json.loads(r.output)
    assert len(d2["time_s"]) == 6 and d2["euler_deg"][:4] == d["euler_deg"]
    for name in ("history.h5", "flight_states.png", "displacements.png", "vtk/simulation.pvd"):
        assert (tmp_path / name).exists(), name
    # the VTK series is in the earth frame: after 5 steps the aircraft has flown V t = 1.5 m
    from meshio import read as read_vtu

    x0 = read_vtu(tmp_path / "vtk/structure_000000.vtu").points[:, 0].mean()
    x5 = read_vtu(tmp_path / "vtk/structure_000005.vtu").points[:, 0].mean()
    assert x5 - x0 == pytest.approx(-SPEED * 5 * DT, rel=1e-3)
    other = [a if a != "elevons=0:1,0.02:1,0.021:0" else "elevons=0:-3" for a in args]
    r = CliRunner().invoke(main, [*other, "--time", str(6 * DT), "--resume"])
    assert r.exit_code == 2 and "cli_controls" in r.output, r.output


@pytest.mark.parametrize(
    "extra, needle",
    [
        (["--control", "nosuch=0:1"], "nosuch"),
        (["--control", "elevons=0-1"], "NAME=T:DEG"),
        (["--control", "elevons=0:nan"], "finite"),
        (["--gust", "1-cos:amplitude=1"], "length"),
        (["--alpha", "3"], "--alpha"),
    ],
)
def test_cli_free_flight_bad_input_fails_before_work(extra, needle):
    r = CliRunner().invoke(main, ["simulate", "sfw", *SMALL, "--speed", "30", "--time", "1",
                                  *extra])  # fmt: skip
    assert r.exit_code == 2 and needle in r.output, r.output


def test_cli_body_frame_refused_for_a_clamped_case():
    r = CliRunner().invoke(
        main, ["simulate", "ricketts-doggett", "--speed", "30", "--time", "1", "--frame", "body"]
    )
    assert r.exit_code == 2 and "--frame" in r.output


@pytest.mark.parametrize("t0, tau", [(0.02, 1e-3), (0.019, 1e-3), (0.015, 1e-3), (0.0133, 0.0),
                                     (0.02, 0.0), (0.02, 0.03)])  # fmt: skip
def test_hinge_rate_moves_the_lattice_by_the_jump_once(monkeypatch, t0, tau):
    """_Coupled._hinge_velocity on a unit jump or ramp of the deflection (dt = 0.01 s): summed
    over the steps, rate x dt is the jump (1) whether the jump falls on a step time, between
    step times, or is a ramp shorter or longer than a step; a smooth 1-cos input keeps its
    rate to 2e-4 of its peak (measured 1.6e-4 where its second derivative jumps)."""
    from types import SimpleNamespace

    import flexwing.coupling.dynamic as dyn

    dt = 0.01

    def history(t):
        return float(np.clip((t - t0) / tau, 0.0, 1.0)) if tau > 0 else float(t >= t0)

    monkeypatch.setattr(dyn, "grid_points", lambda smap, state: np.array([[smap(0)]]))
    C = dyn._Coupled

    def rate(cp, t):
        zeta = dyn.grid_points(cp.maps(t)[0], None)
        return C._hinge_velocity(cp, 0, None, t, C._deflection_jumps(cp, t), zeta)[0, 0]

    cp = SimpleNamespace(uvlm=SimpleNamespace(dt=dt), controls={"flap": history})
    cp._previous_step_time = lambda t: C._previous_step_time(cp, t)
    cp.deflections = lambda t: {"flap": cp.controls["flap"](t)}
    cp.maps = lambda t: [lambda _: cp.controls["flap"](t)]
    total = sum(rate(cp, k * dt) * dt for k in range(1, 20))
    assert total == pytest.approx(1.0, abs=1e-9)
    T = 0.1

    def smooth(t):
        return 0.5 * (1 - np.cos(2 * np.pi * t / T)) if 0 <= t <= T else 0.0

    cp.controls = {"flap": smooth}
    rates = [rate(cp, k * dt) for k in range(1, 15)]
    exact = [np.pi / T * np.sin(2 * np.pi * k * dt / T) * (k * dt <= T) for k in range(1, 15)]
    assert np.abs(np.subtract(rates, exact)).max() < 2e-4 * np.pi / T


def test_resume_with_other_inputs_is_refused(aircraft, trimmed, tmp_path):
    """Another release incidence, other monitors or other control surfaces: CaseError naming
    the parameter, before any step."""
    out = tmp_path / "r.h5"
    simulate_free_flight_aeroelastic(aircraft, 2 * DT, dt=DT, alpha_deg=3.0, out_h5=out)
    for kw, key in (
        (dict(alpha_deg=0.0), "alpha_deg"),
        (dict(alpha_deg=3.0, monitors={"n3": 3}), "monitors"),
        (dict(alpha_deg=3.0, control_history={"right_inboard": lambda t: 0.0}), "controls"),
    ):
        with pytest.raises(CaseError, match=key):
            simulate_free_flight_aeroelastic(aircraft, 4 * DT, dt=DT, out_h5=out, resume=True,
                                             **kw)  # fmt: skip


def test_cli_untrimmed_release_in_the_earth_frame():
    """--initial undeformed --alpha 3 --inertial-frame earth: no trim, pitch 3 deg at t = 0,
    the aircraft sinks (its lift at 3 deg is below the weight)."""
    r = CliRunner().invoke(main, ["simulate", "sfw", *SMALL, "--speed", "30", "--dt", str(DT),
                                  "--time", str(3 * DT), "--initial", "undeformed", "--alpha",
                                  "3", "--inertial-frame", "earth", "--json"])  # fmt: skip
    assert r.exit_code == 0, r.output
    d = json.loads(r.output)
    assert d["trim"] is None and d["inertial_frame"] == "earth"
    assert d["euler_deg"][0][1] == pytest.approx(3.0)
    assert d["altitude_m"][-1] < 0


@pytest.mark.parametrize("flag", ["FAR_FIELD", "MIXED_PRECISION"])
def test_resume_with_the_distant_wake_switched_is_refused(
    aircraft, trimmed, tmp_path, monkeypatch, flag
):
    """A run checkpointed with the distant wake's expansion (unsteady.FAR_FIELD) or its float32
    terms (unsteady.MIXED_PRECISION) on is not resumed with it off: its parameters name the
    flag (review findings: neither flag was among them, so a switched resume went on with other
    arithmetic)."""
    from flexwing.aero import unsteady

    out = tmp_path / "r.h5"
    monkeypatch.setattr(unsteady, flag, True)
    simulate_free_flight_aeroelastic(aircraft, 2 * DT, dt=DT, alpha_deg=3.0, out_h5=out)
    monkeypatch.setattr(unsteady, flag, False)
    with pytest.raises(CaseError, match=flag.lower()):
        simulate_free_flight_aeroelastic(aircraft, 4 * DT, dt=DT, alpha_deg=3.0, out_h5=out,
                                         resume=True)  # fmt: skip
