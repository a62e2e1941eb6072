"""A trimmed study's result does not depend on timing nor on the number of processes (issue 19:
the trim of a speed continued from the previous speed's trim in the same process, so which
process trimmed it, and hence its start, depended on the split: two runs agreed to the trim
tolerance only). Every trim is now that of its chunk of the speed grid (analysis/trimmed.py
``_TrimCache``), so the models and the roots are the same bit for bit, whatever the split.
The splits are forced by pools that run the worker's share at once, never, or not at all (no
timing); small mesh."""

from __future__ import annotations

import json
from concurrent.futures import Future
from concurrent.futures import TimeoutError as Timeout

import numpy as np
import pytest

from flexwing.analysis import trimmed
from flexwing.analysis.free_flight import free_flight_stability
from flexwing.cases.sfw import sfw

OPTS = (2.0, 0.01, 2, 0, ())  # wake chords, alpha, gamma_dot order, node, no controls
SPEEDS = np.arange(30.0, 52.0 + 1e-9, 2.0)  # 12 speeds: 6 chunks of 2 (TRIM_BATCH below)


def _aircraft():
    return sfw(0.1, n_elements=10, m_chordwise=2)


class _AtOnce:
    """The worker runs each run as it is submitted: it builds all it can claim first."""

    def submit(self, fn, *args):
        f = Future()
        f.set_result(fn(*args))
        return f


class _Idle:
    """The worker never starts: this process builds the worker's run itself (``steal``)."""

    def submit(self, *args):
        return self

    def result(self, timeout=None):
        raise Timeout


def _split(monkeypatch, pool) -> dict:
    """{V: (trim, model)} of a two-process study whose worker behaves as ``pool``."""
    monkeypatch.setattr(trimmed, "_pool", lambda n: pool)
    monkeypatch.setattr(trimmed, "_quick_start", lambda n: True)  # submitted here
    coming = trimmed._Prebuild(_aircraft(), SPEEDS, 1.225, 6, OPTS, 2)
    built = {V: coming.take(V) or coming.here[V] for V in coming.order}
    return built, coming


def _same(a: dict, b: dict) -> None:
    assert sorted(a) == sorted(b)
    for V in a:
        (ta, ma), (tb, mb) = a[V], b[V]
        assert (ta.alpha_deg, ta.elevon_deg, ta.thrust_N) == (tb.alpha_deg, tb.elevon_deg,
                                                              tb.thrust_N), V  # fmt: skip
        assert np.array_equal(ta.equilibrium.state.pos_A, tb.equilibrium.state.pos_A), V
        sa, sb = ma.state_space(V, 1.225), mb.state_space(V, 1.225)
        assert np.array_equal(sa.A, sb.A) and np.array_equal(sa.B, sb.B), V


@pytest.fixture
def serial(monkeypatch):
    monkeypatch.setattr(trimmed, "TRIM_BATCH", 2)  # several chunks on 12 speeds
    return trimmed.prebuilt(_aircraft(), SPEEDS, 1.225, 6, OPTS, 1)


def test_a_fast_worker_gives_the_serial_models_bit_for_bit(monkeypatch, serial):
    built, coming = _split(monkeypatch, _AtOnce())
    assert len(coming.here) < len(SPEEDS) // 2  # the worker built most of the speeds
    _same(built, serial)


def test_an_idle_worker_gives_the_serial_models_bit_for_bit(monkeypatch, serial):
    built, coming = _split(monkeypatch, _Idle())
    assert coming.stolen >= 2  # this process built the worker's run, from its top down
    _same(built, serial)


def test_a_probe_off_the_grid_starts_from_the_nearest_grid_trim(monkeypatch):
    """Off the grid (a crossing's probe) a speed is trimmed from the nearest grid speed's trim
    whatever else is known: the same trim here, on a worker, or after other probes."""
    monkeypatch.setattr(trimmed, "TRIM_BATCH", 2)
    ac = _aircraft()
    grid = trimmed._speed_grid(SPEEDS)
    alone = trimmed._TrimCache(ac, 1.225, grid).at(37.0)
    after = trimmed._TrimCache(ac, 1.225, grid)
    for V in (36.8, 37.5, 38.0, 36.0):  # other trims known first, nearer than the grid
        after.at(V)
    assert grid.nearest(37.0) == 36.0 and grid.nearest(39.0) == 38.0  # a tie: the lower
    assert after.at(37.0).alpha_deg == alone.alpha_deg
    assert np.array_equal(after.at(37.0).equilibrium.state.pos_A, alone.equilibrium.state.pos_A)


def _study(workers: int):
    return free_flight_stability(_aircraft(), SPEEDS[::2], 1.225, n_modes=6, wake_chords=2.0,
                                 about="trim", workers=workers)  # fmt: skip


def _without_timings(r) -> str:
    """The result as its JSON file has it (every float exactly: repr), but for its timings."""
    d = r.to_dict()
    d.pop("timings_s")
    return json.dumps(d)


def test_studies_on_one_and_two_processes_are_the_same_bit_for_bit(monkeypatch):
    """Two runs of a study, on two processes and on one: the same result, every root of the
    locus and every crossing (its bisection probes trimmed from the grid's trims)."""
    monkeypatch.setattr(trimmed, "TRIM_BATCH", 2)  # three chunks
    two, again, one = _study(2), _study(2), _study(1)
    assert two.instabilities  # the 1sfb onset among them: a bisection ran
    assert _without_timings(two) == _without_timings(again) == _without_timings(one)
