"""The TOML case file as pydantic models, and the checks that need more than one field.

Validation has two passes, both before any work:

1. ``pydantic`` checks keys, types and ranges of single fields (``extra="forbid"``: an unknown
   key is an error; ``strict``: no silent coercion, so ``n_elements = 2.5`` or ``mirror = "yes"``
   are errors). Its ``ValidationError`` becomes a :class:`~flexwing.errors.CaseError` naming the
   field path (``beams[0].root_section.GJ``), the value and what was expected.
2. :func:`check_case` checks what needs several fields: names referred to exist, node and station
   indices are in range, a section gives its stiffness in exactly one form, 6x6 stiffness is
   positive definite, a beam has non-zero length.

docs/case-file.md is the reference of every field; keep the two in step.
"""

from __future__ import annotations

import difflib
import types
import typing
from collections.abc import Sequence
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError
from pydantic.fields import FieldInfo

from flexwing.checks import is_real
from flexwing.errors import CaseError
from flexwing.model.parts import is_positive_definite

Vec3 = Annotated[list[float], Field(min_length=3, max_length=3)]
Matrix = list[list[float]]
Inertia = list[Any]  # 3 numbers or 3 rows of 3; checked by check_inertia
STIFFNESS_NAMES = ("EA", "GA2", "GA3", "GJ", "EI2", "EI3")
# Sectional stiffness (N, N m2) and mass (kg/m, kg m) below these, in SI: a steel beam of 1 m2
# has EA = 2e11 N; 1e20 leaves room for any aircraft and keeps the tangent, whose entries go
# as S / L^3, far from overflow (EA = 1e300 otherwise ends as "buckled or diverged").
MAX_STIFFNESS = 1e20
MAX_SECTION_MASS = 1e20


class _Spec(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, frozen=True)


def _stiffness(description: str) -> Any:
    """An optional sectional stiffness scalar: > 0 and below MAX_STIFFNESS."""
    return Field(None, gt=0, lt=MAX_STIFFNESS, description=description)


class SectionSpec(_Spec):
    """Sectional properties at one end of a beam, frame B (e1 along the beam, e2 chordwise)."""

    EA: float | None = _stiffness("axial stiffness, N")
    GA2: float | None = _stiffness("shear stiffness along e2, N")
    GA3: float | None = _stiffness("shear stiffness along e3, N")
    GJ: float | None = _stiffness("torsional stiffness, N m2")
    EI2: float | None = _stiffness("bending stiffness about e2 (flapwise), N m2")
    EI3: float | None = _stiffness("bending stiffness about e3 (in-plane), N m2")
    stiffness: Matrix | None = Field(
        None, description="full 6x6 sectional stiffness instead of the six scalars, SI"
    )
    mass_per_length: float | None = Field(
        None, ge=0, lt=MAX_SECTION_MASS, description="mass per unit length, kg/m"
    )
    cg: Vec3 | None = Field(None, description="centre-of-mass offset, frame B, m (default 0)")
    inertia: Inertia | None = Field(
        None, description="inertia per length about the cg, 3 diagonal terms or 3x3, kg m"
    )
    mass: Matrix | None = Field(
        None, description="full 6x6 sectional mass instead of mass_per_length/cg/inertia, SI"
    )


class BeamSpec(_Spec):
    """A straight beam from root to tip, properties linear in between."""

    name: str = Field(min_length=1, description="beam name, unique in the case")
    root: Vec3 = Field(description="root point, frame A, m")
    tip: Vec3 = Field(description="tip point, frame A, m")
    n_elements: int = Field(ge=1, description="number of elements")
    e2_hint: Vec3 = Field([1.0, 0.0, 0.0], description="direction of section axis e2, frame A")
    twist_root_deg: float = Field(0.0, description="twist of e2 about e1 at the root, deg")
    twist_tip_deg: float | None = Field(None, description="twist at the tip, deg")
    spacing: Literal["uniform", "cosine", "tip", "root"] = Field(
        "uniform", description="node spacing law along the beam (model.parts.station_fractions)"
    )
    stations: list[float] | None = Field(
        None, description="explicit node stations, fractions of root-to-tip from 0 to 1"
    )
    root_section: SectionSpec | None = Field(None, description="sectional properties at the root")
    tip_section: SectionSpec | None = Field(None, description="sectional properties at the tip")
    sections: list[SectionSpec] | None = Field(
        None, description="one section per element, root to tip, instead of root/tip_section"
    )


class NodeRefSpec(_Spec):
    """A node of a beam: ``node`` (local index, 0 = root, -1 = tip) or ``span_fraction``."""

    beam: str = Field(description="name of a beam")
    node: int | None = Field(None, description="local node index along the beam, 0 = root")
    span_fraction: float | None = Field(
        None, ge=0.0, le=1.0, description="fraction of the beam length, nearest node"
    )

    def local_node(self, n_elements: int) -> int:
        """The local node index in 0..n_elements (after :func:`check_case`)."""
        if self.node is not None:
            return self.node % (n_elements + 1)
        return int(np.floor(float(self.span_fraction) * n_elements + 0.5))  # ties: toward tip


class ClampSpec(NodeRefSpec):
    """A clamped node: all six degrees of freedom fixed."""


class LumpedMassSpec(NodeRefSpec):
    """A point mass attached to a node."""

    mass: float = Field(ge=0, description="mass, kg")
    offset: Vec3 = Field([0.0, 0.0, 0.0], description="offset from the node, frame A, m")
    inertia: Inertia = Field(
        [0.0, 0.0, 0.0], description="inertia about its cg, 3 diagonal terms or 3x3, kg m2"
    )


class LoadSpec(NodeRefSpec):
    """A nodal force and moment, frame A at the reference configuration."""

    force: Vec3 = Field([0.0, 0.0, 0.0], description="force, frame A, N")
    moment: Vec3 = Field([0.0, 0.0, 0.0], description="moment, frame A, N m")
    follower: bool = Field(False, description="true: the load turns with the node")


class MonitorSpec(NodeRefSpec):
    """A monitored node of a time simulation; its output is named ``<name>`` in the results."""

    name: str = Field(min_length=1, description="output name, e.g. tip_displacement")


class SimulationSpec(_Spec):
    """Settings of a time simulation (``flexwing simulate``); CLI flags override them."""

    t_end: float | None = Field(None, gt=0, description="simulated time, s")
    dt: float | None = Field(None, gt=0, description="time step, s")
    alpha: float = Field(0.01, ge=0, le=0.5, description="Newmark numerical damping")
    load_history: list[Annotated[list[float], Field(min_length=2, max_length=2)]] = Field(
        [],
        description="piecewise-linear factor on the case's loads: [[t, factor], ...], "
        "constant outside; empty = factor 1",
    )


class ControlSurfaceSpec(_Spec):
    """A trailing-edge flap between two spanwise stations of its surface."""

    name: str = Field(min_length=1, description="control surface name, unique in the case")
    first_station: int = Field(ge=0, description="first spanwise station (0 = beam root node)")
    last_station: int = Field(ge=0, description="last spanwise station")
    hinge_chord: float = Field(0.75, gt=0, lt=1, description="hinge, fraction of chord from LE")


class SurfaceSpec(_Spec):
    """A lifting surface along one beam, one spanwise station per beam node."""

    beam: str = Field(description="name of the beam carrying the surface")
    name: str | None = Field(None, min_length=1, description="surface name (default: the beam's)")
    chord_root: float = Field(gt=0, description="chord at the root station, m")
    chord_tip: float | None = Field(None, gt=0, description="chord at the tip station, m")
    elastic_axis: float = Field(
        ge=0, le=1, description="beam position, fraction of chord from the leading edge"
    )
    elastic_axis_tip: float | None = Field(None, ge=0, le=1, description="same, at the tip")
    chord_dir: Vec3 | None = Field(None, description="leading to trailing edge, frame A")
    twist_root_deg: float = Field(0.0, description="chord twist about the beam, nose up, deg")
    twist_tip_deg: float | None = Field(None, description="chord twist at the tip, deg")
    m_chordwise: int = Field(8, ge=1, description="chordwise panels")
    n_span_per_element: int = Field(1, ge=1, description="spanwise panels per beam element")
    chordwise_spacing: Literal["uniform", "cosine"] = Field(
        "uniform", description="chordwise panel spacing"
    )
    mirror: bool = Field(False, description="mirror image in the plane y = 0")
    control_surfaces: list[ControlSurfaceSpec] = Field([], description="trailing-edge flaps")
    camber: Annotated[list[float], Field(min_length=2, max_length=2)] | None = Field(
        None, description="NACA 4-digit mean line [max camber, its position], chord fractions"
    )
    chords: list[float] | None = Field(
        None, description="chord at each station (one per beam node), m; overrides chord_root/tip"
    )
    elastic_axes: list[float] | None = Field(
        None, description="elastic axis at each station, chord fraction; overrides elastic_axis"
    )
    twists_deg: list[float] | None = Field(
        None, description="chord twist at each station, nose up, deg; overrides twist_*_deg"
    )


class CaseFile(_Spec):
    """A whole case file."""

    name: str = Field(min_length=1, description="case name")
    description: str = Field("", description="free text")
    merge_tol: float = Field(1e-9, gt=0, description="nodes of different beams closer merge, m")
    rho: float = Field(
        1.225, gt=0, description="air density of the case's analyses unless --rho is given, kg/m3"
    )
    beams: list[BeamSpec] = Field(min_length=1, description="the beams")
    lumped_masses: list[LumpedMassSpec] = Field([], description="point masses")
    clamped: list[ClampSpec] = Field([], description="clamped nodes (none: free-flying)")
    loads: list[LoadSpec] = Field([], description="nodal loads")
    surfaces: list[SurfaceSpec] = Field([], description="lifting surfaces")
    monitors: list[MonitorSpec] = Field([], description="monitored nodes of simulations")
    simulation: SimulationSpec = Field(SimulationSpec(), description="time-simulation settings")


# ---------------------------------------------------------------------------------------------
# pass 1: pydantic, with its errors turned into CaseError


class _Missing:
    def __repr__(self) -> str:
        return "nothing (the field is missing)"


MISSING = _Missing()


def validate_case(data: dict[str, Any]) -> CaseFile:
    """Validate a parsed case document; raises CaseError naming the first bad field."""
    try:
        case = CaseFile.model_validate(data)
    except ValidationError as exc:
        raise _case_error(exc) from None
    check_case(case)
    return case


def format_path(loc: Sequence[str | int]) -> str:
    """('beams', 0, 'root_section', 'GJ') -> 'beams[0].root_section.GJ'."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += f".{part}" if out else str(part)
    return out or "case"


_BOUNDS = {"gt": ">", "ge": ">=", "lt": "<", "le": "<="}


def _case_error(exc: ValidationError) -> CaseError:
    # an unknown key first: a misspelt key also shows up as the required key it was meant to be
    errors = sorted(exc.errors(include_url=False), key=lambda e: e["type"] != "extra_forbidden")
    first = errors[0]
    value = MISSING if first["type"] == "missing" else first.get("input")
    expected = _expected(first)
    if len(errors) > 1:
        others = [f"{format_path(e['loc'])} ({_expected(e)})" for e in errors[1:4]]
        more = "; ..." if len(errors) > 4 else ""
        expected += f" | also: {'; '.join(others)}{more}"
    return CaseError(format_path(first["loc"]), value, expected)


def _expected(err: dict[str, Any]) -> str:
    kind, ctx, loc = err["type"], err.get("ctx", {}), tuple(err["loc"])
    if kind == "extra_forbidden":
        model = model_at(loc[:-1])
        keys = sorted(model.model_fields) if model else []
        return f"a known key ({loc[-1]!r} is not one)" + suggest_keys(str(loc[-1]), keys)
    info = field_at(loc)
    number = "an integer" if info is not None and _unwrap(info.annotation) is int else "a number"
    limits = _limits(info) if any(k in ctx for k in _BOUNDS) else []
    phrases = {
        "missing": "a value for this required field",
        "int_type": "an integer",
        "float_type": "a number",
        "bool_type": "true or false",
        "string_type": "a string",
        "list_type": "an array",
        "model_type": "a table",
        "dict_type": "a table",
        "finite_number": "a finite number",
        "literal_error": str(ctx.get("expected")),
        "too_short": _length(info, "at least"),
        "too_long": _length(info, "at most"),
        "string_too_short": "a non-empty string",
    }
    if limits:
        text = f"{number} {' and '.join(limits)}"
    else:
        text = phrases.get(kind, err["msg"])
    if info is not None and info.description:
        text += f" ({info.description})"
    return text


def _constraints(info: FieldInfo | None, keys: Sequence[str]) -> dict[str, Any]:
    """The constraints ``keys`` (gt, min_length, ...) a field sets, in the field's order."""
    metadata = info.metadata if info is not None else []
    given = ((key, getattr(meta, key, None)) for meta in metadata for key in keys)
    return {key: value for key, value in given if value is not None}


def _length(info: FieldInfo | None, bound: str) -> str:
    """'an array of 3 items' for a fixed length, else 'an array of at least 1 item(s)'."""
    sizes = _constraints(info, ("min_length", "max_length"))
    low, high = sizes.get("min_length"), sizes.get("max_length")
    if low is not None and low == high:
        return f"an array of {low} items"
    n = low if bound == "at least" else high
    return f"an array of {bound} {n} item(s)"


def _limits(info: FieldInfo | None) -> list[str]:
    """The bounds of a field, as ['>= 0', '<= 1']."""
    return [f"{_BOUNDS[key]} {value:g}" for key, value in _constraints(info, _BOUNDS).items()]


def suggest_keys(word: str, keys: Sequence[str], label: str = "valid keys here") -> str:
    """The tail of an error message: "; valid keys here: a, b; did you mean 'a'?"."""
    close = difflib.get_close_matches(word, keys, n=3, cutoff=0.5)
    text = f"; {label}: {', '.join(keys)}" if keys else ""
    if close:
        text += f"; did you mean {' or '.join(repr(c) for c in close)}?"
    return text


# ---------------------------------------------------------------------------------------------
# walking the schema along a path (for error messages and for --set overrides)


def _unwrap(annotation: Any) -> Any:
    """Strip Optional / Annotated; keep the first non-None member of a union."""
    while True:
        origin = typing.get_origin(annotation)
        if origin is Annotated:
            annotation = typing.get_args(annotation)[0]
        elif origin in (typing.Union, types.UnionType):
            args = [a for a in typing.get_args(annotation) if a is not type(None)]
            annotation = args[0]
        else:
            return annotation


def _step(annotation: Any, part: str | int) -> tuple[Any, FieldInfo | None] | None:
    """The annotation (and field info) one step below ``annotation`` along ``part``."""
    annotation = _unwrap(annotation)
    if isinstance(part, int):
        if typing.get_origin(annotation) is list:
            return typing.get_args(annotation)[0], None
        return None
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        info = annotation.model_fields.get(part)
        if info is None:
            return None
        return info.annotation, info
    return None


def _walk(loc: Sequence[str | int]) -> tuple[Any, FieldInfo | None] | None:
    annotation: Any = CaseFile
    info: FieldInfo | None = None
    for part in loc:
        found = _step(annotation, part)
        if found is None:
            return None
        annotation, info = found
    return annotation, info


def field_at(loc: Sequence[str | int]) -> FieldInfo | None:
    """The pydantic field a path ends on, or None."""
    found = _walk(loc)
    return found[1] if found else None


def model_at(loc: Sequence[str | int]) -> type[BaseModel] | None:
    """The spec class of the table a path points to (``()`` is the whole file), or None."""
    found = _walk(loc)
    if found is None:
        return None
    annotation = _unwrap(found[0])
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    return None


# ---------------------------------------------------------------------------------------------
# pass 2: checks across fields


def check_case(case: CaseFile) -> None:
    """Checks that need more than one field; raises CaseError naming the field path."""
    n_elements: dict[str, int] = {}
    for i, beam in enumerate(case.beams):
        where = f"beams[{i}]"
        if beam.name in n_elements:
            first = [b.name for b in case.beams].index(beam.name)
            raise CaseError(f"{where}.name", beam.name, f"a name not used by beams[{first}]")
        n_elements[beam.name] = beam.n_elements
        check_beam(beam, where)
    for group in ("lumped_masses", "clamped", "loads", "monitors"):
        for k, ref in enumerate(getattr(case, group)):
            check_node_ref(ref, f"{group}[{k}]", n_elements)
    for k, lm in enumerate(case.lumped_masses):
        check_inertia(lm.inertia, f"lumped_masses[{k}].inertia")
    names = [m.name for m in case.monitors]
    for k, name in enumerate(names):
        if name in names[:k]:
            raise CaseError(f"monitors[{k}].name", name, "a monitor name used once")
    times = [t for t, _ in case.simulation.load_history]
    if any(b <= a for a, b in zip(times, times[1:], strict=False)):
        raise CaseError("simulation.load_history", times, "strictly increasing times")
    surface_names: dict[str, str] = {}
    flap_names: dict[str, str] = {}
    for k, surf in enumerate(case.surfaces):
        check_surface(surf, f"surfaces[{k}]", n_elements, surface_names, flap_names)


def check_beam(beam: BeamSpec, where: str) -> None:
    """Non-zero length, e2_hint off the beam axis, valid sections."""
    axis = np.subtract(beam.tip, beam.root)
    length = float(np.linalg.norm(axis))
    if length <= 1e-12:
        raise CaseError(f"{where}.tip", beam.tip, f"a point distinct from root {beam.root}")
    hint = np.asarray(beam.e2_hint)
    normal = hint - (hint @ axis) / length**2 * axis
    if np.linalg.norm(normal) <= 1e-9 * max(np.linalg.norm(hint), 1e-300):
        default = "e2_hint" not in beam.model_fields_set
        raise CaseError(
            f"{where}.e2_hint" + (" (the default, not given in the file)" if default else ""),
            beam.e2_hint,
            "a direction not along the beam (root to tip); set it in this [[beams]] table, "
            f'e.g. e2_hint = {_across(axis)}, or --set {where}.e2_hint="{_across(axis)}"',
        )
    check_stations(beam, where)
    if (beam.root_section is None) == (beam.sections is None):
        value = MISSING if beam.root_section is None else "both"
        raise CaseError(
            f"{where}.root_section", value, "root_section, or sections (one per element)"
        )
    if beam.sections is not None:
        if beam.tip_section is not None:
            raise CaseError(f"{where}.tip_section", "given", "no tip_section with sections")
        if len(beam.sections) != beam.n_elements:
            raise CaseError(
                f"{where}.sections", len(beam.sections), f"one per element ({beam.n_elements})"
            )
        for k, sec in enumerate(beam.sections):
            check_section(sec, f"{where}.sections[{k}]")
        return
    check_section(beam.root_section, f"{where}.root_section")
    if beam.tip_section is not None:
        check_section(beam.tip_section, f"{where}.tip_section")


def check_stations(beam: BeamSpec, where: str) -> None:
    """Explicit stations: n_elements + 1 fractions rising strictly from 0 to 1."""
    if beam.stations is None:
        return
    s = np.asarray(beam.stations, dtype=float)
    expected = f"{beam.n_elements + 1} fractions rising strictly from 0 to 1"
    if len(s) != beam.n_elements + 1 or s[0] != 0.0 or s[-1] != 1.0 or np.any(np.diff(s) <= 0):
        raise CaseError(f"{where}.stations", beam.stations, expected)


def _across(axis: np.ndarray) -> list[float]:
    """A unit frame-A axis normal to ``axis``: the one least aligned with it."""
    k = int(np.argmin(np.abs(axis)))
    return [1.0 if i == k else 0.0 for i in range(3)]


def check_section(sec: SectionSpec, where: str) -> None:
    """Stiffness and mass each given in exactly one form, and physically admissible."""
    given = [n for n in STIFFNESS_NAMES if getattr(sec, n) is not None]
    scalars = "all six of EA, GA2, GA3, GJ, EI2, EI3 (> 0)"
    if sec.stiffness is not None:
        if given:
            raise CaseError(
                f"{where}.{given[0]}", getattr(sec, given[0]), f"either stiffness or {scalars}"
            )
        if np.abs(np.asarray(sec.stiffness, dtype=float)).max() >= MAX_STIFFNESS:
            raise CaseError(
                f"{where}.stiffness", sec.stiffness, f"entries below {MAX_STIFFNESS:g} (SI)"
            )
        check_matrix(sec.stiffness, f"{where}.stiffness", 6, "stiffness", definite=True)
    elif len(given) < 6:
        missing = next(n for n in STIFFNESS_NAMES if n not in given)
        raise CaseError(f"{where}.{missing}", MISSING, f"{scalars}, or stiffness = 6x6 array")
    if sec.mass is not None:
        for key in ("mass_per_length", "cg", "inertia"):
            if getattr(sec, key) is not None:
                raise CaseError(
                    f"{where}.{key}", getattr(sec, key), "either mass (6x6) or mass_per_length"
                )
        if sec.mass and sec.mass[0] and sec.mass[0][0] < 0:
            raise CaseError(f"{where}.mass[0][0]", sec.mass[0][0], "a mass per length >= 0")
        check_matrix(sec.mass, f"{where}.mass", 6, "mass", definite=False)
    elif sec.mass_per_length is None:
        raise CaseError(
            f"{where}.mass_per_length", MISSING, "a mass per length >= 0 (kg/m), or mass = 6x6"
        )
    elif sec.inertia is not None:
        check_inertia(sec.inertia, f"{where}.inertia")


def check_matrix(rows: Matrix, where: str, n: int, what: str, definite: bool) -> None:
    """``rows`` is a symmetric n x n matrix, positive definite (or semi-definite)."""
    if len(rows) != n or any(len(r) != n for r in rows):
        shape = [len(r) for r in rows]
        raise CaseError(where, f"rows of lengths {shape}", f"a {n}x{n} array ({what})")
    a = np.asarray(rows, dtype=float)
    scale = max(float(np.abs(a).max()), 1e-300)
    if np.abs(a - a.T).max() > 1e-9 * scale:
        raise CaseError(where, rows, f"a symmetric {n}x{n} {what} matrix")
    low = float(np.linalg.eigvalsh(a)[0])
    if definite and not is_positive_definite(a):
        raise CaseError(
            where, f"min eigenvalue {low:.4g}", f"a positive definite {n}x{n} {what} matrix"
        )
    if not definite and low < -1e-12 * scale:
        raise CaseError(
            where, f"min eigenvalue {low:.4g}", f"a positive semi-definite {n}x{n} {what} matrix"
        )


def inertia_matrix(value: Inertia) -> np.ndarray:
    """3 diagonal terms or a 3x3 array as a 3x3 array (after :func:`check_inertia`)."""
    a = np.asarray(value, dtype=float)
    return np.diag(a) if a.ndim == 1 else a


def check_inertia(value: Inertia, where: str) -> None:
    """3 diagonal terms >= 0, or a symmetric positive semi-definite 3x3 array."""
    form = "3 diagonal terms [I1, I2, I3] or a 3x3 array of finite numbers"
    if len(value) == 3 and all(is_real(x) for x in value):
        if min(value) < 0:
            raise CaseError(where, value, "diagonal inertia terms >= 0")
        return
    rows_ok = all(isinstance(r, list) and all(is_real(x) for x in r) for r in value)
    if len(value) != 3 or not rows_ok:
        raise CaseError(where, value, form)
    check_matrix(value, where, 3, "inertia", definite=False)


def _unknown_beam(where: str, name: str, names: list[str]) -> CaseError:
    return CaseError(where, name, "the name of a beam" + suggest_keys(name, names, "beams"))


def check_node_ref(ref: NodeRefSpec, where: str, n_elements: dict[str, int]) -> None:
    """The beam exists; exactly one of node / span_fraction; the node exists on the beam."""
    if ref.beam not in n_elements:
        raise _unknown_beam(f"{where}.beam", ref.beam, list(n_elements))
    if (ref.node is None) == (ref.span_fraction is None):
        value = MISSING if ref.node is None else [ref.node, ref.span_fraction]
        raise CaseError(f"{where}.node", value, "exactly one of node or span_fraction")
    n = n_elements[ref.beam]
    if ref.node is not None and not -(n + 1) <= ref.node <= n:
        raise CaseError(
            f"{where}.node",
            ref.node,
            f"a node of beam {ref.beam!r}: 0..{n} (or -1 for the tip, down to {-(n + 1)})",
        )


def check_surface(
    surf: SurfaceSpec,
    where: str,
    n_elements: dict[str, int],
    names: dict[str, str],
    flaps: dict[str, str],
) -> None:
    """Beam exists, names unique (flaps: over the whole case), stations in range."""
    if surf.beam not in n_elements:
        raise _unknown_beam(f"{where}.beam", surf.beam, list(n_elements))
    name = surf.name or surf.beam
    if name in names:
        raise CaseError(f"{where}.name", name, f"a surface name not used by {names[name]}")
    names[name] = where
    if surf.chord_dir is not None and np.linalg.norm(surf.chord_dir) <= 1e-12:
        raise CaseError(f"{where}.chord_dir", surf.chord_dir, "a non-zero direction")
    n = n_elements[surf.beam]
    for key in ("chords", "elastic_axes", "twists_deg"):
        values = getattr(surf, key)
        if values is not None and len(values) != n + 1:
            raise CaseError(f"{where}.{key}", len(values), f"one value per station ({n + 1})")
    for k, cs in enumerate(surf.control_surfaces):
        at = f"{where}.control_surfaces[{k}]"
        if cs.name in flaps:
            raise CaseError(f"{at}.name", cs.name, f"a name not used by {flaps[cs.name]}")
        flaps[cs.name] = at
        if cs.last_station > n:
            raise CaseError(
                f"{at}.last_station", cs.last_station, f"a station of beam {surf.beam!r}: 0..{n}"
            )
        if cs.first_station >= cs.last_station:
            raise CaseError(
                f"{at}.first_station",
                cs.first_station,
                f"a station before last_station = {cs.last_station}",
            )
