"""What a tracked root branch says about stability: where the discrete model resolves it, and
where it crosses into instability and back. Shared by the clamped (analysis/flutter.py) and the
free-flight (analysis/free_flight.py) searches, so that every instability is found, bracketed
and reported by the same rules whichever way its roots were computed.

Resolution. The coupled model is discrete in time with dt = ds / V (a wake panel per step), so
a root lambda = ln(z) / dt is only meaningful while its frequency is well below the Nyquist
frequency pi / dt of that speed; above a quarter of the sampling frequency (|Im lambda| dt >
``RESOLVED_OMEGA_DT`` = pi / 2) the wake panel no longer resolves the oscillation and the root
is not trusted. Such a point is kept in the result as *unresolved*, never dropped in silence.

The tracker's shared stage (``find_crossings``): for both searches, a branch is a sequence of
roots (lambda, structural vector v) over the speeds; each run is bisected on the speed with the
search's own ``root_at`` (the branch continued from a known root to another speed), the kind is
read from the unstable root (real: divergence) and the search names the mechanism.

Crossings. Along a branch, each run of resolved unstable points (``unstable_runs``) is one
instability. Its onset is

- ``"crossing"``: the previous point is resolved and stable; the onset speed is bisected;
- ``"first_speed"``: the branch is unstable at the first speed of the grid; the onset lies at
  or below it and is not known (``speed_ms`` None, ``onset_bracket_ms`` (None, V0));
- ``"first_resolved"``: the branch is unstable where the model first resolves it; the onset is
  between the last unresolved and the first resolved speed (``speed_ms`` None, the bracket).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from flexwing.linear.statespace import frequency_damping
from flexwing.model.json_values import finite_or_null

RESOLVED_OMEGA_DT = 0.5 * np.pi  # |Im lambda| dt above this: a quarter of the sampling rate
OSCILLATORY_HZ = 0.5  # a root below this frequency is treated as a real (static) root


class Root(Protocol):
    """A point of a branch: the root lambda (1/s) and its structural vector v."""

    lam: complex
    v: NDArray


RootAt = Callable[[int, float, Any, float], Any]  # (branch, V_from, root_from, V_to) -> root


def mac(a: NDArray, b: NDArray) -> float:
    """Modal assurance criterion |a^H b|^2 / (|a|^2 |b|^2) (0 for a zero vector)."""
    den = np.vdot(a, a).real * np.vdot(b, b).real
    return float(abs(np.vdot(a, b)) ** 2 / den) if den > 0 else 0.0


def resolved(lam: NDArray, dts: NDArray) -> NDArray:
    """True where a root lambda (n_speeds, n_branches) is finite and resolved by its speed's time
    step dt (n_speeds,): |Im lambda| dt <= RESOLVED_OMEGA_DT."""
    lam = np.asarray(lam, complex)
    with np.errstate(invalid="ignore"):
        return np.isfinite(lam) & (np.abs(lam.imag) * np.asarray(dts)[:, None] <= RESOLVED_OMEGA_DT)


@dataclass(frozen=True)
class Run:
    """Indices of one run of resolved unstable points of a branch: first unstable ``start``,
    first index after it ``stop`` (n_speeds at the end of the grid), how the onset is known
    ('crossing', 'first_speed' or 'first_resolved') and whether the run ends because the
    branch stops being resolved."""

    start: int
    stop: int
    onset: str
    ends_unresolved: bool


def unstable_runs(unstable: NDArray, known: NDArray) -> list[Run]:
    """Runs of points that are known (resolved) and unstable along one branch."""
    bad = np.asarray(unstable, bool) & np.asarray(known, bool)
    n = len(bad)
    out = []
    i = 0
    while i < n:
        if not bad[i]:
            i += 1
            continue
        onset = "first_speed" if i == 0 else "crossing" if known[i - 1] else "first_resolved"
        k = i
        while k < n and bad[k]:
            k += 1
        out.append(Run(i, k, onset, bool(k < n and not known[k])))
        i = k
    return out


def onset_bracket(speeds: NDArray, known: NDArray, run: Run) -> tuple[float | None, float]:
    """(lower, upper) bound of the onset speed of a run that is not bisected."""
    if run.onset == "first_speed":
        return None, float(speeds[0])
    return float(speeds[run.start - 1]), float(speeds[run.start])


@dataclass
class Crossing:
    """One instability of a branch: the onset ``speed_ms`` (None when the grid does not bracket
    it: see ``onset``, ``onset_bracket_ms``), the frequency at the onset (0 for a real root:
    divergence), the restabilisation (None: unstable to the end of the range, or while
    resolved), the least damping ratio zeta = -Re lambda / |lambda| on the grid over the unstable
    run (-1 exactly for a real root) and where, the mechanism and the participating modes."""

    branch: int
    speed_ms: float | None
    frequency_hz: float
    restabilises_ms: float | None
    min_damping_ratio: float
    speed_min_damping_ms: float
    mechanism: str
    participation: dict[str, float]
    kind: str = "flutter"  # "divergence" (real root), "flight dynamics" (slow rigid root)
    onset: str = "crossing"
    onset_bracket_ms: tuple[float | None, float] | None = None
    unresolved_from_ms: float | None = None
    extra: dict = field(default_factory=dict)

    @property
    def unstable_at_first_speed(self) -> bool:
        return self.onset == "first_speed"

    @property
    def sort_speed(self) -> float:
        """The onset, or the upper end of its bracket, for ordering."""
        if self.speed_ms is not None:
            return self.speed_ms
        return self.onset_bracket_ms[1] if self.onset_bracket_ms else float("inf")

    def to_dict(self) -> dict:
        b = self.onset_bracket_ms
        return {
            "speed_ms": self.speed_ms,
            "frequency_hz": self.frequency_hz,
            "restabilises_ms": self.restabilises_ms,
            "min_damping_ratio": self.min_damping_ratio,
            "speed_min_damping_ms": self.speed_min_damping_ms,
            "mechanism": self.mechanism,
            "kind": self.kind,
            "branch": self.branch,
            "participation": self.participation,
            "onset": self.onset,
            "unstable_at_first_speed": self.unstable_at_first_speed,
            "onset_bracket_ms": None if b is None else list(b),
            "unresolved_from_ms": self.unresolved_from_ms,
            **self.extra,
        }


def bisect(
    root_at: RootAt,
    unstable: Callable[[complex], bool],
    j: int,
    Va: float,
    pa: Root,
    Vb: float,
    pb: Root,
    unstable_at_b: bool,
    tol: float,
) -> tuple[float, Root, Root]:
    """Bisection on the speed for the stability change of branch j between (Va, pa) and
    (Vb, pb), each midpoint continued from the known side: the speed and the last roots on
    the side of Va and of Vb."""
    while Vb - Va > tol:
        Vm = 0.5 * (Va + Vb)
        pm = root_at(j, Va, pa, Vm)
        if unstable(pm.lam) == unstable_at_b:
            Vb, pb = Vm, pm
        else:
            Va, pa = Vm, pm
    return 0.5 * (Va + Vb), pa, pb


def secant_bracket(root_at: RootAt, unstable: Callable[[complex], bool], j: int, Va: float,
                   pa: Root, Vb: float, pb: Root, unstable_at_b: bool,
                   tol: float) -> tuple[float, Root, Root]:  # fmt: skip
    """``bisect``'s bracket to ``tol`` in fewer roots: each pass probes the two speeds tol / 2
    either side of the regula-falsi estimate of Re lambda = 0 (each continued from the known
    side), which straddle the crossing once the estimate is within tol / 2 (Re lambda is smooth
    in V: the secant error falls quadratically with the bracket); a pass that does not halve
    the bracket, or ends whose Re lambda share a sign (``unstable`` excepts a neutral root),
    falls back to the midpoint. The speed and the last roots on the side of Va and of Vb, as
    ``bisect``."""
    halve = False
    while Vb - Va > tol:
        width = Vb - Va
        probes = secant_probes(Va, pa.lam.real, Vb, pb.lam.real, tol, halve)
        for Vm in probes:
            if not Va < Vm < Vb:
                continue
            pm = root_at(j, Va, pa, Vm)
            if unstable(pm.lam) == unstable_at_b:
                Vb, pb = Vm, pm
                break
            Va, pa = Vm, pm
        halve = Vb - Va > 0.5 * width
    return 0.5 * (Va + Vb), pa, pb


def secant_probes(Va: float, fa: float, Vb: float, fb: float, tol: float,
                  halve: bool = False) -> list[float]:  # fmt: skip
    """The speeds ``secant_bracket`` probes in (Va, Vb) with Re lambda = fa, fb there: tol / 2
    either side of the regula-falsi zero, or the midpoint (``halve``, or no sign change)."""
    if halve or not (np.isfinite(fa) and np.isfinite(fb)) or fa * fb >= 0:
        return [0.5 * (Va + Vb)]
    Vs = Va + fa / (fa - fb) * (Vb - Va)
    Vs = min(max(Vs, Va + 0.5 * tol), Vb - 0.5 * tol)
    return [Vs - 0.5 * tol, Vs + 0.5 * tol]


def branch_lambdas(points: list[list[Any]], n_branches: int = -1) -> NDArray:
    """lambda (n_speeds, n_branches) of the branches' points at every speed (NaN: no point)."""
    nan = complex(np.nan, np.nan)
    lam = np.array([[nan if p is None else p.lam for p in row] for row in points], complex)
    return lam.reshape(len(points), n_branches)


Describe = Callable[[int, Root, str], dict]  # (branch, root, kind) -> fields (mechanism, ...)


def find_crossings(
    speeds: NDArray,
    points: list[list[Any]],
    known: NDArray,
    unstable: Callable[[complex], bool],
    root_at: RootAt,
    describe: Describe,
    tol_ms: float,
    make: type[Crossing] | None = None,
    refine: Callable = bisect,
) -> list[Crossing]:
    """Every crossing into instability and every restabilisation of every branch where its
    roots are known (``known`` (n_speeds, n_branches): resolved), bracketed to ``tol_ms`` by
    ``root_at`` (``refine``: ``bisect`` or ``secant_bracket``); ``describe(j, root, kind)``
    gives the mechanism fields of the crossing root (and may change the kind), ``make`` the
    Crossing class."""
    make = make or Crossing
    speeds = np.asarray(speeds, float)
    lam = np.where(known, branch_lambdas(points, known.shape[1]), complex(np.nan, np.nan))
    with np.errstate(invalid="ignore", divide="ignore"):
        g = np.where(np.abs(lam) > 0, -lam.real / np.abs(lam), 0.0)
    bad = np.array([[known[i, j] and unstable(lam[i, j]) for j in range(lam.shape[1])]
                    for i in range(len(speeds))], bool).reshape(known.shape)  # fmt: skip

    def change(j: int, k: int, unstable_after: bool) -> tuple[float, Any, Any]:
        """The stability change of branch j between speeds k - 1 and k, refined."""
        return refine(root_at, unstable, j, speeds[k - 1], points[k - 1][j], speeds[k],
                      points[k][j], unstable_after, tol_ms)  # fmt: skip

    out = []
    for j in range(lam.shape[1]):
        for run in unstable_runs(bad[:, j], known[:, j]):
            i, k = run.start, run.stop
            V_on, bracket = None, None
            p_on = p_unstable = points[i][j]
            if run.onset == "crossing":
                V_on, p_on, p_unstable = change(j, i, True)
            else:
                bracket = onset_bracket(speeds, known[:, j], run)
            V_off = None
            if k < len(speeds) and not run.ends_unresolved:
                V_off = change(j, k, False)[0]
            im = int(np.nanargmin(g[i:k, j])) + i
            slow = abs(p_unstable.lam.imag) / (2 * np.pi) < OSCILLATORY_HZ
            kind = "divergence" if slow else "flutter"
            fields = describe(j, p_unstable if slow else p_on, kind)
            kind = fields.pop("kind", kind)
            out.append(
                make(
                    branch=j,
                    speed_ms=None if V_on is None else float(V_on),
                    frequency_hz=_frequency_hz(p_unstable.lam if slow else p_on.lam),
                    restabilises_ms=None if V_off is None else float(V_off),
                    min_damping_ratio=float(g[im, j]),
                    speed_min_damping_ms=float(speeds[im]),
                    kind=kind,
                    onset=run.onset,
                    onset_bracket_ms=bracket,
                    unresolved_from_ms=float(speeds[k]) if run.ends_unresolved else None,
                    **fields,
                )
            )
    return sorted(out, key=lambda x: x.sort_speed)


def _frequency_hz(lam: complex) -> float:
    """|Im lambda| / 2 pi, exactly 0 for a real root (|Im| at round-off of |lambda|)."""
    if abs(lam.imag) <= 1e-9 * max(abs(lam), 1.0):
        return 0.0
    return float(abs(lam.imag) / (2 * np.pi))


# the keys of a stability result's JSON in their order; each search has its own subset
JSON_KEYS = (
    "flutter_speed_ms", "flutter_frequency_hz", "flutter_mechanism", "divergence_speed_ms",
    "divergence_q_pa", "flutter_onset_bracket_ms", "unstable_at_first_speed", "warnings",
    "unresolved_branches", "instabilities", "first_instability_ms", "first_instability", "rho",
    "free_flight", "n_neutral_roots", "root_locus", "lost_branches", "parameters", "timings_s",
)  # fmt: skip


@dataclass
class StabilityResult:
    """What the clamped and the free-flight results share: the root locus ``eigenvalues``
    (n_speeds, n_branches; 1/s) over ``speeds_ms`` at density ``rho``, every instability, the
    first oscillatory one (``flutter_fields``; None if none in the range), its frequencies and
    damping ratios and the keys that say how far the grid brackets the onsets."""

    speeds_ms: NDArray
    rho: float
    eigenvalues: NDArray
    branch_names: list[str]
    instabilities: list[Crossing]
    flutter_speed_ms: float | None
    flutter_frequency_hz: float | None
    flutter_mechanism: str | None
    parameters: dict = field(default_factory=dict, kw_only=True)
    timings_s: dict = field(default_factory=dict, kw_only=True)
    model: Any = field(default=None, repr=False, kw_only=True)  # the linear model searched
    unresolved: list[dict] = field(default_factory=list, kw_only=True)  # unresolved_summary
    flutter_onset_bracket_ms: tuple[float | None, float] | None = field(default=None,
                                                                        kw_only=True)  # fmt: skip
    warnings: list[str] = field(default_factory=list, kw_only=True)  # what the user should know

    @classmethod
    def found(cls, speeds_ms: NDArray, rho: float, eigenvalues: NDArray, branch_names: list[str],
              instabilities: list[Crossing], clock: tuple[float, ...], **fields):  # fmt: skip
        """The result of a search: its first oscillatory instability (``flutter_fields``) and
        the time of its stages from the ``clock`` (perf_counter at the start, after the model,
        the tracking and the refinement)."""
        t0, t1, t2, t3 = clock
        timings = {"model": t1 - t0, "tracking": t2 - t1, "refinement": t3 - t2}
        return cls(speeds_ms, float(rho), eigenvalues, branch_names, instabilities,
                   **flutter_fields(instabilities), timings_s=timings, **fields)  # fmt: skip

    @property
    def unstable_at_first_speed(self) -> bool:
        """True when some branch is already unstable at the first speed of the grid."""
        return any(i.unstable_at_first_speed for i in self.instabilities)

    @property
    def frequencies_hz(self) -> NDArray:
        return np.abs(self.eigenvalues.imag) / (2 * np.pi)

    @property
    def damping_ratios(self) -> NDArray:
        """-Re lambda / |lambda| (NaN where a root is absent or unresolved)."""
        return frequency_damping(self.eigenvalues)[1]

    def onset_keys(self) -> dict:
        """The JSON keys of the grid's bracketing, the warnings and the unresolved branches."""
        b = self.flutter_onset_bracket_ms
        return {
            "flutter_onset_bracket_ms": None if b is None else list(b),
            "unstable_at_first_speed": self.unstable_at_first_speed,
            "warnings": list(self.warnings),
            "unresolved_branches": self.unresolved,
        }

    def root_locus(self) -> dict:
        """The root locus for JSON: per branch, its values over speed (None where absent)."""
        lam = self.eigenvalues
        return {
            "speeds_ms": self.speeds_ms.tolist(),
            "branches": self.branch_names,
            "real": per_branch(lam.real),
            "imag": per_branch(lam.imag),
            "frequency_hz": per_branch(self.frequencies_hz),
            "damping_ratio": per_branch(self.damping_ratios),
        }

    def own_keys(self) -> dict:
        """The JSON keys of one search only (``JSON_KEYS``)."""
        return {}

    def to_dict(self) -> dict:
        """Plain JSON-ready summary with the root-locus data: the keys both searches share and
        the search's own (``own_keys``), in the order of ``JSON_KEYS``."""
        keys = {
            "flutter_speed_ms": self.flutter_speed_ms,
            "flutter_frequency_hz": self.flutter_frequency_hz,
            "flutter_mechanism": self.flutter_mechanism,
            **self.onset_keys(),
            "instabilities": [i.to_dict() for i in self.instabilities],
            "rho": self.rho,
            "root_locus": self.root_locus(),
            "parameters": self.parameters,
            "timings_s": self.timings_s,
            **self.own_keys(),
        }
        return {k: keys[k] for k in JSON_KEYS if k in keys}


def per_branch(a: NDArray) -> list:
    """Per branch, the values over speed with None where the root is absent or unresolved."""
    return [finite_or_null(row.tolist()) for row in np.asarray(a, float).T]


def first_flutter(crossings: list[Crossing]) -> Crossing | None:
    """The first oscillatory instability (by onset, or by the upper end of its bracket)."""
    flutter = sorted((c for c in crossings if c.kind == "flutter"), key=lambda c: c.sort_speed)
    return flutter[0] if flutter else None


def flutter_fields(crossings: list[Crossing]) -> dict:
    """The result fields of the first oscillatory instability (``first_flutter``; None: none)."""
    first = first_flutter(crossings)
    keys = ("speed_ms", "frequency_hz", "mechanism", "onset_bracket_ms")
    return {f"flutter_{k}": None if first is None else getattr(first, k) for k in keys}


def unresolved_summary(
    speeds: NDArray, ok: NDArray, started: NDArray, names: list[str]
) -> list[dict]:
    """Per branch with an unresolved point: its name and the speeds (m/s) where the model does
    not resolve it (``ok`` False), and whether it was never resolved on the grid."""
    out = []
    for j, name in enumerate(names):
        bad = ~ok[:, j]
        if not bad.any():
            continue
        out.append(
            {
                "branch": j,
                "name": name,
                "speeds_ms": [float(v) for v in np.asarray(speeds)[bad]],
                "never_resolved": bool(not ok[:, j].any()),
                "tracked_from_ms": (
                    float(np.asarray(speeds)[np.argmax(started[:, j])])
                    if started[:, j].any()
                    else None
                ),
            }
        )
    return out


def first_instability(instabilities: list[dict]) -> tuple[float, dict] | None:
    """The lowest-speed instability of any kind (oscillatory, real-root divergence or flight
    dynamics): its onset speed (m/s; where the grid does not bracket it, the first speed it is
    seen unstable, the top of ``onset_bracket_ms``) and its record; None if none."""

    def seen(i: dict) -> float:
        b = i.get("onset_bracket_ms")
        return i["speed_ms"] if i.get("onset") not in ("first_speed", "first_resolved") else b[1]

    found = [(seen(i), i) for i in instabilities]
    return min(found, key=lambda f: f[0]) if found else None
