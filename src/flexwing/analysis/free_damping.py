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
    fastest_slow_root_of,
    free_onset_gradient,
    onset_root,
    root_speed_rate,
    trimmed_state_matrix,
)
from flexwing.coupling.trim import TrimResult
from flexwing.errors import CaseError
from flexwing.linear.beam import LinearBeam
from flexwing.model.parts import Aircraft

PEAK_TOL_MS = 1e-3  # m/s, Brent's bracket on the maximiser, then Newton (``refined_peak``)
NEWTON_STEP_MS = 2e-3  # m/s, half-step of the central differences of Re s in V there (near
# the meeting of two roots Re s bends on 0.02 m/s: the SFW optimum's peak moved 1e-3 m/s with 0.02)
NEWTON_TOL_MS = 1e-6  # m/s: the peak's error |Re s''| dV^2 / 2 ~ 1e-13 /s (Brent's 1e-3 left
# up to 2.5e-8 /s, which differences of the peak over a design step of 3e-5 read as 1e-3)
CURVATURE_STEP_MS = 1e-2  # m/s, half-step of the differences of the exact Re ds/dV for the
# curvature (its scatter ~2e-5 /s per m/s: 1e-3 of the SFW optimum's peak curvature, -1.49)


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
    """Trims of one design by speed: each new trim starts from the nearest one (trim_sweep);
    ``polish``: every model's modes refined to round-off (sensitivity_trim.polished_model:
    near the meeting of two roots the eigensolver's ~1e-8 in the shapes moves the peak by
    ~1e-5 /s)."""

    def __init__(self, aircraft: Aircraft, rho: float, basis: LinearBeam, wake_chords: float,
                 alpha: float = 0.01, seed: Mapping[float, TrimResult] | None = None,
                 polish: bool = False):  # fmt: skip
        self.aircraft, self.rho, self.basis = aircraft, rho, basis
        self.wake_chords, self.alpha, self.polish = wake_chords, alpha, polish
        self.trims: dict[float, TrimResult] = dict(seed or {})
        self.models: dict[float, tuple[NDArray, float, TrimResult]] = {}

    def model(self, V: float) -> tuple[NDArray, float, TrimResult]:
        """(A, dt, trim) of the discrete model about the trim at V (kept: every root at V)."""
        if V in self.models:
            return self.models[V]
        start = self.trims[min(self.trims, key=lambda u: abs(u - V))] if self.trims else None
        A, dt, tr = trimmed_state_matrix(self.aircraft, V, self.rho, self.basis, start,
                                         self.wake_chords, self.alpha,
                                         polish=self.polish)  # fmt: skip
        self.trims[V] = tr
        self.models[V] = (A, dt, tr)
        return A, dt, tr

    def root(self, V: float, s_guess: complex) -> FreeOnset:
        """The root of A(V) nearest s_guess (inverse iteration twice: v, w to round-off)."""
        A, dt, tr = self.model(V)
        return onset_root(A, dt, V, s_guess, tr, self.basis)

    def ds_dV(self, root: FreeOnset) -> complex:
        """ds/dV of ``root`` by Eq. B (w^H dA/dV v / w^H v, dA/dV by differences of the model
        re-trimmed at V +- 1e-3 V): not a difference of two roots, whose ~5e-7 /s scatter (the
        trims' own, times the root's condition ~1e4) a small step would divide."""
        return root_speed_rate(self.aircraft, root, self.rho, self.wake_chords, self.alpha,
                      polish=self.polish)  # fmt: skip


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
    predictor: steps small against the distance to the next root): its first interior local
    maximum along the range, after the first rise (refined by Brent's method between the grid
    points about it, then Newton: ``refined_peak``), or speed_hi where Re s still rises
    there; or the first speed where Re s is higher there (the max over the range up to that
    peak: a root that first falls and then rises to a crossing is not bounded by its start).
    The first, not the global, maximum: past its peak a root may meet another one (the SFW's
    BFF pair the phugoid) and leave on the other's path, which the first peak does not
    follow."""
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
    rises = np.flatnonzero(np.diff(re) > 0)
    falls = np.flatnonzero(np.diff(re) < 0)
    falls = falls[falls > rises[0]] if rises.size else falls[:0]
    k = int(falls[0]) if falls.size else n - 1
    if k == n - 1:
        peak = BranchPeak(float(re[k]), roots[k].speed_ms, True, roots[k], track, roots[-1])
    else:
        best = _interior_peak(cache, roots[k - 1], roots[k], roots[k + 1])
        peak = BranchPeak(best.s.real, best.speed_ms, False, best, track, roots[-1])
    if re[0] > peak.value:  # the start is the range's maximum up to the first peak
        return BranchPeak(float(re[0]), roots[0].speed_ms, False, roots[0], track, roots[-1])
    return peak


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
    return refined_peak(cache, max(known.values(), key=lambda r: r.s.real))


def refined_peak(cache, best: FreeOnset, steps: int = 3) -> FreeOnset:
    """The maximiser of Re s refined by Newton on d(Re s)/dV = 0 from ``best``. With a cache
    that has ``ds_dV`` (TrimCache): d(Re s)/dV exact (Eq. B) at each iterate, d2/dV2 once by
    central differences of it of half-step CURVATURE_STEP_MS (a chord Newton); Re s itself
    scatters by ~5e-7 /s from one trim to the next (the trims' residual floor times the root's
    condition kappa ~ 1e4 on the SFW optimum), so its differences over NEWTON_STEP_MS would place
    the maximiser only to ~1e-4 m/s, and the envelope gradient dg/dp = Re ds/dp there, which
    moves 0.33 % per mm/s, to a few 1e-4 (docs/sensitivity.md, eighth session). Without it:
    d/dV and d2/dV2 by central differences of Re s of half-step NEWTON_STEP_MS (truncation ~
    h^2 d3/dV3 / (6 d2/dV2), ~1e-7 m/s), a step that does not raise Re s stopping. Either way
    until the step is below NEWTON_TOL_MS; no maximum there (a curvature >= 0) stops it; the
    root at the last iterate."""
    if not hasattr(cache, "ds_dV"):
        return _refined_by_values(cache, best, steps)
    h = CURVATURE_STEP_MS
    V = best.speed_ms
    plus, minus = (cache.ds_dV(cache.root(V + k * h, best.s)).real for k in (1.0, -1.0))
    curvature = (plus - minus) / (2 * h)
    if not curvature < 0:  # no maximum, or no finite slope (w^H v -> 0 where two roots meet)
        return best
    for _ in range(steps):
        step = -cache.ds_dV(best).real / curvature
        if not abs(step) <= h:  # outside the curvature's own interval (or NaN): not its Newton
            break
        best = cache.root(best.speed_ms + step, best.s)
        if abs(step) < NEWTON_TOL_MS:
            break
    return best


def _refined_by_values(cache, best: FreeOnset, steps: int) -> FreeOnset:
    """``refined_peak`` by central differences of Re s (a cache with ``root`` only)."""
    h = NEWTON_STEP_MS
    for _ in range(steps):
        V = best.speed_ms
        f_plus, f_minus = (cache.root(V + k * h, best.s).s.real for k in (1.0, -1.0))
        curvature = (f_plus - 2 * best.s.real + f_minus) / h**2
        if curvature >= 0:
            break
        step = -(f_plus - f_minus) / (2 * h) / curvature
        moved = cache.root(V + step, best.s)
        if moved.s.real < best.s.real - 1e-12:
            break
        best = moved
        if abs(step) < NEWTON_TOL_MS:
            break
    return best


def peak_gradient(
    aircraft: Aircraft, root: FreeOnset, at_end: bool, variables: Sequence[DesignVariable],
    rho: float, wake_chords: float, design: Mapping[str, float] | None = None,
    alpha: float = 0.01, method: str = "fd",
) -> tuple[NDArray, float, float]:  # fmt: skip
    """(dg/dp for every variable, dg/dt, Re ds/dV) of g = Re s of ``root`` (a BranchPeak's
    ``root`` or ``end``): Re ds/dp there (at an interior peak the envelope theorem), dg/dt =
    Re ds/dV where the root is at the range's end t (``at_end``), else 0 (and Re ds/dV ~ 0
    there: the maximiser's check)."""
    _, ds_dV, ds_dp = free_onset_gradient(aircraft, root, variables, rho, wake_chords, alpha,
                                          design=design, method=method)  # fmt: skip
    d_dt = ds_dV.real if at_end else 0.0
    return np.array([d.real for d in ds_dp]), float(d_dt), float(ds_dV.real)
