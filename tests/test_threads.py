"""The one thread policy (flexwing/threads.py): BLAS and numba threads set together."""

from __future__ import annotations

import os
import subprocess
import sys

import numba
import pytest

import flexwing
from flexwing import threads


class FakeProcStat:
    """A /proc/stat reader whose every read is 100 jiffies a core later, ``busy`` of this
    process's cores busy (user time) and the others idle."""

    def __init__(self, busy: int) -> None:
        self.busy = busy
        self.ticks = {c: [0] * 8 for c in sorted(os.sched_getaffinity(0))}

    def __call__(self) -> str:
        for k, t in enumerate(self.ticks.values()):
            t[0 if k < self.busy else 3] += 100
        lines = [f"cpu{c} " + " ".join(map(str, t)) + " 0 0" for c, t in self.ticks.items()]
        return "cpu  0 0 0 0 0 0 0 0 0 0\n" + "\n".join(lines) + "\n"


@pytest.fixture
def machine(monkeypatch):
    """Set the machine's busy cores (fake /proc/stat, this process's CPU time frozen, no
    sample kept from before)."""
    monkeypatch.setattr(threads.time, "process_time", lambda: 0.0)

    def busy(n: int) -> None:
        monkeypatch.setattr(threads, "_last", {})
        monkeypatch.setattr(threads, "_read_proc_stat", FakeProcStat(n))

    return busy


def test_blas_threads_leaves_numba_the_remaining_cores_and_restores(machine):
    machine(0)  # an idle machine: blas_threads(n) takes n BLAS threads (within the cores)
    before = numba.get_num_threads()
    for n in (1, 2, 64):
        with threads.blas_threads(n):
            inside = numba.get_num_threads()
            blas = max(1, min(n, threads.cores()))
            # their product never exceeds the cores (nor numba's own pool)
            assert inside * blas <= max(threads.cores(), 1)
            assert inside == max(1, min(numba.config.NUMBA_NUM_THREADS, threads.cores() // blas))
        assert numba.get_num_threads() == before


def test_small_kernel_calls_run_on_one_thread(machine):
    machine(0)  # an idle machine
    before = numba.get_num_threads()
    with threads.numba_threads_for(threads.SERIAL_BELOW - 1):
        assert numba.get_num_threads() == 1
    with threads.numba_threads_for(threads.SERIAL_BELOW):
        assert numba.get_num_threads() == before
    assert numba.get_num_threads() == before


def test_large_kernel_calls_leave_busy_cores_alone(machine):
    """On a machine whose other work holds every core, a large call runs on one thread (split
    threads would wait on each other a scheduler slice at a time); idle, on the pool."""
    before = numba.get_num_threads()
    machine(threads.cores())
    with threads.numba_threads_for(10 * threads.SERIAL_BELOW):
        assert numba.get_num_threads() == 1
    machine(0)
    with threads.numba_threads_for(10 * threads.SERIAL_BELOW):
        assert numba.get_num_threads() == min(before, threads.cores())
    assert numba.get_num_threads() == before


def test_idle_cores_reads_the_machine_now_not_the_load_average(machine, monkeypatch):
    """A load that has just started (load average still 0) or just ended (still high): the
    policy follows /proc/stat, where the 1-minute average over- or undersubscribed."""
    n = threads.cores()
    monkeypatch.setattr(threads.os, "getloadavg", lambda: (0.0, 0.0, 0.0))  # lagging: idle
    for busy in range(n + 1):
        machine(busy)
        assert threads.idle_cores() == max(1, n - busy)
    monkeypatch.setattr(threads.os, "getloadavg", lambda: (1.0 + n, 0.0, 0.0))  # lagging: busy
    machine(0)
    assert threads.idle_cores() == n


def test_idle_cores_continues_from_the_last_sample(machine, monkeypatch):
    """A call after SAMPLE_S reads the machine against the last call's sample, without a new
    pair: the busy cores it reports are those of that interval."""
    n = threads.cores()
    machine(0)
    assert threads.idle_cores() == n
    threads._read_proc_stat.busy = n  # busy from now on
    last = threads._last["sample"]
    monkeypatch.setattr(threads, "_last", {**threads._last, "sample": threads.dataclasses.replace(
        last, t_s=last.t_s - 2 * threads.SAMPLE_S)})  # fmt: skip
    assert threads.idle_cores() == 1


def test_own_threads_are_not_other_work():
    """Cores busy with this process's own threads (its CPU time) count as free for it."""
    n = threads.cores()
    a = threads._CpuSample(0.0, idle=0.0, total=0.0, own_s=0.0)
    busy_by_me = threads._CpuSample(1.0, idle=0.0, total=100.0 * n, own_s=float(n))
    busy_by_others = threads._CpuSample(1.0, idle=0.0, total=100.0 * n, own_s=0.0)
    assert threads._free_cores(a, busy_by_me) == pytest.approx(n)
    assert threads._free_cores(a, busy_by_others) == 0.0


def test_idle_cores_falls_back_to_the_load_average_without_proc_stat(monkeypatch):
    def missing() -> str:
        raise OSError("no /proc/stat")

    monkeypatch.setattr(threads, "_last", {})
    monkeypatch.setattr(threads, "_read_proc_stat", missing)
    monkeypatch.setattr(threads.os, "getloadavg", lambda: (1.0 + threads.cores(), 0.0, 0.0))
    assert threads.idle_cores() == 1
    monkeypatch.setattr(threads.os, "getloadavg", lambda: (1.0, 0.0, 0.0))
    assert threads.idle_cores() == threads.cores()


def test_blas_blocks_of_several_threads_leave_busy_cores_alone(machine):
    """blas_threads(n > 1) takes no more BLAS threads than the idle cores (numba's share
    follows), so the two libraries together never oversubscribe a loaded machine."""
    machine(threads.cores())
    with threads.blas_threads(threads.cores()):
        assert numba.get_num_threads() * 1 <= threads.cores()
        assert all(int(get()) == 1 for _, get in threads._openblas())


@pytest.mark.parametrize(
    ("user", "set_here"),
    [
        ({}, {"OMP_WAIT_POLICY": "PASSIVE", "OPENBLAS_THREAD_TIMEOUT": "4"}),
        ({"OMP_WAIT_POLICY": "ACTIVE"}, {"OPENBLAS_THREAD_TIMEOUT": "4"}),
        ({"GOMP_SPINCOUNT": "300000"}, {"OPENBLAS_THREAD_TIMEOUT": "4"}),
        ({"KMP_BLOCKTIME": "200"}, {"OPENBLAS_THREAD_TIMEOUT": "4"}),
        ({"OPENBLAS_THREAD_TIMEOUT": "28"}, {"OMP_WAIT_POLICY": "PASSIVE"}),
    ],
)
def test_thread_wait_defaults_only_where_the_user_set_nothing(user, set_here):
    """The sleeping-pool defaults fill only what is unset: a user's wait policy (or libgomp's
    spin count, Intel's block time, OpenBLAS's timeout) is kept as given."""
    environ = dict(user)
    assert flexwing.set_thread_wait_defaults(environ) == set_here
    assert environ == {**user, **set_here}
    assert flexwing.set_thread_wait_defaults(environ) == {}  # a second import changes nothing


PARALLEL_CALL = """
import flexwing, numba
from numba import njit, prange

@njit(parallel=True)
def total(n):
    s = 0.0
    for i in prange(n):
        s += i
    return s

total(64)
print(numba.threading_layer())
"""


@pytest.mark.parametrize(("user", "policy", "spin"), [
    ({}, "PASSIVE", "0"),
    ({"OMP_WAIT_POLICY": "ACTIVE"}, "ACTIVE", "30000000000"),
    ({"GOMP_SPINCOUNT": "300000"}, "PASSIVE", "300000"),  # libgomp's own default when unset
])  # fmt: skip
def test_numbas_openmp_pool_starts_with_the_wait_policy_in_force(user, policy, spin):
    """In a fresh process importing flexwing, libgomp (numba's omp layer) reads the default
    or the user's setting when numba starts it (its own report, OMP_DISPLAY_ENV)."""
    waits = {k for name, (_, alt) in flexwing.THREAD_WAIT_DEFAULTS.items() for k in (name, *alt)}
    keep = {k: v for k, v in os.environ.items() if k not in waits}  # the runner's too
    env = {**keep, **user, "OMP_DISPLAY_ENV": "VERBOSE", "NUMBA_NUM_THREADS": "2"}
    env.pop("OMP_NUM_THREADS", None)
    run = subprocess.run([sys.executable, "-c", PARALLEL_CALL], env=env, capture_output=True,
                         text=True, check=True)  # fmt: skip
    if run.stdout.split()[-1] != "omp":
        pytest.skip(f"numba's threading layer is {run.stdout.split()[-1]}, not libgomp")
    assert f"OMP_WAIT_POLICY = '{policy}'" in run.stderr
    assert f"GOMP_SPINCOUNT = '{spin}'" in run.stderr


LOADED_LATE = """
import ctypes, shutil, sys
from flexwing import threads

threads._openblas()  # the first call: the libraries loaded now are found and kept
maps = sorted({line.split()[-1] for line in open("/proc/self/maps") if "openblas" in line.lower()})
if not maps:
    sys.exit(77)
late = sys.argv[1] + "/libopenblas_loaded_late.so"  # a copy: the loader maps it anew
shutil.copy(maps[0], late)
set_threads, get = next(threads._thread_functions(ctypes.CDLL(late)))
set_threads(2)
if int(get()) < 2:
    sys.exit(78)
with threads.blas_threads(1):
    inside = int(get())
print(inside, int(get()))
"""


def test_an_openblas_loaded_after_the_first_call_is_limited_too(tmp_path):
    """The OpenBLAS found are kept between calls, yet one loaded later (as scipy's after
    numpy's) runs the block on one thread and is restored after: a fresh process loads a copy
    of its OpenBLAS (a new object for the loader) after a first call."""
    run = subprocess.run([sys.executable, "-c", LOADED_LATE, str(tmp_path)], capture_output=True,
                         text=True)  # fmt: skip
    if run.returncode in (77, 78):
        pytest.skip("no OpenBLAS loaded" if run.returncode == 77 else "one core: one thread")
    assert run.returncode == 0, run.stderr
    assert run.stdout.split() == ["1", "2"]


THREADS_AND_IMPORTS = """
import importlib.machinery, importlib.util, shutil, sys, threading
import _bisect
from flexwing import threads

def look(n):
    for _ in range(n):
        threads._openblas()

def imports(n):  # a thread's imports of extension modules: each a dlopen with the GIL held
    for k in range(n):
        path = shutil.copy(_bisect.__file__, f"{sys.argv[1]}/_bisect{k}.so")
        loader = importlib.machinery.ExtensionFileLoader("_bisect", path)
        importlib.util.module_from_spec(importlib.util.spec_from_loader("_bisect", loader))
        sum(range(20000))  # Python work between them: it asks for the GIL

runs = [threading.Thread(target=look, args=(20000,)) for _ in range(2)]
runs.append(threading.Thread(target=imports, args=(100,)))
for t in runs:
    t.start()
for t in runs:
    t.join()
print("done")
"""


def test_the_loaders_counts_are_read_safely_beside_other_threads(tmp_path):
    """Threads looking for the OpenBLAS (blas_threads) beside each other and beside a thread
    importing extension modules all finish: no Python runs inside the loader's lock, where a
    thread switch let the other thread's dlopen (GIL held) wait for it while it waited for
    the GIL (a hang of the process within 0.5 s in each of 4 runs with a Python callback)."""
    run = subprocess.run([sys.executable, "-c", THREADS_AND_IMPORTS, str(tmp_path)],
                         capture_output=True, text=True, timeout=300)  # fmt: skip
    assert run.returncode == 0 and run.stdout.split() == ["done"], run.stderr
