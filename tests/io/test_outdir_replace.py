"""--overwrite replaces exactly the earlier run's files (io.outdir: the run record lists what a
run wrote): a 2-mode run over a 6-mode one leaves only its own files, another command's run is
replaced cleanly, the user's files (and anything a record does not list) are never deleted, a
record never reaches outside DIR, and a run that fails or is killed before writing puts the
earlier run back."""

import json
import os
import subprocess
import sys

import pytest
from click.testing import CliRunner

from flexwing.cli import main
from flexwing.errors import CaseError
from flexwing.io.outdir import MARKER_NAME, REPLACED_NAME, claim_out_dir, read_marker

SMALL = ["--set", "n_elements=4"]
HIDDEN = {".flexwing.lock", MARKER_NAME}


def tree(d) -> set[str]:
    """Every path under ``d`` but the lock and the record (folders as ``name/``)."""
    return {str(p.relative_to(d)) + "/" * p.is_dir() for p in d.rglob("*")} - HIDDEN


def run(*args: str) -> object:
    r = CliRunner().invoke(main, list(args))
    assert r.exit_code == 0, (r.output, r.exception)
    return r


def test_two_modes_over_six_leave_only_the_second_runs_files(tmp_path):
    d, fresh = tmp_path / "D", tmp_path / "fresh"
    run("modes", "ricketts-doggett", *SMALL, "--out", str(d))
    assert "modes_vtk/mode_06.pvd" in tree(d)
    r = run("modes", "ricketts-doggett", *SMALL, "--modes", "2", "--out", str(d), "--overwrite")
    run("modes", "ricketts-doggett", *SMALL, "--modes", "2", "--out", str(fresh))
    assert tree(d) == tree(fresh) and "modes_vtk/mode_03.pvd" not in tree(d)
    assert "replaces the finished 'modes' run: its 3 entries are removed" in r.stderr
    assert read_marker(d)["files"] == ["modes.h5", "modes.png", "modes_vtk/"]


def test_another_commands_run_is_replaced_cleanly_and_a_user_file_survives(tmp_path):
    d, fresh = tmp_path / "D", tmp_path / "fresh"
    run("static", "ricketts-doggett", *SMALL, "--tip-force", "0,0,0.5", "--out", str(d))
    (d / "notes.txt").write_text("mine")
    (d / "mine").mkdir()
    (d / "mine" / "a.csv").write_text("1,2")
    r = run("modes", "ricketts-doggett", *SMALL, "--modes", "2", "--out", str(d), "--overwrite")
    run("modes", "ricketts-doggett", *SMALL, "--modes", "2", "--out", str(fresh))
    assert tree(d) == tree(fresh) | {"notes.txt", "mine/", "mine/a.csv"}
    assert (d / "notes.txt").read_text() == "mine" and (d / "mine" / "a.csv").read_text() == "1,2"
    assert "finished 'static' run: its 4 entries are removed" in r.stderr
    assert "2 entries are kept, as flexwing did not write them (mine/, notes.txt)" in r.stderr
    marker = read_marker(d)
    assert marker["kept"] == ["mine/", "notes.txt"] and "notes.txt" not in marker["files"]
    # and a third run over it keeps them again
    run("modes", "ricketts-doggett", *SMALL, "--modes", "1", "--out", str(d), "--overwrite")
    assert (d / "notes.txt").read_text() == "mine" and "modes_vtk/mode_02.pvd" not in tree(d)


def test_a_folder_of_user_files_is_refused_as_such_and_overwrite_keeps_them(tmp_path):
    (tmp_path / "mine.csv").write_text("1,2")
    r = CliRunner().invoke(main, ["modes", "ricketts-doggett", *SMALL, "--out", str(tmp_path)])
    assert r.exit_code == 2
    assert "files no flexwing run recorded (mine.csv), which flexwing never deletes" in r.stderr
    assert "--overwrite to write this 'modes' run beside them" in r.stderr
    assert "earlier run" not in r.stderr
    r = run("modes", "ricketts-doggett", *SMALL, "--out", str(tmp_path), "--overwrite")
    assert "1 entry is kept, as no flexwing run recorded them (mine.csv)" in r.stderr
    assert (tmp_path / "mine.csv").read_text() == "1,2"


def test_a_record_of_an_older_flexwing_without_the_list_deletes_nothing(tmp_path):
    (tmp_path / "modes.h5").write_bytes(b"old")
    (tmp_path / "modes_vtk").mkdir()
    (tmp_path / "modes_vtk" / "mode_05.pvd").write_bytes(b"old")
    (tmp_path / MARKER_NAME).write_text(json.dumps({"command": "modes", "status": "finished"}))
    r = run("modes", "ricketts-doggett", *SMALL, "--modes", "2", "--out", str(tmp_path),
            "--overwrite")  # fmt: skip
    assert "as the record of an older flexwing does not list its files (modes.h5, modes_vtk/)" in (
        r.stderr
    )
    assert (tmp_path / "modes_vtk" / "mode_05.pvd").read_bytes() == b"old"  # kept, and said so
    assert read_marker(tmp_path)["kept"] == ["modes.h5", "modes_vtk/"]


def test_an_interrupted_runs_record_replaces_all_but_what_it_kept(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    (tmp_path / "history.h5").write_bytes(b"25 rows")
    record = {"command": "simulate", "status": "running", "kept": ["notes.txt"]}
    (tmp_path / MARKER_NAME).write_text(json.dumps(record))
    with claim_out_dir(tmp_path, "modes", overwrite=True):
        assert set(os.listdir(tmp_path)) == HIDDEN | {REPLACED_NAME, "notes.txt"}
        (tmp_path / "modes.h5").write_bytes(b"new")
    assert tree(tmp_path) == {"notes.txt", "modes.h5"}


def test_a_record_never_reaches_outside_the_folder(tmp_path):
    d, outside = tmp_path / "D", tmp_path / "outside"
    outside.mkdir()
    (outside / "precious.h5").write_bytes(b"keep")
    d.mkdir()
    (d / "link").symlink_to(outside, target_is_directory=True)
    (d / "sub").mkdir()
    (d / "sub" / "x").write_bytes(b"keep")
    files = ["link", "../outside/", str(outside / "precious.h5"), "sub/x", "..", ".", ""]
    (d / MARKER_NAME).write_text(json.dumps({"command": "modes", "status": "finished",
                                             "files": files}))  # fmt: skip
    with claim_out_dir(d, "static", overwrite=True):
        (d / "static.h5").write_bytes(b"new")
    assert (outside / "precious.h5").read_bytes() == b"keep"  # the link went, not its target
    assert not os.path.lexists(d / "link") and (d / "sub" / "x").read_bytes() == b"keep"
    assert tree(d) == {"static.h5", "sub/", "sub/x"} and read_marker(d)["kept"] == ["sub/"]


def test_a_run_that_fails_before_writing_puts_the_earlier_run_back(tmp_path):
    with claim_out_dir(tmp_path, "modes"):
        (tmp_path / "modes.h5").write_bytes(b"first")
        (tmp_path / "modes_vtk").mkdir()
        (tmp_path / "modes_vtk" / "mode_06.pvd").write_bytes(b"first")
    before = {p: (tmp_path / p).read_bytes() for p in ("modes.h5", "modes_vtk/mode_06.pvd")}
    marker = (tmp_path / MARKER_NAME).read_text()
    with pytest.raises(CaseError), claim_out_dir(tmp_path, "static", overwrite=True):
        assert tree(tmp_path) == {REPLACED_NAME + "/"} | {
            REPLACED_NAME + "/" + p for p in ("modes.h5", "modes_vtk/", "modes_vtk/mode_06.pvd",
                                              MARKER_NAME)}  # fmt: skip
        raise CaseError("--tip-force", "x", "three numbers")
    assert {p: (tmp_path / p).read_bytes() for p in before} == before
    assert (tmp_path / MARKER_NAME).read_text() == marker and not (
        tmp_path / REPLACED_NAME
    ).exists()


KILLED = """
import os, sys
from flexwing.io.outdir import claim_out_dir
with claim_out_dir(sys.argv[1], "static", overwrite=True):
    if sys.argv[2] == "wrote":
        open(os.path.join(sys.argv[1], "static.h5"), "wb").write(b"half")
    os._exit(9)
"""


@pytest.mark.parametrize("wrote", ["nothing", "wrote"])
def test_a_run_killed_while_replacing_is_recovered_by_the_next_claim(wrote, tmp_path):
    with claim_out_dir(tmp_path, "modes"):
        (tmp_path / "modes.h5").write_bytes(b"first")
    killed = subprocess.run([sys.executable, "-c", KILLED, str(tmp_path), wrote], check=False)
    assert killed.returncode == 9 and (tmp_path / REPLACED_NAME).is_dir()
    assert read_marker(tmp_path)["replaced"] == ["modes.h5"]  # the record says what is aside
    if wrote == "nothing":  # the next claim finds the earlier, finished run back in place
        with (
            pytest.raises(CaseError, match="finished 'modes' run"),
            claim_out_dir(tmp_path, "modes"),
        ):
            pass
        assert (tmp_path / "modes.h5").read_bytes() == b"first"
    else:  # the killed run's file is its own: the next --overwrite replaces it
        with claim_out_dir(tmp_path, "modes", overwrite=True):
            assert tree(tmp_path) == {REPLACED_NAME + "/", REPLACED_NAME + "/static.h5",
                                      REPLACED_NAME + "/" + MARKER_NAME}  # fmt: skip
    assert not (tmp_path / REPLACED_NAME / "modes.h5").exists()


def test_a_move_that_fails_half_way_puts_the_earlier_run_back(tmp_path, monkeypatch):
    import flexwing.io.outdir as outdir

    with claim_out_dir(tmp_path, "modes"):
        for name in ("a.vtu", "b.vtu", "modes.h5"):
            (tmp_path / name).write_bytes(name.encode())
    marker = (tmp_path / MARKER_NAME).read_text()
    calls, real_rename = [], os.rename

    def rename(src, dst):  # the third rename fails once (the move of modes.h5)
        calls.append(src)
        if len(calls) == 3:
            raise OSError(28, "No space left on device", str(src))
        real_rename(src, dst)

    monkeypatch.setattr(outdir.os, "rename", rename)
    with pytest.raises(outdir.OutputError), claim_out_dir(tmp_path, "static", overwrite=True):
        pass
    monkeypatch.undo()
    assert len(calls) == 5  # two moved aside, the third failed, two put back
    assert tree(tmp_path) == {"a.vtu", "b.vtu", "modes.h5"}
    assert (tmp_path / MARKER_NAME).read_text() == marker
