"""The first worker run builds this process's run from its top down until it meets this
process's claims, then its own run (issue 19: this process's run was fixed in advance, so a
worker faster than this process, on the idle core, stood idle ~2 s of a 5 s study while this
process built and tracked). Small mesh, claims made by hand: no timing."""

from __future__ import annotations

import os

import numpy as np

from flexwing.analysis import trimmed
from flexwing.cases.sfw import sfw

OPTS = (2.0, 0.01, 2, 0, ())  # wake chords, alpha, gamma_dot order, node, no controls


def _posted(folder: str) -> list[float]:
    return sorted(float(f[:-4]) for f in os.listdir(folder) if f.endswith(".pkl"))


def test_the_descent_stops_at_this_process_claims_then_builds_its_own_run(tmp_path):
    ac = sfw(0.1, n_elements=10, m_chordwise=2)
    mine, own = np.array([30.0, 32.0, 34.0, 36.0]), np.array([38.0, 40.0])
    folder = str(tmp_path)
    for V in mine[:2]:  # this process has claimed the bottom of its run
        assert trimmed._claim(folder, V)
    out = trimmed._trimmed_chunk(ac, own, 1.225, 6, OPTS, 2, folder, down=mine[::-1])
    assert out == [] and _posted(folder) == [34.0, 36.0, 38.0, 40.0]
    serial = dict(trimmed.prebuilt(ac, np.concatenate([mine, own]), 1.225, 6, OPTS, 1))
    for V in (34.0, 36.0, 38.0, 40.0):
        tr, m = trimmed._collect(folder, V)
        # built downwards, then upwards: the trims of the grid's chunks, the serial ones bit
        # for bit (``_TrimCache``)
        assert tr.alpha_deg == serial[V][0].alpha_deg and m.n == serial[V][1].n


def test_this_process_stops_at_the_worker_claims_and_takes_the_rest(monkeypatch):
    """The worker claimed the top of this process's run (its run then never submitted: no
    process could start): this process builds the bottom, stops at the claims and builds the
    top as the rest of that run."""

    def no_start(n):
        raise OSError("no process could start")

    monkeypatch.setattr(trimmed, "_pool", no_start)
    monkeypatch.setattr(trimmed, "_quick_start", lambda n: True)
    made = trimmed._file_folder()
    monkeypatch.setattr(trimmed, "_file_folder", lambda: made)
    speeds = np.arange(30.0, 52.0 + 1e-9, 2.0)  # 12: this process's run the first 6
    mine = trimmed._shared_top(trimmed._runs(speeds, 2))[0]
    assert len(mine) >= 3
    for V in mine[-2:]:  # the worker's descent has claimed the top two
        assert trimmed._claim(made, V)
    ac = sfw(0.1, n_elements=10, m_chordwise=2)
    coming = trimmed._Prebuild(ac, speeds, 1.225, 6, OPTS, 2)
    assert sorted(coming.here) == [float(V) for V in mine[:-2]]
    assert coming.down == [float(V) for V in mine[-2:]]
    got = {V: coming.take(V) for V in coming.order if V not in coming.here}
    assert sorted(got) == [float(V) for V in speeds if V not in coming.here]
    assert all(m.n == 6 + 6 for _, m in got.values())
