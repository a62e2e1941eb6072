"""Case files: read a TOML file, apply ``--set key=value`` overrides, validate, build an Aircraft.

    aircraft = load_case("examples/ricketts_doggett.toml", {"beams.0.n_elements": "40"})

Every malformed input raises :class:`~flexwing.errors.CaseError` naming the field, the value and
what was expected, before any work. The format is described in docs/case-file.md.
"""

from __future__ import annotations

import copy
import dataclasses
import datetime
import os
import re
import tomllib
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from flexwing.errors import CaseError
from flexwing.model.parts import (
    Aircraft,
    Beam,
    ControlSurface,
    LiftingSurface,
    LumpedMass,
    NodalLoad,
    Structure,
    beam_along,
    beam_from_table,
    build_structure,
    sectional_mass,
    sectional_stiffness,
    station_fractions,
)
from flexwing.model.schema import (
    STIFFNESS_NAMES,
    BeamSpec,
    CaseFile,
    SectionSpec,
    SurfaceSpec,
    format_path,
    inertia_matrix,
    model_at,
    suggest_keys,
    validate_case,
)
from flexwing.written import note_read

# ---------------------------------------------------------------------------------------------
# public entry points


def load_case(
    path: str | os.PathLike[str], overrides: Mapping[str, Any] | None = None, insist: bool = False
) -> Aircraft:
    """Read a TOML case file, apply ``overrides`` (dotted key -> value, see
    :func:`apply_overrides`), validate it and build the :class:`Aircraft` (a structure beyond
    memory is refused before it is built, unless ``insist``: model.size)."""
    doc = read_case_document(path)
    doc = apply_overrides(doc, overrides or {})
    return aircraft_from_dict(doc, _record(str(path), overrides), insist)


def loads_case(
    text: str, overrides: Mapping[str, Any] | None = None, source: str = "<string>"
) -> Aircraft:
    """As :func:`load_case`, from the text of a case file."""
    doc = parse_toml(text, source)
    return aircraft_from_dict(apply_overrides(doc, overrides or {}), _record(source, overrides))


def aircraft_from_dict(
    doc: Mapping[str, Any], parameters: dict[str, Any] | None = None, insist: bool = False
) -> Aircraft:
    """Validate a case document (the parsed TOML) and build the Aircraft; ``parameters`` are
    recorded in ``Aircraft.parameters``."""
    from flexwing.model.size import check_elements

    case = validate_case(dict(doc))
    counts = [b.n_elements for b in case.beams]
    k = counts.index(max(counts))
    check_elements(f"beams[{k}].n_elements", counts[k], sum(counts), insist)
    return build_aircraft(case, parameters)


def _record(source: str, overrides: Mapping[str, Any] | None) -> dict[str, Any]:
    return {"source": source, "overrides": dict(overrides or {})}


# ---------------------------------------------------------------------------------------------
# reading TOML


def read_case_document(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The parsed TOML document of a case file; CaseError if it is missing or not valid TOML."""
    p = Path(path)
    note_read(p)  # an input: an --overwrite of its folder never moves it
    if not p.is_file():
        what = "a directory" if p.is_dir() else "no such file"
        raise CaseError("case file", str(p), f"an existing TOML case file (found {what})")
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise CaseError("case file", str(p), f"a readable UTF-8 text file ({exc})") from None
    return parse_toml(text, str(p))


_AT_LINE = re.compile(r"\s*\(at line (\d+), column (\d+)\)")


def parse_toml(text: str, source: str = "<string>") -> dict[str, Any]:
    """``tomllib.loads`` with syntax errors as CaseError naming the file and line."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        message = str(exc)
        found = _AT_LINE.search(message)
        if found is None:
            raise CaseError(source, "", f"valid TOML ({message})") from None
        line = int(found.group(1))
        lines = text.splitlines()
        shown = lines[line - 1].strip() if 0 < line <= len(lines) else ""
        reason = _AT_LINE.sub("", message)
        raise CaseError(
            f"{source}, line {line}, column {found.group(2)}", shown, f"valid TOML ({reason})"
        ) from None


# ---------------------------------------------------------------------------------------------
# overrides: --set key=value


def parse_overrides(items: Iterable[str], flag: str = "--set") -> dict[str, str]:
    """``["beams.0.n_elements=40", "name=x"]`` -> ``{"beams.0.n_elements": "40", "name": "x"}``.

    Splits at the first ``=``; values stay text (:func:`apply_overrides` parses them as TOML).
    A later item with the same key wins. A malformed item is a CaseError naming ``flag``.
    """
    out: dict[str, str] = {}
    for item in items:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key:
            example = ", e.g. beams.0.n_elements=40" if flag == "--set" else ""  # a case key
            raise CaseError(flag, item, f"key=value{example}")
        out[key] = value.strip()
    return out


def parse_value(text: str) -> Any:
    """A TOML value (``40``, ``1.5e3``, ``true``, ``[0, 0.5, 0]``, ``"wing"``); text that is not
    a TOML value is taken as a bare string (``name=my-wing``), and so is a TOML date or time
    (no field is one: ``speeds=20:40:10`` is a speed grid, not 20:40:10 o'clock)."""
    try:
        value = tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text
    return text if isinstance(value, datetime.date | datetime.time) else value


def apply_overrides(doc: Mapping[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """A copy of ``doc`` with each dotted key set to its value.

    Keys follow the TOML document: tables by name, arrays by index (``beams.0.n_elements`` or
    ``beams[0].n_elements``; negative indices count from the end). A key may name a field the
    file leaves at its default, but not a key the format does not have (CaseError listing the
    valid keys there) nor an array entry the file does not have. String values are parsed with
    :func:`parse_value`; other values are used as they are.
    """
    out = copy.deepcopy(dict(doc))
    for key, value in overrides.items():
        _set_override(out, key, parse_value(value) if isinstance(value, str) else value)
    return out


def _split_key(key: str) -> list[str]:
    parts = re.sub(r"\[(-?\d+)\]", r".\1", key.strip()).split(".")
    if any(p.strip() == "" for p in parts):
        raise CaseError(key, key, "a dotted key such as beams.0.n_elements (no empty parts)")
    return [p.strip() for p in parts]


def _set_override(doc: dict[str, Any], key: str, value: Any) -> None:
    parts = _split_key(key)
    node: Any = doc
    loc: list[str | int] = []
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        where = format_path(loc) if loc else "the top level"
        if isinstance(node, list):
            index = _list_index(part, len(node), key, where)
            if last:
                node[index] = value
                return
            loc.append(index)
            node = node[index]
            continue
        if not isinstance(node, dict):
            raise CaseError(key, part, f"nothing below {where}, which is a single value")
        model = model_at(loc)
        keys = sorted(model.model_fields) if model is not None else sorted(node)
        if part not in keys:
            raise CaseError(key, part, f"a key of {where}" + suggest_keys(part, keys))
        if last:
            node[part] = value
            return
        loc.append(part)
        if part not in node:
            if model_at(loc) is None:
                raise CaseError(key, part, f"{format_path(loc)} present in the file")
            node[part] = {}
        node = node[part]


def _list_index(part: str, n: int, key: str, where: str) -> int:
    expected = f"an index into {where}, which has {n} entries: 0..{n - 1}" if n else None
    if expected is None:
        raise CaseError(key, part, f"entries in {where} (the file has none)")
    try:
        index = int(part)
    except ValueError:
        raise CaseError(key, part, expected) from None
    if not -n <= index < n:
        raise CaseError(key, index, expected)
    return index % n


# ---------------------------------------------------------------------------------------------
# building the Aircraft from a validated CaseFile


def build_aircraft(case: CaseFile, parameters: dict[str, Any] | None = None) -> Aircraft:
    """The Aircraft of a validated case (see :func:`flexwing.model.schema.validate_case`)."""
    beams = [build_beam(spec) for spec in case.beams]
    structure = build_structure(beams, merge_tol=case.merge_tol)
    structure = dataclasses.replace(
        structure,
        lumped_masses=tuple(_lumped_masses(case, structure)),
        clamped_nodes=tuple(_global_node(c, case, structure) for c in case.clamped),
        loads=tuple(_loads(case, structure)),
    )
    stations = {b.name: beam_stations(b) for b in case.beams}
    surfaces = tuple(build_surface(s, structure, stations[s.beam]) for s in case.surfaces)
    monitors = {m.name: _global_node(m, case, structure) for m in case.monitors}
    return Aircraft(
        name=case.name,
        structure=structure,
        surfaces=surfaces,
        parameters=dict(parameters or {}),
        description=case.description,
        monitors=monitors,
        simulation=case.simulation.model_dump(),
        rho=case.rho,
    )


def section_matrices(sec: SectionSpec) -> tuple[np.ndarray, np.ndarray]:
    """The 6x6 sectional stiffness and mass of a validated section."""
    if sec.stiffness is not None:
        stiffness = np.asarray(sec.stiffness, dtype=float)
    else:
        stiffness = sectional_stiffness(*(getattr(sec, n) for n in STIFFNESS_NAMES))
    if sec.mass is not None:
        mass = np.asarray(sec.mass, dtype=float)
    else:
        inertia = None if sec.inertia is None else inertia_matrix(sec.inertia)
        cg = (0.0, 0.0, 0.0) if sec.cg is None else sec.cg
        mass = sectional_mass(sec.mass_per_length, cg, inertia)
    return stiffness, mass


def beam_stations(spec: BeamSpec) -> np.ndarray:
    """The node stations of a beam (fractions root to tip): explicit, or by its spacing law."""
    if spec.stations is not None:
        return np.asarray(spec.stations, dtype=float)
    return station_fractions(spec.n_elements, spec.spacing)


def build_beam(spec: BeamSpec) -> Beam:
    """A straight beam, properties linear from root_section to tip_section (or one section
    per element), nodes at its stations."""
    if spec.sections is not None:
        K, M = zip(*(section_matrices(sec) for sec in spec.sections), strict=True)
        s = beam_stations(spec)
        eta = 0.5 * (s[1:] + s[:-1])  # element mid-points
        twist = np.radians(_linear(spec.twist_root_deg, spec.twist_tip_deg, eta))
        return beam_along(
            spec.name, spec.root, spec.tip, s, np.stack(K), np.stack(M), spec.e2_hint, twist
        )
    k_root, m_root = section_matrices(spec.root_section)
    k_tip, m_tip = (None, None)
    if spec.tip_section is not None:
        k_tip, m_tip = section_matrices(spec.tip_section)
    twist_tip = None if spec.twist_tip_deg is None else np.radians(spec.twist_tip_deg)
    uniform = spec.spacing == "uniform" and spec.stations is None  # beam_from_table's linspace
    return beam_from_table(spec.name, spec.root, spec.tip, spec.n_elements,
                           stiffness_root=k_root, mass_root=m_root,
                           stiffness_tip=k_tip, mass_tip=m_tip, e2_hint_A=spec.e2_hint,
                           twist_root=float(np.radians(spec.twist_root_deg)), twist_tip=twist_tip,
                           stations=None if uniform else beam_stations(spec))  # fmt: skip


def build_surface(spec: SurfaceSpec, structure: Structure, stations: np.ndarray) -> LiftingSurface:
    """A lifting surface with one station per node of its beam, chord and elastic axis linear
    root to tip along the beam (``stations``: the beam's node fractions), or given per
    station."""
    s = np.asarray(stations, dtype=float)
    twist = None
    if spec.twists_deg is not None:
        twist = np.radians(np.asarray(spec.twists_deg, dtype=float))
    elif spec.twist_root_deg != 0.0 or spec.twist_tip_deg not in (None, 0.0):
        twist = np.radians(_linear(spec.twist_root_deg, spec.twist_tip_deg, s))
    chord_dir = None
    if spec.chord_dir is not None:
        unit = np.asarray(spec.chord_dir, dtype=float) / np.linalg.norm(spec.chord_dir)
        chord_dir = np.tile(unit, (len(s), 1))
    flaps = tuple(
        ControlSurface(cs.name, (cs.first_station, cs.last_station), cs.hinge_chord)
        for cs in spec.control_surfaces
    )
    return LiftingSurface(
        name=spec.name or spec.beam,
        nodes=structure.beam_nodes[spec.beam].copy(),
        chord=_per_station(spec.chords, spec.chord_root, spec.chord_tip, s),
        elastic_axis=_per_station(spec.elastic_axes, spec.elastic_axis, spec.elastic_axis_tip, s),
        chord_dir_A=chord_dir,
        twist=twist,
        m_chordwise=spec.m_chordwise,
        n_span_per_element=spec.n_span_per_element,
        chordwise_spacing=spec.chordwise_spacing,
        mirror=spec.mirror,
        control_surfaces=flaps,
        camber=None if spec.camber is None else (spec.camber[0], spec.camber[1]),
    )


def _per_station(values, root: float, tip: float | None, s: np.ndarray) -> np.ndarray:
    if values is not None:
        return np.asarray(values, dtype=float)
    return _linear(root, tip, s)


def _linear(root: float, tip: float | None, s: np.ndarray) -> np.ndarray:
    if tip is None:
        return np.full(len(s), float(root))
    return root + (tip - root) * s


def _global_node(ref: Any, case: CaseFile, structure: Structure) -> int:
    n = next(b.n_elements for b in case.beams if b.name == ref.beam)
    return int(structure.beam_nodes[ref.beam][ref.local_node(n)])


def _lumped_masses(case: CaseFile, structure: Structure) -> list[LumpedMass]:
    return [
        LumpedMass(
            node=_global_node(lm, case, structure),
            mass=lm.mass,
            offset_A=np.asarray(lm.offset, dtype=float),
            inertia_A=inertia_matrix(lm.inertia),
        )
        for lm in case.lumped_masses
    ]


def _loads(case: CaseFile, structure: Structure) -> list[NodalLoad]:
    return [
        NodalLoad(
            node=_global_node(ld, case, structure),
            force_A=np.asarray(ld.force, dtype=float),
            moment_A=np.asarray(ld.moment, dtype=float),
            follower=ld.follower,
        )
        for ld in case.loads
    ]
