"""Ctrl-C taken at a safe point: SIGINT sets a flag that a run loop polls between its steps.

Python raises KeyboardInterrupt wherever the main thread happens to be; inside a finalizer or a
weakref callback (h5py's object registry, a Dask callback) it is printed as "Exception
ignored" and swallowed, and the run goes on to its end as if never interrupted. A loop that
polls the flag stops where its state is whole, keeps its work and then raises."""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from typing import Any


@contextlib.contextmanager
def sigint_flag() -> Iterator[threading.Event]:
    """SIGINT sets the event instead of raising KeyboardInterrupt; a second SIGINT raises at
    once, and a block that ends normally with the event set raises on exit (a SIGINT after its
    last poll is not lost: the old handler is back first). Nothing is installed off the main
    thread, where SIGINT is ignored, or where its handler was not installed from Python
    (``getsignal`` None: it could not be put back). Inside another sigint_flag (a march in a
    sweep's point) SIGINT sets both events, the event's ``outer`` is True, and the block's end
    raises nothing: the enclosing loop stops after the work in flight, which it keeps."""
    stop = threading.Event()
    previous = signal.getsignal(signal.SIGINT)
    enclosing = getattr(previous, "flag", None)  # an enclosing sigint_flag's event
    stop.outer = enclosing is not None
    off_main = threading.current_thread() is not threading.main_thread()
    if off_main or previous is None or previous == signal.SIG_IGN:
        yield stop
        return

    def on_sigint(signum: int, frame: Any) -> None:
        if stop.is_set():
            raise KeyboardInterrupt
        stop.set()
        if enclosing is not None:
            enclosing.set()

    on_sigint.flag = stop
    signal.signal(signal.SIGINT, on_sigint)
    try:
        yield stop
    finally:
        signal.signal(signal.SIGINT, previous)
    if stop.is_set() and not stop.outer:  # taken after the block's last look: not dropped
        raise KeyboardInterrupt("interrupted")
