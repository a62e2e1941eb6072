"""--overwrite moves the earlier run's files it did not write into DIR/replaced-<UTC time>/ once
it finishes, and flexwing deletes nothing (io.outdir): the run record lists the files a run
wrote (registered by its writers, with their stats); a failed or interrupted run moves nothing;
a refused claim touches nothing; a user's file (in DIR, in a run's sub-folder, saved during a
run, edited since, the case file) is never moved, nor a file in a nested run's folder; a
sweep's kept points stay."""

import json
import os
import subprocess
import sys
from pathlib import Path

import h5py
import pytest
from click.testing import CliRunner

from flexwing.cli import main
from flexwing.errors import CaseError
from flexwing.io.outdir import MARKER_NAME, REPLACED_PREFIX, claim_out_dir, read_marker
from flexwing.written import note_read, note_written

SMALL = ["--set", "n_elements=4"]
CASE = Path(__file__).resolve().parents[2] / "examples" / "ricketts_doggett.toml"


def tree(d: Path) -> dict[str, bytes]:
    """Every file under ``d`` but the lock, the marker and the replaced-* folders: its bytes."""
    return {
        p.relative_to(d).as_posix(): p.read_bytes()
        for p in sorted(d.rglob("*"))
        if p.is_file()
        and not p.name.startswith(".flexwing")
        and not p.relative_to(d).parts[0].startswith(REPLACED_PREFIX)
    }


def replaced(d: Path) -> list[Path]:
    return sorted(d.glob(REPLACED_PREFIX + "*"))


def run(*args: str, code: int = 0):
    r = CliRunner().invoke(main, list(args))
    assert r.exit_code == code, (r.output, r.stderr, r.exception)
    return r


def write(d: Path, *names: str, text: str = "first") -> None:
    """Files written by this process and registered (as a run's writers do), with ``text``."""
    for name in names:
        (d / name).parent.mkdir(parents=True, exist_ok=True)
        (d / name).write_text(f"{text} {name}")
        note_written(d / name)


def save_by_another_process(path: Path, text: str) -> None:
    """A file saved by someone else (an editor, a shell) while the run holds the folder."""
    code = "import sys; open(sys.argv[1], 'w').write(sys.argv[2])"
    subprocess.run([sys.executable, "-c", code, str(path), text], check=True)


def test_two_modes_over_six_through_the_cli_leave_the_fresh_runs_files(tmp_path):
    """The issue: modes 3-6 of the earlier run no longer sit beside the new files; they are
    moved, with their paths, into one replaced-* folder; a user's note in modes_vtk/ stays."""
    d, fresh = tmp_path / "D", tmp_path / "fresh"
    run("modes", "ricketts-doggett", *SMALL, "--out", str(d))
    six = tree(d)
    assert "modes_vtk/mode_06.pvd" in six and read_marker(d)["files"] == sorted(six)
    (d / "modes_vtk" / "note.txt").write_text("mine")  # case 3: a user file in a run's folder
    r = run("modes", "ricketts-doggett", *SMALL, "--modes", "2", "--out", str(d), "--overwrite")
    run("modes", "ricketts-doggett", *SMALL, "--modes", "2", "--out", str(fresh))
    assert set(tree(d)) == set(tree(fresh)) | {"modes_vtk/note.txt"}
    assert (d / "modes_vtk" / "note.txt").read_text() == "mine"
    [folder] = replaced(d)
    stale = sorted(set(six) - set(tree(fresh)))
    assert stale and all(n.startswith("modes_vtk/") and "mode_0" in n for n in stale)
    assert tree(folder) == {n: six[n] for n in stale}  # moved whole, under their paths
    line = f"moved {len(stale)} files of the earlier 'modes' run that this run did not write to"
    assert line in r.stderr and str(folder) in r.stderr and "nothing is deleted" in r.stderr
    marker = read_marker(d)
    assert marker["files"] == sorted(tree(fresh)) and "note.txt" not in str(marker["files"])
    assert marker["replaced"] == {"folder": folder.name + "/", "files": len(stale),
                                  "command": "modes"}  # fmt: skip


def test_a_run_interrupted_through_the_cli_after_its_first_write_moves_nothing(
    tmp_path, monkeypatch
):
    """Case 1: Ctrl-C after modes.h5 of the new run is written: every other file of the
    earlier run is where it was, byte for byte; the next --overwrite that finishes moves them."""
    import flexwing.io.outputs as outputs

    d = tmp_path / "D"
    run("modes", "ricketts-doggett", *SMALL, "--out", str(d))
    six = tree(d)

    def interrupted(out, aircraft, result):
        (Path(out) / "modes.png").write_bytes(b"half a figure")
        note_written(Path(out) / "modes.png")  # as flexwing's writers register theirs
        raise KeyboardInterrupt

    monkeypatch.setitem(outputs.WRITERS, "modes", interrupted)
    r = CliRunner().invoke(main, ["modes", "ricketts-doggett", *SMALL, "--modes", "2",
                                  "--out", str(d), "--overwrite"])  # fmt: skip
    assert r.exit_code != 0 and (d / "modes.png").read_bytes() == b"half a figure"
    after = tree(d)
    assert {n: after[n] for n in six if n not in ("modes.h5", "modes.png")} == {
        n: b for n, b in six.items() if n not in ("modes.h5", "modes.png")
    }
    assert replaced(d) == [] and "moved" not in r.stderr
    marker = read_marker(d)
    assert marker["status"] == "failed" and marker["files"] == ["modes.h5", "modes.png"]
    assert "modes_vtk/mode_06.pvd" in marker["replacing"]["files"]
    monkeypatch.undo()
    run("modes", "ricketts-doggett", *SMALL, "--modes", "2", "--out", str(d), "--overwrite")
    assert "modes_vtk/mode_06.pvd" not in tree(d)
    assert "modes_vtk/mode_06.pvd" in tree(replaced(d)[0])


@pytest.mark.parametrize("error", [KeyboardInterrupt, CaseError, OSError])
def test_a_failed_or_interrupted_overwrite_moves_nothing(error, tmp_path):
    """Case 1 in the claim: the run fails after its first write; the earlier run's other files
    stay and are listed for the next --overwrite, which moves them when it finishes."""
    with claim_out_dir(tmp_path, "modes"):
        write(tmp_path, "modes.h5", "modes_vtk/mode_06.vtu", "modes.png")
    exc = CaseError("x", 1, "y") if error is CaseError else error()
    with pytest.raises(error), claim_out_dir(tmp_path, "static", overwrite=True):
        write(tmp_path, "modes.h5", text="second")
        raise exc
    assert tree(tmp_path) == {"modes.h5": b"second modes.h5", "modes.png": b"first modes.png",
                              "modes_vtk/mode_06.vtu": b"first modes_vtk/mode_06.vtu"}  # fmt: skip
    assert replaced(tmp_path) == []
    marker = read_marker(tmp_path)
    assert marker["status"] == "failed" and marker["files"] == ["modes.h5"]
    assert marker["replacing"]["files"] == ["modes.png", "modes_vtk/mode_06.vtu"]
    with claim_out_dir(tmp_path, "static", overwrite=True):
        write(tmp_path, "static.h5", text="third")
    assert tree(tmp_path) == {"static.h5": b"third static.h5"}
    assert set(tree(replaced(tmp_path)[0])) == {"modes.h5", "modes.png", "modes_vtk/mode_06.vtu"}


KILLED = """
import os, sys
from flexwing.io.outdir import claim_out_dir
with claim_out_dir(sys.argv[1], "static", overwrite=True):
    open(os.path.join(sys.argv[1], "static.h5"), "w").write("half")
    os._exit(9)
"""

HOLD = """
import sys, time
from flexwing.io.outdir import claim_out_dir
with claim_out_dir(sys.argv[1], "modes"):
    print("held", flush=True)
    sys.stdin.readline()
"""


def test_a_refused_claim_moves_nothing(tmp_path):
    """Case 2: a run killed mid-way, then claims refused (no --overwrite; the folder held by
    another run, even with --overwrite): every file stays where it is."""
    with claim_out_dir(tmp_path, "modes"):
        write(tmp_path, "modes.h5", "modes_vtk/mode_06.vtu")
    killed = subprocess.run([sys.executable, "-c", KILLED, str(tmp_path)], check=False)
    assert killed.returncode == 9
    before, marker = tree(tmp_path), read_marker(tmp_path)
    assert marker["status"] == "running" and "replacing" in marker
    with pytest.raises(CaseError, match="interrupted 'static' run"):
        with claim_out_dir(tmp_path, "static"):
            pass
    holder = subprocess.Popen([sys.executable, "-c", HOLD, str(tmp_path / "other")],
                              stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)  # fmt: skip
    try:
        assert holder.stdout.readline() == "held\n"
        write(tmp_path, "other/result.h5")
        inside = tree(tmp_path / "other")
        with pytest.raises(CaseError, match="holds it"):
            with claim_out_dir(tmp_path / "other", "static", overwrite=True):
                pass
        assert tree(tmp_path / "other") == inside
    finally:
        holder.communicate("\n", timeout=30)
    assert tree(tmp_path) == before | {"other/result.h5": b"first other/result.h5"}
    assert read_marker(tmp_path) == marker and replaced(tmp_path) == []


def test_a_killed_runs_listed_files_move_and_the_rest_is_named(tmp_path, capsys):
    """The next --overwrite after a kill: the earlier finished run's files (kept in the killed
    run's record) move; the killed run's own (its list never written) are named, not moved."""
    with claim_out_dir(tmp_path, "modes"):
        write(tmp_path, "modes.h5")
    subprocess.run([sys.executable, "-c", KILLED, str(tmp_path)], check=False)
    with claim_out_dir(tmp_path, "modes", overwrite=True):
        write(tmp_path, "mode_01.vtu")
    assert set(tree(tmp_path)) == {"mode_01.vtu", "static.h5"}
    assert set(tree(replaced(tmp_path)[0])) == {"modes.h5"}
    err = capsys.readouterr().err
    assert (
        "not part of this run (it did not write them), left in place: 1 file (static.h5): "
        "the earlier 'static' run's record does not list its files" in err
    )


def test_user_files_in_dir_and_in_a_runs_sub_folder_stay(tmp_path):
    """Case 3: the user's files beside the run and inside its sub-folder are never moved; the
    sub-folder stays with them (it is emptied of the earlier run's files only)."""
    with claim_out_dir(tmp_path, "static"):
        write(tmp_path, "static.h5", "static_vtk/beam.vtu", "lattice/one/a.vtu")
    write(tmp_path, "notes.txt", "static_vtk/mine.txt", text="mine")
    with claim_out_dir(tmp_path, "modes", overwrite=True):
        write(tmp_path, "modes.h5", text="second")
    assert tree(tmp_path) == {"modes.h5": b"second modes.h5", "notes.txt": b"mine notes.txt",
                              "static_vtk/mine.txt": b"mine static_vtk/mine.txt"}  # fmt: skip
    assert not (tmp_path / "lattice").exists()  # its folders, emptied, went with the files
    assert set(tree(replaced(tmp_path)[0])) == {"static.h5", "static_vtk/beam.vtu",
                                                "lattice/one/a.vtu"}  # fmt: skip


def test_a_file_saved_during_a_run_is_not_the_runs_and_is_never_moved(tmp_path, capsys):
    """Case 4: a file another process saved in DIR during the run is not in its list (it is in
    'unlisted'); the next --overwrite leaves it, and names it; so does a user's file saved over
    a stale file of the earlier run during an --overwrite."""
    with claim_out_dir(tmp_path, "modes"):
        write(tmp_path, "modes.h5", "modes_vtk/mode_06.vtu")
        save_by_another_process(tmp_path / "notes.txt", "saved while it ran")
        save_by_another_process(tmp_path / "modes_vtk" / "mine.csv", "1,2")
    marker = read_marker(tmp_path)
    assert marker["files"] == ["modes.h5", "modes_vtk/mode_06.vtu"]
    assert marker["unlisted"] == ["modes_vtk/mine.csv", "notes.txt"]
    with claim_out_dir(tmp_path, "static", overwrite=True):
        write(tmp_path, "static.h5")
        save_by_another_process(tmp_path / "modes.h5", "the user's own, saved over it")
    assert tree(tmp_path) == {"static.h5": b"first static.h5",
                              "modes.h5": b"the user's own, saved over it",
                              "notes.txt": b"saved while it ran",
                              "modes_vtk/mine.csv": b"1,2"}  # fmt: skip
    assert set(tree(replaced(tmp_path)[0])) == {"modes_vtk/mode_06.vtu"}
    err = capsys.readouterr().err
    assert "1 file changed since the earlier run wrote them (edited or replaced) (modes.h5)" in err
    assert (
        "left in place: 2 files (modes_vtk/mine.csv, notes.txt): they changed during the "
        "earlier 'modes' run but no flexwing writer registered them" in err
    )
    assert read_marker(tmp_path)["unlisted"] == ["modes.h5"]


def test_the_case_file_in_dir_and_dir_as_dot_are_never_moved(tmp_path, monkeypatch):
    """``modes DIR/case.toml --out DIR`` and ``--out .``: the case stays; DIR stays."""
    d = tmp_path / "D"
    d.mkdir()
    (d / "case.toml").write_bytes(CASE.read_bytes())
    monkeypatch.chdir(d)
    r = run("modes", "case.toml", "--modes", "3", "--out", ".", code=2)  # a folder of files
    assert "files no flexwing run recorded" in r.stderr
    r = run("modes", "case.toml", "--modes", "3", "--out", ".", "--overwrite")
    assert "left in place: 1 file (case.toml): no flexwing run recorded them" in r.stderr
    assert "case.toml" not in read_marker(d)["files"]
    run("modes", str(d / "case.toml"), "--modes", "1", "--out", str(d), "--overwrite")
    run("modes", "case.toml", "--modes", "2", "--out", ".", "--overwrite")
    assert (d / "case.toml").read_bytes() == CASE.read_bytes() and d.is_dir()
    assert "modes_vtk/mode_02.pvd" in tree(d) and "modes_vtk/mode_03.pvd" not in tree(d)
    assert (
        all("case.toml" not in tree(f) for f in replaced(d)) and len(replaced(d)) == 1
    )  # modes 2-3


def test_a_record_without_a_list_moves_nothing_and_names_the_files(tmp_path, capsys):
    """An earlier run of a flexwing before the list: its files stay, named in one line (the
    entries directly in DIR: a folder by its name, the tree is never walked)."""
    write(tmp_path, "modes.h5", "modes_vtk/mode_05.pvd", text="old")
    (tmp_path / MARKER_NAME).write_text(json.dumps({"command": "modes", "status": "finished"}))
    with claim_out_dir(tmp_path, "modes", overwrite=True):
        write(tmp_path, "modes.h5", text="new")
    assert tree(tmp_path) == {"modes.h5": b"new modes.h5",
                              "modes_vtk/mode_05.pvd": b"old modes_vtk/mode_05.pvd"}  # fmt: skip
    assert replaced(tmp_path) == []
    [line] = capsys.readouterr().err.splitlines()
    assert line.endswith("not part of this run (it did not write them), left in place: 1 folder "
                         "(modes_vtk/): the earlier 'modes' run's record does not "
                         "list its files (a flexwing before the list, or a run killed before "
                         "its end)")  # fmt: skip


def test_a_record_never_moves_a_path_outside_or_through_a_link(tmp_path):
    d, outside = tmp_path / "D", tmp_path / "outside"
    write(outside, "precious.h5", "x/y.h5", text="keep")
    d.mkdir()
    (d / "link").symlink_to(outside, target_is_directory=True)
    (d / "file_link").symlink_to(outside / "precious.h5")
    write(d, "sub/x", text="keep")
    names = ["link/precious.h5", "file_link", "../outside/precious.h5", str(outside / "x/y.h5"),
             "sub", "..", ".", "", "/", MARKER_NAME, 7, None]  # fmt: skip
    (d / MARKER_NAME).write_text(json.dumps({"command": "modes", "status": "finished",
                                             "files": names}))  # fmt: skip
    with claim_out_dir(d, "static", overwrite=True):
        write(d, "static.h5")
    assert tree(outside) == {"precious.h5": b"keep precious.h5", "x/y.h5": b"keep x/y.h5"}
    assert (d / "link").is_symlink() and (d / "file_link").is_symlink()
    assert (d / "sub" / "x").read_text() == "keep sub/x" and replaced(d) == []


def test_two_overwrites_in_one_second_get_two_folders_and_nothing_is_lost(tmp_path):
    for i, name in enumerate(["a.vtu", "b.vtu", "c.vtu"]):
        with claim_out_dir(tmp_path, "modes", overwrite=i > 0):
            write(tmp_path, name, "same.h5", text=str(i))
    assert tree(tmp_path) == {"c.vtu": b"2 c.vtu", "same.h5": b"2 same.h5"}
    folders = replaced(tmp_path)
    assert [set(tree(f)) for f in folders] == [{"a.vtu"}, {"b.vtu"}]


def test_a_file_this_run_reads_is_not_moved(tmp_path, capsys):
    """An input of the run in DIR that an earlier run wrote (a controller) stays, named."""
    with claim_out_dir(tmp_path, "control"):
        write(tmp_path, "controller.npz", "control.json")
    with claim_out_dir(tmp_path, "simulate", overwrite=True):
        (tmp_path / "controller.npz").read_bytes()
        note_read(tmp_path / "controller.npz")  # as flexwing's readers register their inputs
        write(tmp_path, "history.png")
    assert set(tree(tmp_path)) == {"controller.npz", "history.png"}
    assert "1 file read by this process (controller.npz)" in capsys.readouterr().err
    assert read_marker(tmp_path)["replacing"]["files"] == ["controller.npz"]


def test_a_file_opened_outside_python_is_listed_once_named(tmp_path):
    """Only a registered file is the run's: one written unregistered (here by h5py in C) is
    'unlisted', recorded apart and never moved."""
    with claim_out_dir(tmp_path, "simulate"):
        h5py.File(tmp_path / "history.h5", "w").close()
        with h5py.File(tmp_path / "named.h5", "w"):
            note_written(tmp_path / "named.h5")
    marker = read_marker(tmp_path)
    assert marker["files"] == ["named.h5"] and marker["unlisted"] == ["history.h5"]


def test_a_resumed_run_keeps_the_earlier_files_and_moves_nothing(tmp_path):
    with pytest.raises(KeyboardInterrupt), claim_out_dir(tmp_path, "simulate"):
        write(tmp_path, "history.h5.checkpoint.h5", "simulate_vtk/step_000.vtu")
        raise KeyboardInterrupt
    with claim_out_dir(tmp_path, "simulate", resume=True):
        write(tmp_path, "simulate_vtk/step_001.vtu", "history.h5.checkpoint.h5", text="more")
    assert read_marker(tmp_path)["files"] == ["history.h5.checkpoint.h5",
                                              "simulate_vtk/step_000.vtu",
                                              "simulate_vtk/step_001.vtu"]  # fmt: skip
    assert replaced(tmp_path) == [] and len(tree(tmp_path)) == 3


SWEEP = ["sweep", "ricketts-doggett", "--analysis", "modes", "--set", "n_elements=4",
         "--scheduler", "inline", "--no-progress"]  # fmt: skip


def test_a_sweep_keeps_its_points_and_overwrite_rewrites_them_all(tmp_path):
    """(c) a sweep resuming its folder moves nothing (its kept points are its own); with
    --overwrite every point of the grid is written again, so none of them is moved."""
    d = tmp_path / "S"
    run(*SWEEP, "--param", "sweep_deg=0,-15", "--out", str(d))
    first = tree(d)
    run(*SWEEP, "--param", "sweep_deg=0,-15,-30", "--out", str(d))  # resumes: 2 points kept
    resumed = tree(d)
    points = sorted(n for n in first if n.startswith("points/"))
    assert len(points) == 2 and {n: resumed[n] for n in points} == {n: first[n] for n in points}
    assert replaced(d) == [] and set(read_marker(d)["files"]) == set(resumed)
    r = run(*SWEEP, "--param", "sweep_deg=0,-15,-30", "--out", str(d), "--overwrite")
    assert replaced(d) == [] and "moved" not in r.stderr
    assert set(read_marker(d)["files"]) == set(tree(d)) == set(resumed)


def test_a_file_that_cannot_be_moved_stays_named_and_listed(tmp_path, monkeypatch, capsys):
    """A move that fails (an immutable file, another filesystem mounted in DIR): the file
    stays, is named, and is kept in the record for the next --overwrite; the run finishes."""
    import flexwing.io.outdir as outdir

    with claim_out_dir(tmp_path, "modes"):
        write(tmp_path, "a.vtu", "b.vtu")
    real_replace = os.replace

    def replace(src, dst):
        if str(src).endswith("b.vtu"):
            raise OSError(1, "Operation not permitted", str(src))
        real_replace(src, dst)

    monkeypatch.setattr(outdir.os, "replace", replace)
    with claim_out_dir(tmp_path, "static", overwrite=True):
        write(tmp_path, "static.h5")
    monkeypatch.undo()
    assert set(tree(tmp_path)) == {"b.vtu", "static.h5"}
    assert set(tree(replaced(tmp_path)[0])) == {"a.vtu"}
    marker = read_marker(tmp_path)
    assert marker["status"] == "finished" and marker["replacing"]["files"] == ["b.vtu"]
    assert "1 file that could not be moved (b.vtu)" in capsys.readouterr().err


def test_a_resume_of_an_interrupted_overwrite_moves_nothing_and_says_what_is_left(tmp_path, capsys):
    with claim_out_dir(tmp_path, "modes"):
        write(tmp_path, "modes.h5")
    with pytest.raises(KeyboardInterrupt), claim_out_dir(tmp_path, "simulate", overwrite=True):
        write(tmp_path, "history.h5.checkpoint.h5")
        raise KeyboardInterrupt
    with claim_out_dir(tmp_path, "simulate", resume=True):
        write(tmp_path, "history.png")
    assert set(tree(tmp_path)) == {"modes.h5", "history.h5.checkpoint.h5", "history.png"}
    assert replaced(tmp_path) == []
    assert "1 file left for the next --overwrite to move (modes.h5)" in capsys.readouterr().err
    marker = read_marker(tmp_path)
    assert marker["files"] == ["history.h5.checkpoint.h5", "history.png"]
    assert marker["replacing"]["files"] == ["modes.h5"]


def test_an_interrupt_while_moving_keeps_the_finished_run_and_what_is_left(tmp_path, monkeypatch):
    """Ctrl-C while a finished --overwrite moves the earlier files: the run stays "finished"
    with its list (it was "running" without one, so its files were no run's from then on);
    the earlier files not yet moved stay listed, and the next --overwrite moves all of them."""
    import flexwing.io.outdir as outdir

    with claim_out_dir(tmp_path, "modes"):
        write(tmp_path, "a.vtu", "b.vtu", "c.vtu")
    real_replace, moves = os.replace, []

    def replace(src, dst):
        if REPLACED_PREFIX in str(dst):
            moves.append(src)
            if len(moves) == 2:
                raise KeyboardInterrupt
        real_replace(src, dst)

    monkeypatch.setattr(outdir.os, "replace", replace)
    with pytest.raises(KeyboardInterrupt), claim_out_dir(tmp_path, "static", overwrite=True):
        write(tmp_path, "static.h5")
    monkeypatch.undo()
    marker = read_marker(tmp_path)
    assert marker["status"] == "finished" and marker["files"] == ["static.h5"]
    assert set(tree(tmp_path)) == {"static.h5", "b.vtu", "c.vtu"}
    assert set(marker["replacing"]["files"]) >= {"b.vtu", "c.vtu"}
    with claim_out_dir(tmp_path, "modes", overwrite=True):
        write(tmp_path, "d.vtu")
    assert set(tree(tmp_path)) == {"d.vtu"}
    assert {n for f in replaced(tmp_path) for n in tree(f)} == {"a.vtu", "b.vtu", "c.vtu",
                                                                 "static.h5"}  # fmt: skip


def test_python_and_numba_caches_under_dir_are_never_the_runs(tmp_path, monkeypatch):
    """``--out`` a folder holding a source tree or a venv (HOME, a repo's parent): the
    bytecode and numba caches this process writes in its __pycache__ folders while the claim
    is held are not the run's, so a later --overwrite never moves them out of the tree."""
    import importlib

    pkg = tmp_path / "venv" / "r1_cached_pkg"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("X = 1\n")
    monkeypatch.syspath_prepend(str(tmp_path / "venv"))
    monkeypatch.setattr(sys, "dont_write_bytecode", False)
    importlib.invalidate_caches()
    with claim_out_dir(tmp_path, "modes", overwrite=True):
        importlib.import_module("r1_cached_pkg")  # writes __pycache__/__init__.cpython-*.pyc
        write(tmp_path, "venv/r1_cached_pkg/__pycache__/kernel-12.py311.nbi", "modes.h5")
    caches = sorted(n for n in tree(tmp_path) if "__pycache__" in n)
    assert len(caches) == 2 and read_marker(tmp_path)["files"] == ["modes.h5"]
    with claim_out_dir(tmp_path, "static", overwrite=True):
        write(tmp_path, "static.h5")
    assert sorted(n for n in tree(tmp_path) if "__pycache__" in n) == caches


def test_a_record_with_a_nul_in_a_name_is_skipped_not_a_crash(tmp_path):
    """A hand-edited or damaged record ("x\\u0000y": os.lstat raises ValueError, not OSError):
    the name is skipped like any unsafe one; the other listed files move."""
    write(tmp_path, "a.h5", text="old")
    (tmp_path / MARKER_NAME).write_text(json.dumps({"command": "modes", "status": "finished",
                                                    "files": ["a.h5", "x\u0000y"]}))  # fmt: skip
    with claim_out_dir(tmp_path, "static", overwrite=True):
        write(tmp_path, "static.h5")
    assert set(tree(tmp_path)) == {"static.h5"} and set(tree(replaced(tmp_path)[0])) == {"a.h5"}


def test_a_file_edited_or_replaced_after_the_run_stays_named(tmp_path, capsys):
    """The record keeps (size, mtime_ns, inode) of each listed file: one the user edited (same
    inode, new size) or replaced (a new inode) since is theirs now: it stays, named once."""
    with claim_out_dir(tmp_path, "modes"):
        write(tmp_path, "a.vtu", "b.vtu", "c.vtu")
    (tmp_path / "a.vtu").write_text("edited by hand")
    (tmp_path / "b.new").write_text("first b.vtu")  # same bytes and size, another file
    os.replace(tmp_path / "b.new", tmp_path / "b.vtu")
    with claim_out_dir(tmp_path, "static", overwrite=True):
        write(tmp_path, "static.h5")
    assert tree(tmp_path) == {"a.vtu": b"edited by hand", "b.vtu": b"first b.vtu",
                              "static.h5": b"first static.h5"}  # fmt: skip
    assert set(tree(replaced(tmp_path)[0])) == {"c.vtu"}
    err = capsys.readouterr().err
    assert (
        "2 files changed since the earlier run wrote them (edited or replaced) (a.vtu, b.vtu)"
        in err
    )
    assert "replacing" not in read_marker(tmp_path)  # not named again by the next --overwrite


def test_files_in_a_sub_folder_holding_its_own_run_are_left_to_it(tmp_path, capsys):
    """P5: a nested claim lists its own files (not the outer run); a file the outer run listed
    that now lies in a folder with its own run marker is never moved by the outer --overwrite."""
    d = tmp_path / "D"
    with claim_out_dir(d, "flutter"):
        write(d, "flutter.json", "sub/a.vtu")
        with claim_out_dir(d / "case_0", "flutter"):
            write(d, "case_0/vg.png")
    assert read_marker(d)["files"] == ["flutter.json", "sub/a.vtu"]
    assert read_marker(d / "case_0")["files"] == ["vg.png"]
    with claim_out_dir(d / "sub", "static", overwrite=True):  # sub/ is a run's folder now
        write(d, "sub/static.h5")
    with claim_out_dir(d, "modes", overwrite=True):
        write(d, "modes.h5")
    assert set(tree(d)) == {"modes.h5", "sub/a.vtu", "sub/static.h5", "case_0/vg.png"}
    assert set(tree(replaced(d)[0])) == {"flutter.json"}
    assert "1 file in a sub-folder that holds its own run (left to it) (sub/a.vtu)" in (
        capsys.readouterr().err
    )


def test_a_claim_lists_only_the_folders_its_run_wrote_into(tmp_path, monkeypatch):
    """The run's record comes from its writers' registrations and their stats: the tree is
    never walked (``--out ~`` lists HOME's own entries once, never its sub-folders)."""
    import flexwing.io.outdir as outdir

    for i in range(3):
        (tmp_path / "home" / f"dir{i}" / "deep").mkdir(parents=True)
        (tmp_path / "home" / f"dir{i}" / "deep" / "x.txt").write_text("the user's")
    home = tmp_path / "home"
    listed, real_scandir = [], os.scandir

    def scandir(path="."):
        listed.append(os.path.relpath(path, home))
        return real_scandir(path)

    monkeypatch.setattr(outdir.os, "scandir", scandir)
    with claim_out_dir(home, "modes", overwrite=True):
        write(home, "modes.h5", "modes_vtk/mode_01.vtu")
    with claim_out_dir(home, "static", overwrite=True):
        write(home, "static.h5")
    monkeypatch.undo()
    assert set(listed) <= {".", "modes_vtk"}, listed
    assert set(tree(replaced(home)[0])) == {"modes.h5", "modes_vtk/mode_01.vtu"}
    assert all((home / f"dir{i}" / "deep" / "x.txt").is_file() for i in range(3))


def test_a_registration_outside_a_held_folder_does_nothing(tmp_path):
    from flexwing.written import WATCHES

    note_written(tmp_path / "x")
    assert WATCHES == []
    with claim_out_dir(tmp_path / "D", "modes"):
        note_written(tmp_path / "outside.h5")  # not in the held folder: no run's
        write(tmp_path, "D/modes.h5")
    assert read_marker(tmp_path / "D")["files"] == ["modes.h5"]


def test_an_input_read_before_the_claim_is_never_moved(tmp_path, capsys):
    """P1: the controller is loaded before --out is claimed (flutter --free --controller
    C/controller.npz --out C --overwrite): its read is registered all the same, and it stays."""
    with claim_out_dir(tmp_path, "control"):
        write(tmp_path, "controller.npz", "control.json")
    note_read(tmp_path / "controller.npz")
    with claim_out_dir(tmp_path, "flutter", overwrite=True):
        write(tmp_path, "flutter.json")
    assert set(tree(tmp_path)) == {"controller.npz", "flutter.json"}
    assert "1 file read by this process (controller.npz)" in capsys.readouterr().err


def test_the_moved_files_are_named_by_the_run_that_wrote_them(tmp_path, capsys):
    """An interrupted 'modes' --overwrite over a 'divergence' run, then another: the files
    moved are the divergence run's, and the line and the record say so (not 'modes', the
    command of the marker found); files of two runs name both."""
    with claim_out_dir(tmp_path, "divergence"):
        write(tmp_path, "divergence.json", "divergence_fit.png")
    for _ in range(2):  # the second interrupted run keeps the first one's list as it was
        with pytest.raises(KeyboardInterrupt), claim_out_dir(tmp_path, "modes", overwrite=True):
            write(tmp_path, "modes.h5", "modes_vtk/mode_06.vtu")
            raise KeyboardInterrupt
        assert read_marker(tmp_path)["replacing"]["command"] == "divergence"
    capsys.readouterr()
    with claim_out_dir(tmp_path, "modes", overwrite=True):
        write(tmp_path, "modes.h5", "modes_vtk/mode_06.vtu", text="third")
    assert "moved 2 files of the earlier 'divergence' run " in capsys.readouterr().err
    assert read_marker(tmp_path)["replaced"]["command"] == "divergence"
    with pytest.raises(KeyboardInterrupt), claim_out_dir(tmp_path, "static", overwrite=True):
        write(tmp_path, "static.h5")
        raise KeyboardInterrupt
    with claim_out_dir(tmp_path, "flutter", overwrite=True):
        write(tmp_path, "flutter.json")
    err = capsys.readouterr().err
    assert "moved 3 files of the earlier 'modes' and 'static' runs " in err
    assert read_marker(tmp_path)["replaced"]["command"] == "modes, static"


def test_an_overwrite_that_fails_before_writing_leaves_the_earlier_record(tmp_path):
    """A typo in an --overwrite run (its case refused after the claim): the folder stays as it
    was found, the earlier run's record included, so the next command names that run (was:
    'a failed divergence run', its files demoted to 'replacing'); with no earlier record, no
    record is left (the user's files are no run's)."""
    with claim_out_dir(tmp_path / "run", "modes"):
        write(tmp_path / "run", "modes.h5", "modes_vtk/mode_06.vtu")
    before = (tmp_path / "run" / MARKER_NAME).read_bytes()
    with pytest.raises(CaseError), claim_out_dir(tmp_path / "run", "divergence", overwrite=True):
        raise CaseError("n_elements", "n_elements", "a key of the top level")
    assert (tmp_path / "run" / MARKER_NAME).read_bytes() == before
    with pytest.raises(CaseError, match="a finished 'modes' run"):
        with claim_out_dir(tmp_path / "run", "modes"):
            pass
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("mine")
    with pytest.raises(CaseError), claim_out_dir(tmp_path / "mine", "divergence", overwrite=True):
        raise CaseError("n_elements", "n_elements", "a key of the top level")
    assert not (tmp_path / "mine" / MARKER_NAME).exists()
    with pytest.raises(CaseError, match="files no flexwing run recorded"):
        with claim_out_dir(tmp_path / "mine", "modes"):
            pass


def test_a_registration_survives_another_threads_claim_clearing_the_folder_cache(
    tmp_path, monkeypatch
):
    """note_written checked the folder cache, then read it: a claim starting or ending in
    another thread (REAL_FOLDERS.clear()) in between raised KeyError in the writer. The cache
    here forgets every store, as if cleared right after it."""
    from flexwing import written

    class Cleared(dict):
        def __setitem__(self, key, value) -> None:
            pass

    with claim_out_dir(tmp_path, "modes"):
        monkeypatch.setattr(written, "REAL_FOLDERS", Cleared())
        write(tmp_path, "modes.h5")
    assert read_marker(tmp_path)["files"] == ["modes.h5"]
