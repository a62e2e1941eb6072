"""Ctrl-C stops a march between two steps (``flexwing.interrupt``): the step in flight ends,
no later step starts, and the terminal's SIGINT handler is back afterwards. In the last step the
run ends whole and then raises, and the flag is gone with the march."""

import signal
from types import SimpleNamespace

import pytest

from flexwing import interrupt
from flexwing.run.march import MarchFiles, march


@pytest.fixture
def terminal_sigint():
    """SIGINT as a terminal gives it: a runner started in the background of a non-interactive
    shell inherits it ignored, and the march then (rightly) installs nothing."""
    runner = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, runner)


def counting_march(n_steps: int, taken: list, rows: list, sigint_in: int | None = None):
    """March a counter ``n_steps`` steps (no files), each step appended to ``taken``; a SIGINT
    to this thread in the middle of step ``sigint_in`` (as Ctrl-C; its handler runs before
    ``raise_signal`` returns, whatever the machine's speed)."""

    def step(m):
        taken.append(m.k + 1)
        if m.k + 1 == sigint_in:
            signal.raise_signal(signal.SIGINT)
        return SimpleNamespace(k=m.k + 1, state=None, uv=None), None, 1, [0.0], 1

    m0 = SimpleNamespace(k=0, state=None, uv=None)
    return march(m0, n_steps, 0.1, step, lambda m, *a: {"time_s": m.k * 0.1}, lambda m: {}, rows,
                 [], MarchFiles(None, None, {}, {}), None)  # fmt: skip


def test_a_sigint_during_a_step_stops_the_march_after_that_step(terminal_sigint):
    taken = []
    with pytest.raises(KeyboardInterrupt, match="after step 3"):
        counting_march(10, taken, [], sigint_in=3)
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    assert taken == [1, 2, 3]


def test_a_sigint_in_the_last_step_ends_the_run_whole_then_raises(terminal_sigint):
    """The last step's row is kept (the run is done: its history and final checkpoint are
    written), then KeyboardInterrupt, not a normal return (was: the Ctrl-C dropped, exit 0)."""
    taken, rows = [], []
    with pytest.raises(KeyboardInterrupt, match="last step, 10: nothing is kept"):  # no files
        counting_march(10, taken, rows, sigint_in=10)
    assert taken == list(range(1, 11)) and [r["time_s"] for r in rows] == [k * 0.1 for k in taken]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    again = []  # a later march in this process: the old flag stops nothing
    assert counting_march(10, again, []).k == 10 and again == list(range(1, 11))


def test_a_sigint_after_the_blocks_last_look_raises_on_exit(terminal_sigint):
    """A flag set after the block's last poll is not lost: raised once the handler is back."""
    with pytest.raises(KeyboardInterrupt), interrupt.sigint_flag() as stop:
        signal.raise_signal(signal.SIGINT)
        assert stop.is_set()
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    with interrupt.sigint_flag() as fresh:
        assert not fresh.is_set()


def test_a_sigint_handler_not_from_python_is_left_alone(monkeypatch):
    """getsignal None (a handler installed by C code): it could not be restored, so the flag
    installs nothing instead of failing at its exit (signal.signal(SIGINT, None) raises)."""
    installed = []
    monkeypatch.setattr(interrupt.signal, "getsignal", lambda signum: None)
    monkeypatch.setattr(interrupt.signal, "signal", lambda *a: installed.append(a))
    with interrupt.sigint_flag() as stop:
        assert not stop.is_set()
    assert installed == []


def test_a_sigint_in_the_last_step_of_a_march_in_a_sweeps_point_returns_it(terminal_sigint):
    """Inside an enclosing flag (an inline sweep's point) the finished march is returned, not
    raised, and the enclosing flag is set: the sweep keeps the point and stops after it."""
    taken = []
    with pytest.raises(KeyboardInterrupt, match="interrupted"):
        with interrupt.sigint_flag() as sweep_stop:
            assert counting_march(10, taken, [], sigint_in=10).k == 10
            assert sweep_stop.is_set()
    assert taken == list(range(1, 11))
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_a_sigint_mid_march_in_a_sweeps_point_still_stops_the_march(terminal_sigint):
    taken = []
    with interrupt.sigint_flag() as sweep_stop:
        with pytest.raises(KeyboardInterrupt, match="after step 3"):
            counting_march(10, taken, [], sigint_in=3)
        assert sweep_stop.is_set()
        sweep_stop.clear()  # the sweep took it
    assert taken == [1, 2, 3]
