"""``flexwing simulate CASE --out DIR`` without --speed writes what the aeroelastic runs write:
history figures (displacements.png) and a ParaView series of the structure (vtk/simulation.pvd,
a .vtu per frame, every --vtk-every steps), its frame times the history's time_s, continued
by --resume with every frame once. Was: the structural run wrote neither."""

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from flexwing.cli import main
from flexwing.io.history import read_history

ELBOW = str(Path(__file__).parents[2] / "examples" / "elbow_cantilever.toml")


def _simulate(*args):
    r = CliRunner().invoke(main, ["simulate", ELBOW, "--no-progress", *args])
    assert r.exit_code == 0, r.output
    return r


def _frames(pvd: Path) -> list[tuple[int, float]]:
    """(step, time) of every DataSet of a .pvd, checking its file exists."""
    out = []
    for ds in ET.parse(pvd).getroot().iter("DataSet"):
        assert (pvd.parent / ds.get("file")).exists(), ds.get("file")
        assert ds.get("file").startswith("structure_"), ds.get("file")  # no lattice, no wake
        out.append((int(Path(ds.get("file")).stem.rsplit("_", 1)[1]), float(ds.get("timestep"))))
    return out


def test_structural_run_writes_figures_and_a_vtk_series(tmp_path):
    """dt = 0.05 s, --time 0.5: 10 steps; --vtk-every 3 gives frames 0, 3, 6, 9 and the final
    state, step 10 (was: no frame of the final state)."""
    out = tmp_path / "run"
    r = _simulate("--time", "0.5", "--vtk-every", "3", "--out", str(out))
    assert (out / "displacements.png").stat().st_size > 0
    pvd = out / "vtk" / "simulation.pvd"
    assert f"wrote {pvd}" in r.output and f"wrote {out / 'displacements.png'}" in r.output
    frames = _frames(pvd)
    t = read_history(out / "history.h5")["time_s"]
    assert [k for k, _ in frames] == [0, 3, 6, 9, 10]
    assert [tk for _, tk in frames] == [float(t[k]) for k, _ in frames]


def test_the_final_state_of_a_shortened_last_step_is_a_frame_at_the_end_time(tmp_path):
    """--time 0.52: 11 steps, the last shortened to land on 0.52 s; --vtk-every 4 gives frames
    0, 4, 8 and the final state, step 11, at t = 0.52 s in the .pvd."""
    out = tmp_path / "run"
    _simulate("--time", "0.52", "--vtk-every", "4", "--out", str(out))
    frames = _frames(out / "vtk" / "simulation.pvd")
    assert [k for k, _ in frames] == [0, 4, 8, 11]
    assert frames[-1][1] == 0.52


def test_resumed_structural_run_continues_the_series(tmp_path):
    """A run to 0.5 s continued by --resume to 1 s: one series, frames 0..20 each once, at the
    history's times."""
    out = tmp_path / "run"
    _simulate("--time", "0.5", "--vtk-every", "1", "--out", str(out))
    _simulate("--time", "1.0", "--vtk-every", "1", "--out", str(out), "--resume")
    frames = _frames(out / "vtk" / "simulation.pvd")
    t = read_history(out / "history.h5")["time_s"]
    assert [k for k, _ in frames] == list(range(21))
    np.testing.assert_array_equal([tk for _, tk in frames], t)


def test_structural_run_lands_on_the_time():
    """--time 0.52 at dt = 0.05 s: 10 steps of dt and a last one of 0.02 s, ending at 0.52 s
    (was: 11 whole steps, ending at 0.55 s); the text says so."""
    r = _simulate("--time", "0.52")
    text = "ends at t = 0.52 s = --time (11 steps of dt = 0.05 s, the last shortened to 0.02 s"
    assert text in r.output, r.output


def test_the_shortened_last_step_is_a_newmark_step_like_the_others(tmp_path):
    """The run to 0.52 s (last step 0.02 s) ends where a run at dt = 0.01 s (52 whole steps)
    does, within the Newmark scheme's O(dt^2) error: 1 % of the elbow's motion (0.3 % seen at
    dt = 0.05 s; the old end, 0.03 s later at 0.55 s, is 18 % off)."""
    from flexwing.cases import get_case
    from flexwing.structure.body_frame import simulate_structure

    a = get_case(ELBOW)
    hat = lambda t: t if t < 1 else (2 - t if t < 2 else 0.0)  # noqa: E731 (the case's pulse)
    kw = dict(load_history=hat, alpha=0.0, monitor_nodes={"elbow": 10}, progress=False)
    coarse = simulate_structure(a.structure, 0.52, 0.05, **kw)
    fine = simulate_structure(a.structure, 0.52, 0.01, **kw)
    assert coarse.time_s[-1] == 0.52 and len(coarse.time_s) == 12
    np.testing.assert_allclose(np.diff(coarse.time_s)[-1], 0.02, rtol=1e-12)
    z_coarse, z_fine = coarse.displacements["elbow"][-1, 2], fine.displacements["elbow"][-1, 2]
    assert abs(z_coarse - z_fine) < 0.01 * abs(z_fine), (z_coarse, z_fine)


def test_resume_to_a_time_that_is_not_a_whole_step_is_bit_identical(tmp_path):
    """A run to 0.5 s resumed to 0.52 s: the same history as the run to 0.52 s in one go; a run
    that landed on 0.52 s goes no further (its last step was shortened)."""
    from flexwing.cases import get_case
    from flexwing.errors import CaseError
    from flexwing.structure.body_frame import simulate_structure

    a = get_case(ELBOW)
    kw = dict(alpha=0.0, monitor_nodes={"elbow": 10}, progress=False, checkpoint_every=5)
    full = simulate_structure(a.structure, 0.52, 0.05, out_h5=tmp_path / "a.h5", **kw)
    simulate_structure(a.structure, 0.5, 0.05, out_h5=tmp_path / "b.h5", **kw)
    resumed = simulate_structure(a.structure, 0.52, 0.05, out_h5=tmp_path / "b.h5", resume=True,
                                 **kw)  # fmt: skip
    np.testing.assert_array_equal(resumed.time_s, full.time_s)
    np.testing.assert_array_equal(resumed.displacements["elbow"], full.displacements["elbow"])
    with pytest.raises(CaseError, match="shortened"):
        simulate_structure(a.structure, 1.0, 0.05, out_h5=tmp_path / "a.h5", resume=True, **kw)
