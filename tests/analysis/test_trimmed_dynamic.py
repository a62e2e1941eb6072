"""The trimmed study's speeds handed out as the processes go (issue 19): this process builds
a speed of the worker's run only while that ends the study sooner, so a fast worker (this
process's core the loaded one) builds all of its run (small mesh)."""

from __future__ import annotations

from concurrent.futures import Future

import numpy as np

from flexwing.analysis import trimmed
from flexwing.cases.sfw import sfw

OPTS = (2.0, 0.01, 2, 0, ())  # wake chords, alpha, gamma_dot order, node, no controls


class _AtOnce:
    """A pool whose worker runs each submitted run at once (a worker faster than this
    process: its models are all written before this process asks)."""

    def submit(self, fn, *args):
        f = Future()
        f.set_result(fn(*args))
        return f


def test_a_fast_worker_builds_all_of_its_run(monkeypatch):
    monkeypatch.setattr(trimmed, "_pool", lambda n: _AtOnce())
    monkeypatch.setattr(trimmed, "_quick_start", lambda n: True)  # submitted here, not on a
    # thread (the forkserver path once numba's threads have started in this process)
    monkeypatch.setattr(trimmed, "TRIM_BATCH", 2)
    ac = sfw(0.1, n_elements=10, m_chordwise=2)
    speeds = np.arange(30.0, 52.0 + 1e-9, 2.0)  # 12 speeds
    coming = trimmed._Prebuild(ac, speeds, 1.225, 6, OPTS, 2)
    got = {V: coming.take(V) for V in coming.order if V not in coming.here}
    assert len(got) >= 6
    assert coming.stolen == 0 and coming.waited_s == 0.0
    serial = trimmed.prebuilt(ac, speeds, 1.225, 6, OPTS, 1)
    for V, (tr, m) in got.items():
        # the trims of the grid's chunks (``_TrimCache``): the serial ones bit for bit
        assert (tr.alpha_deg, tr.thrust_N) == (serial[V][0].alpha_deg, serial[V][0].thrust_N)
        assert m.n == serial[V][1].n


def _in_flight(tmp_path, *, worker_s: float, follow_s: float, build_s: float, written: int):
    """A study in flight (no model built): 10 speeds, this process's run the first 2, the
    worker's models written every ``worker_s`` s, the first ``written`` of its run written
    and not yet taken, this process following a speed every ``follow_s`` s."""
    tmp_path.mkdir()
    coming = object.__new__(trimmed._Prebuild)
    speeds = [float(V) for V in range(30, 50, 2)]
    coming.order = speeds
    coming.args = [(None, np.array(speeds[:2])), (None, np.array(speeds[2:]))]
    coming.run_of = {V: 0 for V in speeds[2:]}
    coming.folder = str(tmp_path)
    for V in speeds[2 : 2 + written]:
        open(trimmed._posted(coming.folder, V), "wb").close()
    coming.posted_at = [0.0, worker_s]
    coming.follow_s = [follow_s]
    coming.build_s = [build_s]
    return coming


def test_this_process_builds_only_while_the_worker_is_the_slower(tmp_path):
    """A speed is built here only if the roots still to follow end before the worker's models
    not yet written; else it would leave the worker idle at the end (steals by rates)."""
    # 8 speeds to follow at 0.03 s + one build 0.1 s = 0.34 s, against 8 models at 0.1 s
    slow = _in_flight(tmp_path / "a", worker_s=0.1, follow_s=0.03, build_s=0.1, written=0)
    # against 2 unwritten models at 0.1 s: the worker ends first
    fast = _in_flight(tmp_path / "b", worker_s=0.1, follow_s=0.03, build_s=0.1, written=6)
    # this process's core loaded: following 8 speeds at 0.2 s is longer than the worker's run
    loaded = _in_flight(tmp_path / "c", worker_s=0.1, follow_s=0.2, build_s=0.3, written=0)
    assert slow._steal_pays(34.0)
    assert not fast._steal_pays(34.0)
    assert not loaded._steal_pays(34.0)
    unknown = _in_flight(tmp_path / "d", worker_s=0.1, follow_s=0.2, build_s=0.3, written=0)
    unknown.posted_at = [0.0]  # one model written: no rate yet
    assert unknown._steal_pays(34.0)
