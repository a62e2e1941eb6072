"""``python -m flexwing.cli.sweep`` runs the command as ``flexwing sweep`` does, through the
group's handling (cli.core.run_alone): a usage error is one line and exit status 2, Ctrl-C one
line and exit status 130 (was click's usage block, and "Aborted!" with exit status 1; before
that the entry called the command before the module had defined what it calls)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ENTRY = [sys.executable, "-m", "flexwing.cli.sweep"]
# flutter points of about 1 s each, in this process: the signal arrives mid-sweep
SWEEP = ["ricketts-doggett", "--analysis", "flutter", "--param", "sweep_deg=0,-5,-10,-15"]
SWEEP += ["--set", "n_elements=6", "--set", "m_chordwise=3", "--option", "speeds=10:150:2"]
SWEEP += ["--option", "n_modes=4", "--option", "wake_chords=3", "--no-save-statespace"]
SWEEP += ["--scheduler", "inline", "--no-progress", "--json"]
THREADS = {k: "1" for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}
GENEROUS_S = 300  # a bound on a hung process, not a measurement: the machine may be loaded


def _flexwing_lines(stderr: str) -> list[str]:
    """stderr without runpy's warning that the package imported the module before -m ran it."""
    return [line for line in stderr.splitlines() if "runpy" not in line and line.strip()]


def test_a_usage_error_of_the_module_entry_is_one_line():
    r = subprocess.run([*ENTRY, "ricketts-doggett", "--bogus"], capture_output=True, text=True,
                       timeout=GENEROUS_S)  # fmt: skip
    assert r.returncode == 2, r.stderr
    assert _flexwing_lines(r.stderr) == [
        "flexwing: error: No such option '--bogus'. Did you mean '--out'?"
    ]


def test_ctrl_c_of_the_module_entry_is_one_line_and_exit_130(tmp_path: Path):
    for module in ("dask.distributed", "xarray", "h5netcdf"):  # the sweep extra
        pytest.importorskip(module)
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [*ENTRY, *SWEEP, "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True, env={**os.environ, **THREADS, "NUMBA_NUM_THREADS": "1"},
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),  # not ignored
    )  # fmt: skip
    try:
        deadline = time.monotonic() + GENEROUS_S
        while not list((out / "points").glob("[!.]*.json")):
            assert proc.poll() is None, f"ended before its first point: {proc.stderr.read()}"
            assert time.monotonic() < deadline, "no point written"
            time.sleep(0.05)
        proc.send_signal(signal.SIGINT)  # as Ctrl-C
        _, err = proc.communicate(timeout=GENEROUS_S)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, err
    (line,) = _flexwing_lines(err)
    assert line.startswith("flexwing: ") and "interrupted" in line, err
