"""A trimmed study's worker runs in a session of its own where the scheduler shares the cores
between sessions (Linux autogroup), and ends with its parent (issue 19: beside a busy process
of another session, the study's two processes in one session got one session's part)."""

from __future__ import annotations

import multiprocessing
import os
import subprocess
import sys
import time
from concurrent.futures import ProcessPoolExecutor

import pytest

from flexwing.analysis import trimmed

AUTOGROUP_ON = trimmed.sessions_share_cpu()


def test_sessions_share_cpu_reads_the_autogroup_switch(tmp_path):
    switch = tmp_path / "sched_autogroup_enabled"
    switch.write_text("1\n")
    assert trimmed.sessions_share_cpu(str(switch))
    switch.write_text("0\n")
    assert not trimmed.sessions_share_cpu(str(switch))
    assert not trimmed.sessions_share_cpu(str(tmp_path / "absent"))


def test_the_study_pool_starts_its_workers_with_own_session(monkeypatch):
    monkeypatch.setattr(trimmed, "_POOLS", {})
    pool = trimmed._pool(1)
    try:
        assert pool._initializer is trimmed.own_session
    finally:
        pool.shutdown()


def _session_of_worker() -> int:
    return os.getsid(0)


@pytest.mark.skipif(not AUTOGROUP_ON, reason="sessions do not share the cores here")
@pytest.mark.parametrize("share", [True, False])
def test_worker_session_follows_the_rule(monkeypatch, share):
    monkeypatch.setattr(trimmed, "sessions_share_cpu", lambda: share)  # inherited by fork
    ctx = multiprocessing.get_context("fork")
    with ProcessPoolExecutor(1, mp_context=ctx, initializer=trimmed.own_session) as pool:
        sid = pool.submit(_session_of_worker).result()
    assert (sid != os.getsid(0)) is share


_ORPHAN = """
import multiprocessing, os
from concurrent.futures import ProcessPoolExecutor
from flexwing.analysis import trimmed
pool = ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("fork"),
                           initializer=trimmed.own_session)
pid, sid = pool.submit(os.getpid).result(), pool.submit(os.getsid, 0).result()
print(pid, sid, os.getsid(0), flush=True)
os._exit(0)  # no shutdown: the worker is left to its own session
"""


def _state(pid: int) -> str:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0]
    except OSError:
        return "gone"


@pytest.mark.skipif(not AUTOGROUP_ON, reason="sessions do not share the cores here")
def test_a_worker_in_its_own_session_ends_with_its_parent():
    out = subprocess.run([sys.executable, "-c", _ORPHAN], capture_output=True, text=True,
                         check=True, timeout=120)  # fmt: skip
    pid, sid, parent_sid = map(int, out.stdout.split())
    assert sid != parent_sid  # out of reach of a signal to the parent's group
    for _ in range(200):  # the kernel's SIGKILL at the parent's exit: at once, 10 s at most
        if _state(pid) in ("gone", "Z", "X"):
            break
        time.sleep(0.05)
    assert _state(pid) in ("gone", "Z", "X")


_INTERRUPTED = """
import os, time
from flexwing.analysis import trimmed
pool = trimmed._pool(1)
print(pool.submit(os.getpid).result(), flush=True)
pool.submit(time.sleep, 600)  # a worker run in flight
raise KeyboardInterrupt  # a Ctrl-C that reaches this process only (the worker's own session)
"""


def test_an_interrupted_parent_exits_without_waiting_for_its_worker():
    run = subprocess.run([sys.executable, "-c", _INTERRUPTED], capture_output=True, text=True,
                         timeout=120)  # fmt: skip  # waiting for the run: the 600 s sleep
    assert "KeyboardInterrupt" in run.stderr
    pid = int(run.stdout.split()[0])
    for _ in range(200):  # ended at the parent's exit (its pool's exit hook), 10 s at most
        if _state(pid) in ("gone", "Z", "X"):
            break
        time.sleep(0.05)
    assert _state(pid) in ("gone", "Z", "X")


_FORKED_ON_A_THREAD = """
import os, threading
from flexwing.analysis import trimmed
pids = []
thread = threading.Thread(target=lambda: pids.append(trimmed._pool(1).submit(os.getpid).result()))
thread.start()
thread.join()  # the thread that forked the kept pool has ended
print(pids[0], trimmed._pool(1).submit(os.getpid).result(timeout=60), flush=True)
"""


def test_a_pool_forked_on_a_thread_outlives_that_thread():
    run = subprocess.run([sys.executable, "-c", _FORKED_ON_A_THREAD], capture_output=True,
                         text=True, check=True, timeout=120)  # fmt: skip
    first, later = map(int, run.stdout.split())
    assert first == later  # the same worker serves the next call
