"""The one thread policy: numba's threads and BLAS's threads set together, never oversubscribed.

A block runs with ``n`` BLAS threads and ``cores // n`` numba threads, so their product never
exceeds the cores this process may run on (``os.sched_getaffinity``), and each is capped by what
its library was started with (``NUMBA_NUM_THREADS``, ``OPENBLAS_NUM_THREADS``: a user who asks
for one thread gets one). Small kernel calls run on one numba thread (``numba_threads_for``):
waking the pool costs more than the work; large ones on the cores that other work leaves idle
now (``idle_cores``: two /proc/stat samples, not the lagging load average), as are BLAS blocks
of more than one thread. Imports nothing of flexwing (part of the shared base).
"""

from __future__ import annotations

import ctypes
import dataclasses
import os
import time
from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager, contextmanager

import numba

# cost (plain segment-point evaluations) below which one thread runs. Set on the Zen 3 machine
# at ~3e8 evaluations a core-second (~5 ms of work); the coupled step's calls replayed on the
# Zen 5 one run 1.0e9-1.7e9 a CPU-second above 2e6 (1.2-2 ms of a core; 24 Dec, load 5.5,
# the kernels of the working tree at 14:45 UTC).
# Where two threads pay on two idle cores: benchmarks/bench_threads.py (one idle run so far,
# at odds with the clamped benchmark's idle gain from them: docs/performance.md).
# On a loaded machine waking a second thread costs a scheduler slice (measured: the R&D
# reference-loading jacobian, 2 ms on one thread, took 60 ms on two at load 7): idle_cores.
SERIAL_BELOW = 2_000_000


def cores() -> int:
    """Cores this process may run on (its CPU affinity, not the machine's count)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


def _openblas() -> list:
    """(``set``, ``get``) thread-count functions of every OpenBLAS loaded (numpy and scipy each
    ship their own: scipy.linalg uses its copy, numpy's products the other). Found once and
    kept while the dynamic loader has loaded and unloaded nothing since (its counts, 1 us),
    so a library loaded later (scipy's after numpy's) is found at the next call; where the
    loader has no counts, looked for at every call (reading /proc/self/maps: ~1 ms)."""
    counts = _loaded_objects()
    if counts is None or _found.get("counts") != counts:
        _found.update(counts=counts, libs=_find_openblas())
    return list(_found["libs"])


_found: dict[str, object] = {}  # the OpenBLAS found and the loader's counts when looked for


def _find_openblas() -> list:
    """The thread-count functions of the OpenBLAS libraries mapped in this process now."""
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


class _DlPhdrInfo(ctypes.Structure):
    """The head of glibc's (and musl's) ``struct dl_phdr_info`` up to the loader's counts."""

    _fields_ = [
        ("dlpi_addr", ctypes.c_void_p),
        ("dlpi_name", ctypes.c_char_p),
        ("dlpi_phdr", ctypes.c_void_p),
        ("dlpi_phnum", ctypes.c_uint16),
        ("dlpi_adds", ctypes.c_ulonglong),  # objects loaded since the process started
        ("dlpi_subs", ctypes.c_ulonglong),  # objects unloaded
    ]


_HEAD = ctypes.sizeof(_DlPhdrInfo)  # the loader's struct holds the counts if this long
_ADDS = _DlPhdrInfo.dlpi_adds.offset  # dlpi_subs right after it
_COUNTS = 2 * ctypes.sizeof(ctypes.c_ulonglong)


def _copy_counts(info, size, out):  # pragma: no cover - compiled (_counts_callback)
    """dl_iterate_phdr's callback: the loader's counts from the first object (the same in all)
    into ``out``, then stop (where the struct holds them: ``size``)."""
    if size >= _HEAD:
        head = numba.carray(info, _HEAD, dtype=numba.types.uint8)
        counts = numba.carray(out, _COUNTS, dtype=numba.types.uint8)
        for i in range(_COUNTS):
            counts[i] = head[_ADDS + i]
    return 1


def _dl_iterate_phdr():
    """libc's ``dl_iterate_phdr``, or None where there is none. Called with the GIL released
    and a compiled callback: no Python runs inside the loader's lock (where a thread switch
    would let another thread's import, a dlopen with the GIL held, wait for it forever)."""
    try:
        fn = ctypes.CDLL(None).dl_iterate_phdr
    except (OSError, AttributeError, TypeError):  # no such loader (not Linux or BSD)
        return None
    fn.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
    fn.restype = ctypes.c_int
    return fn


_iterate = _dl_iterate_phdr()
_compiled: dict[str, object] = {}  # the callback, compiled (or loaded from numba's cache) once


def _counts_callback():
    """The compiled ``_copy_counts`` (kept alive here), or None where it cannot be built."""
    if "callback" not in _compiled:
        sig = numba.types.intc(numba.types.voidptr, numba.types.uintp, numba.types.voidptr)
        try:
            built = numba.cfunc(sig, cache=True)(_copy_counts)
        except Exception:  # noqa: BLE001 - no compiler: the libraries are looked for each call
            built = None
        _compiled.setdefault("callback", built)  # one callback for all threads
    return _compiled["callback"]


def _loaded_objects() -> tuple[int, ...] | None:
    """(loaded, unloaded) counts of the dynamic loader (``dl_iterate_phdr``'s ``dlpi_adds``,
    ``dlpi_subs``, ~1 us): unchanged, no library came or went. None where there are none."""
    callback = _counts_callback() if _iterate is not None else None
    if callback is None:
        return None
    out = (ctypes.c_ulonglong * 2)()  # left 0 where the struct has no counts (adds >= 1)
    _iterate(callback.address, out)
    return tuple(out) if out[0] else None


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
    """Run a block with ``n`` OpenBLAS threads in every OpenBLAS loaded (at most the idle cores
    and what each library runs now) and numba on the cores left, ``cores // n`` (module docstring).
    Long sequences of small dense products are faster on one BLAS thread than split over two
    (and far faster on a shared machine, where split threads wait on each other)."""
    n = max(1, min(int(n), cores()))
    n = n if n == 1 else min(n, idle_cores())  # never onto a core other work holds
    return _threads(lambda k: min(n, max(k, 1)), numba_share(n))


def default_workers() -> int:
    """Processes for work split over the cores (a study's speeds): one per core it may run on."""
    return cores()


def worker_threads(workers: int) -> AbstractContextManager[None]:
    """Run a block as one of ``workers`` processes sharing the cores: one BLAS thread and
    ``cores // workers`` numba threads, so that all of them together never oversubscribe."""
    return _threads(lambda k: 1, numba_share(workers))


SAMPLE_S = 0.03  # interval of a fresh pair of /proc/stat samples: 3 scheduler ticks (USER_HZ
# 100), enough to tell a busy core from an idle one, short beside any call it decides
SAMPLE_MAX_AGE_S = 2.0  # the last sample older than this is stale: a fresh pair is taken


@dataclasses.dataclass(frozen=True)
class _CpuSample:
    """One reading of the machine: when (monotonic s), the idle and total jiffies summed over
    this process's cores (/proc/stat) and this process's own CPU seconds (all its threads)."""

    t_s: float
    idle: float
    total: float
    own_s: float


_last: dict[str, object] = {}  # the last sample and the idle cores it gave, per process


def _read_proc_stat() -> str:
    with open("/proc/stat") as f:
        return f.read()


def _cpu_sample() -> _CpuSample:
    """idle (idle + iowait) and total jiffies of the cores this process may run on."""
    mine = _affinity()
    idle = total = 0.0
    for line in _read_proc_stat().splitlines():
        name, *fields = line.split()
        if not (name.startswith("cpu") and name[3:].isdigit()):
            continue
        if mine is not None and int(name[3:]) not in mine:
            continue
        ticks = [float(x) for x in fields[:8]]  # user nice system idle iowait irq softirq steal
        idle += ticks[3] + ticks[4]
        total += sum(ticks)
    return _CpuSample(time.monotonic(), idle, total, time.process_time())


def _affinity() -> set[int] | None:
    try:
        return set(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return None


def _free_cores(a: _CpuSample, b: _CpuSample) -> float:
    """Cores other work left idle between samples ``a`` and ``b``: the idle share of the
    jiffies plus this process's own CPU time (its own threads are not other work), in cores."""
    dt_s = b.t_s - a.t_s
    d_total = b.total - a.total
    if d_total <= 0 or dt_s <= 0:
        return float(cores())
    tick_s = dt_s * cores() / d_total  # seconds a jiffy (summed over the cores)
    idle_s = (b.idle - a.idle) * tick_s + max(0.0, b.own_s - a.own_s)
    return idle_s / dt_s


def idle_cores() -> int:
    """Cores not busy with other work now, at least one: from two /proc/stat samples
    (``_free_cores``), the first the last call's if it is under SAMPLE_MAX_AGE_S old, else one
    taken SAMPLE_S before (the answer kept for SAMPLE_S, a tick's resolution); where there is no
    /proc/stat, the cores less the run queue beyond this thread (the 1-minute load average,
    which lags a load that has just started or ended). A kernel split over a core another
    process holds waits for it a scheduler slice at a time."""
    now = time.monotonic()
    last = _last.get("sample")
    if isinstance(last, _CpuSample) and now - last.t_s < SAMPLE_S:
        return int(_last["idle"])
    try:
        if not isinstance(last, _CpuSample) or now - last.t_s > SAMPLE_MAX_AGE_S:
            last = _cpu_sample()
            time.sleep(SAMPLE_S)
        sample = _cpu_sample()
    except (OSError, ValueError, IndexError):  # no /proc/stat (not Linux)
        return _idle_from_load()
    free = _free_cores(last, sample)
    n = max(1, min(cores(), int(free + 0.5)))
    _last.update(sample=sample, idle=n)
    return n


def _idle_from_load() -> int:
    """idle_cores from the 1-minute load average: the cores less the run queue beyond this
    thread."""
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
    use = 1 if cost < SERIAL_BELOW or n == 1 else min(n, idle_cores())  # n == 1: no sample
    if use == n:
        yield
        return
    numba.set_num_threads(use)
    try:
        yield
    finally:
        numba.set_num_threads(n)
