"""External velocity fields: the free stream plus gusts convected at the free-stream speed.

A flow is a callable ``flow(points_A (P, 3), t) -> velocity_A (P, 3)``. A gust's profile is a
function of the distance s = x0 + U t - p . V/|V| that its front has travelled past the point p,
so it is frozen in the air and convected with the free stream.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from flexwing.errors import CaseError


def _as_vector(name: str, v: ArrayLike) -> NDArray:
    a = np.asarray(v, dtype=float)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise CaseError(name, np.asarray(v).tolist(), "a finite 3-vector")
    return a


@dataclass(frozen=True)
class UniformFlow:
    """The free stream V_inf_A, the same everywhere."""

    V_inf_A: NDArray

    def __call__(self, points: NDArray, t: float) -> NDArray:
        return np.broadcast_to(np.asarray(self.V_inf_A, dtype=float), np.shape(points)).copy()


def free_stream_A(alpha_rad: float, beta_rad: float = 0.0) -> NDArray[np.float64]:
    """Unit free-stream direction (cos a cos b, -sin b, sin a cos b) in frame A."""
    a, b = alpha_rad, beta_rad
    return np.array([np.cos(a) * np.cos(b), -np.sin(b), np.sin(a) * np.cos(b)])


def free_stream(speed: float, alpha: float = 0.0, beta: float = 0.0) -> UniformFlow:
    """Free stream of ``speed`` at incidence alpha and sideslip beta (rad), frame A."""
    if not np.isfinite(speed) or speed < 0:
        raise CaseError("speed", speed, "a speed >= 0 (m/s)")
    return UniformFlow(speed * free_stream_A(alpha, beta))


@dataclass(frozen=True)
class Gust:
    """Free stream plus a gust w(s) direction, s the distance travelled past the point by the
    gust front, which is on the plane p . V/|V| = x0 at t = 0."""

    V_inf_A: NDArray
    profile: Callable[[NDArray], NDArray]
    direction_A: NDArray
    x0: float = 0.0

    def __call__(self, points: NDArray, t: float) -> NDArray:
        V = np.asarray(self.V_inf_A, dtype=float)
        U = np.linalg.norm(V)
        s = self.x0 + U * t - np.asarray(points) @ (V / U)
        return V[None, :] + self.profile(s)[:, None] * self.direction_A[None, :]


def sharp_edged_gust(
    V_inf_A: ArrayLike, amplitude: float, direction_A: ArrayLike = (0, 0, 1), x0: float = 0.0
) -> Gust:
    """Sharp-edged gust of velocity ``amplitude`` (m/s) behind a front convected with V."""
    V = _as_vector("V_inf_A", V_inf_A)
    if np.linalg.norm(V) <= 0:
        raise CaseError("V_inf_A", V.tolist(), "a non-zero free stream (the gust convects with it)")
    d = _as_vector("direction_A", direction_A)
    amp = float(amplitude)
    return Gust(V, lambda s: np.where(s >= 0.0, amp, 0.0), d / np.linalg.norm(d), float(x0))


def one_minus_cosine_gust(
    V_inf_A: ArrayLike,
    length: float,
    amplitude: float,
    direction_A: ArrayLike = (0, 0, 1),
    x0: float = 0.0,
) -> Gust:
    """1-cosine gust w = (w0 / 2)(1 - cos(2 pi s / L)) for 0 <= s <= L (L the gust length, m)."""
    V = _as_vector("V_inf_A", V_inf_A)
    if np.linalg.norm(V) <= 0:
        raise CaseError("V_inf_A", V.tolist(), "a non-zero free stream (the gust convects with it)")
    if not np.isfinite(length) or length <= 0:
        raise CaseError("length", length, "a gust length > 0 (m)")
    d = _as_vector("direction_A", direction_A)
    L, w0 = float(length), float(amplitude)

    def profile(s):
        return np.where((s >= 0) & (s <= L), 0.5 * w0 * (1 - np.cos(2 * np.pi * s / L)), 0.0)

    return Gust(V, profile, d / np.linalg.norm(d), float(x0))


@dataclass(frozen=True)
class UserGust:
    """Free stream plus a user gust field ``func(points_A, t) -> (P, 3)`` (m/s, frame A)."""

    V_inf_A: NDArray
    func: Callable[[NDArray, float], NDArray]

    def __call__(self, points: NDArray, t: float) -> NDArray:
        return np.asarray(self.V_inf_A, dtype=float)[None, :] + np.asarray(self.func(points, t))
