"""The trimmed free-flight study on both cores (issue 19): the models of the speed grid trimmed
and built on worker processes (analysis/trimmed.py ``prebuilt``) give the roots and the
instabilities of the serial study (small mesh)."""

from __future__ import annotations

import os

import numpy as np
import pytest

from flexwing.analysis.free_flight import free_flight_stability
from flexwing.cases.sfw import sfw
from flexwing.errors import CaseError
from flexwing.threads import cores, worker_threads

SPEEDS = np.arange(30.0, 60.0 + 1e-9, 6.0)  # six speeds, the 1sfb onset (~40 m/s) among them


def _study(workers: int):
    ac = sfw(0.1, n_elements=10, m_chordwise=2)
    return free_flight_stability(ac, SPEEDS, 1.225, n_modes=6, wake_chords=2.0, about="trim",
                                 workers=workers)  # fmt: skip


@pytest.fixture(scope="module")
def serial_and_parallel():
    return _study(1), _study(2)


def test_parallel_models_give_the_serial_roots(serial_and_parallel):
    one, two = serial_and_parallel
    assert sorted(one.branch_names) == sorted(two.branch_names)
    for name in one.branch_names:
        a = one.eigenvalues[:, one.branch_names.index(name)]
        b = two.eigenvalues[:, two.branch_names.index(name)]
        assert np.array_equal(np.isfinite(a), np.isfinite(b)), name
        ok = np.isfinite(a)
        # every trim that of its chunk of the grid, whoever built it: the same bit for bit
        assert np.array_equal(a[ok], b[ok]), name


def test_parallel_study_finds_the_serial_instabilities(serial_and_parallel):
    one, two = serial_and_parallel

    def onsets(r):
        return sorted((i.branch_name, i.speed_ms, i.restabilises_ms) for i in r.instabilities)

    assert onsets(one) == onsets(two)  # the same models and probes: bit for bit


def test_workers_must_be_a_positive_integer():
    with pytest.raises(CaseError, match="workers"):
        free_flight_stability(sfw(0.1, n_elements=10, m_chordwise=2), SPEEDS, workers=0)


def test_worker_threads_share_the_cores():
    import numba

    with worker_threads(2):
        assert numba.get_num_threads() <= max(1, cores() // 2)


def test_a_dead_worker_run_is_built_here(monkeypatch):
    from concurrent.futures.process import BrokenProcessPool

    from flexwing.analysis import trimmed

    class _Dead:
        def submit(self, *args):
            return self

        def result(self, timeout=None):
            raise BrokenProcessPool("killed")

    ac = sfw(0.1, n_elements=10, m_chordwise=2)
    args = (ac, np.array([30.0, 36.0]), 1.225, 6, (2.0, 0.01, 2, 0, ()))
    serial = trimmed.prebuilt(*args, 1)
    monkeypatch.setattr(trimmed, "_pool", lambda n: _Dead())
    built = trimmed.prebuilt(*args, 2)
    assert sorted(built) == [30.0, 36.0]
    assert all(m.n == 6 + 6 for _, m in built.values())
    for V, (tr, _) in built.items():  # rebuilt here, the trims of the serial study bit for bit
        assert tr.alpha_deg == serial[V][0].alpha_deg and tr.thrust_N == serial[V][0].thrust_N


def test_a_slow_worker_run_is_built_here_from_its_top(monkeypatch):
    """A worker that never starts (the pool still starting, a loaded core): this process
    builds the run itself from its top speed down (``_Prebuild.steal``), each the trim of its
    chunk of the grid, and the claims keep the worker off those speeds."""
    from concurrent.futures import TimeoutError as Timeout

    from flexwing.analysis import trimmed

    class _Idle:
        def submit(self, *args):
            return self

        def result(self, timeout=None):
            raise Timeout

    monkeypatch.setattr(trimmed, "_pool", lambda n: _Idle())
    ac = sfw(0.1, n_elements=10, m_chordwise=2)
    speeds = np.array([30.0, 36.0, 42.0, 48.0])
    coming = trimmed._Prebuild(ac, speeds, 1.225, 6, (2.0, 0.01, 2, 0, ()), 2)
    worker_run = [round(float(V), 9) for V in coming.args[1][1]]
    got = {V: coming.take(V) for V in worker_run}
    assert coming.stolen == len(worker_run) >= 2
    assert all(os.path.exists(trimmed._claim_path(coming.folder, V)) for V in worker_run)
    serial = dict(trimmed.prebuilt(ac, speeds, 1.225, 6, (2.0, 0.01, 2, 0, ()), 1))
    for V in worker_run:
        assert got[V][0].alpha_deg == serial[V][0].alpha_deg  # bit for bit
        assert got[V][1].n == serial[V][1].n
