"""The case model: beams, lumped masses, loads, boundary conditions, lifting surfaces, Aircraft.

Conventions (see docs/conventions.md):
- frame A: body-attached; x aft along the free stream at zero incidence, y starboard, z up.
- frame B: the material frame of an element; e1 along the element, e2 and e3 the section axes.
  For a wing, e2 is chordwise (in the plane of the wing) and e3 is normal to it, so kappa2 is
  flapwise bending (EI2) and kappa3 in-plane (lead-lag) bending (EI3).
- sectional stiffness S (6x6) relates (gamma1, gamma2, gamma3, kappa1, kappa2, kappa3) to
  (N1, N2, N3, M1, M2, M3), all in frame B; sectional mass (6x6) is per unit length, about the
  beam reference line, in frame B.
- nodal rotations are Cartesian rotation vectors of the rotation from the reference
  configuration, in frame A.
SI units throughout.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from flexwing.errors import CaseError

# ---------------------------------------------------------------------------------------------
# sectional properties


def sectional_stiffness(
    EA: float, GA2: float, GA3: float, GJ: float, EI2: float, EI3: float
) -> NDArray[np.float64]:
    """Diagonal 6x6 sectional stiffness diag(EA, GA2, GA3, GJ, EI2, EI3), frame B."""
    return np.diag([EA, GA2, GA3, GJ, EI2, EI3]).astype(float)


def skew(v: ArrayLike) -> NDArray:
    """Cross-product matrix: skew(a) @ b == a x b."""
    v = np.asarray(v)
    out = np.zeros(v.shape[:-1] + (3, 3), dtype=v.dtype)
    out[..., 0, 1] = -v[..., 2]
    out[..., 0, 2] = v[..., 1]
    out[..., 1, 0] = v[..., 2]
    out[..., 1, 2] = -v[..., 0]
    out[..., 2, 0] = -v[..., 1]
    out[..., 2, 1] = v[..., 0]
    return out


def sectional_mass(
    mass_per_length: float, cg_B: ArrayLike = (0.0, 0.0, 0.0), inertia_cg_B: ArrayLike | None = None
) -> NDArray[np.float64]:
    """6x6 sectional mass about the reference line: [[m I, -m xi^], [m xi^, J_cg - m xi^ xi^]].

    ``cg_B`` is the centre-of-mass offset of the section from the reference line (frame B, m);
    ``inertia_cg_B`` the 3x3 (or 3 diagonal terms) inertia per unit length about the centre of
    mass (kg m). The kinetic energy per length is 1/2 [v; w]^T M [v; w] with v, w in frame B.
    """
    m = float(mass_per_length)
    xi = np.asarray(cg_B, dtype=float)
    J = np.zeros((3, 3)) if inertia_cg_B is None else np.asarray(inertia_cg_B, dtype=float)
    if J.shape == (3,):
        J = np.diag(J)
    X = skew(xi)
    out = np.zeros((6, 6))
    out[:3, :3] = m * np.eye(3)
    out[:3, 3:] = -m * X
    out[3:, :3] = m * X
    out[3:, 3:] = J - m * X @ X
    return out


# ---------------------------------------------------------------------------------------------
# parts


@dataclass(frozen=True)
class LumpedMass:
    """A point mass attached to a node: mass (kg), offset from the node in frame A at the
    reference configuration (m, rotates with the node), inertia about its own centre of mass in
    frame A at the reference configuration (kg m2)."""

    node: int
    mass: float
    offset_A: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))
    inertia_A: NDArray[np.float64] = field(default_factory=lambda: np.zeros((3, 3)))


@dataclass(frozen=True)
class NodalLoad:
    """A force (N) and a moment (N m) at a node, in frame A at the reference configuration.

    ``follower=False``: a dead load, fixed in direction. ``follower=True``: the load rotates with
    the node (it is fixed in the node's material frame).
    """

    node: int
    force_A: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))
    moment_A: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))
    follower: bool = False


@dataclass(frozen=True)
class Beam:
    """One beam: ordered nodes root to tip and per-element sectional properties.

    ``frame_B[e]`` is the reference material triad of element e: its columns are e1 (along the
    element), e2 and e3, expressed in frame A.
    """

    name: str
    node_pos_A: NDArray[np.float64]  # (n_nodes, 3)
    stiffness: NDArray[np.float64]  # (n_elem, 6, 6)
    mass: NDArray[np.float64]  # (n_elem, 6, 6)
    frame_B: NDArray[np.float64]  # (n_elem, 3, 3)

    @property
    def n_elements(self) -> int:
        return len(self.node_pos_A) - 1


@dataclass(frozen=True)
class ControlSurface:
    """A trailing-edge flap on a lifting surface: spanwise stations [first, last] (station
    indices along the surface), hinge at ``hinge_chord`` (fraction of chord from the leading
    edge); deflection positive trailing edge down."""

    name: str
    stations: tuple[int, int]
    hinge_chord: float = 0.75


@dataclass(frozen=True)
class LiftingSurface:
    """A lifting surface attached to beam nodes, one spanwise station per node.

    ``nodes``: global structural node of each station, ordered along the span.
    ``chord`` (m) and ``elastic_axis`` (fraction of chord from the leading edge at which the
    beam node lies) per station. ``chord_dir_A``: unit vector from leading to trailing edge at
    each station in the reference configuration, frame A (default: +x, a streamwise chord);
    ``twist`` (rad) rotates it about the local beam axis, nose up positive.
    Panels: ``m_chordwise`` along the chord, one spanwise strip between consecutive stations
    times ``n_span_per_element``.
    ``mirror``: the surface has a mirror image in the plane y = 0 (wind-tunnel wall or a
    symmetric half model). ``camber``: a NACA four-digit mean line (maximum camber and its
    chordwise position, fractions of the chord, e.g. (0.02, 0.4) for a NACA 24xx); None: flat.
    """

    name: str
    nodes: NDArray[np.int64]
    chord: NDArray[np.float64]
    elastic_axis: NDArray[np.float64]
    chord_dir_A: NDArray[np.float64] | None = None
    twist: NDArray[np.float64] | None = None
    m_chordwise: int = 8
    n_span_per_element: int = 1
    chordwise_spacing: str = "uniform"
    mirror: bool = False
    control_surfaces: tuple[ControlSurface, ...] = ()
    camber: tuple[float, float] | None = None  # NACA 4-digit (max camber, its position), chords


@dataclass(frozen=True)
class Structure:
    """The assembled structure: global nodes, elements, properties, masses, BCs and loads."""

    node_pos_A: NDArray[np.float64]  # (N, 3) reference node positions
    elements: NDArray[np.int64]  # (E, 2) node pairs
    stiffness: NDArray[np.float64]  # (E, 6, 6)
    mass: NDArray[np.float64]  # (E, 6, 6)
    frame_B: NDArray[np.float64]  # (E, 3, 3)
    lumped_masses: tuple[LumpedMass, ...] = ()
    clamped_nodes: tuple[int, ...] = ()
    loads: tuple[NodalLoad, ...] = ()
    beam_elements: dict[str, NDArray[np.int64]] = field(default_factory=dict)
    beam_nodes: dict[str, NDArray[np.int64]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        validate_structure(self)

    @property
    def n_nodes(self) -> int:
        return len(self.node_pos_A)

    @property
    def n_elements(self) -> int:
        return len(self.elements)

    @property
    def n_dof(self) -> int:
        return 6 * self.n_nodes

    @property
    def element_length(self) -> NDArray[np.float64]:
        d = self.node_pos_A[self.elements[:, 1]] - self.node_pos_A[self.elements[:, 0]]
        return np.sqrt(np.einsum("ei,ei->e", d, d))

    @property
    def extent_m(self) -> float:
        """Largest extent of the reference node cloud (m), or the longest element if flat."""
        extent = float(np.ptp(self.node_pos_A, axis=0).max())
        return extent if extent > 0 else float(self.element_length.max())

    @property
    def is_free(self) -> bool:
        return len(self.clamped_nodes) == 0


@dataclass(frozen=True)
class Aircraft:
    """A case: the structure, its lifting surfaces and the parameters it was built with."""

    name: str
    structure: Structure
    surfaces: tuple[LiftingSurface, ...] = ()
    parameters: dict = field(default_factory=dict)
    description: str = ""
    monitors: dict[str, int] = field(default_factory=dict)  # output name -> node
    simulation: dict = field(default_factory=dict)  # t_end, dt, alpha, load_history
    rho: float = 1.225  # kg/m3: the case's air density, every analysis's default (sea level)

    def __post_init__(self) -> None:
        for name, node in self.monitors.items():
            check_node_id(f"monitors.{name}", node, self.structure.n_nodes)
        for k, s in enumerate(self.surfaces):
            validate_surface(s, self.structure, f"surfaces[{k}]")


# ---------------------------------------------------------------------------------------------
# builders


def element_frames(node_pos_A: NDArray, e2_hint_A: ArrayLike, twist: ArrayLike = 0.0) -> NDArray:
    """Reference triads of the elements of a polyline: e1 along each element, e2 the part of
    ``e2_hint_A`` normal to e1 rotated by ``twist`` (rad) about e1, e3 = e1 x e2."""
    pos = np.asarray(node_pos_A, dtype=float)
    d = np.diff(pos, axis=0)
    L = np.linalg.norm(d, axis=1)
    if np.any(L <= 0):
        k = int(np.argmin(L))
        raise CaseError(f"node_pos_A[{k}:{k + 2}]", pos[k : k + 2].tolist(), "distinct nodes")
    e1 = d / L[:, None]
    hint = np.broadcast_to(np.asarray(e2_hint_A, dtype=float), e1.shape)
    e2 = hint - np.einsum("ei,ei->e", hint, e1)[:, None] * e1
    n2 = np.linalg.norm(e2, axis=1)
    if np.any(n2 < 1e-9):
        raise CaseError("e2_hint_A", np.asarray(e2_hint_A).tolist(), "a vector not along the beam")
    e2 /= n2[:, None]
    e3 = np.cross(e1, e2)
    tw = np.broadcast_to(np.asarray(twist, dtype=float), L.shape)
    c, s = np.cos(tw)[:, None], np.sin(tw)[:, None]
    e2t = c * e2 + s * e3
    e3t = -s * e2 + c * e3
    return np.stack([e1, e2t, e3t], axis=2)


def _interp_table(values_root: ArrayLike, values_tip: ArrayLike, eta: NDArray) -> NDArray:
    """Root and tip values (arrays alike) linear in eta: (1 - eta) root + eta tip, per eta."""
    a = np.asarray(values_root, dtype=float)
    b = np.asarray(values_tip, dtype=float)
    w = eta.reshape((-1,) + (1,) * a.ndim)
    return a[None] * (1.0 - w) + b[None] * w


def points_along(root_A: ArrayLike, tip_A: ArrayLike, stations: ArrayLike) -> NDArray:
    """Points at ``stations`` (fractions 0 to 1) of the straight line root to tip, frame A."""
    root, tip = np.asarray(root_A, dtype=float), np.asarray(tip_A, dtype=float)
    s = np.asarray(stations, dtype=float)[:, None]
    return root[None] * (1 - s) + tip[None] * s


SPACINGS = ("uniform", "cosine", "tip", "root")


def station_fractions(n_elements: int, spacing: str = "uniform") -> NDArray:
    """Node stations along a beam, fractions of its length: uniform i/n; cosine
    (1 - cos(pi i/n))/2, clustered at both ends; tip sin(pi i/2n), clustered at the tip;
    root 1 - cos(pi i/2n), clustered at the root."""
    t = np.arange(int(n_elements) + 1) / int(n_elements)
    laws = {
        "uniform": lambda: t,
        "cosine": lambda: 0.5 * (1.0 - np.cos(np.pi * t)),
        "tip": lambda: np.sin(0.5 * np.pi * t),
        "root": lambda: 1.0 - np.cos(0.5 * np.pi * t),
    }
    if spacing not in laws:
        raise CaseError("spacing", spacing, f"one of {', '.join(SPACINGS)}")
    s = laws[spacing]()
    s[0], s[-1] = 0.0, 1.0
    return s


def beam_along(
    name: str,
    root_A: ArrayLike,
    tip_A: ArrayLike,
    stations: ArrayLike,
    stiffness: NDArray,
    mass: NDArray,
    e2_hint_A: ArrayLike = (1.0, 0.0, 0.0),
    twist: ArrayLike = 0.0,
) -> Beam:
    """A straight beam with nodes at ``stations`` (fractions root to tip) and one sectional
    stiffness and mass (6x6) per element."""
    pos = points_along(root_A, tip_A, stations)
    frames = element_frames(pos, e2_hint_A, twist)
    K, M = np.asarray(stiffness, dtype=float), np.asarray(mass, dtype=float)
    return Beam(name=name, node_pos_A=pos, stiffness=K, mass=M, frame_B=frames)


def beam_from_table(
    name: str,
    root_A: ArrayLike,
    tip_A: ArrayLike,
    n_elements: int,
    stiffness_root: ArrayLike,
    mass_root: ArrayLike,
    stiffness_tip: ArrayLike | None = None,
    mass_tip: ArrayLike | None = None,
    e2_hint_A: ArrayLike = (1.0, 0.0, 0.0),
    twist_root: float = 0.0,
    twist_tip: float | None = None,
    stations: ArrayLike | None = None,
) -> Beam:
    """A straight beam root to tip whose sectional stiffness and mass (6x6) vary linearly from
    root to tip (as the paper's Table 4), sampled at element mid-points; nodes evenly spaced,
    or at ``stations`` (fractions of the length, 0 to 1, see :func:`station_fractions`)."""
    if int(n_elements) < 1:
        raise CaseError(f"{name}.n_elements", n_elements, "an integer >= 1")
    root = np.asarray(root_A, dtype=float)
    tip = np.asarray(tip_A, dtype=float)
    if np.linalg.norm(tip - root) <= 0:
        raise CaseError(f"{name}.tip_A", tip.tolist(), "a tip distinct from the root")
    s = np.linspace(0.0, 1.0, int(n_elements) + 1)
    if stations is not None:
        s = np.asarray(stations, dtype=float)
        if s.shape != (int(n_elements) + 1,) or np.any(np.diff(s) <= 0):
            raise CaseError(f"{name}.stations", s.tolist(), "n_elements + 1 rising fractions")
    eta = 0.5 * (s[1:] + s[:-1])
    K = _interp_table(
        stiffness_root, stiffness_root if stiffness_tip is None else stiffness_tip, eta
    )
    M = _interp_table(mass_root, mass_root if mass_tip is None else mass_tip, eta)
    tw = twist_root + ((twist_root if twist_tip is None else twist_tip) - twist_root) * eta
    return beam_along(name, root, tip, s, K, M, e2_hint_A, tw)


def build_structure(
    beams: Sequence[Beam],
    lumped_masses: Sequence[LumpedMass] = (),
    clamped_nodes: Sequence[int] = (),
    loads: Sequence[NodalLoad] = (),
    merge_tol: float = 1e-9,
) -> Structure:
    """Join beams into one structure; nodes of different beams closer than ``merge_tol`` (m)
    become one node (so two wings that start at the same root share it). Global node numbers
    follow the beams in order; ``Structure.beam_nodes[name]`` maps each beam's local nodes."""
    if len(beams) == 0:
        raise CaseError("beams", [], "at least one beam")
    names = [b.name for b in beams]
    if len(set(names)) != len(names):
        raise CaseError("beams[].name", names, "unique beam names")
    pos_list: list[NDArray] = []
    elems, Ks, Ms, Fs = [], [], [], []
    beam_nodes: dict[str, NDArray] = {}
    beam_elements: dict[str, NDArray] = {}
    for b in beams:
        validate_beam(b)
        ids = []
        for p in b.node_pos_A:
            found = -1
            for g, q in enumerate(pos_list):
                if np.linalg.norm(p - q) <= merge_tol:
                    found = g
                    break
            if found < 0:
                pos_list.append(np.asarray(p, dtype=float))
                found = len(pos_list) - 1
            ids.append(found)
        ids_arr = np.asarray(ids, dtype=np.int64)
        beam_nodes[b.name] = ids_arr
        e0 = len(elems)
        elems.extend(np.stack([ids_arr[:-1], ids_arr[1:]], axis=1).tolist())
        beam_elements[b.name] = np.arange(e0, len(elems), dtype=np.int64)
        Ks.append(b.stiffness)
        Ms.append(b.mass)
        Fs.append(b.frame_B)
    return Structure(
        node_pos_A=np.asarray(pos_list),
        elements=np.asarray(elems, dtype=np.int64),
        stiffness=np.concatenate(Ks),
        mass=np.concatenate(Ms),
        frame_B=np.concatenate(Fs),
        lumped_masses=tuple(lumped_masses),
        clamped_nodes=tuple(int(n) for n in clamped_nodes),
        loads=tuple(loads),
        beam_elements=beam_elements,
        beam_nodes=beam_nodes,
    )


# ---------------------------------------------------------------------------------------------
# validation: every check names the field, the value and what was expected


def check_node_id(where: str, node: int, n_nodes: int) -> None:
    """A global node id in 0..n_nodes - 1."""
    if not 0 <= int(node) < n_nodes:
        raise CaseError(where, node, f"a node id in 0..{n_nodes - 1}")


def _check_finite(name: str, a: NDArray) -> None:
    if not np.all(np.isfinite(a)):
        bad = np.argwhere(~np.isfinite(a))[0].tolist()
        raise CaseError(f"{name}{bad}", a[tuple(bad)], "a finite number")


def is_positive_definite(a: NDArray) -> bool:
    """The matrix (or every matrix of a stack) has a Cholesky factor."""
    try:
        np.linalg.cholesky(a)
    except np.linalg.LinAlgError:
        return False
    return True


def _not_positive_definite(mats: NDArray) -> NDArray[np.int64]:
    """Indices of the matrices in a stack that have no Cholesky factor."""
    if is_positive_definite(mats):  # the whole stack at once, the usual case
        return np.zeros(0, dtype=np.int64)
    return np.asarray([k for k, a in enumerate(mats) if not is_positive_definite(a)], np.int64)


def _check_spd(name: str, mats: NDArray, semi: bool = False, what: str = "stiffness") -> None:
    """Each matrix of the stack is symmetric and positive definite (``semi``: semi-definite,
    to a round-off tolerance relative to its largest entry)."""
    sym = 0.5 * (mats + np.swapaxes(mats, -1, -2))
    asym = np.abs(mats - np.swapaxes(mats, -1, -2)).max(axis=(-1, -2))
    scale = np.abs(mats).max(axis=(-1, -2))
    bad_sym = np.nonzero(asym > 1e-9 * np.maximum(scale, 1e-300))[0]
    if len(bad_sym):
        k = int(bad_sym[0])
        raise CaseError(f"{name}[{k}]", mats[k].round(6).tolist(), f"a symmetric 6x6 {what} matrix")
    ev = np.linalg.eigvalsh(sym)
    if semi:
        bad = np.nonzero(ev[:, 0] < -1e-12 * scale)[0]
    else:
        bad = _not_positive_definite(sym)
    if len(bad):
        k = int(bad[0])
        diag = np.diag(mats[k]).tolist()
        kind = "positive semi-definite" if semi else "positive definite"
        hint = " (no negative or zero stiffness)" if what == "stiffness" else ""
        raise CaseError(
            f"{name}[{k}]",
            f"diag={diag}, min eigenvalue {ev[k, 0]:.4g}",
            f"a {kind} 6x6 sectional {what} matrix{hint}",
        )


def validate_beam(b: Beam) -> None:
    pos = np.asarray(b.node_pos_A)
    if pos.ndim != 2 or pos.shape[1] != 3 or len(pos) < 2:
        raise CaseError(f"{b.name}.node_pos_A", pos.shape, "an (n_nodes >= 2, 3) array")
    n = len(pos) - 1
    for fname, shape in (("stiffness", (n, 6, 6)), ("mass", (n, 6, 6)), ("frame_B", (n, 3, 3))):
        a = np.asarray(getattr(b, fname))
        if a.shape != shape:
            raise CaseError(f"{b.name}.{fname}", a.shape, f"shape {shape} (one per element)")


def validate_structure(s: Structure) -> None:
    """Checks a Structure before any work; raises CaseError naming the offending field."""
    pos = np.asarray(s.node_pos_A)
    if pos.ndim != 2 or pos.shape[1:] != (3,) or len(pos) < 2:
        raise CaseError("structure.node_pos_A", pos.shape, "an (N >= 2, 3) array of node positions")
    _check_finite("structure.node_pos_A", pos)
    el = np.asarray(s.elements)
    if el.ndim != 2 or el.shape[1] != 2 or len(el) < 1:
        raise CaseError("structure.elements", el.shape, "an (E >= 1, 2) array of node pairs")
    if not np.issubdtype(el.dtype, np.integer):
        raise CaseError("structure.elements", str(el.dtype), "an integer array of node ids")
    if el.min() < 0 or el.max() >= len(pos):
        k = int(np.argmax((el < 0).any(1) | (el >= len(pos)).any(1)))
        raise CaseError(
            f"structure.elements[{k}]", el[k].tolist(), f"node ids in 0..{len(pos) - 1}"
        )
    E = len(el)
    for fname, shape in (("stiffness", (E, 6, 6)), ("mass", (E, 6, 6)), ("frame_B", (E, 3, 3))):
        a = np.asarray(getattr(s, fname))
        if a.shape != shape:
            raise CaseError(f"structure.{fname}", a.shape, f"shape {shape} (one per element)")
        _check_finite(f"structure.{fname}", a)
    L = np.linalg.norm(pos[el[:, 1]] - pos[el[:, 0]], axis=1)
    if np.any(L <= 1e-12):
        k = int(np.argmin(L))
        raise CaseError(f"structure.elements[{k}]", el[k].tolist(), "an element of non-zero length")
    _check_spd("structure.stiffness", np.asarray(s.stiffness, dtype=float))
    M = np.asarray(s.mass, dtype=float)
    if np.any(M[:, 0, 0] < 0):
        k = int(np.argmin(M[:, 0, 0]))
        raise CaseError(f"structure.mass[{k}][0][0]", M[k, 0, 0], "a mass per length >= 0")
    _check_spd("structure.mass", M, semi=True, what="mass")
    F = np.asarray(s.frame_B, dtype=float)
    orth = np.abs(np.swapaxes(F, 1, 2) @ F - np.eye(3)).max(axis=(1, 2))
    bad_frame = (orth > 1e-8) | (np.linalg.det(F) < 0)
    if np.any(bad_frame):
        k = int(np.argmax(bad_frame))
        raise CaseError(
            f"structure.frame_B[{k}]", F[k].round(6).tolist(), "a right-handed orthonormal triad"
        )
    d = pos[el[:, 1]] - pos[el[:, 0]]
    along = np.einsum("ei,ei->e", d, F[:, :, 0]) / L
    if np.any(along < 1 - 1e-8):
        k = int(np.argmin(along))
        raise CaseError(
            f"structure.frame_B[{k}][:, 0]", F[k, :, 0].tolist(), "e1 along the element"
        )
    n = len(pos)
    for k, node in enumerate(s.clamped_nodes):
        check_node_id(f"structure.clamped_nodes[{k}]", node, n)
    for k, lm in enumerate(s.lumped_masses):
        check_node_id(f"lumped_masses[{k}].node", lm.node, n)
        if not np.isfinite(lm.mass) or lm.mass < 0:
            raise CaseError(f"lumped_masses[{k}].mass", lm.mass, "a mass >= 0 (kg)")
        if np.shape(lm.offset_A) != (3,):
            raise CaseError(f"lumped_masses[{k}].offset_A", lm.offset_A, "a 3-vector (m)")
        J = np.asarray(lm.inertia_A, dtype=float)
        if J.shape != (3, 3) or np.abs(J - J.T).max() > 1e-9 * max(np.abs(J).max(), 1.0):
            raise CaseError(f"lumped_masses[{k}].inertia_A", J.tolist(), "a symmetric 3x3 inertia")
        if np.linalg.eigvalsh(J)[0] < -1e-12 * max(np.abs(J).max(), 1.0):
            raise CaseError(
                f"lumped_masses[{k}].inertia_A", J.tolist(), "a positive semi-definite inertia"
            )
    for k, ld in enumerate(s.loads):
        check_node_id(f"loads[{k}].node", ld.node, n)
        for fname in ("force_A", "moment_A"):
            v = np.asarray(getattr(ld, fname), dtype=float)
            if v.shape != (3,) or not np.all(np.isfinite(v)):
                raise CaseError(f"loads[{k}].{fname}", v.tolist(), "a finite 3-vector")
    used = np.zeros(n, dtype=bool)
    used[el.ravel()] = True
    if not used.all():
        k = int(np.argmin(used))
        raise CaseError(f"structure.node_pos_A[{k}]", pos[k].tolist(), "every node in some element")


def check_camber(camber, where: str) -> None:
    """A NACA four-digit mean line (max camber in [0, 0.2), its position in (0, 1)) or None."""
    if camber is None:
        return
    cm = tuple(float(v) for v in np.ravel(camber))
    if len(cm) != 2 or not (0.0 <= cm[0] < 0.2 and 0.0 < cm[1] < 1.0):
        raise CaseError(where, camber, "(max camber in [0, 0.2), its position in (0, 1))")


def validate_surface(surf: LiftingSurface, structure: Structure, where: str) -> None:
    nodes = np.asarray(surf.nodes)
    if nodes.ndim != 1 or len(nodes) < 2:
        raise CaseError(f"{where}.nodes", nodes.tolist(), "at least two beam nodes along the span")
    if nodes.min() < 0 or nodes.max() >= structure.n_nodes:
        raise CaseError(f"{where}.nodes", nodes.tolist(), f"node ids in 0..{structure.n_nodes - 1}")
    ns = len(nodes)
    for fname, unit in (("chord", ""), ("elastic_axis", ""), ("twist", ", rad")):
        if fname == "twist" and surf.twist is None:  # the one optional per-station value
            continue
        a = np.asarray(getattr(surf, fname), dtype=float)
        if a.shape != (ns,):
            raise CaseError(f"{where}.{fname}", a.shape, f"one value per station ({ns}){unit}")
        _check_finite(f"{where}.{fname}", a)
    if surf.chord_dir_A is not None:
        cd = np.asarray(surf.chord_dir_A, dtype=float)
        if cd.shape != (ns, 3):
            raise CaseError(f"{where}.chord_dir_A", cd.shape, f"shape ({ns}, 3), one per station")
        n_cd = np.linalg.norm(cd, axis=1)
        if not np.all(np.abs(n_cd - 1.0) < 1e-8):
            k = int(np.argmax(np.abs(n_cd - 1.0)))
            raise CaseError(f"{where}.chord_dir_A[{k}]", cd[k].tolist(), "a unit vector")
    if np.any(np.asarray(surf.chord) <= 0):
        raise CaseError(f"{where}.chord", np.asarray(surf.chord).tolist(), "chords > 0 (m)")
    if int(surf.m_chordwise) < 1:
        raise CaseError(f"{where}.m_chordwise", surf.m_chordwise, "an integer >= 1 (panels)")
    if int(surf.n_span_per_element) < 1:
        raise CaseError(f"{where}.n_span_per_element", surf.n_span_per_element, "an integer >= 1")
    if surf.chordwise_spacing not in ("uniform", "cosine"):
        raise CaseError(
            f"{where}.chordwise_spacing", surf.chordwise_spacing, "'uniform' or 'cosine'"
        )
    check_camber(surf.camber, f"{where}.camber")
    for k, cs in enumerate(surf.control_surfaces):
        a, b = cs.stations
        if not (0 <= a < b < ns):
            raise CaseError(
                f"{where}.control_surfaces[{k}].stations", [a, b], f"0 <= first < last <= {ns - 1}"
            )
        if not 0 < cs.hinge_chord < 1:
            raise CaseError(
                f"{where}.control_surfaces[{k}].hinge_chord", cs.hinge_chord, "in (0, 1)"
            )
