"""Interrupted and failed ``flexwing simulate`` runs keep their work (issue 14, items 10 and 6).

A real ``python -m flexwing simulate`` process is stopped by SIGINT (Ctrl-C) or SIGKILL once its
first checkpoint exists, then continued with ``--resume``: the final history is bit-identical
to an uninterrupted run (the checkpoint holds the marching state exactly, and a step depends
only on it). A step that fails leaves the folder with the history up to the last good step and
one line on stderr (exit 2). Was: a structural run wrote nothing until the end and refused
--resume; a rerun over a finished run was not refused; ``--dt 1e-9`` started an unbounded run.
"""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from flexwing.cli import main
from flexwing.coupling import dynamic as aeroelastic
from flexwing.io.history import read_checkpoint, read_history
from flexwing.structure.body_frame import RECORDS

ELBOW = str(Path(__file__).parents[2] / "examples" / "elbow_cantilever.toml")
ENV = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
       "MKL_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1"}  # fmt: skip
# 100 steps of the elbow, checkpoints every 5: the first exists long before the end
STRUCTURAL = ["simulate", ELBOW, "--time", "5", "--checkpoint-every", "5", "--no-progress"]
# 100 coupled steps (beam + UVLM) of a coarse Ricketts-Doggett wing at 20 m/s
AEROELASTIC = ["simulate", "ricketts-doggett", "--set", "n_elements=4", "--set", "m_chordwise=2",
               "--speed", "20", "--time", "0.1", "--dt", "0.001", "--checkpoint-every", "5",
               "--vtk-every", "1000", "--no-progress"]  # fmt: skip
RUNS = {  # the command, its history records and monitors
    "structural": (STRUCTURAL, RECORDS, ["tip_displacement", "elbow_displacement"]),
    "aeroelastic": (AEROELASTIC, aeroelastic.RECORDS, ["tip"]),
}


def flexwing(*args: str, **kw) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "flexwing", *args]
    return subprocess.run(cmd, env=ENV, capture_output=True, text=True, timeout=900, **kw)


def default_sigint() -> None:
    """In the child before exec: SIGINT back to its default action."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def interrupted(args: list[str], out: Path, sig: int) -> int:
    """Start ``flexwing ARGS --out OUT``, send ``sig`` once its first checkpoint exists (it
    must still be running then) and return its exit status."""
    cmd = [sys.executable, "-m", "flexwing", *args, "--out", str(out)]
    # SIGINT as a terminal's Ctrl-C gives it: a test run started in the background of a
    # non-interactive shell inherits SIGINT ignored, and the child would then finish its run
    proc = subprocess.Popen(cmd, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            preexec_fn=default_sigint)  # fmt: skip
    ckpt = out / "history.h5.checkpoint.h5"
    deadline = time.monotonic() + 600
    while not ckpt.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    assert proc.poll() is None, proc.communicate()
    proc.send_signal(sig)
    proc.communicate(timeout=300)
    return proc.returncode


@pytest.fixture(scope="module", params=list(RUNS))
def uninterrupted(request, tmp_path_factory):
    """(kind, history of the run without interruption)."""
    out = tmp_path_factory.mktemp("uninterrupted") / "run"
    r = flexwing(*RUNS[request.param][0], "--out", str(out))
    assert r.returncode == 0, r.stderr
    return request.param, read_history(out / "history.h5")


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL], ids=["SIGINT", "SIGKILL"])
def test_interrupted_run_resumes_bit_identical(sig, uninterrupted, tmp_path):
    kind, full = uninterrupted
    args, records, monitors = RUNS[kind]
    out = tmp_path / "run"
    assert interrupted(args, out, sig) == (130 if sig == signal.SIGINT else -signal.SIGKILL)
    done = read_checkpoint(out / "history.h5.checkpoint.h5", records=records)["step"]
    assert 5 <= done < 100  # stopped in the middle, a checkpoint kept
    again = flexwing(*args, "--out", str(out))  # neither --resume nor --overwrite
    assert again.returncode == 2 and "--resume" in again.stderr, again.stderr
    r = flexwing(*args, "--out", str(out), "--resume")
    assert r.returncode == 0, r.stderr
    resumed = read_history(out / "history.h5")
    for key in [*records, *(f"monitors/{m}" for m in monitors)]:
        assert np.array_equal(resumed[key], full[key]), key


def test_failed_step_leaves_the_history_up_to_the_last_good_step(tmp_path):
    """A load spike at t = 0.25 s: step 5 fails; DIR holds steps 0..4 and the error is one line
    with the residuals (was: nothing written, the folder never created)."""
    case = tmp_path / "spike.toml"
    text = (
        Path(ELBOW)
        .read_text()
        .replace(
            "load_history = [[0.0, 0.0], [1.0, 1.0], [2.0, 0.0]]",
            "load_history = [[0.0, 0.0], [0.2, 0.0], [0.25, 1.0e7]]",
        )
    )
    case.write_text(text)
    out = tmp_path / "run"
    r = CliRunner().invoke(main, ["simulate", str(case), "--time", "1", "--no-progress",
                                  "--out", str(out)])  # fmt: skip
    assert r.exit_code == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "dynamic step 5" in lines[0] and "last residuals" in lines[0]
    h = read_history(out / "history.h5")
    assert np.allclose(h["time_s"], [0.0, 0.05, 0.1, 0.15, 0.2])
    assert read_checkpoint(out / "history.h5.checkpoint.h5", records=RECORDS)["failed_step"] == 5


def test_a_finished_run_is_replaced_only_with_overwrite(tmp_path):
    out = str(tmp_path / "run")
    args = ["simulate", ELBOW, "--time", "0.1", "--no-progress", "--out", out]
    assert CliRunner().invoke(main, args).exit_code == 0
    before = (tmp_path / "run" / "history.h5").read_bytes()
    r = CliRunner().invoke(main, args)
    assert r.exit_code == 2 and "--overwrite" in r.stderr, r.output
    assert (tmp_path / "run" / "history.h5").read_bytes() == before
    assert CliRunner().invoke(main, [*args, "--overwrite"]).exit_code == 0


def test_a_time_step_far_too_small_is_refused_before_any_work(tmp_path):
    out = tmp_path / "run"
    r = CliRunner().invoke(main, ["simulate", ELBOW, "--dt", "1e-9", "--out", str(out)])
    assert r.exit_code == 2
    line = r.stderr.strip()
    assert line.startswith("flexwing: error: --dt") and "3e+10 time steps" in line, line
    assert "--insist" in line and not out.exists()
