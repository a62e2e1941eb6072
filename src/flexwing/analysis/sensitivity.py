"""Design sensitivities: derivatives of natural frequencies, the clamped flutter onset, the linear
divergence dynamic pressure, the static aeroelastic tip displacement and the free-flight onsets
with respect to design variables named by the case model's field paths (``PATH_FORMS``,
``parse_variables``; docs/sensitivity.md "Design variables" and "How it is differentiated").

dK/dp and dM/dp at the undeformed state are exact (``matrix_derivatives``: the element matrices
are linear in the section; the elastic axis by complex steps, analysis/sensitivity_geometry.py).
With mass-normalised modes phi, a clamped flutter root of T(lambda, V, p) v = 0, w^H T = 0
(analysis/stability.py, r = V / ds, s(z) the Newmark relation of linear/beam.py), a free-flight
root s = log(z) / dt of the discrete A(V, p) about the trim (A v = z v, w^H A = z w^H):

    d omega / dp = phi^T (dK - omega^2 dM) phi / (2 omega)                               (F)
    dV_F / dp = -Re(d lambda / dp) / Re(d lambda / dV),
        d lambda / dp = -(w^H dT/dp v) / (w^H dT/dlambda v), dT/dp = Phi^T (dM r^2/s + dK) Phi (O)
    [[K - omega_j^2 M, M Phi], [Phi^T M, 0]] [dphi_j; mu] = [-(dK - omega_j^2 dM) phi_j; 0]  (N)
    dV / dp = -Re(ds/dp) / Re(ds/dV),  ds = w^H dA v / (w^H v z dt) - s d(dt) / dt          (B)

(F) takes a repeated root's cluster (``REPEATED_RTOL``); (N) is Nelson's method bordered by the
retained modes of a modal model (``modes="frozen"`` holds them); about a static equilibrium q*
(``deformed``) dT/dp gains dT/dq* dq*/dp, J dq*/dp = -dQ_stif/dp (implicit function theorem).
Divergence K_a r = mu K_s r, q_D = 1 / mu: dq_D / dp = q_D (l^H dK_s r) / (l^H K_s r); tip
displacement u_tip = e^T (K_s - q K_a)^-1 q f_alpha: d u_tip / dp = -lam^T dK_s u with the
adjoint (K_s - q K_a)^T lam = e. The free-flight dA/dV and dA/dp are differences of the model
rebuilt about a fresh trim (the trim's own sensitivity included), or exact (``FREE_METHOD``).
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
import scipy.sparse as sp
from numpy.typing import NDArray

from flexwing.analysis.crossings import first_flutter
from flexwing.analysis.divergence import aero_stiffness
from flexwing.analysis.free_flight import FreeFlightResult, FreeInstability
from flexwing.analysis.sensitivity_geometry import (
    aero_stiffness_rate,
    axis_stations,
    axis_structure_rates,
    generalised_transfer_rate,
    moved_sections,
    node_blocks,
    node_shift_rate,
    shared_nodes,
    transfer_rate,
)
from flexwing.analysis.sensitivity_geometry import mass_parts as _mass_parts
from flexwing.analysis.sensitivity_trim import (
    STRUCTURAL_KINDS,
    onset_rate,
    physical_rates,
    polished_model,
    rebuilt_rate,
    trim_point,
    trim_rate,
)
from flexwing.analysis.stability import BranchPoint, solve_root
from flexwing.coupling.trim import TrimResult
from flexwing.errors import CaseError, ConvergenceError
from flexwing.linear.assemble import CoupledModel, coupled_model
from flexwing.linear.beam import LinearBeam, linear_beam, newmark_pz
from flexwing.model.parts import Aircraft, LumpedMass, sectional_mass
from flexwing.model.schema import STIFFNESS_NAMES
from flexwing.structure.assembly import (
    element_dofs,
    free_dofs,
    internal_forces,
    mass_matrix,
    reference_state,
    tangent_stiffness,
)
from flexwing.structure.element import element_mass, element_tangent
from flexwing.structure.modal import modal_analysis

EA_STEP = 1e-3  # chord fraction: the elastic axis's margin from the chord's edges (the step of
# the free-flight differences and of a finite-difference check)
REPEATED_RTOL = 1e-6  # natural frequencies closer than this (relative) are one repeated root
OUTPUTS = ("flutter_speed", "divergence_q", "frequency:N", "tip_displacement")
FREE_METHODS = ("fd", "ift", "exact")  # free-flight dA/dp: docs/sensitivity.md "Free-flight onsets"
FREE_METHOD = "exact"  # the default: right per element (fd's one-step re-trims leave up to 3.8e-3
# of a small entry), at 0.95-1.10 x fd's cost (docs/sensitivity.md "The default method")
PATH_FORMS = (
    "beams.<b>.stiffness.<EA|GA2|GA3|GJ|EI2|EI3>[<e>|*]",
    "beams.<b>.mass_per_length[<e>|*]",
    "beams.<b>.inertia[<e>|*]",
    "beams.<b>.cg.<x|y|z>[<e>|*]",
    "beams.<b>.elastic_axis",
    "lumped_masses.<k>[,<k>..].mass",
    "lumped_masses.<k>[,<k>..].span_fraction",
    "mass_span_fraction",
)
_BEAM_PATH = re.compile(
    r"^beams(?:\.|\[)(?P<beam>[^.\]]+)\]?\."
    r"(?P<what>stiffness\.(?P<term>[A-Za-z0-9]+)|mass_per_length|inertia|cg\.(?P<axis>[xyz]))"
    r"(?:\[(?P<elem>-?\d+|\*)\])?$"
)
_EA_PATH = re.compile(r"^beams(?:\.|\[)(?P<beam>[^.\]]+)\]?\.elastic_axis$")
_LUMPED_PATH = re.compile(
    r"^lumped_masses(?:\.|\[)(?P<k>[^.\]]+)\]?\.(?P<what>mass|span_fraction)$"
)


# ---------------------------------------------------------------------------------------------
# design variables


@dataclass(frozen=True)
class DesignVariable:
    """One scalar design variable: its path, what it acts on (global elements or lumped-mass
    indices), its value at the design point and its unit."""

    path: str
    kind: str  # "stiffness", "mass_per_length", "inertia", "cg", "lumped_mass", "span_fraction",
    # "elastic_axis" (term: the first beam; beams: every beam of the variable)
    elements: tuple[int, ...] = ()
    term: int = -1  # stiffness term 0..5 (EA, GA2, GA3, GJ, EI2, EI3); cg: section axis 0..2
    masses: tuple[int, ...] = ()
    value: float = 1.0
    unit: str = "scale factor"
    beams: tuple[int, ...] = ()


def _choices(aircraft: Aircraft) -> str:
    st = aircraft.structure
    beams = ", ".join(f"{k} ({n})" for k, n in enumerate(st.beam_elements))
    forms = [f for f in PATH_FORMS if st.lumped_masses or "lumped" not in f]
    forms = [f for f in forms if st.lumped_masses or f != "mass_span_fraction"]
    return f"one of {'; '.join(forms)} (beams {beams}; {len(st.lumped_masses)} lumped masses)"


def parse_variables(aircraft: Aircraft, paths: Sequence[str]) -> list[DesignVariable]:
    """The design variables named by ``paths`` (``[*]`` expands to one per element); a path
    that names nothing of this case raises CaseError("--wrt", path, the valid forms)."""
    if not paths:
        raise CaseError("--wrt", "nothing", "at least one design variable: " + _choices(aircraft))
    out: list[DesignVariable] = []
    for path in paths:
        out.extend(_parse_one(aircraft, path.strip()))
    seen = [v.path for v in out]
    dup = sorted({p for p in seen if seen.count(p) > 1})
    if dup:
        raise CaseError("--wrt", dup[0], "each design variable once")
    return out


def _parse_one(aircraft: Aircraft, path: str) -> list[DesignVariable]:
    st = aircraft.structure
    bad = CaseError("--wrt", path, _choices(aircraft))
    if path == "mass_span_fraction" and st.lumped_masses:
        fr = [_lumped_position(aircraft, k)[3] for k in range(len(st.lumped_masses))]
        return [DesignVariable(path, "span_fraction", masses=tuple(range(len(fr))),
                               value=float(np.mean(fr)), unit="span fraction")]  # fmt: skip
    m = _LUMPED_PATH.match(path)
    if m:
        ks = _indices(m["k"], len(st.lumped_masses), bad)
        if m["what"] == "mass":
            value = sum(st.lumped_masses[k].mass for k in ks)
            if value <= 0:
                raise CaseError("--wrt", path, "lumped masses > 0 kg (the variable scales them)")
            return [DesignVariable(path, "lumped_mass", masses=ks, value=value, unit="kg")]
        value = float(np.mean([_lumped_position(aircraft, k)[3] for k in ks]))
        return [DesignVariable(path, "span_fraction", masses=ks, value=value, unit="span fraction")]
    m = _EA_PATH.match(path)
    if m:
        names = list(st.beam_elements)
        beams = _indices(m["beam"], len(names), bad, names)
        if m["beam"] == "*":  # every beam carrying a lifting surface (the SFW's two wings)
            beams = tuple(b for b in beams if axis_stations(aircraft, (b,))) or beams
        return [_axis_variable(aircraft, path, beams)]
    m = _BEAM_PATH.match(path)
    if not m:
        raise bad
    names = list(st.beam_elements)
    beams = _indices(m["beam"], len(names), bad, names)
    term = -1
    if m["what"].startswith("stiffness"):
        if m["term"] not in STIFFNESS_NAMES:
            raise bad
        term, kind = STIFFNESS_NAMES.index(m["term"]), "stiffness"
    elif m["axis"]:
        term, kind = "xyz".index(m["axis"]), "cg"
    else:
        kind = m["what"]
    local = [st.beam_elements[names[b]] for b in beams]
    n_el = min(len(x) for x in local)
    stem = path.split("[")[0] if m["elem"] is not None else path

    def var(p: str, elements: tuple[int, ...]) -> DesignVariable:
        if kind != "cg":
            return DesignVariable(p, kind, elements, term)
        xi = float(np.mean([_mass_parts(st.mass[i])[1][term] for i in elements]))
        return DesignVariable(p, kind, elements, term, value=xi, unit="m")

    if m["elem"] == "*":
        return [var(f"{stem}[{e}]", tuple(int(x[e]) for x in local)) for e in range(n_el)]
    if m["elem"] is not None:
        e = int(m["elem"])
        if not -n_el <= e < n_el:
            raise CaseError("--wrt", path, f"an element index in 0..{n_el - 1} (or *)")
        return [var(path, tuple(int(x[e]) for x in local))]
    return [var(path, tuple(int(i) for x in local for i in x))]


def _indices(text: str, n: int, bad: CaseError, names: Sequence[str] = ()) -> tuple[int, ...]:
    if text == "*" and n:
        return tuple(range(n))
    if "," in text:  # a group, e.g. lumped_masses.0,1.mass: a symmetric pair together
        ks = tuple(k for part in text.split(",") for k in _indices(part, n, bad, names))
        if len(set(ks)) < len(ks):
            raise bad
        return ks
    if text in names:
        return (list(names).index(text),)
    try:
        k = int(text)
    except ValueError:
        raise bad from None
    if not -n <= k < n:
        raise bad
    return (k % n,)


def _lumped_position(aircraft: Aircraft, k: int) -> tuple[str, NDArray, int, float]:
    """(beam name, the beam's global nodes, local node, span fraction) of lumped mass k: the
    beam on which its node is not the root (the sfw's wings share their root node)."""
    st = aircraft.structure
    node = int(st.lumped_masses[k].node)
    for name, nodes in st.beam_nodes.items():
        hit = np.nonzero(np.asarray(nodes) == node)[0]
        if hit.size and (hit[0] > 0 or len(st.beam_nodes) == 1):
            s = _arc_fractions(st.node_pos_A[nodes])
            return name, np.asarray(nodes), int(hit[0]), float(s[hit[0]])
    raise CaseError(f"lumped_masses[{k}].node", node, "a node of a beam")


def _axis_variable(aircraft: Aircraft, path: str, beams: tuple[int, ...]) -> DesignVariable:
    """The elastic-axis variable of ``beams``: its value the mean chord fraction of the moved
    stations (a station at a node shared with another beam stays, docs/sensitivity.md)."""
    st = aircraft.structure
    names = list(st.beam_elements)
    for b in beams:
        nodes = {int(n) for n in st.beam_nodes[names[b]]}
        on = {int(n) for s in aircraft.surfaces for n in np.asarray(s.nodes) if int(n) in nodes}
        if not on:
            raise CaseError("--wrt", path, f"a beam carrying a lifting surface (beam {names[b]} "
                            "has none)")  # fmt: skip
        if on != nodes:
            raise CaseError("--wrt", path, f"a beam with a lifting-surface station at every "
                            f"node (beam {names[b]})")  # fmt: skip
    stations = axis_stations(aircraft, beams)
    if not stations:
        raise CaseError("--wrt", path, f"a beam with a node of its own (beams {list(beams)}: "
                        f"every node shared, {sorted(shared_nodes(aircraft, beams))})")  # fmt: skip
    ea = np.concatenate([np.asarray(aircraft.surfaces[k].elastic_axis, float)[on]
                         for k, on in stations])  # fmt: skip
    if ea.min() < EA_STEP or ea.max() > 1.0 - EA_STEP:
        raise CaseError(path, ea.tolist(), f"chord fractions in [{EA_STEP:g}, {1 - EA_STEP:g}] "
                        "(inside the chord by the difference step)")  # fmt: skip
    node_shift_rate(aircraft, beams)  # refuses stations at a common node that would part
    elements = tuple(int(e) for b in beams for e in st.beam_elements[names[b]])
    return DesignVariable(path, "elastic_axis", elements, beams[0], value=float(ea.mean()),
                          unit="chord fraction", beams=tuple(beams))  # fmt: skip


def _moved_axis(aircraft: Aircraft, var: DesignVariable, x: float) -> Aircraft:
    """The aircraft with beam ``var.term``'s reference line at mean chord fraction x: every
    station's elastic axis and node moved by dx c along the twisted chord (the lattice fixed:
    the node moves by the change of the section's leading-edge offset), each section's centre
    of mass and each lumped mass on the beam moved back by the node's motion in the section
    plane (the physical mass fixed), the section frames turned with the line (a taper) and the
    inertia about the cg kept."""
    from flexwing.aero.lattice import section_offsets

    dx = float(x) - var.value
    st = aircraft.structure
    surfaces = list(aircraft.surfaces)
    shift = np.zeros_like(st.node_pos_A)
    for k, on in axis_stations(aircraft, var.beams):
        surf = surfaces[k]
        ea = np.array(surf.elastic_axis, dtype=float)
        ea[on] += dx
        if ea.min() < 0.0 or ea.max() > 1.0:
            raise CaseError(var.path, float(x), "a chord fraction keeping every station's "
                            "elastic axis inside the chord [0, 1]")  # fmt: skip
        new = dataclasses.replace(surf, elastic_axis=ea)
        d = section_offsets(surf, st.node_pos_A)[:, 0] - section_offsets(new, st.node_pos_A)[:, 0]
        shift[np.asarray(surf.nodes)[on]] = d[on]
        surfaces[k] = new
    pos, frames, Ms = moved_sections(aircraft, var.elements, shift)  # a taper turns the line
    lumped = tuple(
        dataclasses.replace(lm, offset_A=np.asarray(lm.offset_A, float) - shift[int(lm.node)])
        for lm in st.lumped_masses
    )
    structure = dataclasses.replace(st, node_pos_A=pos, mass=Ms, frame_B=frames,
                                    lumped_masses=lumped)  # fmt: skip
    return dataclasses.replace(aircraft, structure=structure, surfaces=tuple(surfaces))


def _arc_fractions(pos: NDArray) -> NDArray:
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pos, axis=0), axis=1))])
    return s / s[-1]


# ---------------------------------------------------------------------------------------------
# the design applied, and the derivatives of M and K


def _stiffness_scale(S: NDArray, term: int, s: float) -> NDArray:
    """D S D with D = diag(1, .., sqrt s at ``term``, .., 1)."""
    d = np.ones(6)
    d[term] = np.sqrt(s)
    return d[:, None] * S * d[None, :]


def _scaled_mass(Ms: NDArray, kind: str, s: float) -> NDArray:
    """The section mass with m (at fixed xi and J_cg) or J_cg scaled by s."""
    m, xi, J = _mass_parts(Ms)
    if m <= 0:
        return Ms.copy()
    return (
        sectional_mass(s * m, xi, J) if kind == "mass_per_length" else sectional_mass(m, xi, s * J)
    )


def _shifted_cg(Ms: NDArray, axis: int, d: float) -> NDArray:
    """The section mass with its centre of mass moved by d (m) along section ``axis``, at fixed
    m and inertia about the centre of mass (sectional_mass: quadratic in the offset)."""
    m, xi, J = _mass_parts(Ms)
    return sectional_mass(m, xi + d * np.eye(3)[axis], J) if m > 0 else Ms.copy()


def apply_design(aircraft: Aircraft, values: Mapping[str, float]) -> Aircraft:
    """The aircraft with design variables (path -> value, ``parse_variables`` paths) set: a
    fresh case for a finite-difference check or an optimiser's candidate."""
    variables = parse_variables(aircraft, list(values))
    st = aircraft.structure
    S, Ms = st.stiffness.copy(), st.mass.copy()
    masses = list(st.lumped_masses)
    moved: dict[int, float] = {}
    axes = [v for v in variables if v.kind == "elastic_axis"]
    for v in axes:  # a bad value refused before any change
        _moved_axis(aircraft, v, float(values[v.path]))
    for v in variables:
        x = float(values[v.path])
        if v.kind == "elastic_axis":
            continue
        if v.kind == "stiffness":
            for e in v.elements:
                S[e] = _stiffness_scale(S[e], v.term, x)
        elif v.kind in ("mass_per_length", "inertia"):
            for e in v.elements:
                Ms[e] = _scaled_mass(Ms[e], v.kind, x)
        elif v.kind == "cg":
            for e in v.elements:
                Ms[e] = _shifted_cg(Ms[e], v.term, x - v.value)
        elif v.kind == "lumped_mass":
            for k in v.masses:
                masses[k] = dataclasses.replace(masses[k], mass=x * masses[k].mass / v.value)
        else:
            for k in v.masses:
                moved[k] = x - v.value + _lumped_position(aircraft, k)[3]
    lumped: list[LumpedMass] = []
    for k, lm in enumerate(masses):
        lumped.extend(_lever_rule(aircraft, k, lm, moved[k]) if k in moved else [lm])
    structure = dataclasses.replace(st, stiffness=S, mass=Ms, lumped_masses=tuple(lumped))
    out = dataclasses.replace(aircraft, structure=structure)
    for v in axes:  # last: the cg offsets moved relative to the beam are the designed ones
        out = _moved_axis(out, v, float(values[v.path]))
    return out


def _lever_rule(aircraft: Aircraft, k: int, lm: LumpedMass, s: float) -> list[LumpedMass]:
    """Lumped mass k at span fraction s of its beam: (1 - xi) of it (mass and inertia) at the
    inboard node of the element holding s, xi at the outboard one."""
    _, nodes, _, _ = _lumped_position(aircraft, k)
    frac = _arc_fractions(aircraft.structure.node_pos_A[nodes])
    if not 0.0 <= s <= 1.0:
        raise CaseError(f"lumped_masses[{k}].span_fraction", s, "a span fraction in [0, 1]")
    i = min(int(np.searchsorted(frac, s, side="right")) - 1, len(frac) - 2)
    xi = (s - frac[i]) / (frac[i + 1] - frac[i])
    parts = []
    for node, w in ((nodes[i], 1.0 - xi), (nodes[i + 1], xi)):
        if w > 0:
            parts.append(dataclasses.replace(lm, node=int(node), mass=w * lm.mass,
                                             inertia_A=w * np.asarray(lm.inertia_A)))  # fmt: skip
    return parts


def _lumped_block(lm: LumpedMass, mass: float, inertia: NDArray) -> NDArray:
    """The 6x6 mass of a point mass at the reference (mass_matrix's block)."""
    return sectional_mass(mass, np.asarray(lm.offset_A, float), inertia)


def matrix_derivatives(
    aircraft: Aircraft, variable: DesignVariable
) -> tuple[sp.csr_matrix, sp.csr_matrix]:
    """(dK/dp, dM/dp) (6N, 6N) at the undeformed state, exact (linear element matrices; the
    elastic axis: complex steps of the element matrices on the moved geometry)."""
    st = aircraft.structure
    n = st.n_dof
    zero = sp.csr_matrix((n, n))
    if variable.kind == "elastic_axis":
        rate = node_shift_rate(aircraft, variable.beams)
        return axis_structure_rates(aircraft, variable.elements, rate)
    if variable.kind in ("stiffness", "mass_per_length", "inertia", "cg"):
        e = np.asarray(variable.elements)
        pos = st.node_pos_A
        n1, n2 = st.elements[e, 0], st.elements[e, 1]
        R = np.broadcast_to(np.eye(3), (len(e), 3, 3))
        L = st.element_length[e]
        if variable.kind == "stiffness":
            c = variable.term
            dS = np.zeros((len(e), 6, 6))
            dS[:, c, :] += 0.5 * st.stiffness[e, c, :]
            dS[:, :, c] += 0.5 * st.stiffness[e, :, c]
            Ke = element_tangent(pos[n1], pos[n2], R, R, st.frame_B[e], L, dS)
            return _scatter(st, e, Ke), zero
        if variable.kind == "cg":  # quadratic in the offset: the central difference is exact
            c = variable.term
            dMs = np.stack([(_shifted_cg(st.mass[i], c, 1.0) - _shifted_cg(st.mass[i], c, -1.0)) / 2
                            for i in e])  # fmt: skip
        else:
            dMs = np.stack([_mass_rate(st.mass[i], variable.kind) for i in e])
        Me = element_mass(R, R, st.frame_B[e], L, dMs)
        return zero, _scatter(st, e, Me)
    blocks: dict[int, NDArray] = {}
    for k in variable.masses:
        lm = st.lumped_masses[k]
        if variable.kind == "lumped_mass":
            total = sum(st.lumped_masses[j].mass for j in variable.masses)
            add = {int(lm.node): _lumped_block(lm, lm.mass, np.zeros((3, 3))) / total}
        else:
            add = _position_rate(aircraft, k, lm)
        for node, b in add.items():
            blocks[node] = blocks.get(node, 0.0) + b
    return zero, node_blocks(n, blocks)


def _mass_rate(Ms: NDArray, kind: str) -> NDArray:
    """d(section mass)/d(scale) at scale 1 (linear in the scale: the difference is exact)."""
    return _scaled_mass(Ms, kind, 2.0) - _scaled_mass(Ms, kind, 1.0)


def _position_rate(aircraft: Aircraft, k: int, lm: LumpedMass) -> dict:
    """dM/ds of lumped mass k by the lever rule on the outboard element (the inboard one at
    the tip); ``mass_span_fraction`` moves every mass by ds, so their rates add."""
    _, nodes, i, _ = _lumped_position(aircraft, k)
    frac = _arc_fractions(aircraft.structure.node_pos_A[nodes])
    a, b = (i, i + 1) if i + 1 < len(nodes) else (i - 1, i)
    block = _lumped_block(lm, lm.mass, np.asarray(lm.inertia_A, float)) / (frac[b] - frac[a])
    return {int(nodes[b]): block, int(nodes[a]): -block}


def _scatter(st, elements: NDArray, Ke: NDArray) -> sp.csr_matrix:
    dofs = element_dofs(st)[elements]
    rows = np.broadcast_to(dofs[:, :, None], Ke.shape).ravel()
    cols = np.broadcast_to(dofs[:, None, :], Ke.shape).ravel()
    return sp.csr_matrix((Ke.ravel(), (rows, cols)), shape=(st.n_dof, st.n_dof))


# ---------------------------------------------------------------------------------------------
# results


@dataclass
class Sensitivity:
    """The value of one output and its derivative with respect to each design variable."""

    of: str
    value: float
    unit: str
    gradient: dict[str, float]
    variables: dict[str, tuple[float, str]]  # path -> (value at the design point, unit)
    notes: list[str] = field(default_factory=list)
    extra: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {
            "of": self.of,
            "value": self.value,
            "unit": self.unit,
            "gradient": dict(self.gradient),
            "gradient_units": {p: f"{self.unit} per {u}" for p, (_, u) in self.variables.items()},
            "variables": {p: {"value": x, "unit": u} for p, (x, u) in self.variables.items()},
            "notes": list(self.notes),
            **self.extra,
        }


def _result(of, value, unit, variables, grads, notes=(), extra=None) -> Sensitivity:
    return Sensitivity(
        of, float(value), unit,
        {v.path: float(g) for v, g in zip(variables, grads, strict=True)},
        {v.path: (float(v.value), v.unit) for v in variables}, list(notes), dict(extra or {}),
    )  # fmt: skip


# ---------------------------------------------------------------------------------------------
# natural frequencies


def _elastic_modes(aircraft: Aircraft, n_modes: int):
    """(omega (rad/s), mass-normalised elastic shapes, K, M, modal result) of the lowest
    ``n_modes`` elastic modes, omega the Rayleigh quotients of the shapes on K and M."""
    st = aircraft.structure
    res = modal_analysis(st, n_modes=n_modes)
    shapes = res.shapes[:, res.n_rigid :]
    K = tangent_stiffness(st, reference_state(st))
    M = mass_matrix(st)
    # Rayleigh quotients of the shapes: the frequency to second order in the shape's error
    # (the free structure's rigid-mode penalty leaves ~1e-7 relative noise in modal_analysis)
    # and Rayleigh-Ritz on them: two close roots' shapes mix by ~round-off / gap in the solver,
    # which Eq. (F) would carry (8e-6 of d omega/dGJ at a 1.5e-3 veering of the R&D wing, 1e-8
    # after; docs/sensitivity.md "Two branches crossing")
    m_j = np.einsum("ij,ij->j", shapes, M @ shapes)
    shapes = shapes / np.sqrt(m_j)
    _, Q = scipy.linalg.eigh(shapes.T @ (K @ shapes), shapes.T @ (M @ shapes))
    shapes = shapes @ Q
    shapes = shapes / np.sqrt(np.einsum("ij,ij->j", shapes, M @ shapes))
    omega = np.sqrt(np.maximum(np.einsum("ij,ij->j", shapes, K @ shapes), 0.0))
    return omega, shapes, K, M, res


def _n_elastic(aircraft: Aircraft) -> int:
    st = aircraft.structure
    return len(free_dofs(st)) - (6 if st.is_free else 0)


def _cluster_rates(aircraft: Aircraft, variables, Phi: NDArray, w: float, pick) -> list[float]:
    """d f / dp (Hz) of the root omega = w whose M-orthonormal shapes are Phi's columns, Eq. (F):
    the eigenvalue ``pick(eigenvectors)`` of each variable's projected dK - w^2 dM (ascending;
    one shape: the plain quotient)."""
    grads = []
    for v in variables:
        dK, dM = matrix_derivatives(aircraft, v)
        D = Phi.T @ ((dK - w * w * dM) @ Phi)
        vals, vecs = np.linalg.eigh(0.5 * (D + D.T))
        grads.append(vals[pick(vecs)] / (2 * w) / (2 * np.pi))
    return grads


def frequency_sensitivity(
    aircraft: Aircraft, mode: int, variables: Sequence[DesignVariable]
) -> Sensitivity:
    """Elastic natural frequency ``mode`` (1 = lowest, Hz) and its derivatives, Eq. (F); a
    repeated root: the eigenvalues of the cluster's projected derivative, in ascending order
    (the one-sided derivatives of the sorted places for an increasing variable)."""
    if mode < 1:
        raise CaseError("--of", f"frequency:{mode}", "frequency:N with N >= 1 (elastic mode)")
    n_elastic = _n_elastic(aircraft)
    if mode > n_elastic:
        raise CaseError("--of", f"frequency:{mode}", f"N <= {n_elastic} (the mesh's modes)")
    # two modes above: a cluster's mates
    omega, shapes, _, _, res = _elastic_modes(aircraft, min(mode + 2, n_elastic))
    w = omega[mode - 1]
    cluster = np.nonzero(np.abs(omega - w) <= REPEATED_RTOL * w)[0]
    Phi = shapes[:, cluster]
    place = int(np.nonzero(cluster == mode - 1)[0][0])
    grads = _cluster_rates(aircraft, variables, Phi, w, lambda vecs: place)
    notes = []
    if len(cluster) > 1:
        notes.append(
            f"repeated root: modes {[int(c) + 1 for c in cluster]} within {REPEATED_RTOL:g}; "
            "each entry is the directional derivative of this mode's place in the cluster "
            "(not a gradient: the frequency is not differentiable there)"
        )
    extra = {"mode": mode, "description": res.descriptions[res.n_rigid + mode - 1],
             "repeated": int(len(cluster))}  # fmt: skip
    return _result(f"frequency:{mode}", w / (2 * np.pi), "Hz", variables, grads, notes, extra)


def mode_shape(aircraft: Aircraft, mode: int) -> NDArray:
    """The mass-normalised shape of elastic mode ``mode`` (1 = lowest): a branch's reference
    for ``branch_frequency_sensitivity``."""
    n_elastic = _n_elastic(aircraft)
    if not 1 <= mode <= n_elastic:
        raise CaseError("mode", str(mode), f"1 <= mode <= {n_elastic} (the mesh's modes)")
    return _elastic_modes(aircraft, mode)[1][:, mode - 1]


def _mac(shapes: NDArray, M, ref: NDArray) -> NDArray:
    """Mass-weighted modal assurance criterion of each column of ``shapes`` against ``ref``."""
    Mr = M @ ref
    num = (shapes.T @ Mr) ** 2
    return num / (np.einsum("ij,ij->j", shapes, M @ shapes) * (ref @ Mr))


def branch_frequency_sensitivity(
    aircraft: Aircraft, reference: NDArray, variables: Sequence[DesignVariable],
    n_modes: int = 12,
) -> Sensitivity:  # fmt: skip
    """The frequency (Hz) of the branch whose shape is nearest ``reference`` (mass-weighted
    MAC over the lowest ``n_modes`` elastic modes) and its derivatives, Eq. (F). Where two
    branches cross (a root repeated within REPEATED_RTOL) the branch continued through the
    crossing is, for each variable, the eigenvector of the cluster's projected
    dK - omega^2 dM nearest the reference, its eigenvalue the derivative (both sides alike)."""
    n_elastic = _n_elastic(aircraft)
    omega, shapes, _, M, res = _elastic_modes(aircraft, min(n_modes, n_elastic))
    ref = np.asarray(reference, float)
    if ref.shape != (shapes.shape[0],):
        raise CaseError("reference", f"shape {ref.shape}", f"a shape of {shapes.shape[0]} DOFs")
    norm2 = float(ref @ (M @ ref))
    if not np.isfinite(norm2) or norm2 <= 0.0:  # no MAC with any mode: never pick one silently
        raise CaseError("reference", f"mass-weighted norm^2 {norm2:g}", "a non-zero, finite shape")
    mac = _mac(shapes, M, ref)
    j = int(np.argmax(mac))
    w = omega[j]
    cluster = np.nonzero(np.abs(omega - w) <= REPEATED_RTOL * w)[0]
    Phi = shapes[:, cluster]
    c = Phi.T @ (M @ ref)  # the reference's coordinates in the cluster's (M-orthonormal) basis
    grads = _cluster_rates(aircraft, variables, Phi, w,
                           lambda vecs: int(np.argmax(np.abs(vecs.T @ c))))  # fmt: skip
    notes = []
    if len(cluster) > 1:
        notes.append(
            f"crossing: modes {[int(k) + 1 for k in cluster]} within {REPEATED_RTOL:g}; each "
            "entry is the branch continued through it along that variable (per variable)"
        )
    extra = {"mode": j + 1, "mac": float(mac[j]), "repeated": int(len(cluster)),
             "description": res.descriptions[res.n_rigid + j]}  # fmt: skip
    return _result("branch frequency", w / (2 * np.pi), "Hz", variables, grads, notes, extra)


# ---------------------------------------------------------------------------------------------
# clamped flutter onset


@dataclass
class Onset:
    """A root of the clamped tracker's problem at Re lambda = 0: speed, root, left vector and
    d lambda / dV there."""

    speed_ms: float
    point: BranchPoint
    left: NDArray
    dlam_dV: complex
    dT_dlam_v: NDArray
    iterations: int


def _dT_dlam(model: CoupledModel, lam: complex, V: float, rho: float) -> NDArray:
    """dT/dlambda at fixed V: central differences of the analytic T (as the tracker)."""
    h = 1e-6 * max(abs(lam), 1.0)
    dt = model.dt(V)
    Tp, Tm = model.dynamic_matrices(np.exp(np.array([lam + h, lam - h]) * dt), V, rho)
    return (Tp - Tm) / (2 * h)


def _dT_dV(model: CoupledModel, lam: complex, V: float, rho: float, rel: float = 1e-6) -> NDArray:
    """dT/dV at fixed lambda (z = exp(lambda ds / V) moves with V): central differences (step
    ``rel`` V)."""
    h = rel * V
    return (_T(model, lam, V + h, rho) - _T(model, lam, V - h, rho)) / (2 * h)


def _T(model: CoupledModel, lam: complex, V: float, rho: float) -> NDArray:
    return model.dynamic_matrices(np.array([np.exp(lam * model.dt(V))]), V, rho)[0]


def _left_vector(model: CoupledModel, lam: complex, V: float, rho: float) -> NDArray:
    """w with w^H T(lambda) = 0: the left singular vector of T's smallest singular value."""
    return np.linalg.svd(_T(model, lam, V, rho))[0][:, -1]


def _right_vector(model: CoupledModel, lam: complex, V: float, rho: float) -> NDArray:
    """v with T(lambda) v = 0 (a Newton start): the right singular vector of the smallest."""
    return np.linalg.svd(_T(model, lam, V, rho))[2][-1].conj()


def solve_onset(
    model: CoupledModel,
    rho: float,
    V0: float,
    lam0: complex,
    v0: NDArray | None = None,
    tol: float = 1e-12,
    max_iter: int = 30,
) -> Onset:
    """Newton on Re lambda(V) = 0 along the branch through (V0, lam0): each step the root by
    the tracker's Newton (stability.solve_root) and d lambda / dV from Eq. (O), steps capped at
    0.2 V. It converges to the crossing nearest the start (the caller starts at the tracker's
    bisected onset); it stops at |dV| <= tol V or where |dV| stops falling below 1e-9 V (the
    round-off floor of the root, ~1e-12 |lambda|)."""
    V, lam = float(V0), complex(lam0)
    v = _right_vector(model, lam, V, rho) if v0 is None else v0
    last = np.inf
    for it in range(1, max_iter + 1):
        p = solve_root(model, V, rho, lam, v, tol=1e-12)
        if not p.converged:
            raise ConvergenceError(f"flutter onset: the root at {V:.6g} m/s did not converge")
        w = _left_vector(model, p.lam, V, rho)
        Tl_v = _dT_dlam(model, p.lam, V, rho) @ p.v
        dlam_dV = -np.vdot(w, _dT_dV(model, p.lam, V, rho) @ p.v) / np.vdot(w, Tl_v)
        dV = float(np.clip(-p.lam.real / dlam_dV.real, -0.2 * V, 0.2 * V))
        floor = abs(dV) <= 1e-9 * V and abs(dV) >= 0.5 * last
        if abs(dV) <= tol * V or floor:
            return Onset(V, p, w, complex(dlam_dV), Tl_v, it)
        last = abs(dV)
        V, lam, v = V + dV, p.lam + dlam_dV * dV, p.v
    raise ConvergenceError(f"flutter onset: Newton on the speed stalls at {V:.6g} m/s")


def _dT_dp(model: CoupledModel, lam: complex, V: float, dK, dM) -> NDArray:
    """dT/dp = Phi^T (dM r^2 / s(z) + dK) Phi at the root (C = 0 about the undeformed wing)."""
    z = np.exp(lam * model.dt(V))
    _, s = newmark_pz(z, model.alpha)
    r = V / model.ds
    Phi = model.beam.Phi
    return Phi.T @ (dK @ Phi) + (r * r / s) * (Phi.T @ (dM @ Phi))


@dataclass
class RetainedModes:
    """The modal model's basis on the free DOFs ``dofs``: Phi (nf, n), K and M there, and each
    mode's bordered matrix [[K - omega_j^2 M, M Phi], [Phi^T M, 0]] factorised (Eq. N)."""

    dofs: NDArray
    Phi: NDArray
    K: NDArray
    M: NDArray
    lus: list


def retained_modes(aircraft: Aircraft, Phi: NDArray) -> RetainedModes:
    """The bordered systems of the modal model's shapes ``Phi`` (6N, n) about the undeformed
    structure, omega_j^2 the shapes' Rayleigh quotients."""
    st = aircraft.structure
    d = free_dofs(st)
    K = tangent_stiffness(st, reference_state(st))[d][:, d].toarray()
    M = mass_matrix(st)[d][:, d].toarray()
    P = Phi[d]
    MP = M @ P
    lam = np.einsum("ij,ij->j", P, K @ P) / np.einsum("ij,ij->j", P, MP)
    n = P.shape[1]
    if n < len(d):  # the span of the lowest n is differentiable only if root n+1 is apart
        next_lam = scipy.linalg.eigh(K, M, eigvals_only=True, subset_by_index=[n, n])[0]
        if next_lam - lam.max() <= 2 * REPEATED_RTOL * next_lam:
            raise CaseError("--n-modes", n, f"a count that does not split a repeated root (modes "
                            f"{n} and {n + 1} within {REPEATED_RTOL:g}: the retained span is "
                            "not differentiable there; --modes frozen, another count or full "
                            "order)")  # fmt: skip
    lus = [scipy.linalg.lu_factor(np.block([[K - lj * M, MP], [MP.T, np.zeros((n, n))]]))
           for lj in lam]  # fmt: skip
    return RetainedModes(d, P, K, M, lus)


def basis_rate_outside(rm: RetainedModes, dK, dM) -> NDArray:
    """The part of dPhi/dp M-orthogonal to span(Phi) (nf, n), Nelson's method bordered by the
    retained modes: [[K - lam_j M, M Phi], [Phi^T M, 0]] [x_j; mu] = [-(dK - lam_j dM) phi_j; 0].
    (K - lam_j M) dphi_j = -(dK - lam_j dM) phi_j + dlam_j M phi_j and the part of dphi_j in
    span(Phi) (its normalisation, sign and the mixing of repeated retained roots) maps into
    range(M Phi): a change of basis within the span, T_r -> C^T T_r + T_r C, which moves no
    root (w^H T_r = 0, T_r v = 0), so only x_j enters; the system is regular while no
    truncated root equals a retained one."""
    d = rm.dofs
    dKf, dMf = dK[np.ix_(d, d)], dM[np.ix_(d, d)]
    n = rm.Phi.shape[1]
    out = np.zeros_like(rm.Phi)
    for j, lu in enumerate(rm.lus):
        x = rm.Phi[:, j]
        lj = x @ (rm.K @ x) / (x @ (rm.M @ x))
        rhs = np.concatenate([-(dKf @ x - lj * (dMf @ x)), np.zeros(n)])
        out[:, j] = scipy.linalg.lu_solve(lu, rhs)[: len(d)]
    return out


@dataclass
class ModeChange:
    """The modes' change in Eq. (O) on a modal model: the retained modes' bordered systems and
    the full-order T_f at the onset, T_r = Phi^T T_f Phi (every generalised piece of
    coupled_model is linear in Phi on each side), with T_f (Phi v) and T_f^T (Phi w-bar)."""

    modes: RetainedModes
    Tv: NDArray
    Tw: NDArray  # T_f^H (Phi w), so that (Phi w)^H T_f y = Tw^H y


def mode_change(
    model: CoupledModel, aircraft: Aircraft, onset: Onset, rho: float, wake_chords: float,
    alpha: float, alpha_deg: float = 0.0, rm: RetainedModes | None = None,
) -> ModeChange:  # fmt: skip
    """The full-order T_f at the onset and the retained modes' bordered systems (Eq. N)."""
    rm = retained_modes(aircraft, model.beam.Phi) if rm is None else rm
    full = flutter_model(aircraft, None, wake_chords, alpha, alpha_deg)
    Tf = _T(full, onset.point.lam, onset.speed_ms, rho)
    # the full model's coordinates are the free DOFs in free_dofs' order (linear_beam)
    return ModeChange(rm, Tf @ (rm.Phi @ onset.point.v), Tf.conj().T @ (rm.Phi @ onset.left))


def onset_gradient(
    model: CoupledModel, aircraft: Aircraft, onset: Onset, variables: Sequence[DesignVariable],
    rho: float = 1.0, wake_chords: float = 10.0, modes: ModeChange | None = None,
) -> list[float]:  # fmt: skip
    """dV_F/dp for every variable, Eq. (O); the elastic axis moves the load transfer too: dT/dp
    gains -rho V^2 dH/dx (sensitivity_geometry, exact; ``wake_chords`` as ``model``'s).
    ``modes`` (a modal model): dT_r/dp gains dPhi^T T_f Phi + Phi^T T_f dPhi, dPhi by Eq. (N);
    None: the modes frozen (exact on the full-order model)."""
    p, w = onset.point, onset.left
    den = np.vdot(w, onset.dT_dlam_v)
    out = []
    for v in variables:
        dK, dM = matrix_derivatives(aircraft, v)
        dT = _dT_dp(model, p.lam, onset.speed_ms, dK, dM)
        if v.kind == "elastic_axis":
            V, z = onset.speed_ms, np.exp(p.lam * model.dt(onset.speed_ms))
            rate = node_shift_rate(aircraft, v.beams)
            dT = dT - rho * V * V * generalised_transfer_rate(model, aircraft, rate, z, wake_chords)
        num = np.vdot(w, dT @ p.v)
        if modes is not None:
            dPhi = basis_rate_outside(modes.modes, dK, dM)
            num += np.vdot(dPhi @ w, modes.Tv) + np.vdot(modes.Tw, dPhi @ p.v)
        dlam = -num / den
        out.append(-dlam.real / onset.dlam_dV.real)
    return out


def polished_modes(aircraft: Aircraft, Phi: NDArray, steps: int = 2) -> NDArray:
    """``Phi`` (6N, n) of the undeformed clamped structure with each mode refined by Newton on
    (K - lam M) x = 0, x^T M x = 1 (Jacobian [[K - lam M, -M x], [-x^T M, 0]], quadratic): the
    eigensolver's shapes carry round-off that a difference over p +- h divides by h."""
    rm = retained_modes(aircraft, Phi)
    K, M, P = rm.K, rm.M, rm.Phi.copy()
    for _ in range(steps):
        for j in range(P.shape[1]):
            x = P[:, j]
            Mx = M @ x
            lam = x @ (K @ x) / (x @ Mx)
            J = np.block([[K - lam * M, -Mx[:, None]], [-Mx[None, :], np.zeros((1, 1))]])
            F = np.concatenate([K @ x - lam * Mx, [-0.5 * (x @ Mx - 1.0)]])
            P[:, j] = x - np.linalg.solve(J, F)[:-1]
    out = np.zeros_like(Phi)
    out[rm.dofs] = P
    return out


def polished_modal_model(aircraft: Aircraft, n_modes: int, wake_chords: float = 10.0,
                         alpha: float = 0.01) -> CoupledModel:  # fmt: skip
    """The clamped modal model on its ``polished_modes`` (M = Phi^T M Phi, K = Phi^T K Phi):
    the rebuilt modal model of a finite-difference check, without the eigensolver's noise."""
    beam = linear_beam(aircraft.structure, None, n_modes)
    beam = dataclasses.replace(beam, Phi=polished_modes(aircraft, beam.Phi))
    return coupled_model(aircraft, None, wake_chords, alpha, basis=beam)


MODE_CHOICES = ("exact", "frozen")  # a modal model's onset: the modes' change, or held


def flutter_model(aircraft: Aircraft, n_modes: int | None = None, wake_chords: float = 10.0,
                  alpha: float = 0.01, alpha_deg: float = 0.0) -> CoupledModel:  # fmt: skip
    """The clamped coupled model of the sensitivity (full order unless ``n_modes``), about the
    undeformed lattice at incidence ``alpha_deg`` (a lifting one where it is not 0)."""
    if aircraft.structure.is_free:
        raise CaseError("CASE", aircraft.name, "a clamped case for flutter_speed (free flight: "
                        "not differentiated yet, docs/sensitivity.md)")  # fmt: skip
    a = np.radians(alpha_deg)
    return coupled_model(aircraft, n_modes, wake_chords, alpha, V_dir_A=(np.cos(a), 0.0, np.sin(a)))


def flutter_sensitivity(
    aircraft: Aircraft,
    variables: Sequence[DesignVariable],
    speeds_ms: Sequence[float],
    rho: float = 1.0,
    n_modes: int | None = None,
    wake_chords: float = 10.0,
    alpha: float = 0.01,
    alpha_deg: float = 0.0,
    deformed: bool = False,
    modes: str = "exact",
) -> Sensitivity:
    """The clamped flutter onset (first oscillatory crossing over ``speeds_ms``, refined to
    Re lambda = 0 by Newton) and dV_F/dp, Eq. (O), about the undeformed lattice at ``alpha_deg``
    (lifting where not 0: its reference-loading terms depend on the lattice only, so dT/dp keeps
    Eq. (O)'s form; the elastic axis refused there); ``deformed``: about the static aeroelastic
    equilibrium at ``alpha_deg`` (``lifting_flutter_sensitivity``, full order only). ``modes``
    (a modal model, ``n_modes``): "exact" the modes' change included (Eq. N), "frozen" the
    modes held at the design point (the derivative of the projected problem)."""
    from flexwing.analysis.flutter import flutter_analysis

    if modes not in MODE_CHOICES:
        raise CaseError("--modes", modes, f"one of {', '.join(MODE_CHOICES)}")

    if deformed:
        if n_modes is not None:
            raise CaseError("--n-modes", n_modes, "the full-order model (no --n-modes) about "
                            "the static equilibrium (--deformed)")  # fmt: skip
        return lifting_flutter_sensitivity(aircraft, variables, speeds_ms, alpha_deg, rho,
                                           wake_chords, alpha)  # fmt: skip
    if alpha_deg != 0.0:  # the lifting undeformed lattice: its loading terms do not depend on p
        check_lifting_variables(variables)
    model = flutter_model(aircraft, n_modes, wake_chords, alpha, alpha_deg)
    exact = n_modes is not None and modes == "exact"
    rm = retained_modes(aircraft, model.beam.Phi) if exact else None  # a split root refused
    res = flutter_analysis(aircraft, speeds_ms, rho, n_modes, wake_chords, alpha, model=model,
                           alpha_deg=alpha_deg)  # fmt: skip
    first = first_flutter(res.instabilities)
    if first is None or first.speed_ms is None:
        raise CaseError("--speeds", f"{speeds_ms[0]:g}..{speeds_ms[-1]:g} m/s",
                        "a range bracketing a flutter onset (none found)")  # fmt: skip
    onset = solve_onset(model, rho, first.speed_ms, 2j * np.pi * first.frequency_hz)
    change = (mode_change(model, aircraft, onset, rho, wake_chords, alpha, alpha_deg, rm)
              if exact else None)  # fmt: skip
    grads = onset_gradient(model, aircraft, onset, variables, rho, wake_chords, change)
    notes = (
        []
        if n_modes is None
        else [f"modal model ({model.n} modes): the modes are frozen at the design point"]
        if change is None
        else [f"modal model ({model.n} modes): the modes' change included (Nelson's method "
              "bordered by the retained modes; the derivative of the rebuilt modal model)"]
    )  # fmt: skip
    extra = {"frequency_hz": onset.point.lam.imag / (2 * np.pi), "branch": first.branch,
             "mechanism": first.mechanism, "rho": rho, "n_dof": model.n,
             "bisected_speed_ms": first.speed_ms, "alpha_deg": alpha_deg,
             "linearised_about": "undeformed wing",
             "dlambda_dV": [onset.dlam_dV.real, onset.dlam_dV.imag]}  # fmt: skip
    return _result("flutter_speed", onset.speed_ms, "m/s", variables, grads, notes, extra)


# ---------------------------------------------------------------------------------------------
# the clamped onset about a lifting reference: the static aeroelastic equilibrium at alpha

EQUILIBRIUM_TOL = 1e-11  # the reference's load and residual tolerance: flutter --deformed's
# 1e-8 moves Re lambda by ~1e-8 of the root, which a difference over h = 1e-4 reads as 1e-4
REFERENCE_STEP = 1e-5  # m or rad: the largest nodal move of the reference's directional
# differences (truncation ~(1e-5)^2 of the lattice's curvature, round-off ~1e-16 / 1e-5)
SPEED_STEP = 1e-4  # relative step of dT/dV|q*: at 1e-6 its round-off moves Re d lambda / dV by
# 4e-6 between two onsets 2e-11 apart (R&D, 3 deg), at 1e-4 by 3e-7; truncation (1e-4)^2
AERO_STEP = 1e-6  # m or rad: central differences of the steady loads (the aeroelastic tangent)
LIFTING_STEP = 1e-3  # relative step of p +- h in the fixed-reference rates (linear in p: any step)
LIFTING_KINDS = ("stiffness", "mass_per_length", "inertia", "cg", "lumped_mass", "span_fraction")


@dataclass
class LiftingReference:
    """The static aeroelastic equilibrium ``state`` of a clamped wing at ``speed_ms``, the coupled
    model about it (full order), its steady loads ``f_aero`` (6N,) and the factorised coupled
    tangent J = K_T - dF_a/dq on the free DOFs ``free`` (the static residual's Jacobian)."""

    aircraft: Aircraft
    speed_ms: float
    alpha_deg: float
    rho: float
    wake_chords: float
    alpha: float
    state: object
    model: CoupledModel
    f_aero: NDArray
    free: NDArray
    tangent: tuple | None = None

    def model_about(self, state) -> CoupledModel:
        """The full-order coupled model of the design point about another reference ``state``."""
        a = np.radians(self.alpha_deg)
        return coupled_model(self.aircraft, None, self.wake_chords, self.alpha, state=state,
                             V_dir_A=(np.cos(a), 0.0, np.sin(a)))  # fmt: skip

    def solve(self, rhs: NDArray) -> NDArray:
        """dq (6N,) with J dq = rhs on the free DOFs (the clamped ones 0)."""
        if self.tangent is None:
            self.tangent = scipy.linalg.lu_factor(coupled_tangent(self))
        dq = np.zeros(self.aircraft.structure.n_dof)
        dq[self.free] = scipy.linalg.lu_solve(self.tangent, rhs[self.free])
        return dq

    def speed_rate(self) -> NDArray:
        """dq*/dV: the steady loads at a fixed shape scale with V^2, so dR/dV = -2 F_a / V."""
        return self.solve(2.0 * self.f_aero / self.speed_ms)

    def design_rate(self, plus: Aircraft, minus: Aircraft, h: float) -> NDArray:
        """dq*/dp = -J^-1 dR/dp, dR/dp = (Q_stif(p+) - Q_stif(p-)) / 2h at the fixed state (linear
        in the section stiffness: exact; the loads do not depend on the structural variables)."""
        dF = internal_forces(plus.structure, self.state)
        return self.solve((internal_forces(minus.structure, self.state) - dF) / (2 * h))


def lifting_reference(
    aircraft: Aircraft, speed_ms: float, alpha_deg: float, rho: float, wake_chords: float = 10.0,
    alpha: float = 0.01,
) -> LiftingReference:  # fmt: skip
    """The static aeroelastic equilibrium at ``speed_ms`` (coupling/static.py, to
    ``EQUILIBRIUM_TOL``) and the full-order model about it (analysis/flutter.py's --deformed)."""
    from flexwing.aero.mapping import aircraft_maps
    from flexwing.coupling.static import Flow, aero_loads, static_aeroelastic

    res = static_aeroelastic(aircraft, speed_ms, alpha_deg, rho, tol_load=EQUILIBRIUM_TOL,
                             tol_residual=EQUILIBRIUM_TOL, max_iterations=1000)  # fmt: skip
    if not getattr(res, "converged", True):
        raise ConvergenceError(f"static aeroelastic equilibrium at {speed_ms:g} m/s: {res.message}")
    flow = Flow(float(speed_ms), float(np.radians(alpha_deg)), float(rho))
    f, _ = aero_loads(aircraft, aircraft_maps(aircraft), res.state, flow)
    ref = LiftingReference(aircraft, float(speed_ms), float(alpha_deg), float(rho), wake_chords,
                           alpha, res.state, None, f, free_dofs(aircraft.structure))  # fmt: skip
    ref.model = ref.model_about(res.state)
    return ref


def coupled_tangent(ref: LiftingReference) -> NDArray:
    """J = K_T - dF_a/dq (n_free, n_free) at the equilibrium: the static residual's tangent,
    its aerodynamic part by central differences of the steady loads (step ``AERO_STEP``)."""
    from flexwing.coupling.static import Flow, aero_tangent

    st = ref.aircraft.structure
    flow = Flow(ref.speed_ms, float(np.radians(ref.alpha_deg)), ref.rho)
    dFa = aero_tangent(ref.aircraft, ref.state, flow, AERO_STEP, central=True)[ref.free]
    KT = tangent_stiffness(st, ref.state)[ref.free][:, ref.free].toarray()
    return KT - dFa


def reference_rate(ref: LiftingReference, dq: NDArray, lam: complex, V: float) -> NDArray:
    """dT/dq* . dq at (lambda, V): a central difference of the model about the reference moved
    along dq (geometric stiffness, reference loading, lattice; 2 model builds, no equilibrium)."""
    peak = float(np.abs(dq).max())
    if peak == 0.0:
        return np.zeros((ref.model.n, ref.model.n), complex)
    e = REFERENCE_STEP / peak
    Tp = _T(ref.model_about(ref.state.updated(e * dq)), lam, V, ref.rho)
    Tm = _T(ref.model_about(ref.state.updated(-e * dq)), lam, V, ref.rho)
    return (Tp - Tm) / (2 * e)


def check_lifting_variables(variables: Sequence[DesignVariable]) -> None:
    """The structural variables only (the elastic axis moves the lattice about the reference)."""
    for var in variables:
        if var.kind not in LIFTING_KINDS:
            raise CaseError("--wrt", var.path, "a structural variable about a lifting "
                            "reference (--deformed; the elastic axis: not differentiated "
                            "there yet)")  # fmt: skip


@dataclass
class LiftingOnset:
    """The onset about the equilibrium: its reference, root, left vector, w^H dT/dlambda v and
    d lambda / dV along the equilibrium (the reference's own rate dq*/dV included)."""

    reference: LiftingReference
    point: BranchPoint
    left: NDArray
    den: complex
    dlam_dV: complex
    iterations: int

    @property
    def speed_ms(self) -> float:
        return self.reference.speed_ms


def lifting_onset(
    aircraft: Aircraft, rho: float, V0: float, lam0: complex, alpha_deg: float,
    wake_chords: float = 10.0, alpha: float = 0.01, tol: float = 1e-11, max_iter: int = 30,
) -> LiftingOnset:  # fmt: skip
    """Re lambda(V) = 0 with the model about the equilibrium at V: secant steps on the speed
    (one equilibrium and model each) from (V0, lam0), then d lambda / dV there, Eq. (O) with
    dT/dV = dT/dV|q* + dT/dq* dq*/dV."""
    V, lam, v, prev, iterations = float(V0), complex(lam0), None, None, 0
    for _ in range(max_iter):
        iterations += 1
        ref = lifting_reference(aircraft, V, alpha_deg, rho, wake_chords, alpha)
        v = _right_vector(ref.model, lam, V, rho) if v is None else v
        p = solve_root(ref.model, V, rho, lam, v, tol=1e-12)
        if not p.converged:
            raise ConvergenceError(f"flutter onset: the root at {V:.6g} m/s did not converge")
        if prev is None:  # the first step: d lambda / dV about the fixed reference
            w = _left_vector(ref.model, p.lam, V, rho)
            Tl_v = _dT_dlam(ref.model, p.lam, V, rho) @ p.v
            slope = (-np.vdot(w, _dT_dV(ref.model, p.lam, V, rho) @ p.v) / np.vdot(w, Tl_v)).real
        else:
            slope = (p.lam.real - prev[1]) / (V - prev[0])
        dV = float(np.clip(-p.lam.real / slope, -0.2 * V, 0.2 * V))
        if abs(dV) <= tol * V or abs(p.lam.real) <= 1e-13 * abs(p.lam):
            break
        prev, V, lam, v = (V, p.lam.real), V + dV, p.lam, p.v
    else:
        raise ConvergenceError(f"flutter onset: the secant on the speed stalls at {V:.6g} m/s")
    w = _left_vector(ref.model, p.lam, V, rho)
    den = np.vdot(w, _dT_dlam(ref.model, p.lam, V, rho) @ p.v)
    dTV = _dT_dV(ref.model, p.lam, V, rho, SPEED_STEP)
    dTV = dTV + reference_rate(ref, ref.speed_rate(), p.lam, V)
    return LiftingOnset(ref, p, w, den, complex(-np.vdot(w, dTV @ p.v) / den), iterations)


def lifting_onset_gradient(
    onset: LiftingOnset, variables: Sequence[DesignVariable], step: float = LIFTING_STEP,
) -> tuple[list[float], list[complex]]:  # fmt: skip
    """(dV_F/dp, d lambda/dp at fixed V) for every variable: dT/dp = the fixed-reference part
    Phi^T (dK + r^2/s dM) Phi at the equilibrium (exact, linear in the section; ``physical_rates``
    with p +- ``step``) + dT/dq* dq*/dp (``design_rate``: the implicit function theorem on the
    static residual; ``reference_rate``: one directional difference), Eq. (O)."""
    ref, p, w = onset.reference, onset.point, onset.left
    ac, V = ref.aircraft, onset.speed_ms
    point = {v.path: v.value for v in variables}
    grads, dlams = [], []
    check_lifting_variables(variables)
    for var in variables:
        h = step * max(abs(var.value), 1.0) if var.unit != "span fraction" else step
        one_sided = var.kind == "span_fraction"  # piecewise linear: the outboard rate
        plus = apply_design(ac, {**point, var.path: var.value + h})
        minus = ac if one_sided else apply_design(ac, {**point, var.path: var.value - h})
        hh = h / 2 if one_sided else h
        dM, dK = physical_rates(ref.model, plus, minus, hh)
        dT = _dT_dp(ref.model, p.lam, V, sp.csr_matrix(dK), sp.csr_matrix(dM))
        dq = ref.design_rate(plus, minus, hh)
        dT = dT + reference_rate(ref, dq, p.lam, V)
        dlam = complex(-np.vdot(w, dT @ p.v) / onset.den)
        dlams.append(dlam)
        grads.append(-dlam.real / onset.dlam_dV.real)
    return grads, dlams


def lifting_flutter_sensitivity(
    aircraft: Aircraft, variables: Sequence[DesignVariable], speeds_ms: Sequence[float],
    alpha_deg: float, rho: float = 1.0, wake_chords: float = 10.0, alpha: float = 0.01,
) -> Sensitivity:  # fmt: skip
    """The clamped flutter onset about the static aeroelastic equilibrium at ``alpha_deg``
    (``flexwing flutter --deformed --alpha``, full order) and dV_F/dp, the equilibrium's own
    sensitivity included (``lifting_onset_gradient``); also d(frequency)/dp along the onset."""
    from flexwing.analysis.flutter import flutter_analysis

    check_lifting_variables(variables)
    flutter_model(aircraft)  # a clamped case
    res = flutter_analysis(aircraft, speeds_ms, rho, None, wake_chords, alpha,
                           alpha_deg=alpha_deg, deformed=True)  # fmt: skip
    first = first_flutter(res.instabilities)
    if first is None or first.speed_ms is None:
        raise CaseError("--speeds", f"{speeds_ms[0]:g}..{speeds_ms[-1]:g} m/s",
                        "a range bracketing a flutter onset (none found)")  # fmt: skip
    onset = lifting_onset(aircraft, rho, first.speed_ms, 2j * np.pi * first.frequency_hz,
                          alpha_deg, wake_chords, alpha)  # fmt: skip
    grads, dlams = lifting_onset_gradient(onset, variables)
    f_rates = [(dl + onset.dlam_dV * g).imag / (2 * np.pi)
               for dl, g in zip(dlams, grads, strict=True)]  # fmt: skip
    extra = {"frequency_hz": onset.point.lam.imag / (2 * np.pi), "branch": first.branch,
             "mechanism": first.mechanism, "rho": rho, "n_dof": onset.reference.model.n,
             "bisected_speed_ms": first.speed_ms, "alpha_deg": alpha_deg,
             "linearised_about": "static equilibrium",
             "dlambda_dV": [onset.dlam_dV.real, onset.dlam_dV.imag],
             "frequency_gradient_hz": dict(zip([v.path for v in variables], f_rates,
                                               strict=True))}  # fmt: skip
    notes = ["about the static aeroelastic equilibrium at every speed; its sensitivity "
             "dq*/dp (implicit function theorem) included"]  # fmt: skip
    return _result("flutter_speed", onset.speed_ms, "m/s", variables, grads, notes, extra)


# ---------------------------------------------------------------------------------------------
# divergence and static tip displacement (clamped, linear about the undeformed wing)


def _clamped_static(aircraft: Aircraft, of: str) -> tuple[NDArray, NDArray]:
    st = aircraft.structure
    if st.is_free:
        raise CaseError("CASE", aircraft.name, f"a clamped case for {of}")
    free = free_dofs(st)
    Ks = tangent_stiffness(st, reference_state(st))[free][:, free].toarray()
    return free, Ks


def divergence_q(aircraft: Aircraft, K_a: NDArray | None = None) -> tuple[float, NDArray, NDArray]:
    """(q_D, left l, right r) of K_a r = mu K_s r (analysis/divergence.py Eq. 1), q_D = 1/mu."""
    free, Ks = _clamped_static(aircraft, "divergence_q")
    Ka = (aero_stiffness(aircraft) if K_a is None else np.asarray(K_a))[free]
    mu, left, right = scipy.linalg.eig(Ka, Ks, left=True, right=True)
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(mu) & (np.abs(mu.imag) <= 1e-8 * np.abs(mu)) & (mu.real > 0)
    if not ok.any():
        raise CaseError("--of", "divergence_q", "a case that diverges (no real q_D > 0)")
    j = np.nonzero(ok)[0][np.argmax(mu.real[ok])]
    return 1.0 / float(mu.real[j]), left[:, j], right[:, j]


def divergence_sensitivity(
    aircraft: Aircraft, variables: Sequence[DesignVariable], K_a: NDArray | None = None
) -> Sensitivity:
    """q_D (Pa) and dq_D/dp = q_D (l^H (dK_s - q_D dK_a) r) / (l^H K_s r) (dK_a: the elastic
    axis only, ``_aero_stiffness_rate``)."""
    _check_uncambered(aircraft, variables, "divergence_q")
    free, Ks = _clamped_static(aircraft, "divergence_q")
    K_a = aero_stiffness(aircraft) if K_a is None else np.asarray(K_a)
    q, left, right = divergence_q(aircraft, K_a)
    den = np.vdot(left, Ks @ right)
    grads = []
    for v in variables:
        dK = matrix_derivatives(aircraft, v)[0][free][:, free]
        if v.kind == "elastic_axis":
            dK = dK.toarray() - q * _aero_stiffness_rate(aircraft, v, K_a, free)[0][free]
        grads.append((q * np.vdot(left, dK @ right) / den).real)
    return _result("divergence_q", q, "Pa", variables, grads)


def _aero_stiffness_rate(
    aircraft: Aircraft, var: DesignVariable, K_a: NDArray, free: NDArray
) -> tuple[NDArray, sp.csr_matrix]:
    """(dK_a/dx (6N, n_free), D) of aero_stiffness (q = 1 Pa, alpha 0) for the elastic axis:
    D^T K_a + K_a D (an uncambered wing, ``_check_uncambered``)."""
    D = transfer_rate(node_shift_rate(aircraft, var.beams))
    return aero_stiffness_rate(K_a, D, free), D


def _check_uncambered(aircraft: Aircraft, variables: Sequence[DesignVariable], of: str) -> None:
    """On a cambered (lifting) wing aero_stiffness's forward-difference heave columns are
    noise, which dK_a/dx = D^T K_a + K_a D inherits (7e-3 off, docs/sensitivity.md): the elastic
    axis of divergence_q and tip_displacement refused there."""
    axis = [v.path for v in variables if v.kind == "elastic_axis"]
    if axis and any(s.camber is not None for s in aircraft.surfaces):
        raise CaseError("--wrt", axis[0], f"an uncambered wing for {of} (a cambered one's "
                        "elastic-axis derivative is not verified yet)")  # fmt: skip


def tip_displacement(
    aircraft: Aircraft, speed_ms: float, alpha_deg: float, rho: float,
    K_a: NDArray | None = None,
) -> tuple[float, NDArray, NDArray, NDArray]:  # fmt: skip
    """Vertical tip displacement (m) of the linear static aeroelastic solution about the
    undeformed wing: (K_s - q K_a) u = f(alpha) (rigid-wing VLM loads at q); also u, the
    free DOFs and the aeroelastic stiffness."""
    from flexwing.aero.mapping import aircraft_maps
    from flexwing.coupling.static import Flow, aero_loads

    free, Ks = _clamped_static(aircraft, "tip_displacement")
    Ka = (aero_stiffness(aircraft) if K_a is None else np.asarray(K_a))[free]
    flow = Flow(float(speed_ms), float(np.radians(alpha_deg)), float(rho))
    f, _ = aero_loads(aircraft, aircraft_maps(aircraft), reference_state(aircraft.structure), flow)
    A = Ks - flow.q * Ka
    u = np.linalg.solve(A, f[free])
    k = int(np.nonzero(free == 6 * int(np.asarray(aircraft.surfaces[0].nodes)[-1]) + 2)[0][0])
    return float(u[k]), u, free, A


def tip_sensitivity(
    aircraft: Aircraft, variables: Sequence[DesignVariable], speed_ms: float,
    alpha_deg: float = 1.0, rho: float = 1.0, K_a: NDArray | None = None,
) -> Sensitivity:  # fmt: skip
    """u_tip and d u_tip / dp = -lam^T dK_s u, (K_s - q K_a)^T lam = e_tip (one adjoint)."""
    _check_uncambered(aircraft, variables, "tip_displacement")
    K_a = aero_stiffness(aircraft) if K_a is None else np.asarray(K_a)
    value, u, free, A = tip_displacement(aircraft, speed_ms, alpha_deg, rho, K_a)
    e = np.zeros(len(free))
    e[int(np.nonzero(free == 6 * int(np.asarray(aircraft.surfaces[0].nodes)[-1]) + 2)[0][0])] = 1
    lam = np.linalg.solve(A.T, e)
    grads = []
    for v in variables:
        if v.kind == "elastic_axis":  # the loads move too: d u_tip = lam^T (D^T f - dA u)
            dKa, D = _aero_stiffness_rate(aircraft, v, K_a, free)
            q = 0.5 * rho * speed_ms**2
            dA = matrix_derivatives(aircraft, v)[0][free][:, free].toarray() - q * dKa[free]
            f = np.zeros(aircraft.structure.n_dof)
            f[free] = A @ u  # the alpha loads on the free DOFs (the clamped rows carry none)
            grads.append(lam @ ((D.T @ f)[free] - dA @ u))
        else:
            grads.append(-lam @ (matrix_derivatives(aircraft, v)[0][free][:, free] @ u))
    extra = {"speed_ms": speed_ms, "alpha_deg": alpha_deg, "rho": rho}
    return _result("tip_displacement", value, "m", variables, grads, extra=extra)


# ---------------------------------------------------------------------------------------------
# one entry point


def sensitivity(
    aircraft: Aircraft,
    of: str,
    wrt: Sequence[str],
    speeds_ms: Sequence[float] | None = None,
    rho: float = 1.0,
    speed_ms: float | None = None,
    alpha_deg: float | None = None,
    n_modes: int | None = None,
    wake_chords: float = 10.0,
    free_method: str = FREE_METHOD,
    deformed: bool = False,
    modes: str = "exact",
) -> Sensitivity:
    """Value and gradient of ``of`` (``OUTPUTS``) with respect to the paths ``wrt``; every
    input checked before any work (``free_method``: ``free_onset_gradient``'s method;
    ``modes``: a clamped modal flutter_speed's modes, ``flutter_sensitivity``'s;
    ``alpha_deg``: the incidence of tip_displacement, default 1 deg, or of flutter_speed's
    reference, default 0 (flexwing flutter's); ``deformed``: flutter_speed about the static
    equilibrium at ``alpha_deg``)."""
    variables = parse_variables(aircraft, wrt)
    if deformed and of != "flutter_speed":
        raise CaseError("--deformed", True, "--of flutter_speed (a clamped onset about the "
                        "static aeroelastic equilibrium)")  # fmt: skip
    if of == "flutter_speed":
        if speeds_ms is None:
            raise CaseError("--speeds", None, "a speed grid for flutter_speed, e.g. 40:200:10")
        return flutter_sensitivity(aircraft, variables, speeds_ms, rho, n_modes, wake_chords,
                                   alpha_deg=alpha_deg or 0.0, deformed=deformed,
                                   modes=modes)  # fmt: skip
    if of == "divergence_q":
        return divergence_sensitivity(aircraft, variables)
    if of == "tip_displacement":
        if speed_ms is None:
            raise CaseError("--speed", None, "a speed (m/s) for tip_displacement")
        alpha_deg = 1.0 if alpha_deg is None else alpha_deg
        return tip_sensitivity(aircraft, variables, speed_ms, alpha_deg, rho)
    m = re.fullmatch(r"frequency:(\d+)", of)
    if m:
        return frequency_sensitivity(aircraft, int(m[1]), variables)
    if of == "bff_speed" or of.startswith("onset:"):
        if speeds_ms is None:
            raise CaseError("--speeds", None, f"a speed grid for {of}, e.g. 20:80:5")
        return free_onset_sensitivity(aircraft, variables, speeds_ms, of, rho, n_modes,
                                      wake_chords, method=free_method)  # fmt: skip
    raise CaseError("--of", of, f"one of {', '.join(OUTPUTS + FREE_OUTPUTS)}")


# ---------------------------------------------------------------------------------------------
# free-flight onsets about the trim (body-freedom flutter and the next oscillatory instability)

FREE_OUTPUTS = ("bff_speed", "onset:N")
FREE_STEP = 1e-3  # relative step of the model's differences (docs/sensitivity.md step study)
RETRIM_TOL = 1e-9  # the re-trims' tolerance. The trim residual's round-off floor is ~1e-10 of
# the weight (1e-11 fails on the SFW), and from the design point's trim the first Newton step
# (on the start's approximate Jacobian) already meets it: the differences' trim rate carries
# that Jacobian's error, ~1e-10 / h (2.8e-3 of d alpha / d mass_per_length[7]; docs/sensitivity.md)


@dataclass
class FreeOnset:
    """A free-flight onset about the trim at ``speed_ms``: the discrete state matrix A there,
    its critical eigenvalue z (s = log z / dt the continuous root), right and left vectors
    (A v = z v, w^H A = z w^H), the trim and the reference basis of the generalised
    coordinates (kept for the models at p +- h)."""

    speed_ms: float
    s: complex
    z: complex
    dt: float
    v: NDArray
    w: NDArray
    trim: TrimResult
    basis: LinearBeam
    instability: FreeInstability


def free_onsets(result: FreeFlightResult) -> list[FreeInstability]:
    """The oscillatory free-flight instabilities (kind 'flutter') in the order of their onsets,
    those unstable at the grid's first speed included (``speed_ms`` None): [0] the
    body-freedom flutter on the SFW, [1] the second instability."""
    return sorted(
        (i for i in result.instabilities if i.kind == "flutter"), key=lambda i: i.sort_speed
    )


def _onset_index(of: str) -> int:
    """0-based index of the free-flight onset named by ``of`` (bff_speed = onset:1)."""
    if of == "bff_speed":
        return 0
    m = re.fullmatch(r"onset:(\d+)", of)
    if not m or int(m[1]) < 1:
        raise CaseError("--of", of, "bff_speed or onset:N with N >= 1 (free-flight onsets)")
    return int(m[1]) - 1


def trimmed_state_matrix(
    aircraft: Aircraft, V: float, rho: float, basis: LinearBeam, start: TrimResult | None,
    wake_chords: float, alpha: float,
    gamma_dot_order: int = 2, polish: bool = False,
) -> tuple[NDArray, float, TrimResult]:  # fmt: skip
    """(A, dt, trim) of the discrete model about the trim of ``aircraft`` at V (re-trimmed from
    ``start`` to RETRIM_TOL), its coordinates matched to ``basis`` (analysis/trimmed.py);
    ``polish``: its elastic modes refined to round-off (sensitivity_trim.polished_model)."""
    from flexwing.analysis.trimmed import model_about_trim
    from flexwing.coupling.trim import trim_sweep

    tr = trim_sweep(aircraft, [V], rho, start=start, tol=RETRIM_TOL, tol_residual=RETRIM_TOL)[0]
    if not tr.converged:
        raise ConvergenceError(f"free-flight sensitivity: the trim at {V:.6g} m/s did not converge")
    # the roots need no control surface (as free_flight_stability's models)
    model = model_about_trim(aircraft, tr, basis, wake_chords, alpha, gamma_dot_order, controls=())
    model = polished_model(model, tr) if polish else model
    return model.state_space(V, rho).A, model.dt(V), tr


def eigenpair(A: NDArray, z0: complex) -> tuple[complex, NDArray, NDArray]:
    """(z, v, w) of the eigenvalue of A nearest z0 by inverse iteration (right and left), z the
    Rayleigh quotient w^H A v / w^H v."""
    n = len(A)
    z0 = z0 * (1 + 1e-10)  # a shift exactly at an eigenvalue leaves A - z0 I singular
    lu = scipy.linalg.lu_factor(A - z0 * np.eye(n))
    rng = np.random.default_rng(0)
    v = rng.standard_normal(n) + 0j
    w = rng.standard_normal(n) + 0j
    for _ in range(3):
        v = scipy.linalg.lu_solve(lu, v)
        v /= np.linalg.norm(v)
        w = scipy.linalg.lu_solve(lu, w, trans=2)
        w /= np.linalg.norm(w)
    z = np.vdot(w, A @ v) / np.vdot(w, v)
    return complex(z), v, w


def onset_root(
    A: NDArray, dt: float, V: float, s_guess: complex, trim: TrimResult, basis: LinearBeam,
    instability: FreeInstability | None = None,
) -> FreeOnset:  # fmt: skip
    """The root of A nearest z = exp(s_guess dt) as a FreeOnset at V: ``eigenpair`` twice, the
    second shifted at the converged root (v, w to round-off), s = log(z) / dt."""
    z, v, w = eigenpair(A, np.exp(s_guess * dt))
    z, v, w = eigenpair(A, z)
    return FreeOnset(V, complex(np.log(z) / dt), z, dt, v, w, trim, basis, instability)


def _dz(onset: FreeOnset, dA: NDArray) -> complex:
    """d z = w^H dA v / (w^H v) (simple eigenvalue)."""
    return complex(np.vdot(onset.w, dA @ onset.v) / np.vdot(onset.w, onset.v))


def _ds(onset: FreeOnset, dz: complex, d_dt: float) -> complex:
    """d s of s = log(z) / dt: dz / (z dt) - s d(dt) / dt."""
    return dz / (onset.z * onset.dt) - onset.s * d_dt / onset.dt


def free_flight_onset(
    aircraft: Aircraft, which: int, speeds_ms: Sequence[float], rho: float = 1.225,
    n_modes: int = 16, wake_chords: float = 10.0, alpha: float = 0.01, tol_ms: float = 1e-7,
) -> tuple[FreeOnset, FreeFlightResult]:  # fmt: skip
    """(FreeOnset, FreeFlightResult): the ``which``-th oscillatory onset (0: BFF) of
    free_flight_stability about the trim (bisected to ``tol_ms``), with A, z, v, w there."""
    from flexwing.analysis.free_flight import free_flight_stability

    if not aircraft.structure.is_free:
        raise CaseError("CASE", aircraft.name, "a free-flying case for bff_speed / onset:N")
    res = free_flight_stability(aircraft, speeds_ms, rho, n_modes, wake_chords, alpha,
                                tol_ms=tol_ms)  # fmt: skip
    onsets = free_onsets(res)
    if which >= len(onsets):
        raise CaseError("--speeds", f"{speeds_ms[0]:g}..{speeds_ms[-1]:g} m/s",
                        f"a range bracketing {which + 1} oscillatory onsets "
                        f"(found {len(onsets)})")  # fmt: skip
    inst = onsets[which]
    if inst.speed_ms is None:
        raise CaseError("--speeds", f"{speeds_ms[0]:g}..{speeds_ms[-1]:g} m/s",
                        f"a range bracketing the onset of instability {which + 1} "
                        f"({inst.mechanism}: {inst.onset.replace('_', ' ')})")  # fmt: skip
    V = float(inst.speed_ms)
    st = aircraft.structure
    basis = linear_beam(st, reference_state(st), n_modes)  # as trimmed_model's
    start = res.model.references.get(round(V, 9)) if res.model.references else None
    A, dt, tr = trimmed_state_matrix(aircraft, V, rho, basis, start, wake_chords, alpha)
    lam0 = complex(0.0, 2 * np.pi * inst.frequency_hz)
    return onset_root(A, dt, V, lam0, tr, basis, inst), res


def root_speed_rate(
    aircraft: Aircraft, onset: FreeOnset, rho: float, wake_chords: float, alpha: float,
    step: float = FREE_STEP, polish: bool = False,
) -> complex:  # fmt: skip
    """ds/dV of the root ``onset`` at its speed by Eq. B: d z = w^H dA v / w^H v, dA/dV a central
    difference (step ``step`` relative) of the model about a fresh trim at V +- h (``polish``:
    modes refined, trimmed_state_matrix), not a difference of two roots."""
    V, dV = onset.speed_ms, step * onset.speed_ms
    (Ap, dtp, _), (Am, dtm, _) = (
        trimmed_state_matrix(
            aircraft, u, rho, onset.basis, onset.trim, wake_chords, alpha, polish=polish
        )
        for u in (V + dV, V - dV)
    )
    return _ds(onset, _dz(onset, (Ap - Am) / (2 * dV)), (dtp - dtm) / (2 * dV))


def free_onset_gradient(
    aircraft: Aircraft, onset: FreeOnset, variables: Sequence[DesignVariable], rho: float,
    wake_chords: float = 10.0, alpha: float = 0.01, step: float = FREE_STEP,
    design: Mapping[str, float] | None = None, method: str = FREE_METHOD,
    polish: bool | None = None,
) -> tuple[list[float], complex, list[complex]]:  # fmt: skip
    """dV/dp = -Re(ds/dp) / Re(ds/dV) for every variable (implicit function theorem on
    Re s(V, p) = 0), ds from d z = w^H dA v / w^H v; dA/dV and dA/dp by differences of the
    model about a fresh trim (central, step ``step`` relative; one-sided second order for a
    lumped mass's position, whose derivative at a node is the outboard one). ``design``: the
    point (path -> value, ``apply_design`` of ``aircraft``) at which the onset was found, by
    default the case itself (an optimiser's candidate keeps ``aircraft`` as its base).
    ``method`` "exact" (the default, ``FREE_METHOD``; "fd" the differences above): the
    structural variables' dA/dp split into the exact fixed-trim part
    and the trim's own (implicit function theorem, one directional difference of the model
    about the moved trim; analysis/sensitivity_trim.py); the elastic axis keeps "fd".
    ``polish`` (default: for "exact"): every re-built model's modes refined to round-off
    (their eigensolver noise ~1e-8 is ~1e-5 of a difference at h = 1e-3). Also ds/dV and every
    ds/dp."""
    if method not in FREE_METHODS:
        raise CaseError("--method", method, " or ".join(FREE_METHODS))
    V = onset.speed_ms
    point = {v.path: v.value for v in variables} if design is None else dict(design)
    here = aircraft if design is None else apply_design(aircraft, point)

    def moved(var: DesignVariable, x: float) -> Aircraft:
        return apply_design(aircraft, {**point, var.path: x})

    polish = method == "exact" if polish is None else polish

    def at(ac: Aircraft, speed: float) -> tuple[NDArray, float]:
        A, dt, _ = trimmed_state_matrix(ac, speed, rho, onset.basis, onset.trim, wake_chords,
                                        alpha, polish=polish)  # fmt: skip
        return A, dt

    ds_dV = root_speed_rate(here, onset, rho, wake_chords, alpha, step, polish)
    grads, ds_dp, pt = [], [], None
    for var in variables:
        h = step * max(abs(var.value), 1.0) if var.unit != "span fraction" else step
        x = point.get(var.path, var.value)
        if method in ("exact", "ift") and var.kind in STRUCTURAL_KINDS:
            if pt is None:
                pt = trim_point(here, onset.trim, onset.basis, V, rho, wake_chords, alpha)
            one_sided = var.kind == "span_fraction"  # piecewise linear: the outboard rate
            plus, minus = moved(var, x + h), here if one_sided else moved(var, x - h)
            hh = h / 2 if one_sided else h
            if method == "exact":
                dz, d_dt, _ = onset_rate(pt, onset.z, onset.v, onset.w, plus, minus, hh)
            else:
                dq, dx = trim_rate(pt.jacobian, pt.trim, plus, minus, hh)
                pts = ([(here, 0.0, -1.5), (plus, h, 2.0), (moved(var, x + 2 * h), 2 * h, -0.5)]
                       if one_sided else [(plus, h, 0.5), (minus, -h, -0.5)])  # fmt: skip
                dz, d_dt = rebuilt_rate(pt, onset.z, onset.v, onset.w, pts, dq, dx, h, polish)
            ds = _ds(onset, dz, d_dt)
            ds_dp.append(ds)
            grads.append(-ds.real / ds_dV.real)
            continue
        if var.kind == "span_fraction":  # forward, second order: (-3 f0 + 4 f1 - f2) / 2h
            A0, dt0 = at(here, V)
            (A1, dt1), (A2, dt2) = (at(moved(var, x + k * h), V) for k in (1, 2))
            _same_states(var, A0, A1, A2)
            dA, d_dt = (-3 * A0 + 4 * A1 - A2) / (2 * h), (-3 * dt0 + 4 * dt1 - dt2) / (2 * h)
        else:
            (A1, dt1), (A2, dt2) = (at(moved(var, x + k * h), V) for k in (1, -1))
            _same_states(var, onset.v, A1, A2)
            dA, d_dt = (A1 - A2) / (2 * h), (dt1 - dt2) / (2 * h)
        ds = _ds(onset, _dz(onset, dA), d_dt)
        ds_dp.append(ds)
        grads.append(-ds.real / ds_dV.real)
    return grads, ds_dV, ds_dp


def _same_states(var: DesignVariable, *arrays: NDArray) -> None:
    """The re-trimmed models at p +- h have the design point's states (an asymmetric change,
    e.g. one SFW wing's elastic axis, can add wake-delay states: no difference of A then)."""
    n = {len(a) for a in arrays}
    if len(n) > 1:
        raise ConvergenceError(f"free-flight sensitivity: the re-trimmed model changes its "
                               f"number of states ({sorted(n)}) with {var.path}; a symmetric "
                               "change (e.g. beams.*.elastic_axis) keeps them")  # fmt: skip


def free_onset_sensitivity(
    aircraft: Aircraft, variables: Sequence[DesignVariable], speeds_ms: Sequence[float],
    of: str = "bff_speed", rho: float = 1.225, n_modes: int | None = None,
    wake_chords: float = 10.0, alpha: float = 0.01, step: float = FREE_STEP,
    method: str = FREE_METHOD,
) -> Sensitivity:  # fmt: skip
    """A free-flight onset about the trim (``of``: bff_speed = onset:1, onset:N the N-th
    oscillatory one) and its derivatives (``free_onset_gradient``, ``method``)."""
    if method not in FREE_METHODS:
        raise CaseError("--method", method, " or ".join(FREE_METHODS))
    which = _onset_index(of)
    n = 16 if n_modes is None else n_modes
    onset, res = free_flight_onset(aircraft, which, speeds_ms, rho, n, wake_chords, alpha)
    grads, ds_dV, ds_dp = free_onset_gradient(aircraft, onset, variables, rho, wake_chords,
                                              alpha, step, method=method)  # fmt: skip
    notes = [
        f"about the trim at every speed, {n} modes (the modes at each trim rebuilt at p +- h); "
        f"dA/dV and dA/dp by differences of the re-trimmed model, step {step:g}"
        if method == "fd" else
        f"about the trim at every speed, {n} modes; dA/dV by differences of the re-trimmed "
        f"model, step {step:g}; dA/dp of the structural variables: the trim's rate by the "
        "implicit function theorem, "
        + ("the models about the moved trim (modes rebuilt), step "
           f"{step:g}" if method == "ift" else "the fixed-trim structure and its modes' change "
           "exact (Nelson's bordered system; the model re-projected on the moved modes), the "
           f"trim's part by the model about the moved trim, step {step:g}")
        + "; the elastic axis by differences of the re-trimmed model"
    ]  # fmt: skip
    inst = onset.instability
    extra = {"frequency_hz": onset.s.imag / (2 * np.pi), "mechanism": inst.mechanism,
             "branch_name": inst.branch_name, "rho": rho, "n_modes": n,
             "n_states": int(len(onset.v)), "re_s_at_onset": onset.s.real,
             "ds_dV": [ds_dV.real, ds_dV.imag],
             "ds_dp": {v.path: [d.real, d.imag] for v, d in zip(variables, ds_dp, strict=True)},
             "trim": {"alpha_deg": onset.trim.alpha_deg, "elevon_deg": onset.trim.elevon_deg,
                      "thrust_N": onset.trim.thrust_N}}  # fmt: skip
    return _result(of, onset.speed_ms, "m/s", variables, grads, notes, extra)


# ---------------------------------------------------------------------------------------------
# the rigid-body (slow) roots of the free aircraft (analysis/free_damping.py)

REAL_ROOT_LEVEL = 1.0  # 1/s (time to double 0.69 s): the onset of a rigid root born unstable
SLOW_ROOT_HZ = 2.0  # roots below this frequency are the rigid-body (flight-dynamics) ones


def fastest_slow_root_of(A: NDArray, dt: float) -> complex:
    """The root s = log(z) / dt of A (dense) of largest Re s among the non-neutral ones below
    SLOW_ROOT_HZ: the rigid-body roots (phugoid, short period, spiral, their real splits)."""
    z = scipy.linalg.eigvals(A)
    s = np.log(z.astype(complex)) / dt
    slow = s[(np.abs(s.imag) < 2 * np.pi * SLOW_ROOT_HZ) & (np.abs(s) > 1e-3)]
    return complex(slow[np.argmax(slow.real)]) if slow.size else complex(-np.inf)
