"""Unit tests of the dynamic aeroelastic simulation (coupling.dynamic, io.history): the
lattice follows the beam, gravity, gusts and control histories act with the right
sign, weak and strong coupling agree as dt -> 0, resume reproduces an uninterrupted run exactly,
an interrupted (killed) run leaves a readable history file, a failed step saves a checkpoint."""

import dataclasses
import os
import signal
import subprocess
import sys
import textwrap
import time

import h5py
import numpy as np
import pytest

from flexwing.aero.lattice import aircraft_grids
from flexwing.cases import ricketts_doggett
from flexwing.coupling.dynamic import GustSpec, parse_gust, simulate_aeroelastic
from flexwing.errors import CaseError, ConvergenceError
from flexwing.io.history import read_checkpoint, read_history
from flexwing.model.parts import ControlSurface

V = 30.0


@pytest.fixture(scope="module")
def wing():
    """A coarse Ricketts & Doggett 0 deg wing: 4 elements, 4 chordwise rings."""
    return ricketts_doggett(0.0, n_elements=4, m_chordwise=4)


def run(wing, n, **kw):
    kw.setdefault("alpha_deg", 2.0)
    kw.setdefault("initial", "undeformed")
    return simulate_aeroelastic(wing, V, t_end=n * 0.127 / 4 / V, progress=False, **kw)


def test_lattice_follows_the_deformed_beam(wing):
    """The UVLM lattice is the case lattice on the current beam state; default dt = c / (M V);
    the strong coupling converges to its tolerance every step."""
    h = run(wing, 6)
    st = h.final_state
    ref = aircraft_grids(wing, st.pos_A, st.R)
    np.testing.assert_allclose(h.final_uvlm.grids[0].zeta_A, ref[0].zeta_A, atol=1e-12)
    assert np.abs(h.tip_displacement[-1]).max() > 1e-5  # it moved
    assert h.time_s[1] == pytest.approx(0.127 / 4 / V)  # default dt = c / (M V)
    assert np.all(h.subiterations[1:] >= 2) and np.all(h.coupling_residual <= 1e-6)


def test_weak_and_strong_coupling_agree(wing):
    """Weak coupling lags the loads one step: its tip history differs from the strong one by
    a small fraction of the motion over a short run."""
    s = run(wing, 12)
    w = run(wing, 12, coupling="weak")
    assert np.all(w.subiterations[1:] == 1)
    dz = np.abs(s.tip_displacement[:, 2] - w.tip_displacement[:, 2]).max()
    print("weak - strong tip z:", dz, "of", np.abs(s.tip_displacement[:, 2]).max())
    assert dz < 0.05 * np.abs(s.tip_displacement[:, 2]).max()


def test_parse_gust():
    g = parse_gust("1-cos:length=0.5,amplitude=1.0")
    assert g == GustSpec("1-cos", 1.0, 0.5, None)
    with pytest.raises(CaseError):
        parse_gust("1-cos:amplitude=1.0")  # no length
    with pytest.raises(CaseError):
        parse_gust("sharp:amp=1.0")


def test_gust_response_sign(wing):
    h = run(wing, 15, alpha_deg=0.0, gust=GustSpec("1-cos", 0.5, 0.254))
    assert h.CL[0] == pytest.approx(0.0, abs=1e-9)
    assert h.CL.max() > 0.01 and h.tip_displacement[:, 2].max() > 0


def test_control_surface_history_raises_the_lift(wing):
    """A trailing-edge-down flap ramp adds lift (and the hinge rate moves the lattice)."""
    surf = dataclasses.replace(
        wing.surfaces[0], control_surfaces=(ControlSurface("flap", (2, 4), 0.75),)
    )
    ac = dataclasses.replace(wing, surfaces=(surf,))
    delta = np.radians(2.0)
    h = run(ac, 10, alpha_deg=0.0, control_history={"flap": lambda t: delta * min(1.0, t / 2e-3)})
    assert h.CL[-1] > 0.01
    with pytest.raises(CaseError):
        run(ac, 2, control_history={"aileron": lambda t: 0.0})


def test_resume_reproduces_an_uninterrupted_run_exactly(wing, tmp_path):
    """20 steps in one go against 10 steps, then resume to 20: identical histories, final
    states and history files."""
    kw = dict(gust=GustSpec("1-cos", 0.5, 0.254))
    a = run(wing, 20, out_h5=tmp_path / "a.h5", checkpoint_every=7, **kw)
    run(wing, 10, out_h5=tmp_path / "b.h5", checkpoint_every=5, **kw)
    assert read_checkpoint(tmp_path / "b.h5.checkpoint.h5")["step"] == 10
    b = run(wing, 20, out_h5=tmp_path / "b.h5", resume=True, **kw)
    for f in ("time_s", "tip_displacement", "root_loads_B", "CL", "force_A", "subiterations"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)
    np.testing.assert_array_equal(a.final_state.pos_A, b.final_state.pos_A)
    np.testing.assert_array_equal(a.final_uvlm.gamma, b.final_uvlm.gamma)
    fa, fb = read_history(tmp_path / "a.h5"), read_history(tmp_path / "b.h5")
    assert len(fa["time_s"]) == 21
    for key in ("time_s", "CL", "tip_displacement", "monitors/tip"):
        np.testing.assert_array_equal(fa[key], fb[key], err_msg=key)
    with pytest.raises(CaseError, match="speed"):  # other physics: refused
        simulate_aeroelastic(wing, 2 * V, t_end=1e-2, alpha_deg=2.0, progress=False,
                             out_h5=tmp_path / "b.h5", resume=True)  # fmt: skip


def test_failed_step_raises_and_saves_a_checkpoint(wing, tmp_path):
    out = tmp_path / "f.h5"
    with pytest.raises(ConvergenceError) as err:
        run(wing, 5, out_h5=out, max_subiterations=1, tol_coupling=1e-14)
    e = err.value
    assert e.diagnostics["step"] == 1 and len(e.residual_history) == 1
    ck = read_checkpoint(e.diagnostics["checkpoint"])
    assert ck["failed_step"] == 1 and ck["step"] == 0
    assert ck["residual_history"] == e.residual_history
    assert len(read_history(out)["time_s"]) == 1  # the initial state


SCRIPT = textwrap.dedent(
    """
    import sys
    from flexwing.cases import ricketts_doggett
    from flexwing.coupling.dynamic import simulate_aeroelastic
    ac = ricketts_doggett(0.0, n_elements=4, m_chordwise=4)
    simulate_aeroelastic(ac, 30.0, t_end=10.0, alpha_deg=2.0, initial="undeformed",
                         out_h5=sys.argv[1], flush_every=1, progress=False)
    """
)


def test_killed_run_leaves_a_readable_history(tmp_path):
    """SIGKILL in the middle of a run: the history file opens and holds the flushed steps."""
    out = tmp_path / "k.h5"
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    p = subprocess.Popen([sys.executable, "-c", SCRIPT, str(out)], env=env)
    try:
        deadline = time.time() + 90
        while time.time() < deadline:
            time.sleep(0.5)
            if out.exists() and out.stat().st_size > 0:
                try:
                    with h5py.File(out, "r", locking=False) as f:
                        if int(f.attrs.get("n_steps", 0)) >= 5:
                            break
                except OSError:
                    pass
        p.send_signal(signal.SIGKILL)
        p.wait(timeout=10)
    finally:
        if p.poll() is None:
            p.kill()
    h = read_history(out)
    n = len(h["time_s"])
    print("steps readable after SIGKILL:", n)
    assert n >= 5
    np.testing.assert_allclose(np.diff(h["time_s"]), 0.127 / 4 / 30.0, rtol=1e-12)
    assert np.all(np.isfinite(h["CL"]))


def test_cli_simulate_speed_json_out_and_resume(tmp_path):
    """flexwing simulate CASE --speed V --time T --gust ... --json --out DIR [--resume]:
    "time_s" and one array per monitor; HDF5, PNG and a VTK series with its .pvd index."""
    import json

    from click.testing import CliRunner
    from meshio import read as read_vtu

    from flexwing.cli import main

    args = ["simulate", "ricketts-doggett", "--set", "n_elements=4", "--set", "m_chordwise=4",
            "--speed", "30", "--alpha", "1", "--gust", "1-cos:length=0.254,amplitude=0.5",
            "--out", str(tmp_path), "--json"]  # fmt: skip
    dt = 0.127 / 4 / 30
    r = CliRunner().invoke(main, [*args, "--time", str(4 * dt)])
    assert r.exit_code == 0, r.output
    d = json.loads(r.output)
    assert len(d["time_s"]) == 5 and np.shape(d["tip_displacement"]) == (5, 3)
    r = CliRunner().invoke(main, [*args, "--time", str(8 * dt), "--resume"])
    assert r.exit_code == 0, r.output
    d2 = json.loads(r.output)
    assert len(d2["time_s"]) == 9 and d2["tip_displacement"][:5] == d["tip_displacement"]
    for name in ("history.h5", "displacements.png", "loads.png", "vtk/simulation.pvd"):
        assert (tmp_path / name).exists(), name
    pvd = (tmp_path / "vtk/simulation.pvd").read_text()
    assert pvd.count("<DataSet") == 3 * 9  # structure, lattice, wake at steps 0..8
    lat = read_vtu(tmp_path / "vtk/lattice_000008.vtu")
    assert lat.cells[0].data.shape == (16, 4) and "gamma" in lat.cell_data
    bad = CliRunner().invoke(main, ["simulate", "ricketts-doggett", "--time", "1", "--alpha", "2"])
    assert bad.exit_code == 2 and "--speed" in bad.output


def test_gravity_pulls_the_wing_down(wing):
    h = run(wing, 8, alpha_deg=0.0, gravity_A=(0.0, 0.0, -9.81))
    assert h.tip_displacement[-1, 2] < -1e-6 and h.CL[-1] > 0  # falling: the air pushes up


def test_free_flying_aircraft_records_rigid_body_motion():
    """The Swept Flying Wing (free) released untrimmed under gravity: it sinks; the mean-axes
    velocity and a unit attitude quaternion are recorded. dt = 1 ms: at this coarse lattice's
    default c / (M V) = 11 ms the beam's first Newton step from the predictor (dt^2 a_0 / 2,
    a_0 with the large rotational accelerations the aerodynamic moments give the light
    sections) does not converge (ConvergenceError, measured)."""
    from flexwing.cases import sfw

    ac = sfw(n_elements=10, m_chordwise=2)
    h = simulate_aeroelastic(ac, 40.0, t_end=3e-3, dt=1e-3, alpha_deg=3.0, progress=False,
                             initial="undeformed", gravity_A=(0.0, 0.0, -9.81))  # fmt: skip
    assert h.rigid_velocity.shape == (len(h.time_s), 6)
    assert h.rigid_velocity[-1, 2] < 0
    np.testing.assert_allclose(np.linalg.norm(h.quaternion, axis=1), 1.0, atol=1e-12)


def test_transfer_tangent_matches_differences(wing, rng):
    """The follower-moment tangent of the transferred loads against forward differences."""
    from flexwing.aero.mapping import aircraft_maps
    from flexwing.coupling.dynamic import transfer_lattice_loads, transfer_tangent
    from flexwing.structure.assembly import reference_state

    maps = aircraft_maps(wing)
    n = wing.structure.n_dof
    st = reference_state(wing.structure).updated(np.r_[np.zeros(6), 0.05 * rng.normal(size=n - 6)])
    F = rng.normal(size=sum(3 * int(np.prod(m.shape)) for m in maps))
    K = transfer_tangent(maps, st, F).toarray()
    f0 = transfer_lattice_loads(maps, st, F)
    eps = 1e-7
    FD = np.stack([(transfer_lattice_loads(maps, st.updated(eps * e), F) - f0) / eps
                   for e in np.eye(n)], axis=1)  # fmt: skip
    np.testing.assert_allclose(K, FD, atol=1e-5 * np.abs(K).max())
