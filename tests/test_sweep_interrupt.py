"""Ctrl-C and SIGKILL of a real ``python -m flexwing sweep`` process, then resume (issue 14,
item 11): the interrupted sweep stops promptly with exit status 130 and keeps its finished
points; the resumed sweep is bit-identical to one that was never interrupted."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("dask.distributed")
pytest.importorskip("xarray")
pytest.importorskip("h5netcdf")

from flexwing.sweep import SweepInterrupted, load_sweep, read_point, run_sweep  # noqa: E402

# four flutter points of about 1 s each on one worker: the first is written while three are
# still to do, so the signal arrives mid-sweep; the dense eigensolvers make them reproducible
SWEEP = ["sweep", "ricketts-doggett", "--analysis", "flutter", "--param", "sweep_deg=0,-5,-10,-15"]
SWEEP += ["--set", "n_elements=6", "--set", "m_chordwise=3", "--option", "speeds=10:150:2"]
SWEEP += ["--option", "n_modes=4", "--option", "wake_chords=3", "--no-save-statespace"]
SWEEP += ["--workers", "1", "--no-progress", "--json"]
SINGLE_THREADED = {k: "1" for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}
GENEROUS_S = 300  # a bound on a hung process, not a measurement: the machine may be loaded


def _env() -> dict[str, str]:
    return {**os.environ, **SINGLE_THREADED, "NUMBA_NUM_THREADS": "1"}


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)  # not ignored, whatever the test runner's is


def _start(out: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "flexwing", *SWEEP, "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=_env(),
        start_new_session=True,  # its own process group: the workers are killed with it
        preexec_fn=_default_sigint,
    )


def _run(out: Path) -> dict:
    done = subprocess.run(
        [sys.executable, "-m", "flexwing", *SWEEP, "--out", str(out)],
        capture_output=True,
        text=True,
        env=_env(),
        timeout=GENEROUS_S,
    )
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def _points(out: Path) -> list[Path]:
    return sorted((out / "points").glob("[!.]*.json"))


def _wait_for_first_point(proc: subprocess.Popen, out: Path) -> None:
    deadline = time.monotonic() + GENEROUS_S
    while not _points(out):
        assert proc.poll() is None, f"the sweep ended before its first point: {proc.stderr.read()}"
        assert time.monotonic() < deadline, "no point written"
        time.sleep(0.05)


def _stop_group(proc: subprocess.Popen) -> None:
    """Kill what is left of the sweep this test started (its process group)."""
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("uninterrupted")
    assert _run(out)["n_computed"] == 4
    return out


def _assert_same_sweep(out: Path, reference: Path) -> None:
    """Every output bit-identical (NaN where the reference has NaN), the table byte for byte."""
    got, ref = load_sweep(out), load_sweep(reference)
    assert set(got.data_vars) == set(ref.data_vars)
    for name in ref.data_vars:
        a, b = got[name].values, ref[name].values
        if a.dtype.kind == "f":
            assert np.array_equal(a, b, equal_nan=True), name
        else:
            assert (a == b).all(), name
    assert (out / "summary.csv").read_bytes() == (reference / "summary.csv").read_bytes()


def test_ctrl_c_stops_the_sweep_keeps_points_and_resumes_bit_identical(tmp_path, uninterrupted):
    out = tmp_path / "out"
    proc = _start(out)
    try:
        _wait_for_first_point(proc, out)
        os.killpg(proc.pid, signal.SIGINT)  # as Ctrl-C in a terminal: the workers too
        _, err = proc.communicate(timeout=60)
    finally:
        _stop_group(proc)
    # before the fix: click's "Aborted!" and exit 1, or (once in four) swallowed and exit 0
    assert proc.returncode == 130, err
    assert "interrupted" in err and len(err.strip().splitlines()) == 1
    kept = _points(out)
    assert 1 <= len(kept) and all(read_point(p)["status"] == "done" for p in kept)
    resumed = _run(out)
    assert resumed["n_reused"] == len(kept) and resumed["n_computed"] == 4 - len(kept)
    _assert_same_sweep(out, uninterrupted)


def test_sigkill_then_resume_is_bit_identical(tmp_path, uninterrupted):
    out = tmp_path / "out"
    proc = _start(out)
    try:
        _wait_for_first_point(proc, out)
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=60)
    finally:
        _stop_group(proc)
    kept = [p for p in _points(out) if read_point(p) is not None]
    assert kept, "the finished point was lost"
    resumed = _run(out)  # the dead run's lock went with it; its points are reused
    assert resumed["n_reused"] == len(kept)
    _assert_same_sweep(out, uninterrupted)


def test_ctrl_c_stops_an_inline_sweep_after_the_point_in_flight(tmp_path):
    """In-process (scheduler "inline"): the point running at Ctrl-C finishes and is kept, no
    later point starts (before the fix every remaining point ran, then SweepInterrupted)."""
    runs = []

    def toy(aircraft, options):
        runs.append(1)
        if len(runs) == 1:
            os.kill(os.getpid(), signal.SIGINT)  # as Ctrl-C, in the middle of the first point
        return {"x": float(len(runs))}

    runner = signal.signal(signal.SIGINT, signal.default_int_handler)  # not ignored
    try:
        with pytest.raises(SweepInterrupted):
            run_sweep("ricketts-doggett", toy, {"n_elements": [4, 5, 6, 7]}, tmp_path / "out",
                      scheduler="inline")  # fmt: skip
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    finally:
        signal.signal(signal.SIGINT, runner)
    assert len(runs) == 1
    kept = _points(tmp_path / "out")
    assert len(kept) == 1 and read_point(kept[0])["status"] == "done"


def test_ctrl_c_in_the_last_step_of_a_march_in_an_inline_point_keeps_that_point(tmp_path):
    """A point that marches (a user's analysis) hit by Ctrl-C in its march's last step: the
    march returns whole, the sweep keeps the point and starts no other (was: the march raised
    and the finished point was lost, "0 of 4 points are kept")."""
    from types import SimpleNamespace

    from flexwing.run.march import MarchFiles, march

    runs = []

    def step(m):
        if len(runs) == 1 and m.k + 1 == 5:
            signal.raise_signal(signal.SIGINT)  # as Ctrl-C, in the first point's last step
        return SimpleNamespace(k=m.k + 1, state=None, uv=None), None, 1, [0.0], 1

    def marching(aircraft, options):
        runs.append(1)
        m0 = SimpleNamespace(k=0, state=None, uv=None)
        m = march(m0, 5, 0.1, step, lambda m, *a: {"time_s": m.k * 0.1}, lambda m: {}, [], [],
                  MarchFiles(None, None, {}, {}), None)  # fmt: skip
        return {"steps": float(m.k)}

    runner = signal.signal(signal.SIGINT, signal.default_int_handler)  # not ignored
    try:
        with pytest.raises(SweepInterrupted, match="1 of 4 points are kept"):
            run_sweep("ricketts-doggett", marching, {"n_elements": [4, 5, 6, 7]},
                      tmp_path / "out", scheduler="inline")  # fmt: skip
    finally:
        signal.signal(signal.SIGINT, runner)
    assert len(runs) == 1
    kept = _points(tmp_path / "out")
    assert len(kept) == 1 and read_point(kept[0])["status"] == "done"


def test_the_shutdown_window_silences_dasks_loggers_and_gives_their_levels_back():
    """While a local cluster closes, a heartbeat or comm error logged by Dask (or tornado,
    asyncio) reaches no handler; after it, the loggers have their own levels again."""
    import logging

    from flexwing import sweep

    seen = []
    handler = logging.Handler()
    handler.emit = seen.append
    dask_root, client = logging.getLogger("distributed"), logging.getLogger("distributed.client")
    before = dask_root.level, client.level
    client.setLevel(logging.WARNING)  # a child with its own level, as Dask's config sets some
    dask_root.addHandler(handler)
    try:
        with sweep._quiet_shutdown():
            logging.getLogger("distributed.worker").error("during heartbeat")
            client.critical("comm closed")
            logging.getLogger("distributed.not.made.before").error("a logger made in the window")
            assert logging.getLogger("tornado.application").getEffectiveLevel() > logging.CRITICAL
            assert logging.getLogger("asyncio").getEffectiveLevel() > logging.CRITICAL
        assert seen == []
        assert client.level == logging.WARNING and dask_root.level == before[0]
        logging.getLogger("distributed.worker").error("a real error")
        assert [r.getMessage() for r in seen] == ["a real error"]
    finally:
        dask_root.removeHandler(handler)
        client.setLevel(before[1])


def test_a_heartbeat_cut_short_by_the_local_clusters_close_prints_nothing(
    tmp_path, monkeypatch, capfd
):
    """The scheduler answers no worker heartbeat (as a loaded sweep process answers late): the
    worker's heartbeat is in flight when its close stops its comms, every run. The sweep's end
    prints nothing (before the fix: "distributed.worker - ERROR - Failed to communicate with
    scheduler during heartbeat." and its 30-line traceback, from the worker process)."""
    import asyncio

    from distributed import Scheduler

    plain_init = Scheduler.__init__

    def unanswering(self, *args, **kwargs):
        plain_init(self, *args, **kwargs)

        async def heartbeat_worker(**_):
            await asyncio.sleep(GENEROUS_S)

        self.handlers["heartbeat_worker"] = heartbeat_worker

    monkeypatch.setattr(Scheduler, "__init__", unanswering)

    def toy(aircraft, options):
        time.sleep(1.5)  # a worker heartbeats each second: the first is sent during the points
        return {"x": 1.0}

    capfd.readouterr()
    result = run_sweep("ricketts-doggett", toy, {"n_elements": [4, 5]}, tmp_path / "out",
                       n_workers=1, progress=False)  # fmt: skip
    assert not result.failed
    out, err = capfd.readouterr()
    assert err == ""
