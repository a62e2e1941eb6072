"""A Ctrl-C in a ``flexwing simulate`` run's last step (a real process): the run stops with a
non-zero exit status, its history and checkpoint complete, and ``--resume`` writes the rest,
the history bit-identical to a run never interrupted (was: the Ctrl-C dropped, exit status 0).

The child process sends SIGINT to itself in the middle of its last step (its march's step
wrapped), so the signal arrives there on any machine, however slow or loaded."""

import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from flexwing.io.history import read_checkpoint, read_history

ELBOW = str(Path(__file__).parents[2] / "examples" / "elbow_cantilever.toml")
ENV = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
       "MKL_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1"}  # fmt: skip
RUNS = {  # 10 steps each: the structural elbow, a coarse coupled Ricketts-Doggett wing
    "structural": ["simulate", ELBOW, "--time", "0.5", "--no-progress"],
    "aeroelastic": ["simulate", "ricketts-doggett", "--set", "n_elements=4", "--set",
                    "m_chordwise=2", "--speed", "20", "--time", "0.01", "--dt", "0.001",
                    "--no-progress"],
}  # fmt: skip
CTRL_C_IN_THE_LAST_STEP = """
import signal, sys
import flexwing.coupling.dynamic
import flexwing.structure.body_frame
from flexwing.cli import main
from flexwing.run import march as run


def march(m, n_steps, dt, step, *args, **kw):
    def step_then_ctrl_c(m):
        out = step(m)
        if m.k + 1 == n_steps:
            signal.raise_signal(signal.SIGINT)  # its handler runs before this returns
        return out

    return run.march(m, n_steps, dt, step_then_ctrl_c, *args, **kw)


flexwing.structure.body_frame.march = flexwing.coupling.dynamic.march = march
main(sys.argv[1:], prog_name="flexwing")
"""


def default_sigint() -> None:
    """In the child before exec: SIGINT back to its default action (a test run in the
    background of a non-interactive shell inherits it ignored)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def flexwing(*args: str, ctrl_c: bool = False) -> subprocess.CompletedProcess:
    code = ["-c", CTRL_C_IN_THE_LAST_STEP] if ctrl_c else ["-m", "flexwing"]
    return subprocess.run([sys.executable, *code, *args], env=ENV, capture_output=True,
                          text=True, timeout=900, preexec_fn=default_sigint)  # fmt: skip


@pytest.mark.parametrize("kind", list(RUNS))
def test_ctrl_c_in_the_last_step_stops_the_run_whole_and_resume_finishes_it(kind, tmp_path):
    args = RUNS[kind]
    full, out = tmp_path / "full", tmp_path / "run"
    assert flexwing(*args, "--out", str(full)).returncode == 0
    stopped = flexwing(*args, "--out", str(out), ctrl_c=True)
    assert stopped.returncode == 130, stopped.stderr  # Ctrl-C's status, not click's 1
    said = "flexwing: interrupted in the last step, 10: the history and the checkpoint are complete"
    assert stopped.stderr.splitlines() == [f"{said} (resume writes the rest)"], stopped.stderr
    assert read_checkpoint(out / "history.h5.checkpoint.h5")["step"] == 10
    resumed = flexwing(*args, "--out", str(out), "--resume")
    assert resumed.returncode == 0, resumed.stderr
    a, b = read_history(out / "history.h5"), read_history(full / "history.h5")
    assert len(b["time_s"]) == 11 and set(a) == set(b)
    for key in b:
        assert np.array_equal(a[key], b[key]), key
    assert sorted(p.name for p in out.iterdir()) == sorted(p.name for p in full.iterdir())
