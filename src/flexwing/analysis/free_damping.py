"""Peak growth rate of one tracked root of the free aircraft over a speed range: the smooth
constraint of the bounded first-instability problem (docs/sensitivity.md, issue 16 item 5a).

    g(p, t) = the first peak over V in [V_lo, t] of Re s(V, p)   (s the tracked root, about the
                                                                trim; t itself while Re s rises)

An onset constraint t <= V_c(p) vanishes where the root stops crossing (its crossings merge in a
fold); g does not: at an interior maximiser V* (dRe s/dV = 0) the envelope theorem gives
dg/dp = Re ds/dp at (V*, p) and dg/dt = 0; at the end V* = t, dg/dp = Re ds/dp and dg/dt =
Re ds/dV there. Both from Eq. B (``free_onset_gradient``: d z = w^H dA v / w^H v, dA by
differences of the re-trimmed model). With g(p, t) <= 0 for an oscillatory root, g <= t is
the onset constraint wherever the root crosses once and rises, and the peak damping where it
does not cross.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize_scalar

from flexwing.analysis.sensitivity import (
    DesignVariable,
    FreeOnset,
    eigenpair,
    fastest_slow_root_of,
    free_onset_gradient,
    trimmed_state_matrix,
)
from flexwing.coupling.trim import TrimResult
from flexwing.errors import CaseError
from flexwing.linear.beam import LinearBeam
from flexwing.model.parts import Aircraft

PEAK_TOL_MS = 1e-3  # m/s, the maximiser's; the peak's error ~ |Re s''| tol^2 / 2 ~ 1e-7 /s


@dataclass
class BranchPeak:
    """The first peak over [V_lo, t] of Re s of one root: ``value`` (1/s) at ``speed_ms``;
    ``at_end``: the maximiser is t itself; ``root``: the eigenpair there (for the gradient);
    ``track``: (V, s) along the range, the root followed from ``s_start`` at V_lo."""

    value: float
    speed_ms: float
    at_end: bool
    root: FreeOnset
    track: list[tuple[float, complex]]
    end: FreeOnset  # the root at the last speed


class TrimCache:
    """Trims of one design by speed: each new trim starts from the nearest one (trim_sweep)."""

    def __init__(self, aircraft: Aircraft, rho: float, basis: LinearBeam, wake_chords: float,
                 alpha: float = 0.01, seed: Mapping[float, TrimResult] | None = None):  # fmt: skip
        self.aircraft, self.rho, self.basis = aircraft, rho, basis
        self.wake_chords, self.alpha = wake_chords, alpha
        self.trims: dict[float, TrimResult] = dict(seed or {})
        self.models: dict[float, tuple[NDArray, float, TrimResult]] = {}

    def model(self, V: float) -> tuple[NDArray, float, TrimResult]:
        """(A, dt, trim) of the discrete model about the trim at V (kept: every root at V)."""
        if V in self.models:
            return self.models[V]
        start = self.trims[min(self.trims, key=lambda u: abs(u - V))] if self.trims else None
        A, dt, tr = trimmed_state_matrix(self.aircraft, V, self.rho, self.basis, start,
                                         self.wake_chords, self.alpha)  # fmt: skip
        self.trims[V] = tr
        self.models[V] = (A, dt, tr)
        return A, dt, tr

    def root(self, V: float, s_guess: complex) -> FreeOnset:
        """The root of A(V) nearest s_guess (inverse iteration twice: v, w to round-off)."""
        A, dt, tr = self.model(V)
        z, v, w = eigenpair(A, np.exp(s_guess * dt))
        z, v, w = eigenpair(A, z)
        return FreeOnset(V, complex(np.log(z) / dt), z, dt, v, w, tr, self.basis, None)


def fastest_slow_root(cache: TrimCache, V: float) -> FreeOnset:
    """The least stable rigid-body (slow) root at V (``sensitivity.fastest_slow_root_of`` on the
    dense spectrum, below SLOW_ROOT_HZ), its eigenpair by inverse iteration: where two roots
    meet and leave on each other's paths (the SFW's BFF pair and phugoid) no tracking decides
    which one grows, the spectrum does."""
    A, dt, _ = cache.model(V)
    return cache.root(V, fastest_slow_root_of(A, dt))


def branch_peak(cache: TrimCache, s_start: complex, speeds_ms: Sequence[float]) -> BranchPeak:
    """The first peak of Re s over [speeds_ms[0], speeds_ms[-1]] of the root found nearest
    ``s_start`` at the first speed and followed along ``speeds_ms`` (ascending; linear
    predictor: steps small against the distance to the next root): its first local
    maximum along the range (refined to PEAK_TOL_MS by Brent's method between the grid points
    about it), or speed_hi where Re s still rises there. The first, not the global, maximum:
    past its peak a root may meet another one (the SFW's BFF pair the phugoid) and leave on
    the other's path, which the first peak does not follow."""
    speeds = np.asarray(speeds_ms, float)
    n = len(speeds)
    if n < 2 or np.any(np.diff(speeds) <= 0):
        raise CaseError("speeds_ms", f"{speeds.tolist()}", "two or more ascending speeds")
    roots = [cache.root(float(speeds[0]), s_start)]
    for k in range(1, n):
        guess = roots[-1].s if k == 1 else 2 * roots[-1].s - roots[-2].s
        roots.append(cache.root(float(speeds[k]), guess))
    re = np.array([r.s.real for r in roots])
    track = [(r.speed_ms, r.s) for r in roots]
    falls = np.flatnonzero(np.diff(re) < 0)
    k = int(falls[0]) if falls.size else n - 1
    if k in (0, n - 1):
        return BranchPeak(float(re[k]), roots[k].speed_ms, k == n - 1, roots[k], track, roots[-1])
    best = _interior_peak(cache, roots[k - 1], roots[k], roots[k + 1])
    return BranchPeak(best.s.real, best.speed_ms, False, best, track, roots[-1])


def _interior_peak(
    cache: TrimCache, left: FreeOnset, mid: FreeOnset, right: FreeOnset
) -> FreeOnset:
    """max Re s on [left, right] (mid the best grid point) by Brent's method (parabolic steps),
    the maximiser to PEAK_TOL_MS."""
    known = {mid.speed_ms: mid}

    def minus_re(V: float) -> float:
        near = min(known.values(), key=lambda r: abs(r.speed_ms - V))
        known[V] = cache.root(float(V), near.s)
        return -known[V].s.real

    minimize_scalar(minus_re, bounds=(left.speed_ms, right.speed_ms), method="bounded",
                    options={"xatol": PEAK_TOL_MS})  # fmt: skip
    return max(known.values(), key=lambda r: r.s.real)


def peak_gradient(
    aircraft: Aircraft, root: FreeOnset, at_end: bool, variables: Sequence[DesignVariable],
    rho: float, wake_chords: float, design: Mapping[str, float] | None = None,
    alpha: float = 0.01,
) -> tuple[NDArray, float, float]:  # fmt: skip
    """(dg/dp for every variable, dg/dt, Re ds/dV) of g = Re s of ``root`` (a BranchPeak's
    ``root`` or ``end``): Re ds/dp there (at an interior peak the envelope theorem), dg/dt =
    Re ds/dV where the root is at the range's end t (``at_end``), else 0 (and Re ds/dV ~ 0
    there: the maximiser's check)."""
    _, ds_dV, ds_dp = free_onset_gradient(aircraft, root, variables, rho, wake_chords, alpha,
                                          design=design)  # fmt: skip
    d_dt = ds_dV.real if at_end else 0.0
    return np.array([d.real for d in ds_dp]), float(d_dt), float(ds_dV.real)
