"""Parametric studies: the cartesian product of case parameters, run on Dask (docs/sweep.md).

An *analysis* is a registered function ``(aircraft, options) -> dict`` of scalars and arrays
(:func:`register_analysis`; ``register_analysis("name", from_result(f))`` for a function
returning a result with ``to_dict()``). :func:`run_sweep` builds every point's aircraft with
:func:`flexwing.cases.get_case`, runs the analysis on a ``dask.distributed`` cluster (or inline)
and writes each finished point at once, atomically, to ``DIR/points/<key>.json``: a rerun
computes only the missing points, a point's key being the hash of everything that decides its
result (:meth:`SweepSpec.fingerprint`). The points are gathered into ``DIR/sweep.nc`` (xarray,
h5netcdf), ``DIR/summary.csv`` and ``DIR/sweep.png``; the folder is claimed for the run
(:func:`flexwing.io.outdir.claim_out_dir`) and Ctrl-C keeps the finished points
(:class:`SweepInterrupted`).
"""

from __future__ import annotations

import collections
import contextlib
import csv
import dataclasses
import functools
import hashlib
import io
import itertools
import json
import logging
import math
import os
import re
import shutil
import signal
import socket
import tempfile
import threading
import time
import traceback
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from flexwing import checks
from flexwing.errors import CaseError, FlexwingError
from flexwing.interrupt import sigint_flag
from flexwing.io.atomic import atomic_path, atomic_write_text, plain
from flexwing.model.json_values import finite_or_null
from flexwing.progress import progress_bar
from flexwing.written import note_written

POINT_FORMAT = "flexwing-sweep-point"
POINT_FORMAT_VERSION = 1
POINTS_DIR = "points"
INLINE = "inline"
DASHBOARD_ADDRESS = "127.0.0.1:0"  # loopback only, any free port (several clusters side by side)
OPTION_PREFIX = "option."  # a swept name "option.rho" is the analysis option rho

AnalysisFunction = Callable[[Any, Mapping[str, Any]], Mapping[str, Any]]
OptionCheck = Callable[[Mapping[str, Any], bool], None]
SizeCheck = Callable[[Any, Mapping[str, Any], bool], None]


# --------------------------------------------------------------------------------------------
# the registry of analyses


@dataclass(frozen=True)
class Analysis:
    """A registered analysis: ``function(aircraft, options) -> {name: scalar or array}``.

    ``dims`` names the axes of array outputs (``{"frequency_hz": ("mode",)}``; unnamed axes get
    ``<name>_dim<i>``); ``plot`` is the output drawn against the first swept parameter.
    ``files`` names the file outputs the analysis can make (flutter: ``("statespace",)``): when
    they are asked for, the function is called with ``files=(names,)`` and returns, under each
    name, an object with ``save(base) -> [paths]`` (a DiscreteStateSpace), which the process
    that runs the sweep writes to ``DIR/points/<key>/<name>.*`` (:func:`save_point_files`).
    ``check(options, insist)`` refuses bad option values and ``check_size(aircraft, options,
    insist)`` a model beyond memory, before any point runs (CaseError or ResourceError whose
    ``field`` is the option's name, or the case's mesh). ``options``: the option names it
    takes (None: any), an unknown one refused before any point runs and by every call."""

    name: str
    function: AnalysisFunction
    dims: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    plot: str | None = None
    description: str = ""
    files: tuple[str, ...] = ()
    check: OptionCheck | None = None
    check_size: SizeCheck | None = None
    options: tuple[str, ...] | None = None

    def __call__(
        self, aircraft: Any, options: Mapping[str, Any], files: Sequence[str] = ()
    ) -> Mapping[str, Any]:
        self.check_names(options)
        wanted = tuple(f for f in files if f in self.files)
        if wanted:
            return self.function(aircraft, options, files=wanted)  # type: ignore[call-arg]
        return self.function(aircraft, options)

    def check_names(self, options: Mapping[str, Any]) -> None:
        """Refuse an option the analysis does not take (CaseError naming --option NAME)."""
        if self.options is not None:
            refuse_unknown_options(self.name, options, self.options)


def refuse_unknown_options(analysis: str, options: Mapping, allowed: Sequence[str]) -> None:
    """An option ``analysis`` does not take, refused before any work: a CaseError naming
    ``--option NAME``, its value and the options the analysis takes (the sweep and a direct
    call of the analysis function give the same one line)."""
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        takes = f"{analysis} options among {', '.join(sorted(allowed))}"
        takes = takes if allowed else f"no option ({analysis} takes none)"
        raise CaseError(f"--option {unknown[0]}", options[unknown[0]], takes)


ANALYSES: dict[str, Analysis] = {}


def register_analysis(
    name: str,
    function: AnalysisFunction,
    *,
    dims: Mapping[str, Sequence[str]] | None = None,
    plot: str | None = None,
    description: str = "",
    files: Sequence[str] = (),
    check: OptionCheck | None = None,
    check_size: SizeCheck | None = None,
    options: Sequence[str] | None = None,
) -> Analysis:
    """Register ``function`` as the sweep analysis ``name`` (replacing one of that name)."""
    dims_t = {k: tuple(v) for k, v in (dims or {}).items()}
    doc = description or (function.__doc__ or "").strip().split("\n")[0]
    names = None if options is None else tuple(options)
    entry = Analysis(name, function, dims_t, plot, doc, tuple(files), check, check_size, names)
    ANALYSES[name] = entry
    return entry


def get_analysis(analysis: str | Analysis | AnalysisFunction) -> Analysis:
    """A registered analysis by name, or an :class:`Analysis` / plain function as given."""
    if isinstance(analysis, Analysis):
        return analysis
    if callable(analysis):
        return Analysis(getattr(analysis, "__name__", "custom"), analysis)
    if analysis not in ANALYSES:
        raise CaseError("--analysis", analysis, f"one of {', '.join(sorted(ANALYSES))}")
    return ANALYSES[analysis]


def flatten_scalars(data: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Numbers, strings and numeric arrays of a nested ``to_dict()``; None becomes NaN,
    nested dicts are joined with ``_``; lists of dicts and ragged lists are dropped."""
    out: dict[str, Any] = {}
    for key, value in data.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(flatten_scalars(value, f"{name}_"))
        elif value is None:
            out[name] = math.nan
        elif isinstance(value, bool | int | float | str | np.number | np.bool_):
            out[name] = value
        elif isinstance(value, list | tuple | np.ndarray):
            try:
                arr = np.asarray(value)
            except ValueError:
                continue
            if arr.dtype.kind in "biuf" and arr.size:
                out[name] = arr
    return out


def from_result(function: Callable[..., Any]) -> AnalysisFunction:
    """Adapt ``function(aircraft, **options) -> result with .to_dict()`` to a sweep analysis
    (outputs: :func:`flatten_scalars` of ``to_dict()``)."""

    def analysis(aircraft: Any, options: Mapping[str, Any]) -> dict[str, Any]:
        return flatten_scalars(function(aircraft, **dict(options)).to_dict())

    analysis.__name__ = getattr(function, "__name__", "analysis")
    analysis.__doc__ = function.__doc__
    return analysis


# --------------------------------------------------------------------------------------------
# option checks before any point runs: the checks of the single-analysis commands
# (flexwing.checks, with parse_speeds and check_flutter_flags; flexwing.limits), the
# errors naming the option (run_sweep names it --option NAME or --param option.NAME)


@contextlib.contextmanager
def _options_named(flags: Mapping[str, str]) -> Iterator[None]:
    """An error of a single-analysis command's check names the sweep option instead of the
    command's flag (``flags``: ``{"--wake-chords": "wake_chords"}``)."""
    try:
        yield
    except FlexwingError as exc:
        name = flags.get(getattr(exc, "field", None))  # type: ignore[arg-type]
        if name is None:
            raise
        raise _renamed(exc, name) from None


def _renamed(exc: FlexwingError, field_name: str) -> FlexwingError:
    """The same error (CaseError, ResourceError) naming ``field_name`` as its field."""
    if isinstance(exc, CaseError):
        return CaseError(field_name, exc.value, exc.expected)
    err = type(exc).__new__(type(exc))
    Exception.__init__(err, field_name + str(exc)[len(exc.field) :])  # type: ignore[attr-defined]
    err.__dict__.update(vars(exc), field=field_name)
    return err


def _reals(name: str, value: Any, *, positive: bool = False, nonzero: bool = False,
           at_least: int = 1) -> None:  # fmt: skip
    """A list of finite numbers (> 0, or != 0), at least ``at_least`` of them."""
    if value is None:
        return
    items = list(value) if isinstance(value, list | tuple) else None
    ok = items is not None and len(items) >= at_least
    ok = ok and all(checks.is_real(v) for v in items)  # type: ignore[union-attr]
    ok = ok and not (positive and any(v <= 0 for v in items))  # type: ignore[union-attr]
    ok = ok and not (nonzero and any(v == 0 for v in items))  # type: ignore[union-attr]
    if not ok:
        sign = " > 0" if positive else " != 0" if nonzero else ""
        raise CaseError(name, value, f"a list of at least {at_least} finite numbers{sign}")


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _speeds(value: Any, insist: bool) -> np.ndarray:
    """The flutter speeds (m/s) by checks.parse_speeds: "start:stop:step" or a list."""
    text = value
    if isinstance(value, list | tuple) and not any(isinstance(v, bool | str) for v in value):
        text = ",".join(str(v) for v in value)
    if not isinstance(text, str):
        raise CaseError("speeds", value, 'start:stop:step (a string, e.g. "10:150:5") or a list')
    try:
        return checks.parse_speeds(text, insist)
    except CaseError as exc:  # named as the option, with the value as given
        raise CaseError("speeds", value, exc.expected) from None
    except FlexwingError as exc:  # ResourceError: too many speeds
        raise _renamed(exc, "speeds") from None


MODES_OPTIONS = ("n_modes",)


def check_modes_options(options: Mapping[str, Any], insist: bool = False) -> None:
    """The options of ``modes``: ``n_modes`` an integer >= 1."""
    checks.at_least("n_modes", options.get("n_modes"), 1, "a number of elastic modes")


DIVERGENCE_METHODS = ("fixed-point", "newton")  # coupling.static.static_aeroelastic


def check_divergence_options(options: Mapping[str, Any], insist: bool = False) -> None:
    """The options of ``divergence``: incidences != 0, dynamic pressures and fractions > 0."""
    checks.positive("rho", options.get("rho"), "air density (kg/m3)")
    _reals("alphas_deg", options.get("alphas_deg"), nonzero=True)
    _reals("q_fractions", options.get("q_fractions"), positive=True)
    _reals("q_values_pa", options.get("q_values_pa"), positive=True, at_least=2)
    method = options.get("method")
    if method is not None and method not in DIVERGENCE_METHODS:
        raise CaseError("method", method, " or ".join(repr(m) for m in DIVERGENCE_METHODS))


FLUTTER_OPTIONS = ("speeds", "rho", "n_modes", "wake_chords", "alpha")
# rho: the case's (Aircraft.rho), as for ``flexwing flutter``
FLUTTER_DEFAULTS = {"speeds": "10:150:5", "n_modes": 20, "wake_chords": 10.0,
                    "alpha": 0.01}  # fmt: skip
# the flags of ``flexwing flutter`` that check_flutter_flags names -> the sweep's options
FLUTTER_FLAGS = {"--rho": "rho", "--n-modes": "n_modes", "--wake-chords": "wake_chords",
                 "--numerical-damping": "alpha"}  # fmt: skip


def check_flutter_options(options: Mapping[str, Any], insist: bool = False) -> None:
    """The options of ``flutter``, by the checks of ``flexwing flutter`` (parse_speeds: > 0,
    increasing, at most limits.MAX_ANALYSIS_POINTS unless ``insist``; check_flutter_flags)."""
    _speeds(options.get("speeds", FLUTTER_DEFAULTS["speeds"]), insist)
    with _options_named(FLUTTER_FLAGS):
        checks.check_flutter_flags(options.get("rho"), None, options.get("n_modes"),
                            options.get("wake_chords"), options.get("alpha"))  # fmt: skip


def check_flutter_size(aircraft: Any, options: Mapping[str, Any], insist: bool = False) -> None:
    """The steady lattice and the linear UVLM of the flutter model fit in memory (model.size)."""
    from flexwing.model.size import check_unsteady

    wake = float(options.get("wake_chords", FLUTTER_DEFAULTS["wake_chords"]))
    check_unsteady(aircraft, wake, flag="wake_chords", insist=insist)


def check_lattice_size(aircraft: Any, options: Mapping[str, Any], insist: bool = False) -> None:
    """The steady lattice of a static aeroelastic analysis fits in memory (model.size)."""
    from flexwing.model.size import check_lattice

    check_lattice(aircraft, insist)


TRIM_OPTIONS = ("speed", "rho", "elevons", "reference_node", "alpha0_deg", "elevon_limits_deg",
                "alpha_limits_deg", "tol", "max_iterations")  # fmt: skip


def check_trim_options(options: Mapping[str, Any], insist: bool = False) -> None:
    """The options of ``trim``: a flight speed and density > 0 (checks.flow), the keywords
    of coupling.trim.trim with their types."""
    if "speed" not in options:
        raise CaseError("--option speed", None, "a flight speed: --option speed=V (m/s)")
    with _options_named({"--rho": "rho"}):
        checks.flow("speed", options["speed"], options.get("rho"))
    elevons = options.get("elevons")
    if elevons is not None and not (
        isinstance(elevons, list) and all(isinstance(e, str) for e in elevons)
    ):
        raise CaseError("elevons", elevons, 'a list of control surface names, e.g. ["elevon"]')
    checks.at_least("reference_node", options.get("reference_node"), 0, "a node index")
    checks.finite("alpha0_deg", options.get("alpha0_deg"), "incidence (deg)")
    for name in ("elevon_limits_deg", "alpha_limits_deg"):
        limits = options.get(name)
        _reals(name, limits, at_least=2)
        if limits is not None and not (len(limits) == 2 and limits[0] < limits[1]):
            raise CaseError(name, limits, "[low, high] with low < high (deg)")
    checks.positive("tol", options.get("tol"), "tolerance")
    checks.at_least("max_iterations", options.get("max_iterations"), 1, "a number of iterations")


def modes_analysis(aircraft: Any, options: Mapping[str, Any]) -> dict[str, Any]:
    """Elastic natural frequencies (Hz) about the undeformed structure.

    Options: ``n_modes`` (6)."""
    from flexwing.structure.modal import modal_analysis

    refuse_unknown_options("modes", options, MODES_OPTIONS)

    r = modal_analysis(aircraft.structure, n_modes=int(options.get("n_modes", 6)))
    f = np.asarray(r.elastic_frequencies_hz, float)
    return {"frequency_1_hz": float(f[0]), "frequency_hz": f, "n_rigid": int(r.n_rigid)}


DIVERGENCE_OPTIONS = ("alphas_deg", "q_fractions", "q_values_pa", "rho", "method")


def divergence_analysis(aircraft: Any, options: Mapping[str, Any]) -> dict[str, Any]:
    """Divergence dynamic pressure by the DI projection and by the linear eigenvalue.

    Options: those of :func:`flexwing.analysis.divergence.divergence` (``alphas_deg``,
    ``q_fractions``, ``q_values_pa``, ``rho``, ``method``)."""
    from flexwing.analysis.divergence import divergence

    refuse_unknown_options("divergence", options, DIVERGENCE_OPTIONS)

    r = divergence(aircraft, **{"rho": aircraft.rho, **dict(options)})  # the case's rho
    return {
        "q_divergence_pa": r.q_divergence_pa,
        "q_divergence_linear_pa": r.q_divergence_linear_pa,
        "ratio_di_to_linear": r.ratio,
        "speed_divergence_ms": r.speed_divergence_ms,
        "fit_r2_min": r.fit_r2,
        "alpha2_coefficient_pa_per_deg2": r.alpha2_coefficient,
        "no_divergence": r.no_divergence,  # why q_D is NaN (none in range), else ""
    }


def mass_analysis(aircraft: Any, options: Mapping[str, Any]) -> dict[str, Any]:
    """Rigid-body mass, centre of gravity (frame A) and inertia about it (flight-dynamics axes)."""
    from flexwing.structure.mass import mass_properties

    refuse_unknown_options("mass", options, ())

    d = mass_properties(aircraft).to_dict()
    cg = dict(zip(("cg_x_A_m", "cg_y_A_m", "cg_z_A_m"), d["cg_A_m"], strict=True))
    pct = _or_nan(d["cg_percent_root_chord"])
    inertia = {k: d[k] for k in ("I_roll_kgm2", "I_pitch_kgm2", "I_yaw_kgm2", "I_xz_kgm2")}
    return {"mass_kg": d["mass_kg"], **cg, "cg_percent_root_chord": float(pct), **inertia}


def _or_nan(value: Any) -> Any:
    """A value that may be absent (no flutter in the range: None) as NaN."""
    return math.nan if value is None else value


def flutter_sweep_analysis(
    aircraft: Any, options: Mapping[str, Any], files: Sequence[str] = ()
) -> dict[str, Any]:
    """Flutter onset, divergence speed and root locus over ``speeds`` (m/s).

    Options: ``speeds`` ("start:stop:step" or a list, default "10:150:5"), ``rho`` (the case's),
    ``n_modes`` (20), ``wake_chords`` (10), ``alpha`` (Newmark damping, 0.01). With
    ``files=("statespace",)`` also the labelled discrete state space at the flutter speed (the
    last speed when there is no flutter): outputs ``statespace`` (the model, saved by the sweep),
    ``statespace_speed_ms`` and ``statespace_n_states``."""
    from flexwing.analysis.flutter import flutter_analysis

    refuse_unknown_options("flutter", options, FLUTTER_OPTIONS)
    speeds = options.get("speeds", FLUTTER_DEFAULTS["speeds"])
    # counted against the limit before the sweep (check_flutter_options, with --insist)
    if isinstance(speeds, str):
        speeds = checks.parse_speeds(speeds, True)
    speeds = np.asarray(speeds, float)
    opts = {**FLUTTER_DEFAULTS, "rho": aircraft.rho, **dict(options)}  # rho: the case's
    r = flutter_analysis(aircraft, speeds, rho=float(opts["rho"]), n_modes=int(opts["n_modes"]),
                         wake_chords=float(opts["wake_chords"]),
                         alpha=float(opts["alpha"]))  # fmt: skip
    out = {
        "flutter_speed_ms": _or_nan(r.flutter_speed_ms),
        "flutter_frequency_hz": _or_nan(r.flutter_frequency_hz),
        "flutter_mechanism": r.flutter_mechanism or "",
        # 1: already unstable at the first speed (flutter_speed_ms is then NaN: not "no flutter")
        "unstable_at_first_speed": int(r.unstable_at_first_speed),
        "divergence_speed_ms": r.divergence_speed_ms,
        "divergence_q_pa": r.divergence_q_pa,
        "speed_ms": np.asarray(r.speeds_ms, float),
        "frequency_hz": np.asarray(r.frequencies_hz, float),
        "damping_ratio": np.asarray(r.damping_ratios, float),
    }
    if "statespace" in files:
        speed = float(speeds[-1] if r.flutter_speed_ms is None else r.flutter_speed_ms)
        model = r.model.state_space(speed, r.rho)
        out.update(statespace=model, statespace_speed_ms=speed)
        out["statespace_n_states"] = int(model.n_states)
    return out


def trim_sweep_analysis(aircraft: Any, options: Mapping[str, Any]) -> dict[str, Any]:
    """Trim in steady level flight: angle of attack, elevon deflection, thrust.

    Options: ``speed`` (m/s, required), ``rho`` (the case's), ``elevons`` (list of names), and the
    other keywords of :func:`flexwing.coupling.trim.trim`."""
    from flexwing.coupling.trim import trim

    refuse_unknown_options("trim", options, TRIM_OPTIONS)
    opts = dict(options)
    if "speed" not in opts:
        raise CaseError("trim options", sorted(opts), "a flight speed: --option speed=V (m/s)")
    opts.setdefault("rho", aircraft.rho)  # the case's air density
    r = trim(aircraft, float(opts.pop("speed")), **opts)
    d = r.to_dict()
    keys = ["alpha_deg", "elevon_deg", "thrust_N", "weight_N", "CL", "tip_twist_deg"]
    keys += ["residual_force_x_over_W", "residual_force_z_over_W", "residual_moment_y_over_Wc"]
    out = {k: float(d[k]) for k in keys}
    out["tip_displacement_m"] = np.asarray(d["tip_displacement_m"], float)
    out["iterations"] = int(d["iterations"])
    return out


register_analysis("modes", modes_analysis, dims={"frequency_hz": ("mode",)},
                  plot="frequency_1_hz", check=check_modes_options,
                  options=MODES_OPTIONS)  # fmt: skip
register_analysis("divergence", divergence_analysis, plot="q_divergence_pa",
                  check=check_divergence_options, check_size=check_lattice_size,
                  options=DIVERGENCE_OPTIONS)  # fmt: skip
register_analysis("mass", mass_analysis, plot="I_roll_kgm2", options=[])
register_analysis("flutter", flutter_sweep_analysis, plot="flutter_speed_ms",
                  dims={"speed_ms": ("speed",), "frequency_hz": ("speed", "branch"),
                        "damping_ratio": ("speed", "branch")},
                  files=("statespace",), check=check_flutter_options,
                  check_size=check_flutter_size, options=FLUTTER_OPTIONS)  # fmt: skip
register_analysis("trim", trim_sweep_analysis, dims={"tip_displacement_m": ("xyz",)},
                  plot="alpha_deg", check=check_trim_options,
                  check_size=check_lattice_size, options=TRIM_OPTIONS)  # fmt: skip


# --------------------------------------------------------------------------------------------
# points, keys and their files


def parse_value(text: str) -> Any:
    """A TOML literal (``-15``, ``0.2``, ``true``, ``"a"``, ``[1, 2]``) or the text itself."""
    from flexwing.model.casefile import parse_value as toml_value

    return toml_value(text.strip())


def parse_values(text: str) -> list[Any]:
    """``v1,v2,...`` or ``start:stop:step`` (stop included) -> the list of values."""
    if ":" in text and "," not in text:
        try:
            a, b, s = (float(x) for x in text.split(":"))
        except ValueError as exc:
            raise CaseError("--param", text, "v1,v2,... or start:stop:step") from exc
        if s <= 0 or b < a:
            raise CaseError("--param", text, "start:stop:step with step > 0 and stop >= start")
        n = int(math.floor((b - a) / s + 1e-9)) + 1
        values = [round(a + k * s, 12) for k in range(n)]
        if all(isinstance(parse_value(x), int) for x in text.split(":")):
            return [int(v) for v in values]
        return values
    values = [parse_value(v) for v in text.split(",") if v.strip()]
    if not values:
        raise CaseError("--param", text, "at least one value")
    return values


def parse_params(items: Iterable[str]) -> dict[str, list[Any]]:
    """``["sweep_deg=0,-15,-30", ...]`` -> ``{"sweep_deg": [0, -15, -30]}``."""
    params: dict[str, list[Any]] = {}
    for item in items:
        if "=" not in item:
            raise CaseError("--param", item, "name=v1,v2,...")
        name, text = item.split("=", 1)
        name = name.strip()
        if name in params:
            raise CaseError("--param", name, "each parameter once")
        params[name] = parse_values(text)
    return params


def _digest(obj: Any) -> str:
    """A stable hash of a JSON-ready object (keys sorted; TOML dates as text)."""
    blob = json.dumps(plain(obj), sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def read_case_file(case: str) -> dict[str, Any] | None:
    """The parsed TOML of a case file, read once for the whole sweep (the workers build every
    point from this text, so a file edited during the sweep changes no point); None for a
    built-in case."""
    from flexwing.cases import BUILTIN
    from flexwing.model.casefile import read_case_document

    return None if case in BUILTIN else read_case_document(case)


def _builtin_arguments(case: str, overrides: Mapping[str, Any]) -> dict[str, Any]:
    """The keyword arguments a built-in case is built with: its defaults, then the overrides
    coerced as :func:`flexwing.cases.get_case` does (an explicit default hashes as the default)."""
    from flexwing.cases import builtin_parameters, coerce_parameter

    arguments = builtin_parameters(case)
    for key, value in overrides.items():
        try:
            arguments[key] = coerce_parameter(case, key, value, arguments.get(key))
        except CaseError:  # the point fails when it is built; its key keeps the raw value
            arguments[key] = value
    return arguments


def _resolved_document(document: Mapping[str, Any], overrides: Mapping[str, Any]) -> Any:
    """The case file after the overrides, as validated (defaults filled in) where it is valid."""
    from flexwing.model.casefile import apply_overrides
    from flexwing.model.schema import validate_case

    try:
        doc = apply_overrides(document, overrides)
        return validate_case(doc).model_dump(mode="json")
    except CaseError:  # an invalid point fails when it is built; hash what it was given
        return {"document": document, "overrides": dict(overrides)}


# the parts of a point's fingerprint in the order a changed one is reported, with the reason
FINGERPRINT_PARTS = ("version", "code", "case", "analysis", "options")
CHANGES = tuple((part, f"{part} changed") for part in FINGERPRINT_PARTS)


def tree_digest(root: Path) -> str:
    """A hash of the .py files under ``root``: each relative path and its bytes, sorted by path."""
    h = hashlib.sha256()
    for rel in sorted(p.relative_to(root).as_posix() for p in root.rglob("*.py")):
        h.update(rel.encode() + b"\0")
        h.update((root / rel).read_bytes() + b"\0")
    return h.hexdigest()[:16]


@functools.cache
def source_digest() -> str:
    """:func:`tree_digest` of the installed flexwing package directory, computed once per
    process: the version stays the same between releases, this changes with any edit of the
    code, so a point computed by other code is not reused ("code changed")."""
    import flexwing

    return tree_digest(Path(flexwing.__file__).resolve().parent)


@dataclass(frozen=True)
class SweepSpec:
    """What a sweep computes: the case, its fixed overrides, the analysis and its options;
    ``document`` is the parsed case file (None for a built-in case), read once. ``insist``
    builds meshes beyond the size limits (model.size); it is not part of a point's key."""

    case: str
    analysis: str
    sets: Mapping[str, Any] = field(default_factory=dict)
    options: Mapping[str, Any] = field(default_factory=dict)
    document: Mapping[str, Any] | None = None
    insist: bool = False

    def aircraft(self, overrides: Mapping[str, Any]) -> Any:
        """The point's aircraft: the case with ``sets``, then the point's own ``overrides``."""
        from flexwing.cases import get_case
        from flexwing.model.casefile import aircraft_from_dict, apply_overrides

        merged = {**dict(self.sets), **dict(overrides)}
        if self.document is None:
            return get_case(self.case, merged, insist=self.insist)
        recorded = {"source": self.case, "overrides": merged}
        return aircraft_from_dict(apply_overrides(self.document, merged), recorded, self.insist)

    def case_digest(self, overrides: Mapping[str, Any]) -> str:
        """A hash of the resolved case of a point: the built-in's arguments, or the case file's
        content after ``sets`` and the point's overrides (never its path)."""
        merged = {**dict(self.sets), **dict(overrides)}
        if self.document is None:
            arguments = _builtin_arguments(self.case, merged)
            return _digest({"builtin": self.case, "arguments": arguments})
        return _digest({"case file": _resolved_document(self.document, merged)})

    def fingerprint(self, point: Mapping[str, Any]) -> dict[str, Any]:
        """Everything that decides a point's result: the flexwing version and source
        (:func:`source_digest`), the resolved case, the analysis, all its options and the
        point's parameter values."""
        import flexwing

        overrides, options = split_point(point)
        return {
            "version": flexwing.__version__,
            "code": source_digest(),
            "case": self.case_digest(overrides),
            "analysis": self.analysis,
            "options": plain({**dict(self.options), **options}),
            "point": plain(dict(point)),
        }

    def to_dict(self) -> dict[str, Any]:
        d = plain({k: v for k, v in dataclasses.asdict(self).items() if k != "document"})
        if self.document is not None:
            d["case_file_digest"] = _digest(self.document)
        return d


def grid_points(params: Mapping[str, Sequence[Any]]) -> list[dict[str, Any]]:
    """The cartesian product of the swept values, first parameter slowest."""
    names = list(params)
    return [dict(zip(names, combo, strict=True)) for combo in itertools.product(*params.values())]


def point_path(out: Path, key: str) -> Path:
    return out / POINTS_DIR / f"{key}.json"


def read_point(path: Path) -> dict[str, Any] | None:
    """A point record, or None if the file is missing or not a complete point record."""
    try:
        record = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(record, dict) or record.get("format") != POINT_FORMAT:
        return None
    if isinstance(record.get("result"), dict):  # null: a NaN or inf output (write_point)
        record["result"] = {k: nulls_to_nan(v) for k, v in record["result"].items()}
    return record


def write_point(out: Path, record: dict[str, Any]) -> Path:
    """Store a point record atomically as ``DIR/points/<key>.json``, NaN and inf as null (strict
    JSON; the outputs never hold None: flatten_scalars makes it NaN). The record's outputs
    become what read_point gives back (inf as NaN), so a computed and a reused point agree."""
    stored = finite_or_null(plain(record))
    path = atomic_write_text(
        point_path(out, record["key"]), json.dumps(stored, indent=1, allow_nan=False)
    )
    if isinstance(stored.get("result"), dict):
        record["result"] = {k: nulls_to_nan(v) for k, v in stored["result"].items()}
    return path


def nulls_to_nan(value: Any) -> Any:
    """An output read back from a point record: None (a NaN or inf written as null) as NaN."""
    if value is None:
        return math.nan
    if isinstance(value, list):
        return [nulls_to_nan(v) for v in value]
    return value


# --------------------------------------------------------------------------------------------
# one point (runs on a worker)


def _record(key: str, point: Mapping[str, Any], status: str, **extra: Any) -> dict[str, Any]:
    rec = {
        "format": POINT_FORMAT,
        "format_version": POINT_FORMAT_VERSION,
        "key": key,
        "parameters": dict(point),
        "status": status,
        "result": {},
        "error": None,
        "traceback": None,
        "worker": f"{socket.gethostname()}:{os.getpid()}",
        "finished_utc": datetime.now(UTC).isoformat(timespec="milliseconds"),
    }
    rec.update(extra)
    return rec


def split_point(point: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """(case parameter overrides, analysis options) of a point: ``option.NAME`` is an option."""
    n = len(OPTION_PREFIX)
    options = {k[n:]: v for k, v in point.items() if k.startswith(OPTION_PREFIX)}
    return {k: v for k, v in point.items() if not k.startswith(OPTION_PREFIX)}, options


def run_point(
    spec: SweepSpec,
    analysis: Analysis,
    point: Mapping[str, Any],
    key: str,
    files: Sequence[str] = (),
) -> dict[str, Any]:
    """Build the point's aircraft and run the analysis; a flexwing error (bad parameter, solver
    that does not converge) is returned as a failed record. Other exceptions propagate, so that
    Dask retries the task. The file outputs ``files`` (among ``analysis.files``) come back in
    the record's ``artifacts``, to be written by :func:`save_point_files`."""
    t0 = time.perf_counter()
    overrides, options = split_point(point)
    wanted = [f for f in files if f in analysis.files]
    try:
        aircraft = spec.aircraft(overrides)
        result = dict(analysis(aircraft, {**dict(spec.options), **options}, wanted))
    except FlexwingError as exc:
        return failed_record(key, point, exc, elapsed_s=time.perf_counter() - t0)
    artifacts = {name: result.pop(name) for name in wanted if name in result}
    elapsed = time.perf_counter() - t0
    return _record(key, point, "done", result=plain(result), elapsed_s=elapsed,
                   artifacts=artifacts)  # fmt: skip


def save_point_files(out: Path, record: dict[str, Any]) -> dict[str, Any]:
    """Write the record's ``artifacts`` (objects with ``save(base) -> [paths]``) as
    ``DIR/points/<key>/<name>.<ext>`` and replace them by the paths relative to DIR: in
    ``record["files"]`` (name -> [paths]) and as the string outputs ``<name>_<ext>``.

    The files are written in a temporary directory and moved in place, before the point's
    JSON: a point whose record exists has all its files."""
    artifacts = record.pop("artifacts", None) or {}
    if not artifacts:
        return record
    final = out / POINTS_DIR / record["key"]
    final.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=final.parent, prefix=f".{record['key']}.", suffix=".tmp"))
    try:
        files: dict[str, list[str]] = {}
        for name, obj in artifacts.items():
            for written in obj.save(tmp / name):
                target = final / Path(written).name
                os.replace(written, target)
                note_written(target)
                rel = target.relative_to(out).as_posix()
                files.setdefault(name, []).append(rel)
                record["result"][f"{name}_{target.suffix.lstrip('.')}"] = rel
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    record["files"] = {**(record.get("files") or {}), **files}
    return record


def has_point_files(out: Path, record: Mapping[str, Any], names: Sequence[str]) -> bool:
    """True if the record lists every file output in ``names`` and those files exist."""
    files = record.get("files") or {}
    return all(n in files and all((out / f).is_file() for f in files[n]) for n in names)


def failed_record(
    key: str, point: Mapping[str, Any], exc: BaseException, **extra: Any
) -> dict[str, Any]:
    """The record of a point whose analysis raised a flexwing error, of a task that raised
    (after Dask's retries) or whose workers died."""
    tb = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
    error = f"{type(exc).__name__}: {exc}"
    return _record(key, point, "failed", error=error, traceback=tb, **extra)


# --------------------------------------------------------------------------------------------
# gathering


def _dims_of(analysis: Analysis, name: str, ndim: int) -> tuple[str, ...]:
    dims = tuple(analysis.dims.get(name, ()))[:ndim]
    return dims + tuple(f"{name}_dim{i}" for i in range(len(dims), ndim))


def _pad(arr: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    out = np.full(shape, np.nan)
    out[tuple(slice(0, n) for n in arr.shape)] = arr
    return out


def _output_kinds(records: Sequence[Mapping[str, Any] | None]) -> dict[str, Any]:
    """For every output name: "str", or the largest array shape over the points (() scalar)."""
    kinds: dict[str, Any] = {}
    for rec in records:
        if not rec or rec["status"] != "done":
            continue
        for name, value in rec["result"].items():
            if isinstance(value, str):
                kinds[name] = "str"
                continue
            shape = np.shape(value)
            old = kinds.get(name, shape)
            if old == "str" or len(old) != len(shape):
                kinds[name] = old
                continue
            kinds[name] = tuple(max(a, b) for a, b in zip(old, shape, strict=True))
    return kinds


def gather_dataset(
    spec: SweepSpec,
    analysis: Analysis,
    params: Mapping[str, Sequence[Any]],
    records: Sequence[Mapping[str, Any] | None],
) -> Any:
    """One :class:`xarray.Dataset`: every output over the swept parameters (NaN or "" where a
    point failed or is missing), ``status`` ("done", "failed", "missing") and ``error``."""
    import xarray as xr

    import flexwing

    names = list(params)
    grid_shape = tuple(len(v) for v in params.values())
    done = [rec["result"] if rec and rec["status"] == "done" else {} for rec in records]
    data_vars: dict[str, Any] = {}
    for name, kind in _output_kinds(records).items():
        if kind == "str":
            words = np.array([str(result.get(name, "")) for result in done], dtype=object)
            data_vars[name] = (names, words.reshape(grid_shape))
            continue
        arr = np.full((len(records), *kind), np.nan)
        for i, result in enumerate(done):
            if name in result:
                arr[i] = _pad(np.asarray(_or_nan(result[name]), dtype=float), kind)
        dims = names + list(_dims_of(analysis, name, len(kind)))
        data_vars[name] = (dims, arr.reshape(grid_shape + kind))
    status = [rec["status"] if rec else "missing" for rec in records]
    errors = [(rec or {}).get("error") or "" for rec in records]
    for name, column in (("status", status), ("error", errors)):
        data_vars[name] = (names, np.array(column, dtype=object).reshape(grid_shape))
    coords = {k: np.asarray(v) for k, v in params.items()}
    attrs = {
        "title": f"flexwing sweep: {spec.analysis} of {spec.case}",
        "case": spec.case,
        "analysis": spec.analysis,
        "sets": json.dumps(plain(dict(spec.sets))),
        "options": json.dumps(plain(dict(spec.options))),
        "flexwing_version": flexwing.__version__,
        "created_utc": datetime.now(UTC).isoformat(timespec="seconds"),
    }
    return xr.Dataset(data_vars, coords=coords, attrs=attrs)


def write_netcdf(dataset: Any, path: Path) -> Path:
    """Write the dataset as NetCDF-4 (h5netcdf engine) atomically."""
    ds = dataset.copy()
    for name in list(ds.data_vars) + list(ds.coords):
        if ds[name].dtype == object:
            ds[name] = ds[name].astype(str)
    with atomic_path(path) as tmp:
        ds.to_netcdf(tmp, engine="h5netcdf", invalid_netcdf=False)
    return path


def load_sweep(out: str | os.PathLike) -> Any:
    """The gathered dataset of a sweep directory (``DIR/sweep.nc``), loaded into memory."""
    from flexwing.io.results import read_netcdf

    return read_netcdf(Path(out) / "sweep.nc")


def _cell(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.10g}"
    return str(value)


def write_summary_csv(
    path: Path, params: Mapping[str, Sequence[Any]], records: Sequence[Mapping[str, Any] | None]
) -> Path:
    """One row per point: the swept values, status, every scalar output, the error message."""
    points = grid_points(params)
    scalars: list[str] = []
    for rec in records:
        for name, value in ((rec or {}).get("result") or {}).items():
            if np.ndim(value) == 0 and name not in scalars:
                scalars.append(name)
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow([*params, "status", *scalars, "error"])
    for point, rec in zip(points, records, strict=True):
        rec = rec or {"status": "missing", "result": {}, "error": ""}
        result = rec.get("result") or {}
        row = [_cell(point[k]) for k in params] + [rec["status"]]
        row += [_cell(result[s]) if s in result else "" for s in scalars]
        row.append((rec.get("error") or "").replace("\n", " "))
        writer.writerow(row)
    return atomic_write_text(path, buf.getvalue())


def sweep_figure(dataset: Any, variable: str | None) -> Any:
    """``variable`` against the first swept parameter, one line per combination of the others
    (None for a non-float variable, or no variable); axis labels from the
    names' units ('sweep (deg)', '1st frequency (Hz)')."""
    from flexwing.model.units import quantity_label
    from flexwing.plot.style import new_figure, style

    if variable is None or variable not in dataset or dataset[variable].dtype.kind not in "f":
        return None
    dims = [str(d) for d in dataset["status"].dims]
    da = dataset[variable]
    extra = [d for d in da.dims if d not in dims]
    if extra:  # an array output: plot its first entry
        da = da.isel({d: 0 for d in extra})
    x = dims[0]
    with style():
        fig = new_figure(5.0, 3.4)
        ax = fig.add_subplot()
        others = dims[1:]
        combos = itertools.product(*(range(dataset.sizes[d]) for d in others))
        for combo in combos:
            sel = dict(zip(others, combo, strict=True))
            line = da.isel(sel)
            label = ", ".join(f"{d} = {dataset[d].values[i]}" for d, i in sel.items())
            ax.plot(dataset[x].values, line.values, "o-", label=label or None)
        ax.set_xlabel(quantity_label(x))
        ax.set_ylabel(quantity_label(variable, first=bool(extra)))
        ax.set_title(dataset.attrs.get("title", ""))
        if others:
            ax.legend()
        return fig


# --------------------------------------------------------------------------------------------
# running


@dataclass
class SweepResult:
    """A finished sweep: the gathered dataset, the point records in grid order, counts and the
    files written. ``n_computed`` counts the points computed by this run (not reused) and
    ``recomputed`` says why, reason -> count ("new point", "case changed", ...).
    ``resumed_from`` is the folder when stored points were reused (``earlier_run``: the status
    of the sweep run recorded there, "finished", "interrupted" or "failed")."""

    dataset: Any
    records: list[dict[str, Any]]
    parameters: dict[str, list[Any]]
    n_points: int
    n_computed: int
    n_reused: int
    n_failed: int
    files: list[Path]
    elapsed_s: float
    recomputed: dict[str, int] = field(default_factory=dict)
    resumed_from: str | None = None  # the folder whose stored points this run reused
    earlier_run: str | None = None  # the status of its sweep run then: "finished", ...

    @property
    def failed(self) -> list[dict[str, Any]]:
        return [r for r in self.records if r["status"] != "done"]

    def to_dict(self) -> dict[str, Any]:
        counts = ("n_points", "n_computed", "n_reused", "n_failed")
        return {
            **{name: getattr(self, name) for name in counts},
            "recomputed": dict(self.recomputed),
            "resumed_from": self.resumed_from,
            "earlier_run": self.earlier_run,
            "elapsed_s": self.elapsed_s,
            "parameters": plain(self.parameters),
            "failed": [{"parameters": r["parameters"], "error": r["error"]} for r in self.failed],
            "files": [str(f) for f in self.files],
        }


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C stopped a sweep: ``n_kept`` of ``n_points`` points are stored in ``out`` (with
    ``overwrite``: computed again by this run; the earlier run's points stay until written over)."""

    def __init__(self, out: Path, n_kept: int, n_points: int, overwrite: bool = False):
        self.out, self.n_kept, self.n_points = out, n_kept, n_points
        where = out / POINTS_DIR
        super().__init__(
            f"interrupted: {n_kept} of {n_points} points computed again are kept in {where}, "
            "the earlier run's points and files stay; run the same command again to start over, "
            "or without --overwrite to reuse the points stored"
            if overwrite
            else f"interrupted: {n_kept} of {n_points} points are kept in {where}; "
            "run the same command again to compute the others"
        )


def _local_cluster(n_workers: int, dashboard_address: str = DASHBOARD_ADDRESS) -> Any:
    from dask.distributed import LocalCluster

    return LocalCluster(
        n_workers=n_workers,
        threads_per_worker=1,
        processes=True,
        dashboard_address=dashboard_address,
        silence_logs=40,  # logging.ERROR: a killed worker is reported in the point, not as noise
    )


# the loggers of Dask, of its comms and of its event loop: what they print while a local cluster
# closes (a heartbeat cut short, a comm closed under it) is the cluster's shutdown, not the sweep's
SHUTDOWN_LOGGERS = ("distributed", "tornado", "asyncio")


def _quiet_loggers(roots: Sequence[str] = SHUTDOWN_LOGGERS) -> dict[str, int]:
    """Set ``roots`` and every logger under them above CRITICAL; returns their earlier levels."""
    names = [
        name for name in list(logging.Logger.manager.loggerDict) if name.split(".")[0] in roots
    ]
    levels = {}
    for name in sorted({*roots, *names}):
        logger = logging.getLogger(name)
        levels[name] = logger.level
        logger.setLevel(logging.CRITICAL + 1)
    return levels


def _restore_levels(levels: Mapping[str, int]) -> None:
    """Give each logger named in ``levels`` its level back."""
    for name, level in levels.items():
        logging.getLogger(name).setLevel(level)


@contextlib.contextmanager
def _quiet_shutdown() -> Iterator[None]:
    """The loggers of SHUTDOWN_LOGGERS print nothing in this process while the block runs."""
    levels = _quiet_loggers()
    try:
        yield
    finally:
        _restore_levels(levels)


def _quiet_local_workers(client: Any) -> None:
    """The local cluster's workers ignore SIGINT (a terminal's Ctrl-C reaches the whole process
    group): the sweep process alone stops the work, without a traceback from every worker. A
    worker going quiet as its close starts (the plugin's teardown, before it stops its comms):
    its heartbeat to the scheduler, cut short by that close, prints no traceback to the user's
    stderr; a point's error is the point's record, not a log line, before and after."""
    from distributed.diagnostics.plugin import WorkerPlugin

    class QuietWorker(WorkerPlugin):
        name = "flexwing-quiet-worker"

        def setup(self, worker: Any) -> None:
            if threading.current_thread() is threading.main_thread():
                signal.signal(signal.SIGINT, signal.SIG_IGN)

        def teardown(self, worker: Any) -> None:
            _quiet_loggers()  # for good: the worker process ends with its close

    client.register_plugin(QuietWorker())


def _run_inline(
    todo: list[tuple[str, dict[str, Any]]],
    spec: SweepSpec,
    analysis: Analysis,
    files: Sequence[str] = (),
    stop: threading.Event | None = None,
) -> Iterator[dict[str, Any]]:
    """Run the points in this process; yields each record. When ``stop`` is set (Ctrl-C) no
    further point starts and KeyboardInterrupt is raised."""
    for key, point in todo:
        if stop is not None and stop.is_set():
            raise KeyboardInterrupt
        try:
            yield run_point(spec, analysis, point, key, files)
        except Exception as exc:  # noqa: BLE001 - recorded, the others go on
            yield failed_record(key, point, exc)


def _run_dask(
    todo: list[tuple[str, dict[str, Any]]],
    spec: SweepSpec,
    analysis: Analysis,
    scheduler: str | None,
    n_workers: int,
    retries: int,
    files: Sequence[str] = (),
    stop: threading.Event | None = None,
    dashboard_address: str = DASHBOARD_ADDRESS,
) -> Iterator[dict[str, Any]]:
    """Run the points on Dask; yields each record as it finishes. When ``stop`` is set (Ctrl-C)
    the remaining tasks are cancelled and KeyboardInterrupt is raised (polled every 0.2 s, so
    it does not depend on where the signal arrived)."""
    from dask.distributed import Client, as_completed

    stop = stop or threading.Event()
    cluster = _local_cluster(n_workers, dashboard_address) if scheduler is None else None
    try:
        client = Client(cluster if cluster is not None else scheduler, timeout="20s")
    except (OSError, TimeoutError) as exc:
        if cluster is not None:
            cluster.close()
        raise CaseError("--scheduler", scheduler, f"a reachable Dask scheduler ({exc})") from exc
    try:
        if cluster is not None:
            _quiet_local_workers(client)
        futures = {}
        for key, point in todo:
            fut = client.submit(run_point, spec, analysis, point, key, tuple(files),
                                key=f"flexwing-sweep-{key}", retries=retries,
                                pure=False)  # fmt: skip
            futures[fut] = (key, point)
        running = as_completed(futures)
        while not running.is_empty():
            if stop.is_set():
                client.cancel(list(futures))
                raise KeyboardInterrupt
            batch = running.next_batch(block=False)
            if not batch:
                stop.wait(0.2)
            for fut in batch:
                key, point = futures.pop(fut)
                if fut.status == "finished":
                    yield fut.result()
                elif not stop.is_set():  # a worker Ctrl-C stopped too did not fail the point
                    yield failed_record(key, point, fut.exception())
                fut.release()
    finally:
        with _quiet_shutdown() if cluster is not None else contextlib.nullcontext():
            client.close()
            if cluster is not None:
                cluster.close()


def _validate_names(
    case: str, params: Mapping[str, Sequence[Any]], sets: Mapping, options: Mapping
) -> None:
    from flexwing.cases import BUILTIN, builtin_parameters

    if not params:
        raise CaseError("--param", None, "at least one swept parameter name=v1,v2,...")
    for name, values in params.items():
        if len(values) == 0:
            raise CaseError(f"--param {name}", [], "at least one value")
        if len({json.dumps(plain(v)) for v in values}) != len(values):
            raise CaseError(f"--param {name}", list(values), "distinct values")
    clash = sorted(set(params) & set(sets))
    if clash:
        raise CaseError("--set", clash, "parameters that are not also swept")
    case_params, swept_options = split_point(dict.fromkeys(params))
    clash = sorted(set(swept_options) & set(options))
    if clash:
        raise CaseError("--option", clash, "options that are not also swept (option.NAME)")
    if case in BUILTIN:
        known = builtin_parameters(case)
        for name in [*case_params, *sets]:
            if name not in known:
                raise CaseError(f"{case} parameter", name, f"one of {', '.join(sorted(known))}")


def _document_value(document: Mapping[str, Any], key: str) -> Any:
    """The value at dotted ``key`` of a case document (``beams.0.n_elements``), or None."""
    node: Any = document
    for part in re.sub(r"\[(-?\d+)\]", r".\1", key.strip()).split("."):
        if isinstance(node, Mapping):
            node = node.get(part.strip())
        elif isinstance(node, list) and re.fullmatch(r"-?\d+", part.strip()):
            index = int(part)
            node = node[index] if -len(node) <= index < len(node) else None
        else:
            return None
    return node


def _check_case_values(spec: SweepSpec, params: Mapping[str, Sequence[Any]]) -> None:
    """A word given for a number (``--param sweep_deg=abc``, ``--set n_elements=4.5`` of a
    built-in case) is refused before any point runs; values out of a case's range are not (the
    point fails, the others go on)."""
    from flexwing.cases import builtin_parameters, same_kind

    case_params, _ = split_point(dict.fromkeys(params))
    given = [(f"--set {k}", k, v) for k, v in spec.sets.items()]
    given += [(f"--param {k}", k, v) for k in case_params for v in params[k]]
    defaults = builtin_parameters(spec.case) if spec.document is None else {}
    for flag, key, value in given:
        if spec.document is None:
            default = defaults.get(key)
            if key in defaults and not same_kind(default, value):
                kind = "an integer" if isinstance(default, int) else f"a {type(default).__name__}"
                kind = "a number" if isinstance(default, float) else kind
                raise CaseError(flag, value, f"{kind} (default {default!r})")
            continue
        current = _document_value(spec.document, key)
        if _is_number(current) and not _is_number(value):
            raise CaseError(flag, value, f"a number (the case file has {current!r})")


def _distinct(dicts: Iterable[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """The distinct dicts, in order of first appearance."""
    seen: dict[str, dict[str, Any]] = {}
    for d in dicts:
        seen.setdefault(json.dumps(plain(dict(d)), sort_keys=True), dict(d))
    return list(seen.values())


def _check_before_work(
    spec: SweepSpec,
    entry: Analysis,
    params: Mapping[str, Sequence[Any]],
    points: Sequence[Mapping[str, Any]],
) -> None:
    """Everything about the command that can be refused before any point runs and before any
    file is written, by the checks of the single-analysis commands: the number of points
    (limits.check_points), the kinds of --set and --param values, the analysis options
    (``entry.check``) and the size of every point's model (get_case, ``entry.check_size``).
    Errors name the flag: ``--option NAME``, ``--param NAME`` or ``--set NAME``."""
    from flexwing.limits import ResourceError, check_points

    shape = " x ".join(str(len(v)) for v in params.values())
    check_points("--param", f"{shape} values", len(points), spec.insist)
    _check_case_values(spec, params)
    case_names, swept_options = split_point(dict.fromkeys(params))
    flags = {k: f"--option {k}" for k in spec.options}
    flags.update({k: f"--param {OPTION_PREFIX}{k}" for k in swept_options})
    flags.update({f"--option {k}": f"--param {OPTION_PREFIX}{k}" for k in swept_options})
    flags.update({k: f"--set {k}" for k in spec.sets})
    flags.update({k: f"--param {k}" for k in case_names})
    option_sets = _distinct({**dict(spec.options), **split_point(p)[1]} for p in points)
    with _options_named(flags):
        for options in option_sets:
            entry.check_names(options)
            if entry.check is not None:
                entry.check(options, spec.insist)
        if spec.insist:
            return  # nothing to refuse: a model beyond the limits is built by the points
        for overrides in _distinct(split_point(p)[0] for p in points):
            try:
                aircraft = spec.aircraft(overrides)  # get_case: the structure's size
            except ResourceError:
                raise
            except FlexwingError:
                continue  # a point outside its case's range fails alone; the others go on
            for options in option_sets if entry.check_size else ():
                entry.check_size(aircraft, options, spec.insist)  # type: ignore[misc]


def _file_outputs(entry: Analysis, save_statespace: bool | None) -> tuple[str, ...]:
    """The file outputs to make: the state space when asked for (default: if the analysis can)."""
    if save_statespace is None:
        save_statespace = "statespace" in entry.files
    if save_statespace and "statespace" not in entry.files:
        raise CaseError("--save-statespace", entry.name, "an analysis with a linear model: flutter")
    return ("statespace",) if save_statespace else ()


OVERWRITE = "overwrite"  # the reason of every point of a sweep run with --overwrite


def _why_not_reused(
    out: Path, record: Mapping[str, Any] | None, retry_failed: bool, files: Sequence[str]
) -> str | None:
    """None if the stored point of this key is kept, else why it is computed again."""
    if record is None:
        return "new point"
    if record["status"] != "done":
        return None if not retry_failed else "failed before"
    return None if has_point_files(out, record, files) else "file outputs missing"


def _earlier_fingerprints(out: Path) -> dict[str, Mapping[str, Any] | None]:
    """The latest stored fingerprint of each parameter combination in ``DIR/points`` (None for
    a point stored before points carried one), to say why a point's key no longer matches."""
    latest: dict[str, tuple[str, Mapping[str, Any] | None]] = {}
    for path in (out / POINTS_DIR).glob("[!.]*.json"):
        rec = read_point(path)
        if rec is None:
            continue
        where = json.dumps(plain(rec.get("parameters", {})), sort_keys=True)
        when = str(rec.get("finished_utc", ""))
        if where not in latest or when > latest[where][0]:
            latest[where] = (when, rec.get("fingerprint"))
    return {where: fp for where, (_, fp) in latest.items()}


def _what_changed(fingerprint: Mapping[str, Any], earlier: Mapping[str, Any] | None) -> str:
    """The first part of the fingerprint (:data:`CHANGES`) that differs from the stored one."""
    if earlier is None:
        return "version changed"  # stored by a flexwing whose points had no fingerprint
    for part, reason in CHANGES:
        if earlier.get(part) != fingerprint.get(part):
            return reason
    return "new point"


def _plan(
    spec: SweepSpec,
    points: Sequence[dict[str, Any]],
    out: Path,
    retry_failed: bool,
    files: Sequence[str],
    overwrite: bool = False,
) -> tuple[list[str], dict[str, dict[str, Any]], dict[str, str], dict[str, dict[str, Any]]]:
    """(keys in grid order, the stored records kept, key -> why it is computed, key ->
    fingerprint) of a sweep; with ``overwrite`` no stored point is read: none is kept, every
    point is computed again (reason "overwrite")."""
    fingerprints = [spec.fingerprint(p) for p in points]
    keys = [_digest(fp) for fp in fingerprints]
    by_key = dict(zip(keys, fingerprints, strict=True))
    if overwrite:
        return keys, {}, dict.fromkeys(keys, OVERWRITE), by_key
    kept: dict[str, dict[str, Any]] = {}
    why: dict[str, str] = {}
    earlier = None
    for key, fp in zip(keys, fingerprints, strict=True):
        record = read_point(point_path(out, key))
        reason = _why_not_reused(out, record, retry_failed, files)
        if reason is None:
            kept[key] = record  # type: ignore[assignment]
            continue
        if reason == "new point":
            if earlier is None:
                earlier = _earlier_fingerprints(out)
            where = json.dumps(fp["point"], sort_keys=True)
            if where in earlier:
                reason = _what_changed(fp, earlier[where])
        why[key] = reason
    return keys, kept, why, by_key


def _claim_stored_point(out: Path, record: Mapping[str, Any]) -> None:
    """Name a reused point (its JSON and its file outputs) as this run's: its grid's own."""
    note_written(point_path(out, record["key"]))
    for paths in (record.get("files") or {}).values():
        for rel in paths:
            note_written(out / rel)


def _claim(out: Path, overwrite: bool = False) -> contextlib.AbstractContextManager[Path | None]:
    """Lock the sweep's folder for this run; a folder of another command's run is refused.
    A sweep resumes its points unless ``overwrite`` (then every point is computed again)."""
    from flexwing.io.outdir import claim_out_dir, read_marker

    marker = read_marker(out)
    if marker is not None and marker.get("command") not in (None, "sweep"):
        raise CaseError(
            "--out",
            str(out),
            f"a sweep folder: it holds a '{marker['command']}' run; choose another --out",
        )
    return claim_out_dir(out, "sweep", overwrite=overwrite, resume=not overwrite)


def _earlier_run(out: Path) -> str | None:
    """The status of the sweep run recorded in ``out`` ("finished", "interrupted", "failed"),
    None if there is none."""
    from flexwing.io.outdir import read_marker

    marker = read_marker(out)
    if marker is None or marker.get("command") != "sweep":
        return None
    status = marker.get("status")
    return "interrupted" if status == "running" else status  # a live one holds the lock


def run_sweep(
    case: str,
    analysis: str | Analysis | AnalysisFunction,
    params: Mapping[str, Sequence[Any]],
    out: str | os.PathLike,
    *,
    sets: Mapping[str, Any] | None = None,
    options: Mapping[str, Any] | None = None,
    scheduler: str | None = None,
    n_workers: int = 2,
    retries: int = 2,
    retry_failed: bool = True,
    plot: str | None = None,
    progress: bool = False,
    save_statespace: bool | None = None,
    dashboard_address: str = DASHBOARD_ADDRESS,
    overwrite: bool = False,
    insist: bool = False,
) -> SweepResult:
    """Run ``analysis`` over the cartesian product of ``params`` (name -> values): a name is a
    case parameter, or ``option.NAME`` for the analysis option NAME (a flight speed, a density).

    ``scheduler``: None for a new LocalCluster of ``n_workers`` processes (one thread each,
    its dashboard on ``dashboard_address``, the loopback interface by default), a
    ``dask.distributed`` scheduler address (``tcp://host:8786``) for an existing cluster, or
    ``"inline"`` to run in this process. Points already done in ``out`` with the same
    fingerprint are reused; failed ones are computed again unless ``retry_failed`` is False.
    Writes ``out/points/*.json``, ``out/sweep.nc``, ``out/summary.csv``, ``out/sweep.png`` and
    ``out/sweep.json``. The folder is locked for the run: a second sweep into it is refused
    (CaseError naming ``--out``). Ctrl-C raises :class:`SweepInterrupted` promptly, with the
    finished points kept.

    ``save_statespace`` (default: on for an analysis that can, i.e. flutter) also stores each
    point's linear state space as ``out/points/<key>/statespace.npz`` and ``.mat``; the paths
    (relative to ``out``) are the outputs ``statespace_npz`` and ``statespace_mat``. It is not
    part of a point's key: a done point is reused, unless the state space is asked for and
    the point has none (then it is computed again).

    Bad values of the options, the swept values and the sizes of the points' models are
    refused before any point runs and before anything is written (CaseError or ResourceError
    naming ``--option NAME``, ``--param NAME`` or ``--set NAME``); ``insist`` lets a model
    beyond the size limits (flexwing.limits) run. ``overwrite``: every point is computed again
    (reason "overwrite"), no stored point is read, and each is written over its own stored
    file when done; the stored points not yet written over stay, so an overwrite interrupted
    half-way loses no point (a rerun without it reuses them). Once it finishes, the earlier
    run's files it did not write (points of another grid, their state spaces) are moved into
    ``out/replaced-<UTC time>/`` (:mod:`flexwing.io.outdir`); nothing is deleted. By default
    a rerun resumes (``SweepResult.resumed_from``).
    """
    t0 = time.perf_counter()
    entry = get_analysis(analysis)
    sets = dict(sets or {})
    params = {k: list(v) for k, v in params.items()}
    _validate_names(case, params, sets, dict(options or {}))
    if n_workers < 1:
        raise CaseError("--workers", n_workers, "an integer >= 1")
    files = _file_outputs(entry, save_statespace)
    spec = SweepSpec(case, entry.name, sets, dict(options or {}), read_case_file(case), insist)
    out_dir = Path(out)
    points = grid_points(params)
    _check_before_work(spec, entry, params, points)
    earlier_run = _earlier_run(out_dir)
    with _claim(out_dir, overwrite):
        (out_dir / POINTS_DIR).mkdir(parents=True, exist_ok=True)
        keys, records, why, fingerprints = _plan(
            spec, points, out_dir, retry_failed, files, overwrite
        )
        for record in records.values():
            _claim_stored_point(out_dir, record)
        todo = [(k, p) for k, p in zip(keys, points, strict=True) if k in why]
        n_reused = len(keys) - len(todo)
        n_failed = sum(r["status"] != "done" for r in records.values())
        try:
            with sigint_flag() as stop:
                if scheduler == INLINE:
                    stream = _run_inline(todo, spec, entry, files, stop)
                else:
                    stream = _run_dask(
                        todo, spec, entry, scheduler, n_workers, retries, files, stop,
                        dashboard_address,
                    )  # fmt: skip
                title = f"sweep {entry.name} of {case}"
                with (
                    progress_bar(
                        progress,
                        title,
                        len(keys),
                        "[bold]{task.description}",
                        "bar",
                        "m/n",
                        "elapsed",
                        "remaining",
                        "{task.fields[failed]} failed",
                        done=n_reused,
                        failed=0,
                    ) as advance,  # fmt: skip
                    contextlib.closing(stream),
                ):
                    for rec in stream if todo else ():
                        rec["fingerprint"] = fingerprints[rec["key"]]
                        write_point(out_dir, save_point_files(out_dir, rec))
                        records[rec["key"]] = rec
                        n_failed += rec["status"] != "done"
                        advance(failed=n_failed)
                if stop.is_set():
                    raise KeyboardInterrupt
        except KeyboardInterrupt as exc:
            raise SweepInterrupted(out_dir, len(records), len(keys), overwrite) from exc
        ordered = [records[k] for k in keys]
        recomputed = dict(collections.Counter(why[k] for k, _ in todo))
        resumed = (str(out_dir), earlier_run) if n_reused else (None, None)
        return _finish(
            spec, entry, params, ordered, out_dir, plot, recomputed, n_reused, t0, resumed
        )


def _finish(
    spec: SweepSpec,
    entry: Analysis,
    params: dict[str, list[Any]],
    records: list[dict[str, Any]],
    out_dir: Path,
    plot: str | None,
    recomputed: dict[str, int],
    n_reused: int,
    t0: float,
    resumed: tuple[str | None, str | None] = (None, None),
) -> SweepResult:
    from flexwing.plot.style import save

    ds = gather_dataset(spec, entry, params, records)
    files = [write_netcdf(ds, out_dir / "sweep.nc")]
    files.append(write_summary_csv(out_dir / "summary.csv", params, records))
    fig = sweep_figure(ds, plot or entry.plot or next(iter(_output_kinds(records)), None))
    if fig is not None:
        files.append(save(fig, out_dir / "sweep.png"))
    result = SweepResult(
        dataset=ds,
        records=records,
        parameters=params,
        n_points=len(records),
        n_computed=sum(recomputed.values()),
        n_reused=n_reused,
        n_failed=sum(r["status"] != "done" for r in records),
        files=files,
        elapsed_s=time.perf_counter() - t0,
        recomputed=recomputed,
        resumed_from=resumed[0],
        earlier_run=resumed[1],
    )
    meta = {"spec": spec.to_dict(), "parameters": plain(params), "last_run": result.to_dict()}
    meta["last_run"]["files"].append(str(out_dir / "sweep.json"))
    files.append(atomic_write_text(out_dir / "sweep.json", json.dumps(meta, indent=2)))
    return result


__all__ = [
    "ANALYSES",
    "Analysis",
    "SweepInterrupted",
    "SweepResult",
    "SweepSpec",
    "flatten_scalars",
    "from_result",
    "gather_dataset",
    "get_analysis",
    "grid_points",
    "load_sweep",
    "parse_params",
    "register_analysis",
    "run_point",
    "run_sweep",
    "save_point_files",
]
