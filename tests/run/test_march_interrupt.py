"""Ctrl-C stops a march between two steps (``flexwing.interrupt``): the step in flight ends,
no later step starts, and the terminal's SIGINT handler is back afterwards."""

import os
import signal
from types import SimpleNamespace

import pytest

from flexwing import interrupt
from flexwing.run.march import MarchFiles, march


def test_a_sigint_during_a_step_stops_the_march_after_that_step():
    taken = []

    def step(m):
        taken.append(m.k + 1)
        if m.k + 1 == 3:
            os.kill(os.getpid(), signal.SIGINT)  # as Ctrl-C, in the middle of step 3
        return SimpleNamespace(k=m.k + 1, state=None, uv=None), None, 1, [0.0], 1

    files = MarchFiles(None, None, {}, {})
    # SIGINT as a terminal gives it: a runner started in the background of a non-interactive
    # shell inherits it ignored, and the march then (rightly) installs nothing
    runner = signal.signal(signal.SIGINT, signal.default_int_handler)
    m0 = SimpleNamespace(k=0, state=None, uv=None)
    try:
        with pytest.raises(KeyboardInterrupt, match="after step 3"):
            march(m0, 10, 0.1, step, lambda m, *a: {"time_s": m.k * 0.1}, lambda m: {}, [], [],
                  files, None)  # fmt: skip
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    finally:
        signal.signal(signal.SIGINT, runner)
    assert taken == [1, 2, 3]


def test_a_sigint_handler_not_from_python_is_left_alone(monkeypatch):
    """getsignal None (a handler installed by C code): it could not be restored, so the flag
    installs nothing instead of failing at its exit (signal.signal(SIGINT, None) raises)."""
    installed = []
    monkeypatch.setattr(interrupt.signal, "getsignal", lambda signum: None)
    monkeypatch.setattr(interrupt.signal, "signal", lambda *a: installed.append(a))
    with interrupt.sigint_flag() as stop:
        assert not stop.is_set()
    assert installed == []
