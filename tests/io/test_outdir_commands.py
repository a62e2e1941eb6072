"""Every command with ``--out`` claims its folder before the work (io.outdir.claim_out_dir): an
unusable path, or a finished run there without ``--overwrite``, is refused in one line with exit
status 2 before anything is computed or touched; a write that fails at the end says so in one
line; result files and checkpoints get a plain file's permissions (issue 14, items 7-9)."""

import errno
import importlib
import os

import numpy as np
import pytest
from click.testing import CliRunner

from flexwing.cli import main
from flexwing.errors import CaseError
from flexwing.io.outdir import MARKER_NAME, OutputError, claim_out_dir, read_marker

# (command line without --out, module and name of the first piece of work it does)
COMMANDS = {
    "modes": (["modes", "ricketts-doggett", "--modes", "3"], "flexwing.structure.modal",
              "modal_analysis"),
    "static": (["static", "ricketts-doggett", "--tip-force", "0,0,0.5"],
               "flexwing.structure.static", "solve_static"),
    "static --speed": (["static", "ricketts-doggett", "--speed", "20"],
                       "flexwing.coupling.static", "static_aeroelastic"),
    "divergence": (["divergence", "ricketts-doggett"], "flexwing.analysis.divergence",
                   "divergence"),
    "flutter": (["flutter", "ricketts-doggett", "--speeds", "60,80"],
                "flexwing.analysis.flutter", "flutter_analysis"),
    "flutter --overlay": (["flutter", "ricketts-doggett", "--speeds", "60,80", "--overlay",
                           "sweep_deg=0,-15"], "flexwing.analysis.flutter",
                          "flutter_analysis"),
    "flutter --free": (["flutter", "sfw", "--free", "--speeds", "30,34"],
                       "flexwing.analysis.free_flight", "free_flight_stability"),
    "simulate --speed (free flight)": (["simulate", "sfw", "--speed", "30", "--time", "0.02",
                                        "--dt", "0.01", "--no-progress"],
                                       "flexwing.coupling.trim", "trim"),
}  # fmt: skip


def no_work(monkeypatch, command: str) -> list[str]:
    """The command line of ``command``, with its first piece of work made to fail loudly."""
    args, module, name = COMMANDS[command]

    def work(*a, **k):
        raise AssertionError(f"{command}: the work started before --out was checked")

    monkeypatch.setattr(
        importlib.import_module(module), name, work
    )  # the module, not a name it exports
    return list(args)


def snapshot(d) -> dict[str, bytes]:
    """Every file under folder ``d`` (hidden ones included) and its bytes."""
    return {str(p.relative_to(d)): p.read_bytes() for p in sorted(d.rglob("*")) if p.is_file()}


def finished_run(d, command: str = "modes"):
    """A folder holding a finished run: its result file and its marker."""
    with claim_out_dir(d, command):
        (d / "result.h5").write_bytes(b"the first run's result")
    return snapshot(d)


def refused_in_one_line(r, *needles: str) -> None:
    assert r.exit_code == 2, (r.exit_code, r.output, r.exception)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("flexwing: error: --out"), r.stderr
    assert "Traceback" not in r.output
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])


@pytest.mark.parametrize("command", COMMANDS)
@pytest.mark.parametrize("where", ["/proc", "existing file", "under a file"])
def test_an_unusable_out_is_refused_before_the_work(command, where, tmp_path, monkeypatch):
    # paths that fail for root too (CI runs as root: a chmod 0500 folder is writable for it)
    regular = tmp_path / "file"
    regular.write_bytes(b"not a folder")
    out = {"/proc": "/proc/flexwing-out", "existing file": str(regular),
           "under a file": str(regular / "sub")}[where]  # fmt: skip
    r = CliRunner().invoke(main, [*no_work(monkeypatch, command), "--out", out])
    refused_in_one_line(r, out)
    assert regular.read_bytes() == b"not a folder"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]


@pytest.mark.parametrize("command", COMMANDS)
def test_a_finished_run_is_refused_untouched_without_overwrite(command, tmp_path, monkeypatch):
    before = finished_run(tmp_path)
    r = CliRunner().invoke(main, [*no_work(monkeypatch, command), "--out", str(tmp_path)])
    resumes = command.startswith("simulate")
    refused_in_one_line(r, "finished 'modes' run", "--overwrite", *(["--resume"] * resumes))
    assert snapshot(tmp_path) == before


def test_overwrite_replaces_a_finished_run_and_a_rerun_without_it_is_refused(tmp_path):
    args = ["modes", "ricketts-doggett", "--modes", "3", "--out", str(tmp_path)]
    r = CliRunner().invoke(main, args)
    assert r.exit_code == 0, r.output
    first = snapshot(tmp_path)
    assert read_marker(tmp_path)["status"] == "finished" and "modes.h5" in first
    r = CliRunner().invoke(main, args)
    refused_in_one_line(r, "--overwrite")
    assert snapshot(tmp_path) == first
    r = CliRunner().invoke(main, [*args, "--overwrite"])
    assert r.exit_code == 0, r.output
    marker = read_marker(tmp_path)
    assert marker["status"] == "finished" and marker["command"] == "modes"


def test_free_flight_rerun_without_resume_keeps_the_history_and_checkpoint(tmp_path, monkeypatch):
    """The aeroelastic run (cli.simulate.run_free_flight) over a finished run: refused
    before the trim, history.h5 and its checkpoint byte-identical (was: truncated, replaced)."""
    from flexwing.cases import get_case
    from flexwing.cli.simulate import run_free_flight

    no_work(monkeypatch, "simulate --speed (free flight)")
    with claim_out_dir(tmp_path, "simulate"):
        (tmp_path / "history.h5").write_bytes(b"946 rows")
        (tmp_path / "history.h5.checkpoint.h5").write_bytes(b"state at step 945")
    before = snapshot(tmp_path)
    with pytest.raises(CaseError, match="--resume to continue it"):
        run_free_flight(get_case("sfw", {}), 30.0, 0.02, dt=0.01, out_dir=tmp_path)
    assert snapshot(tmp_path) == before


def _no_space(*args, **kwargs):
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), "/full/disk/result.h5")


@pytest.mark.parametrize(
    "args, writer",
    [
        (["modes", "ricketts-doggett", "--modes", "3"], "flexwing.io.outputs.save_result"),
        (["static", "ricketts-doggett", "--tip-force", "0,0,0.5"],
         "flexwing.io.outputs.save_result"),
        (["divergence", "ricketts-doggett", "--set", "n_elements=4", "--set", "m_chordwise=2",
          "--alphas", "0.5"], "flexwing.cli.divergence.atomic_write_json"),
    ],
)  # fmt: skip
def test_a_write_that_fails_at_the_end_says_so_in_one_line(args, writer, tmp_path, monkeypatch):
    monkeypatch.setattr(writer, _no_space)
    out = tmp_path / "out"
    r = CliRunner().invoke(main, [*args, "--out", str(out)])
    refused_in_one_line(r, "/full/disk/result.h5", "No space left on device", "not saved")
    assert not out.exists()  # nothing was written: the folder the run created is removed


def test_claim_turns_an_oserror_into_one_line_and_marks_the_run_failed(tmp_path):
    with pytest.raises(OutputError, match="No space left on device.*not saved"):
        with claim_out_dir(tmp_path, "static"):
            (tmp_path / "static.png").write_bytes(b"half")
            _no_space()
    assert read_marker(tmp_path)["status"] == "failed"


def test_a_run_that_fails_before_writing_leaves_no_folder(tmp_path):
    out = tmp_path / "new" / "run"
    with pytest.raises(CaseError):
        with claim_out_dir(out, "modes"):
            raise CaseError("n_modes", 0, "at least one mode")
    assert list(tmp_path.iterdir()) == []
    # a pre-existing empty folder is left empty, and a later run is not refused
    out.mkdir(parents=True)
    with pytest.raises(CaseError), claim_out_dir(out, "modes"):
        raise CaseError("n_modes", 0, "at least one mode")
    assert not (out / MARKER_NAME).exists()
    with claim_out_dir(out, "modes"):
        pass


def test_a_failed_run_that_wrote_is_refused_with_the_way_to_resume(tmp_path):
    with pytest.raises(KeyboardInterrupt), claim_out_dir(tmp_path, "simulate"):
        (tmp_path / "history.h5").write_bytes(b"25 rows")
        raise KeyboardInterrupt
    assert read_marker(tmp_path)["status"] == "failed"
    with pytest.raises(CaseError, match="failed 'simulate' run; pass --resume"):
        with claim_out_dir(tmp_path, "simulate", can_resume=True):
            pass
    with claim_out_dir(tmp_path, "simulate", resume=True, can_resume=True):
        pass


def test_a_claim_is_reentrant_within_one_process(tmp_path):
    """A command may claim a folder that a function it calls claims again (run_free_flight)."""
    with claim_out_dir(tmp_path, "simulate") as outer:
        with claim_out_dir(tmp_path, "simulate") as inner:
            assert inner == outer
        assert read_marker(tmp_path)["status"] == "running"
    assert read_marker(tmp_path)["status"] == "finished"


@pytest.mark.parametrize("mask", [0o022, 0o002])
def test_result_and_checkpoint_files_get_a_plain_files_permissions(mask, tmp_path):
    from flexwing.cases import get_case
    from flexwing.io.history import write_checkpoint
    from flexwing.io.results import save_result
    from flexwing.structure.mass import mass_properties

    result = mass_properties(get_case("ricketts-doggett", {}))
    old = os.umask(mask)
    try:
        h5 = save_result(tmp_path / "mass.h5", result)
        ckpt = write_checkpoint(tmp_path / "history.h5.checkpoint.h5", {"k": np.array(0)}, [], {})
    finally:
        os.umask(old)
    for path in (h5, ckpt):
        assert path.stat().st_mode & 0o777 == 0o666 & ~mask, (path, oct(path.stat().st_mode))
