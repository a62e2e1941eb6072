"""The one thread policy: numba's threads and BLAS's threads set together, never oversubscribed.

A block runs with ``n`` BLAS threads and ``cores // n`` numba threads, so their product never
exceeds the cores this process may run on (``os.sched_getaffinity``), and each is capped by what
its library was started with (``NUMBA_NUM_THREADS``, ``OPENBLAS_NUM_THREADS``: a user who asks
for one thread gets one). Small kernel calls run on one numba thread (``numba_threads_for``):
waking the pool costs more than the work; large ones on the cores that other work leaves idle.
Imports nothing of flexwing (part of the shared base).
"""

from __future__ import annotations

import ctypes
import os
from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager, contextmanager

import numba

# cost (plain segment-point evaluations, ~3e8 a core-second) below which one thread runs: ~5 ms
# of work; on a loaded machine waking a second thread costs a scheduler slice (measured: the
# R&D reference-loading jacobian, 2 ms on one thread, took 60 ms on two at load 7)
SERIAL_BELOW = 2_000_000


def cores() -> int:
    """Cores this process may run on (its CPU affinity, not the machine's count)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


def _openblas() -> list:
    """(``set``, ``get``) thread-count functions of every OpenBLAS loaded (numpy and scipy each
    ship their own: scipy.linalg uses its copy, numpy's products the other)."""
    try:
        with open("/proc/self/maps") as f:
            paths = {line.split()[-1] for line in f if "openblas" in line.lower()}
    except OSError:
        return []
    out = []
    for path in sorted(paths):
        lib = ctypes.CDLL(path)
        for name in _thread_functions(lib):
            out.append(name)
            break
    return out


def _thread_functions(lib):
    for pre in ("scipy_openblas_", "openblas_", ""):
        for suf in ("64_", ""):
            s, g = f"{pre}set_num_threads{suf}", f"{pre}get_num_threads{suf}"
            if hasattr(lib, s) and hasattr(lib, g):
                yield getattr(lib, s), getattr(lib, g)


def numba_share(blas: int) -> int:
    """Numba threads beside ``blas`` BLAS threads: cores // blas, within numba's pool."""
    return max(1, min(numba.config.NUMBA_NUM_THREADS, cores() // max(1, int(blas))))


@contextmanager
def _threads(blas: Callable[[int], int], n_numba: int) -> Iterator[None]:
    """Run a block with ``blas(k)`` threads in every OpenBLAS loaded (k its threads now) and
    ``n_numba`` numba threads, both restored after."""
    libs = _openblas()
    old = [int(get()) for _, get in libs]
    for (set_threads, _), k in zip(libs, old, strict=True):
        set_threads(blas(k))
    old_numba = numba.get_num_threads()
    numba.set_num_threads(n_numba)
    try:
        yield
    finally:
        numba.set_num_threads(old_numba)
        for (set_threads, _), k in zip(libs, old, strict=True):
            set_threads(k)


def blas_threads(n: int = 1) -> AbstractContextManager[None]:
    """Run a block with ``n`` OpenBLAS threads in every OpenBLAS loaded (at most the cores and
    what each library runs now) and numba on the cores left, ``cores // n`` (module docstring).
    Long sequences of small dense products are faster on one BLAS thread than split over two
    (and far faster on a shared machine, where split threads wait on each other)."""
    n = max(1, min(int(n), cores()))
    return _threads(lambda k: min(n, max(k, 1)), numba_share(n))


def default_workers() -> int:
    """Processes for work split over the cores (a study's speeds): one per core it may run on."""
    return cores()


def worker_threads(workers: int) -> AbstractContextManager[None]:
    """Run a block as one of ``workers`` processes sharing the cores: one BLAS thread and
    ``cores // workers`` numba threads, so that all of them together never oversubscribe."""
    return _threads(lambda k: 1, numba_share(workers))


def idle_cores() -> int:
    """Cores not busy with other work: the cores less the run queue beyond this thread (the
    1-minute load average), at least one. A kernel split over a core another process holds
    waits for it a scheduler slice at a time."""
    try:
        others = max(0.0, os.getloadavg()[0] - 1.0)
    except OSError:
        others = 0.0
    return max(1, cores() - int(others + 0.5))


@contextmanager
def numba_threads_for(cost: float) -> Iterator[None]:
    """Run a kernel call of ``cost`` (plain segment-point evaluations) on one numba thread when
    it is below SERIAL_BELOW, else on the policy's threads that find an idle core."""
    n = numba.get_num_threads()
    use = 1 if cost < SERIAL_BELOW else min(n, idle_cores())
    if use == n:
        yield
        return
    numba.set_num_threads(use)
    try:
        yield
    finally:
        numba.set_num_threads(n)
