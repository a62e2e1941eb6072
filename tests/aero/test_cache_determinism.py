"""The Biot-Savart kernels give the same bits whether numba compiles them in the process (an
empty cache) or loads them from its cache.

Why they could differ: a ``parallel=True`` kernel's loop body is compiled by numba into
a library of its own, optimised and loaded into the JIT first; the kernel's library links a
copy of it and optimises it again, and only that copy goes into the cache. The compiling
process runs the first (the JIT resolves the copy's weak symbol to it), a process loading from
the cache the second; under ``fastmath`` ``reassoc`` the second optimisation re-associates and
fuses the sums differently (1.8e-15 in most entries of the SFW's bound normal-wash matrix).
Of the kernels here only ``_normalwash_influence`` differed; its fastmath is now without
``reassoc`` (it has no reduction to vectorise), which makes it agree at no cost in its speed.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import pytest

CHILD = textwrap.dedent(
    """
    import hashlib
    import numpy as np
    from flexwing.aero import rectangular_wing
    from flexwing.aero.biot_savart import (grid_induced_velocity, grid_normalwash_influence,
                                          induced_velocity, normalwash_influence, ring_grids,
                                          velocity_influence)

    rng = np.random.default_rng(7)
    p, n = rng.normal(size=(60, 3)), rng.normal(size=(60, 3))
    a, b = rng.normal(size=(300, 3)), rng.normal(size=(300, 3))
    ring = rng.integers(0, 40, size=(300, 2))
    sign = rng.choice([-1.0, 1.0], size=(300, 2))
    v = induced_velocity(p, a, b, rng.normal(size=300), 1e-3)
    w = normalwash_influence(p, n, a, b, ring, sign, 40, 1e-3)
    u = velocity_influence(p, a, b, ring, sign, 40, 1e-3)
    grid = rectangular_wing(8.0, 1.0, 4, 8)
    zw = grid.zeta_A[-1][None] + (np.arange(13) / 4)[:, None, None] * [1.0, 0.0, 0.0]
    zw[1:, :, 2] += 0.01 * rng.normal(size=zw[1:, :, 2].shape)
    gw = ring_grids([zw], [grid.mirror], 1e-6)
    gv = grid_induced_velocity(p, gw, [rng.normal(size=(12, 8))])
    gn = grid_normalwash_influence(p, n, gw, 96)
    for x in (v, w, u, gv, gn):
        print(hashlib.sha256(np.ascontiguousarray(x).tobytes()).hexdigest())
    """
)


def run_child(cache_dir: str) -> list[str]:
    """The kernels' output digests from a child process on numba cache ``cache_dir``."""
    threads = ("OMP", "NUMBA", "OPENBLAS", "MKL")
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir, **{f"{t}_NUM_THREADS": "1" for t in threads})
    env.pop("NUMBA_DISABLE_JIT", None)
    out = subprocess.run([sys.executable, "-c", CHILD], env=env, capture_output=True, text=True,
                         timeout=300, check=True)  # fmt: skip
    return out.stdout.split()


@pytest.fixture(scope="module")
def digests(tmp_path_factory) -> dict[str, list[str]]:
    """Digests of a cold run (empty cache) and of two warm runs after it."""
    cache = str(tmp_path_factory.mktemp("numba_cache"))
    return {name: run_child(cache) for name in ("cold", "warm", "warm2")}


def test_warm_runs_bit_identical(digests):
    assert digests["warm"] == digests["warm2"]


KERNELS = ("induced_velocity", "normalwash_influence", "velocity_influence",
           "grid_induced_velocity", "grid_normalwash_influence")  # fmt: skip


def test_cold_equals_warm(digests):
    pairs = zip(KERNELS, digests["cold"], digests["warm"], strict=True)
    differ = [k for k, c, w in pairs if c != w]
    assert not differ, f"compiled in the process against loaded from the cache: {differ}"
