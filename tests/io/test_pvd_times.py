"""The ParaView series' .pvd times are the simulation's own times (they were step x a nominal
dt, 0.5025 against the run's 0.5022 s)."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import h5py
import numpy as np
from click.testing import CliRunner

from flexwing.cli import main
from flexwing.io.vtk import retime_pvd, write_pvd


def _times(pvd) -> dict[str, float]:
    return {d.get("file"): float(d.get("timestep"))
            for d in ET.parse(pvd).getroot().iter("DataSet")}  # fmt: skip


def test_retime_sets_each_frame_to_its_step_time(tmp_path):
    pvd = write_pvd(tmp_path / "s.pvd", [(0.0025 * k, f"structure_{k:06d}.vtu") for k in (0, 2, 4)])
    run = np.cumsum(np.full(5, 0.00251)) - 0.00251  # the run's times: another dt
    times = _times(retime_pvd(pvd, run))
    assert times == {f"structure_{k:06d}.vtu": float(run[k]) for k in (0, 2, 4)}


def test_a_simulation_series_carries_the_history_times(tmp_path):
    out = tmp_path / "run"
    args = ["simulate", "ricketts-doggett", "--set", "n_elements=4", "--set", "m_chordwise=2",
            "--speed", "50", "--time", "0.006", "--no-progress", "--vtk-every", "2"]  # fmt: skip
    r = CliRunner().invoke(main, [*args, "--out", str(out)])
    assert r.exit_code == 0, r.output
    with h5py.File(out / "history.h5") as f:
        t = f["time_s"][()]
    frames = _times(out / "vtk" / "simulation.pvd")
    assert frames and all(v == float(t[int(k.split("_")[-1][:6])]) for k, v in frames.items())


def test_an_aeroelastic_series_ends_with_the_final_state(tmp_path):
    """--vtk-every larger than the run: frames of step 0 and of the last step (was: step 0
    only), the last at the history's final time, lattice and wake included."""
    out = tmp_path / "run"
    args = ["simulate", "ricketts-doggett", "--set", "n_elements=4", "--set", "m_chordwise=2",
            "--speed", "50", "--time", "0.006", "--no-progress", "--vtk-every", "1000"]  # fmt: skip
    r = CliRunner().invoke(main, [*args, "--out", str(out)])
    assert r.exit_code == 0, r.output
    with h5py.File(out / "history.h5") as f:
        t = f["time_s"][()]
    n = len(t) - 1
    frames = _times(out / "vtk" / "simulation.pvd")
    assert set(frames) == {f"{kind}_{k:06d}.vtu" for kind in ("structure", "lattice", "wake")
                           for k in (0, n)}  # fmt: skip
    assert frames[f"structure_{n:06d}.vtu"] == float(t[-1])
