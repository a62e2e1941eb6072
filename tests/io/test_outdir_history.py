"""history.h5 is opened by HDF5's C library: HistoryWriter (and write_group) register it with
note_written, so a simulation's run record lists it and an --overwrite of another command that
finishes moves it aside with the run's other files."""

from pathlib import Path

import h5py
from click.testing import CliRunner

from flexwing.cli import main
from flexwing.io.outdir import REPLACED_PREFIX, read_marker

SIMULATE = ["simulate", "ricketts-doggett", "--set", "n_elements=4", "--set", "m_chordwise=2",
            "--speed", "50", "--time", "0.006", "--no-progress", "--vtk-every", "1000"]  # fmt: skip
MODES = ["modes", "ricketts-doggett", "--set", "n_elements=4", "--modes", "2"]


def run(*args: str):
    r = CliRunner().invoke(main, list(args))
    assert r.exit_code == 0, (r.output, r.stderr, r.exception)
    return r


def files_in(d: Path) -> set[str]:
    """Every file under ``d`` but the lock, the marker and the replaced-* folders."""
    return {
        p.relative_to(d).as_posix()
        for p in d.rglob("*")
        if p.is_file()
        and not p.name.startswith(".flexwing")
        and not p.relative_to(d).parts[0].startswith(REPLACED_PREFIX)
    }


def test_simulate_lists_its_history_and_modes_overwrite_moves_it(tmp_path):
    d = tmp_path / "D"
    run(*SIMULATE, "--out", str(d))
    simulated = files_in(d)
    marker = read_marker(d)
    # without note_written in HistoryWriter: history.h5 would be 'unlisted' (unregistered)
    assert "history.h5" in marker["files"] and "unlisted" not in marker
    assert set(marker["files"]) == simulated
    with h5py.File(d / "history.h5") as f:
        n_steps = int(f.attrs["n_steps"])
    r = run(*MODES, "--out", str(d), "--overwrite")
    [folder] = sorted(d.glob(REPLACED_PREFIX + "*"))
    modes = set(read_marker(d)["files"])
    assert files_in(d) == modes and "history.h5" not in modes
    assert files_in(folder) == simulated - modes  # every file of the simulation, history.h5 too
    with h5py.File(folder / "history.h5") as f:
        assert int(f.attrs["n_steps"]) == n_steps  # moved whole
    assert f"moved {len(simulated - modes)} files of the earlier 'simulate' run" in r.stderr
    assert "not part of this run" not in r.stderr
