"""Checks of the numbers a user gives (command-line flags, sweep options) before any work: each
raises a CaseError naming the flag, the value and what was expected (flexwing.cli turns it into
one line and exit status 2; flexwing.sweep renames the flag to its option). Also the parsing of
a speed grid, ``parse_speeds``, shared by ``flexwing flutter`` and flutter sweeps.

``None`` means "not given" and passes every check; the command's default applies.
"""

from __future__ import annotations

import math

import numpy as np

from flexwing.errors import CaseError
from flexwing.limits import check_points

MAX_NEWMARK_DAMPING = 0.5  # Newmark alpha: gamma = 1/2 + alpha, beta = (1 + alpha)^2 / 4 stays


def is_real(value) -> bool:
    """A finite int or float (not a bool, a word or None)."""
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def positive(flag: str, value: float | None, what: str) -> None:
    """A finite number > 0 (a speed, a density, a time step, a wake length)."""
    if value is not None and not (is_real(value) and value > 0):
        raise CaseError(flag, value, f"a finite {what} > 0")


def finite(flag: str, value: float | None, what: str) -> None:
    """A finite number (an incidence, a sideslip, a load component)."""
    if value is not None and not is_real(value):
        raise CaseError(flag, value, f"a finite {what}")


def within(flag: str, value: float | None, low: float, high: float, what: str) -> None:
    """A finite number in [low, high]."""
    if value is not None and not (is_real(value) and low <= value <= high):
        raise CaseError(flag, value, f"{what} in [{low:g}, {high:g}]")


def at_least(flag: str, value: int | None, minimum: int, what: str) -> None:
    """An integer >= minimum (a number of modes, of load steps; not a bool, a float or a word)."""
    integer = isinstance(value, int) and not isinstance(value, bool)
    if value is not None and not (integer and value >= minimum):
        raise CaseError(flag, value, f"{what}: an integer >= {minimum}")


def newmark_damping(flag: str, value: float | None) -> None:
    """The Newmark-beta numerical damping alpha, in [0, 0.5] as [simulation].alpha."""
    within(flag, value, 0.0, MAX_NEWMARK_DAMPING, "a Newmark numerical damping alpha")


def flow(speed_flag: str, speed: float | None, rho: float | None) -> None:
    """A flow: speed (m/s) and air density (kg/m3), both finite and > 0."""
    positive(speed_flag, speed, "speed (m/s)")
    positive("--rho", rho, "air density (kg/m3)")


def parse_speeds(text: str, insist: bool = False) -> np.ndarray:
    """'60:140:2' (start:stop:step, stop included when on the grid, never passed) or
    '60,80,100' -> speeds (m/s): finite, > 0, increasing, at least two, at most
    limits.MAX_ANALYSIS_POINTS (unless ``insist``)."""
    form = "start:stop:step (0 < start < stop, step > 0) or a list of speeds (m/s)"
    try:
        if ":" in text:
            a, b, s = (float(x) for x in text.split(":"))
            if not (np.isfinite([a, b, s]).all() and 0 < a < b and s > 0):
                raise ValueError
            n = np.floor((b - a) / s + 1e-9) + 1  # grid points a + k s <= b (round-off kept)
            check_points("--speeds", text, n, insist)
            v = np.arange(a, a + (n - 0.5) * s, s)
        else:
            v = np.array([float(x) for x in text.replace(",", " ").split()])
    except ValueError as exc:
        raise CaseError("--speeds", text, form) from exc
    if v.size < 2 or not np.all(np.isfinite(v)) or np.any(np.diff(v) <= 0) or v[0] <= 0:
        raise CaseError("--speeds", text, "at least two finite, increasing speeds > 0 (m/s)")
    check_points("--speeds", text, v.size, insist)
    return v


def check_flutter_flags(rho, alpha_deg, n_modes, wake_chords, numerical_damping) -> None:
    """The numbers of ``flexwing flutter`` and of flutter sweeps, before any work."""
    positive("--rho", rho, "air density (kg/m3)")
    within("--alpha", alpha_deg, -30.0, 30.0, "an incidence (deg)")
    at_least("--n-modes", n_modes, 1, "a number of vibration modes")
    positive("--wake-chords", wake_chords, "wake length (chords)")
    newmark_damping("--numerical-damping", numerical_damping)
