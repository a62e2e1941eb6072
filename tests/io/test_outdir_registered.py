"""Every file a command writes into its --out folder is registered by flexwing's writers
(flexwing.written.note_written): the run record lists each of them with its stats, and no
file it created is left out ('unlisted'). A writer that forgets fails here, not in a user's
folder (where its file would only be named, never moved). The check is a snapshot of the tree
before and after each command (it sees C writers too: HDF5, NetCDF); the runtime never walks
the tree. Small cases (n_elements=4, a few speeds) keep it fast."""

import os
from pathlib import Path

import pytest
from click.testing import CliRunner

from flexwing.cli import main
from flexwing.io.outdir import MARKER_NAME, REPLACED_PREFIX, read_marker

RD = ["ricketts-doggett", "--set", "n_elements=4"]
SFW = ["sfw", "--set", "n_elements=10", "--set", "m_chordwise=2"]
SFW_MODES = [*SFW, "--n-modes", "6", "--speeds", "36:44:8"]
SIM_RD = ["simulate", *RD, "--set", "m_chordwise=2", "--speed", "50", "--time", "0.006",
          "--vtk-every", "2", "--no-progress"]  # fmt: skip
SWEEP = ["sweep", *RD, "--scheduler", "inline", "--no-progress", "--param", "sweep_deg=0,-15"]

# name -> command line without --out (each writes every kind of file it can)
COMMANDS = {
    "modes": ["modes", *RD, "--modes", "2"],
    "modes --free": ["modes", *SFW, "--free", "--modes", "8"],
    "static --tip-force": ["static", *RD, "--tip-force", "0,0,0.5"],
    "static --speed": ["static", *RD, "--speed", "20"],
    "divergence": ["divergence", *RD],
    "flutter": ["flutter", *RD, "--speeds", "60,80"],
    "flutter --overlay": ["flutter", *RD, "--speeds", "60,80", "--overlay", "sweep_deg=0,-15"],
    "flutter --free": ["flutter", *SFW_MODES, "--free"],
    "simulate": SIM_RD,
    "simulate --checkpoint-every": [*SIM_RD, "--checkpoint-every", "1"],
    "simulate --speed (free flight)": ["simulate", *SFW, "--speed", "30", "--time", "0.02",
                                       "--dt", "0.01", "--no-progress"],
    "sweep modes": [*SWEEP, "--analysis", "modes"],
    "sweep flutter": [*SWEEP, "--analysis", "flutter", "--option", "speeds=60:80:20"],
    "sweep divergence": [*SWEEP, "--analysis", "divergence"],
    "sweep mass": [*SWEEP, "--analysis", "mass"],
}  # fmt: skip


def files_under(d: Path) -> dict[str, os.stat_result]:
    """Every regular file under ``d`` a run may own (not the lock and marker, not hidden, not
    the replaced-* folders): relative path -> its stat."""
    return {
        p.relative_to(d).as_posix(): p.lstat()
        for p in d.rglob("*")
        if p.is_file()
        and not p.is_symlink()
        and not any(part.startswith(".") for part in p.relative_to(d).parts)
        and not p.relative_to(d).parts[0].startswith(REPLACED_PREFIX)
    }


def run_registered(out: Path, args: list[str]) -> dict:
    """Run ``args --out out``: every file it created or rewrote is in its record, with the
    (size, mtime_ns, inode) it has now; returns the record."""
    before = files_under(out) if out.exists() else {}
    r = CliRunner().invoke(main, [*args, "--out", str(out)])
    assert r.exit_code == 0, (r.output, r.stderr, r.exception)
    after = files_under(out)
    changed = {n for n, st in after.items() if n not in before or before[n] != st}
    marker = read_marker(out)
    assert marker["status"] == "finished" and "unlisted" not in marker, marker.get("unlisted")
    assert changed and changed <= set(marker["files"]), sorted(changed - set(marker["files"]))
    for name in marker["files"]:
        st = after[name]
        assert marker["stats"][name] == [st.st_size, st.st_mtime_ns, st.st_ino], name
    return marker


@pytest.mark.parametrize("command", COMMANDS)
def test_every_file_a_command_writes_is_registered(command, tmp_path):
    run_registered(tmp_path / "out", COMMANDS[command])


def test_control_and_its_controller_read_from_the_folder_it_overwrites(tmp_path):
    """control writes its files registered; flutter --free --controller C/controller.npz
    --out C --overwrite, and simulate --controller, register theirs, and the controller they
    read (loaded before the folder is claimed) is never moved (P1)."""
    c = tmp_path / "C"
    control = ["control", *SFW_MODES, "--design", "lqg", "--design-speeds", "44"]
    run_registered(c, control)
    controller = (c / "controller.npz").read_bytes()
    flutter = ["flutter", *SFW_MODES, "--free", "--controller", str(c / "controller.npz")]
    run_registered(c, [*flutter, "--overwrite"])
    assert (c / "controller.npz").read_bytes() == controller
    assert all(not (f / "controller.npz").exists() for f in c.glob(REPLACED_PREFIX + "*"))
    assert "controller.npz" in read_marker(c)["replacing"]["files"]  # still the control run's
    simulate = ["simulate", *SFW, "--speed", "45", "--time", "0.02", "--dt", "0.01",
                "--no-progress", "--controller", str(c / "controller.npz")]  # fmt: skip
    run_registered(c, [*simulate, "--overwrite"])
    assert (c / "controller.npz").read_bytes() == controller
    assert (c / MARKER_NAME).is_file()


@pytest.mark.parametrize("suffix", [".json", ".npz", ".mat", ".nc", ".csv"])
def test_load_result_names_every_kind_of_file_it_reads_as_read(suffix, tmp_path):
    import numpy as np

    from flexwing.io import load_result
    from flexwing.written import READ, real_path

    path = tmp_path / f"r{suffix}"
    if suffix == ".json":
        path.write_text('{"a": 1}')
    elif suffix == ".npz":
        np.savez(path, a=np.ones(2))
    elif suffix == ".mat":
        pytest.importorskip("scipy").io.savemat(path, {"a": np.ones(2)})
    elif suffix == ".nc":
        pytest.importorskip("h5netcdf")
        pytest.importorskip("xarray").Dataset({"a": ("x", np.ones(2))}).to_netcdf(
            path, engine="h5netcdf"
        )
    else:
        path.write_text("a,b\n1,2\n")
    load_result(path)
    assert real_path(path) in READ  # was: not for .mat, .nc, .csv
