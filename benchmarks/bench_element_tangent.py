"""Time per element of the closed-form element tangent (compiled, element.element_tangent) vs
the complex-step one (10,000 elements).

Run: python benchmarks/bench_element_tangent.py
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from flexwing.structure.element import element_tangent
from flexwing.structure.rotations import crv_to_rot

# the complex-step oracle lives with its test (tests/structure/test_element_tangent.py)
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "structure"))
from test_element_tangent import element_tangent_complex_step  # noqa: E402

N_ELEMENTS = 10_000
REPEATS = 5


def _state(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)

    def rots(max_angle):
        v = rng.normal(size=(n, 3))
        v *= (rng.uniform(0.0, max_angle, n) / np.linalg.norm(v, axis=1))[:, None]
        return crv_to_rot(v)

    R1 = rots(np.pi)
    R2 = R1 @ rots(2.5)
    L0 = rng.uniform(0.3, 2.0, n)
    x1 = rng.normal(size=(n, 3))
    x2 = x1 + L0[:, None] * rng.normal(size=(n, 3))
    A = rng.normal(size=(n, 6, 6))
    S = A @ np.swapaxes(A, -1, -2) + np.eye(6)
    return x1, x2, R1, R2, rots(np.pi), L0, S


def _best_time(fun, args) -> float:
    fun(*args)  # warm-up
    best = np.inf
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        fun(*args)
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    args = _state(N_ELEMENTS)
    ta = _best_time(element_tangent, args)
    tc = _best_time(element_tangent_complex_step, args)
    per = 1e6 / N_ELEMENTS
    print(f"elements: {N_ELEMENTS}, best of {REPEATS}")
    print(f"closed form:   {ta * per:8.3f} us/element  ({ta * 1e3:8.2f} ms total)")
    print(f"complex step:  {tc * per:8.3f} us/element  ({tc * 1e3:8.2f} ms total)")
    print(f"ratio complex-step / closed form: {tc / ta:.2f}")


if __name__ == "__main__":
    main()
