"""The processes of a trimmed study share what each would build alike (issue 19): the start
stiffness of the trim continuation built block by block by whoever claims a block first, and
the worker pool started on a thread while this process trims, and a dropped study's folder of
models removed at once (no reference cycle through a done callback)."""

from __future__ import annotations

import gc
import os
import threading
from concurrent.futures import Future

import numpy as np

from flexwing.analysis import trimmed
from flexwing.cases.sfw import sfw
from flexwing.coupling.trim import start_aero_stiffness, trim_sweep


def _small():
    return sfw(0.2, n_elements=5, m_chordwise=2)


def test_shared_start_stiffness_is_the_one_built_alone(tmp_path, monkeypatch):
    monkeypatch.setattr(trimmed, "STIFFNESS_BLOCK", 10)  # several blocks on this small mesh
    ac = _small()
    alone = start_aero_stiffness(ac, 30.0, 1.225)
    assert np.array_equal(trimmed._start_stiffness(ac, 1.225, str(tmp_path), 30.0), alone)
    posted = sorted(f for f in os.listdir(tmp_path) if f.endswith(".npy"))
    assert len(posted) == -(-alone.shape[1] // 10)  # every block posted once
    # a second process finds every block claimed and posted: it builds none
    monkeypatch.setattr(trimmed, "start_aero_stiffness", None)
    assert np.array_equal(trimmed._start_stiffness(ac, 1.225, str(tmp_path), 30.0), alone)


def test_a_block_claimed_elsewhere_but_not_posted_is_built_here(tmp_path, monkeypatch):
    monkeypatch.setattr(trimmed, "STIFFNESS_BLOCK", 10)
    ac = _small()
    alone = start_aero_stiffness(ac, 30.0, 1.225)
    open(os.path.join(tmp_path, "K30.0-10.claim"), "w").close()  # the other process's, unposted
    assert np.array_equal(trimmed._start_stiffness(ac, 1.225, str(tmp_path), 30.0), alone)
    assert not os.path.exists(os.path.join(tmp_path, "K30.0-10.npy"))  # its claimant posts it


def test_start_stiffness_at_another_speed_is_the_same_per_pascal():
    ac = _small()
    a, b = start_aero_stiffness(ac, 30.0), start_aero_stiffness(ac, 60.0)
    # steady VLM loads scale with q at fixed geometry and incidence: K / q agrees to the
    # forward differences' round-off (step 1e-6 against loads of order 1: ~1e-10 relative)
    assert np.abs(a - b).max() <= 1e-8 * np.abs(a).max()


def test_trim_sweep_with_a_given_start_stiffness_is_the_same_trim():
    ac = _small()
    speeds = [30.0, 34.0]
    own = trim_sweep(ac, speeds)
    given = trim_sweep(ac, speeds, aero_stiffness_1pa=start_aero_stiffness(ac, 30.0))
    for a, b in zip(own, given, strict=True):
        assert a.alpha_deg == b.alpha_deg and a.thrust_N == b.thrust_N  # the same K_a1


def test_worker_runs_are_submitted_while_this_process_builds_its_own(monkeypatch):
    """The pool's start (a forkserver's imports) is waited for on a thread, not by this
    process, which builds its own run while the submission is still pending."""
    here = threading.get_ident()
    entered, go, returned = threading.Event(), threading.Event(), threading.Event()
    pending = []  # at the start of this process's run: submit entered and not returned

    class _Starting:
        def submit(self, fn, *args):
            entered.set()
            if threading.get_ident() != here:  # held until this process builds (here it
                go.wait(60)  # would wait on itself: the test fails at once instead)
            returned.set()
            return _Done()

    class _Done:
        def result(self, timeout=None):
            return []

    chunk = trimmed._trimmed_chunk

    def own_run(*args, **kw):  # only this process's run is built: _Starting runs nothing
        pending.append(entered.wait(60) and not returned.is_set())
        go.set()
        return chunk(*args, **kw)

    monkeypatch.setattr(trimmed, "_pool", lambda n: _Starting())
    monkeypatch.setattr(trimmed, "_trimmed_chunk", own_run)
    monkeypatch.setattr(trimmed, "_start_method", lambda: "forkserver")  # a slow start
    monkeypatch.setattr(trimmed, "_POOLS", {})  # none running yet
    coming = trimmed._Prebuild(_small(), np.array([30.0, 36.0]), 1.225, 4,
                               (2.0, 0.01, 2, 0, ()), 2)  # fmt: skip
    assert pending == [True] and coming._future(0) is not None and returned.is_set()
    assert list(coming.here) == [30.0]  # its own run built meanwhile


def test_a_dropped_study_removes_its_model_folder_at_once(monkeypatch):
    """A worker run's done callback holds no reference to the study (no cycle future ->
    callback -> study): dropped, its finalize removes the folder of models at once, not at
    the next garbage collection."""
    running = Future()  # a worker run not ended: its callbacks are kept

    class _Pool:
        def submit(self, fn, *args):
            return running

    monkeypatch.setattr(trimmed, "_pool", lambda n: _Pool())
    monkeypatch.setattr(trimmed, "_start_method", lambda: "fork")  # submitted here, no thread
    monkeypatch.setattr(trimmed, "_POOLS", {})
    monkeypatch.setattr(trimmed, "_trimmed_chunk", lambda *a, **kw: [])  # no run needed
    gc.disable()
    try:
        coming = trimmed._Prebuild(_small(), np.array([30.0, 36.0]), 1.225, 4,
                                   (2.0, 0.01, 2, 0, ()), 2)  # fmt: skip
        folder = coming.folder
        assert os.path.isdir(folder) and running._done_callbacks
        del coming
        assert not os.path.exists(folder)
    finally:
        gc.enable()
    running.set_result([])  # the run ends after the study: its time still stamped harmlessly


def test_workers_fork_until_numba_has_started_its_threads(monkeypatch):
    monkeypatch.setattr(trimmed, "_numba_threads_started", lambda: False)
    assert trimmed._start_method() == "fork" and trimmed._quick_start(7)
    monkeypatch.setattr(trimmed, "_numba_threads_started", lambda: True)
    assert trimmed._start_method() == "forkserver" and not trimmed._quick_start(7)


FORKED = """
import json
import numpy as np
from flexwing.analysis import trimmed
from flexwing.cases.sfw import sfw
from flexwing.threads import blas_threads
ac = sfw(0.2, n_elements=5, m_chordwise=2)
trimmed.start_workers(2)  # as free_flight_stability: forked before numba starts its threads
with blas_threads(1):
    built = trimmed.prebuilt(ac, np.array([30.0, 34.0, 38.0]), 1.225, 4, (2.0, 0.01, 2, 0, ()),
                             2)
print(trimmed._POOLS[1]._mp_context.get_start_method())
print(json.dumps([built[V][0].alpha_deg for V in sorted(built)]))
"""


def test_forked_workers_build_the_serial_trims():
    """A fresh process forks its worker (``start_workers`` before numba's threads start): the
    study runs and its trims are the serial ones bit for bit (JSON floats: repr)."""
    import json
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-c", FORKED], capture_output=True, text=True,
                         timeout=600, check=True).stdout.split("\n")  # fmt: skip
    assert out[0] == "fork"
    ac = _small()
    serial = trimmed.prebuilt(ac, np.array([30.0, 34.0, 38.0]), 1.225, 4,
                              (2.0, 0.01, 2, 0, ()), 1)  # fmt: skip
    assert json.loads(out[1]) == [serial[V][0].alpha_deg for V in sorted(serial)]


def test_an_out_dir_is_released_while_a_forked_worker_lives(tmp_path):
    """A forked worker holds a copy of every descriptor, the out-dir lock's among them: the
    run's end unlocks it (a second run into the folder is not refused while the pool lives)."""
    import multiprocessing

    from flexwing.io.outdir import claim_out_dir

    ctx = multiprocessing.get_context("fork")
    go = ctx.Event()
    with claim_out_dir(tmp_path / "out", "test"):
        worker = ctx.Process(target=go.wait, args=(60,))
        worker.start()
    try:
        with claim_out_dir(tmp_path / "out", "test", overwrite=True):
            pass
    finally:
        go.set()
        worker.join()
