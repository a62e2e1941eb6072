"""Vortex-ring lattices on lifting surfaces that follow the (deformed, moving) beam.

A surface grid ``zeta_A`` (M+1, N+1, 3) holds the corners of M x N vortex rings: index i runs
chordwise from the leading edge, j spanwise along the surface's stations. As in Katz & Plotkin
(sec. 12.3) each ring's leading segment lies on the quarter-chord line of its geometric panel and
the last ring ends a quarter panel behind the trailing edge, so the collocation point (ring
centre) falls on the panel's three-quarter chord line. Ring (i, j) is traversed
zeta[i, j] -> zeta[i, j+1] -> zeta[i+1, j+1] -> zeta[i+1, j]; its normal is
(zeta[i+1, j+1] - zeta[i, j]) x (zeta[i, j+1] - zeta[i+1, j]) normalised (+z for a wing along +y).
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from flexwing.errors import CaseError
from flexwing.model.parts import LiftingSurface, check_camber


@dataclass(frozen=True)
class SurfaceGrid:
    """The vortex-ring corners of one surface and their velocities, frame A.

    ``span_station[j]``, ``span_weight[j]``: grid column j lies at (1 - w) station s + w station
    s + 1 (for mapping loads to the beam). ``area``: planform reference area of the geometric
    panels (m2); ``mirror``: an image surface in the plane y = 0.
    """

    name: str
    zeta_A: NDArray[np.float64]
    zeta_dot_A: NDArray[np.float64]
    mirror: bool = False
    area: float = 0.0
    span_station: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    span_weight: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))

    @property
    def shape(self) -> tuple[int, int]:
        """(M, N): rings chordwise and spanwise."""
        return self.zeta_A.shape[0] - 1, self.zeta_A.shape[1] - 1

    @property
    def n_rings(self) -> int:
        m, n = self.shape
        return m * n


# ---------------------------------------------------------------------------------------------
# ring geometry


def collocation_points(zeta: NDArray) -> NDArray:
    """Ring centres (M, N, 3): the mean of the four corners."""
    return 0.25 * (zeta[:-1, :-1] + zeta[:-1, 1:] + zeta[1:, :-1] + zeta[1:, 1:])


def cross(a: NDArray, b: NDArray) -> NDArray:
    """a x b over the last axis (broadcast), by components: np.cross costs ~30 us of axis
    handling a call, more than the product itself on a lattice."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


@njit(cache=True)
def _ring_geometry_kernel(zeta):
    """Collocation points (``collocation_points``), unit normals (the diagonals' cross product
    d1 x d2 over its norm) and areas (half that norm) of every ring, in one pass."""
    m, n = zeta.shape[0] - 1, zeta.shape[1] - 1
    colloc, normal, area = np.empty((m, n, 3)), np.empty((m, n, 3)), np.empty((m, n))
    for i in range(m):
        for j in range(n):
            p00, p01, p10, p11 = zeta[i, j], zeta[i, j + 1], zeta[i + 1, j], zeta[i + 1, j + 1]
            d1 = (p11[0] - p00[0], p11[1] - p00[1], p11[2] - p00[2])
            d2 = (p01[0] - p10[0], p01[1] - p10[1], p01[2] - p10[2])
            c0 = d1[1] * d2[2] - d1[2] * d2[1]
            c1 = d1[2] * d2[0] - d1[0] * d2[2]
            c2 = d1[0] * d2[1] - d1[1] * d2[0]
            size = np.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
            normal[i, j, 0], normal[i, j, 1], normal[i, j, 2] = c0 / size, c1 / size, c2 / size
            area[i, j] = 0.5 * size
            for k in range(3):
                colloc[i, j, k] = 0.25 * (p00[k] + p01[k] + p10[k] + p11[k])
    return colloc, normal, area


def ring_geometry(zeta: NDArray) -> tuple[NDArray, NDArray, NDArray]:
    """(collocation points (M, N, 3), unit normals (M, N, 3), areas (M, N)) of a ring grid: one
    compiled pass (three vectorised numpy functions cost ~80 us a surface)."""
    return _ring_geometry_kernel(np.ascontiguousarray(zeta, dtype=np.float64))


@dataclass(frozen=True)
class Segments:
    """Straight vortex segments a -> b, each shared by up to two rings with orientation signs
    (sign 0: no ring). ``kind`` 0 for spanwise (i-lines), 1 for chordwise (j-lines)."""

    a: NDArray[np.float64]
    b: NDArray[np.float64]
    ring: NDArray[np.int64]
    sign: NDArray[np.float64]

    def __len__(self) -> int:
        return len(self.a)

    def strengths(self, gamma: NDArray) -> NDArray:
        """Net circulation of every segment from the ring strengths (flat)."""
        g = np.asarray(gamma, dtype=float).ravel()
        return self.sign[:, 0] * g[self.ring[:, 0]] + self.sign[:, 1] * g[self.ring[:, 1]]

    def mirrored(self) -> Segments:
        """The image segments in the plane y = 0: reflected and reversed (a vortex's image turns
        the other way)."""
        flip = np.array([1.0, -1.0, 1.0])
        return Segments(self.b * flip, self.a * flip, self.ring, self.sign)

    @staticmethod
    def concat(parts: Sequence[Segments]) -> Segments:
        parts = [p for p in parts if len(p)]
        if not parts:
            return Segments(
                np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 2), np.int64), np.zeros((0, 2))
            )
        return Segments(
            np.concatenate([p.a for p in parts]),
            np.concatenate([p.b for p in parts]),
            np.concatenate([p.ring for p in parts]),
            np.concatenate([p.sign for p in parts]),
        )


def ring_segments(zeta: NDArray, ring_index: NDArray | None = None, offset: int = 0) -> Segments:
    """Unique segments of an (M, N) ring grid with the rings they bound.

    ``ring_index`` (M, N) maps each ring to a global unknown (default offset + i N + j), so a
    wake can point its rings at the trailing-edge bound rings whose strength they carry.
    """
    m, n = zeta.shape[0] - 1, zeta.shape[1] - 1
    a_s, b_s = zeta[:, :-1].reshape(-1, 3), zeta[:, 1:].reshape(-1, 3)
    a_c, b_c = zeta[:-1, :].reshape(-1, 3), zeta[1:, :].reshape(-1, 3)
    if ring_index is None:  # the rings and signs depend on the shape alone: kept
        ring, sign = _default_ring_signs(m, n, int(offset))
    else:
        ring, sign = _ring_signs(m, n, ring_index)
    return Segments(np.concatenate([a_s, a_c]), np.concatenate([b_s, b_c]), ring, sign)


_RING_SIGNS: dict[tuple[int, int, int], tuple[NDArray, NDArray]] = {}


def _default_ring_signs(m: int, n: int, offset: int) -> tuple[NDArray, NDArray]:
    """``_ring_signs`` of rings numbered offset + i N + j, built once per (M, N, offset) and
    read-only (a lattice's segments are built at every coupled pass)."""
    key = (m, n, offset)
    if key not in _RING_SIGNS:
        if len(_RING_SIGNS) > 64:
            _RING_SIGNS.clear()
        ring, sign = _ring_signs(m, n, offset + np.arange(m * n).reshape(m, n))
        ring.flags.writeable = sign.flags.writeable = False
        _RING_SIGNS[key] = (ring, sign)
    return _RING_SIGNS[key]


def _ring_signs(m: int, n: int, idx: NDArray) -> tuple[NDArray, NDArray]:
    """The rings (and orientation signs) each segment of ``ring_segments`` bounds."""
    # spanwise segments on lines i = 0..M: + ring (i, j), - ring (i - 1, j)
    ring_s = np.zeros((m + 1, n, 2), dtype=np.int64)
    sign_s = np.zeros((m + 1, n, 2))
    ring_s[:-1, :, 0] = idx
    sign_s[:-1, :, 0] = 1.0
    ring_s[1:, :, 1] = idx
    sign_s[1:, :, 1] = -1.0
    # chordwise segments on lines j = 0..N: + ring (i, j - 1), - ring (i, j)
    ring_c = np.zeros((m, n + 1, 2), dtype=np.int64)
    sign_c = np.zeros((m, n + 1, 2))
    ring_c[:, 1:, 0] = idx
    sign_c[:, 1:, 0] = 1.0
    ring_c[:, :-1, 1] = idx
    sign_c[:, :-1, 1] = -1.0
    return (
        np.concatenate([ring_s.reshape(-1, 2), ring_c.reshape(-1, 2)]),
        np.concatenate([sign_s.reshape(-1, 2), sign_c.reshape(-1, 2)]),
    )


def in_mirror_plane(segs: Segments) -> NDArray[np.bool_]:
    """Segments lying in the plane y = 0, which cancel exactly with their own images."""
    scale = 1e-12 * max(1.0, float(np.abs(segs.a).max(initial=0.0)))
    return (np.abs(segs.a[:, 1]) <= scale) & (np.abs(segs.b[:, 1]) <= scale)


def with_images(segs: Segments, mirror: bool) -> Segments:
    """The segments plus their images in y = 0 when ``mirror`` (segments in the plane itself
    and their images cancel, so both are left out)."""
    if not mirror:
        return segs
    keep = ~in_mirror_plane(segs)
    kept = Segments(segs.a[keep], segs.b[keep], segs.ring[keep], segs.sign[keep])
    return Segments.concat([kept, kept.mirrored()])


# ---------------------------------------------------------------------------------------------
# chordwise stations


def chordwise_fractions(m: int, spacing: str = "uniform") -> NDArray:
    """Geometric panel edges xi_0..xi_M along the chord (0 LE, 1 TE)."""
    s = np.arange(m + 1) / m
    if spacing == "uniform":
        return s
    if spacing == "cosine":
        return 0.5 * (1.0 - np.cos(np.pi * s))
    raise CaseError("chordwise_spacing", spacing, "'uniform' or 'cosine'")


def naca_mean_line(xi: NDArray, max_camber: float, position: float) -> NDArray:
    """NACA four-digit mean line z_c / c at chord fractions xi (Abbott & von Doenhoff, 6.4)."""
    m, p = float(max_camber), float(position)
    fore = m / p**2 * (2 * p * xi - xi**2)
    aft = m / (1 - p) ** 2 * ((1 - 2 * p) + 2 * p * xi - xi**2)
    return np.where(xi < p, fore, aft)


def ring_fractions(xi: NDArray) -> NDArray:
    """Ring corners: each geometric panel edge moved a quarter panel aft (the last ring ends a
    quarter of the last panel behind the trailing edge)."""
    h = np.diff(xi)
    return np.concatenate([xi[:-1] + 0.25 * h, [xi[-1] + 0.25 * h[-1]]])


# ---------------------------------------------------------------------------------------------
# input checks


def check_core_radius(core_radius: float) -> float:
    r = float(core_radius)
    if not np.isfinite(r) or r < 0:
        raise CaseError("core_radius", core_radius, "a vortex core radius >= 0 (m)")
    return r


def _check_surface(surface: LiftingSurface, n_nodes: int) -> None:
    where = f"surface '{surface.name}'"
    nodes = np.asarray(surface.nodes)
    if nodes.ndim != 1 or len(nodes) < 2:
        raise CaseError(f"{where}.nodes", nodes.tolist(), "at least two beam nodes along the span")
    if nodes.min() < 0 or nodes.max() >= n_nodes:
        raise CaseError(f"{where}.nodes", nodes.tolist(), f"node ids in 0..{n_nodes - 1}")
    ns = len(nodes)
    chord = np.asarray(surface.chord, dtype=float)
    if chord.shape != (ns,) or not np.all(np.isfinite(chord)) or np.any(chord <= 0):
        raise CaseError(f"{where}.chord", chord.tolist(), f"{ns} chords > 0 (m)")
    ea = np.asarray(surface.elastic_axis, dtype=float)
    if ea.shape != (ns,) or not np.all(np.isfinite(ea)):
        raise CaseError(f"{where}.elastic_axis", ea.tolist(), f"{ns} chord fractions")
    if int(surface.m_chordwise) < 1:
        raise CaseError(f"{where}.m_chordwise", surface.m_chordwise, "an integer >= 1 (panels)")
    check_camber(surface.camber, f"{where}.camber")
    if int(surface.n_span_per_element) < 1:
        raise CaseError(
            f"{where}.n_span_per_element", surface.n_span_per_element, "an integer >= 1"
        )


def rotate_about(v: NDArray, axis: NDArray, angle: NDArray) -> NDArray:
    """Rodrigues' rotation of vectors v (..., 3) about unit axes by angles (...)."""
    c = np.cos(angle)[..., None]
    s = np.sin(angle)[..., None]
    return v * c + cross(axis, v) * s + axis * np.sum(axis * v, axis=-1, keepdims=True) * (1 - c)


def chord_directions(surface: LiftingSurface, ns: int) -> NDArray:
    """Unit chord directions (leading to trailing edge) of the ``ns`` stations, frame A (+x
    when the surface gives none)."""
    d = (1.0, 0.0, 0.0) if surface.chord_dir_A is None else surface.chord_dir_A
    d = np.broadcast_to(np.asarray(d, dtype=float), (ns, 3))
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def nose_up_axes(tangent: NDArray, chord_dir: NDArray) -> NDArray:
    """Unit axes about which a positive rotation pitches the section nose up: the beam tangent,
    reversed where chord x tangent points down (a port wing built root to tip along -y)."""
    up = cross(chord_dir, tangent)[:, 2]
    return np.where((up < 0)[:, None], -tangent, tangent)


# ---------------------------------------------------------------------------------------------
# generators


_REFERENCE: OrderedDict = OrderedDict()  # (id(surface), deflections) -> (surface, p0, off, area)
_REFERENCE_LOCK = threading.Lock()
REFERENCE_KEPT = 64  # surfaces x deflections whose reference sections are kept


def _reference_sections(
    surface: LiftingSurface, node_pos0_A: NDArray, deflections: dict[str, float] | None
) -> tuple[NDArray, float]:
    """(section_offsets (read-only), planform area) of ``surface`` on the reference nodes,
    memoised: a trim or a study asks for the same frozen surface at the same deflections
    thousands of times. A hit needs the same surface object (held, so its id is not reused)
    and equal reference node positions."""
    p0 = np.asarray(node_pos0_A, dtype=float)
    key = (id(surface), tuple(sorted((deflections or {}).items())))
    with _REFERENCE_LOCK:
        hit = _REFERENCE.get(key)
        if hit is not None and hit[0] is surface and np.array_equal(hit[1], p0):
            _REFERENCE.move_to_end(key)
            return hit[2], hit[3]
    _check_surface(surface, len(p0))
    off = _section_offsets(surface, p0, deflections)
    off.flags.writeable = False
    area = _planform_area(surface, p0)
    with _REFERENCE_LOCK:
        _REFERENCE[key] = (surface, p0.copy(), off, area)
        while len(_REFERENCE) > REFERENCE_KEPT:
            _REFERENCE.popitem(last=False)
    return off, area


def section_offsets(
    surface: LiftingSurface,
    node_pos0_A: NDArray,
    deflections: dict[str, float] | None = None,
) -> NDArray:
    """Ring-corner offsets from the beam node at every station, reference frame A (ns, M+1, 3).

    Offsets are (xi - elastic_axis) c d with d the chord direction twisted nose up about the
    beam axis; panels aft of a control-surface hinge rotate by its deflection (trailing edge down
    positive) about the spanwise axis through the hinge. (Memoised, read-only.)
    """
    return _reference_sections(surface, node_pos0_A, deflections)[0]


def _section_offsets(
    surface: LiftingSurface, node_pos0_A: NDArray, deflections: dict[str, float] | None
) -> NDArray:
    """``section_offsets``, computed."""
    nodes = np.asarray(surface.nodes)
    ns = len(nodes)
    p0 = np.asarray(node_pos0_A, dtype=float)[nodes]
    tangent = np.gradient(p0, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    d = chord_directions(surface, ns)
    axes = nose_up_axes(tangent, d)
    if surface.twist is not None:
        d = rotate_about(d, axes, np.broadcast_to(np.asarray(surface.twist, dtype=float), (ns,)))
    chord_vec = np.asarray(surface.chord, dtype=float)[:, None] * d  # (ns, 3)
    xi_r = ring_fractions(chordwise_fractions(int(surface.m_chordwise), surface.chordwise_spacing))
    ea = np.asarray(surface.elastic_axis, dtype=float)
    off = (xi_r[None, :] - ea[:, None])[:, :, None] * chord_vec[:, None, :]
    if surface.camber is not None:
        up = cross(d, axes)  # section normal, +z for a wing in the x-y plane
        z_c = naca_mean_line(np.minimum(xi_r, 1.0), *surface.camber)  # 0 behind the TE
        off = off + z_c[None, :, None] * (np.asarray(surface.chord, float)[:, None] * up)[:, None]
    for hinge_chord, angle in station_flap_angles(surface, ns, deflections).items():
        st = np.flatnonzero(angle != 0.0)
        aft = np.flatnonzero(xi_r > hinge_chord)
        hinge = (hinge_chord - ea[st])[:, None, None] * chord_vec[st, None, :]  # (n, 1, 3)
        rel = (xi_r[aft] - hinge_chord)[None, :, None] * chord_vec[st, None, :]
        ax = np.broadcast_to(axes[st, None, :], rel.shape)
        turn = np.broadcast_to(angle[st, None], rel.shape[:2])
        off[st[:, None], aft[None, :]] = hinge + rotate_about(rel, ax, turn)
    return off


def flap_station_shares(surface: LiftingSurface, ns: int) -> NDArray:
    """How many control surfaces of ``surface`` end on or cover each of its ``ns`` stations
    (0 where none): adjacent flaps share their common station."""
    count = np.zeros(ns)
    for cs in surface.control_surfaces:
        count[cs.stations[0] : cs.stations[1] + 1] += 1
    return count


def station_flap_angles(
    surface: LiftingSurface, ns: int, deflections: dict[str, float] | None
) -> dict[float, NDArray]:
    """Flap rotation (rad) of every station, per hinge chord: a station shared by n flaps turns
    by the mean of their deflections, so the lattice is linear in each flap's deflection to
    first order and the linear model's hinge rates (1/n of a flap's at a shared station) are
    its exact derivative (equal hinge chords; flaps of different hinges at one station: the
    last listed one sets that station)."""
    shares = flap_station_shares(surface, ns)
    angles: dict[float, NDArray] = {}
    for cs in surface.control_surfaces:
        delta = 0.0 if deflections is None else float(deflections.get(cs.name, 0.0))
        if delta == 0.0:
            continue
        st = np.arange(cs.stations[0], cs.stations[1] + 1)
        angle = angles.setdefault(float(cs.hinge_chord), np.zeros(ns))
        angle[st] += delta / shares[st]
    return angles


def surface_grid(
    surface: LiftingSurface,
    node_pos0_A: ArrayLike,
    pos_A: ArrayLike | None = None,
    R: ArrayLike | None = None,
    vel_A: ArrayLike | None = None,
    omega_A: ArrayLike | None = None,
    deflections: dict[str, float] | None = None,
) -> SurfaceGrid:
    """Lattice of a surface on the deformed beam: zeta = pos + R (xi - ea) c d, its velocity
    vel + omega x (R r0); stations rigidly attached to their nodes, linear between them.

    ``node_pos0_A`` (N, 3) reference node positions; ``pos_A`` (N, 3) current positions;
    ``R`` (N, 3, 3) rotations from the reference; ``vel_A``, ``omega_A`` (N, 3) nodal velocities
    and angular velocities, all frame A. Defaults: the undeformed structure at rest.
    """
    p0 = np.asarray(node_pos0_A, dtype=float)
    off0, area = _reference_sections(surface, p0, deflections)  # (ns, M+1, 3), checked
    nodes = np.asarray(surface.nodes)
    n_nodes = len(p0)
    pos = p0 if pos_A is None else np.asarray(pos_A, dtype=float)
    rot = np.broadcast_to(np.eye(3), (n_nodes, 3, 3)) if R is None else np.asarray(R, dtype=float)
    vel = np.zeros((n_nodes, 3)) if vel_A is None else np.asarray(vel_A, dtype=float)
    om = np.zeros((n_nodes, 3)) if omega_A is None else np.asarray(omega_A, dtype=float)
    off = np.einsum("sij,skj->ski", rot[nodes], off0)
    pts = pos[nodes][:, None, :] + off
    vpts = vel[nodes][:, None, :] + cross(om[nodes][:, None, :], off)
    ns = len(nodes)
    n_sub = int(surface.n_span_per_element)
    station = np.repeat(np.arange(ns - 1), n_sub)
    weight = np.tile(np.arange(n_sub) / n_sub, ns - 1)
    station = np.concatenate([station, [ns - 2]])
    weight = np.concatenate([weight, [1.0]])
    w = weight[:, None, None]
    zeta = (1 - w) * pts[station] + w * pts[station + 1]  # (N+1, M+1, 3)
    zeta_dot = (1 - w) * vpts[station] + w * vpts[station + 1]
    return SurfaceGrid(
        name=surface.name,
        zeta_A=np.ascontiguousarray(zeta.transpose(1, 0, 2)),
        zeta_dot_A=np.ascontiguousarray(zeta_dot.transpose(1, 0, 2)),
        mirror=bool(surface.mirror),
        area=area,
        span_station=station.astype(np.int64),
        span_weight=weight,
    )


def _planform_area(surface: LiftingSurface, node_pos0_A: NDArray) -> float:
    """Reference area: trapezoidal chord times station spacing normal to the chord, reference
    configuration."""
    p = node_pos0_A[np.asarray(surface.nodes)]
    c = np.asarray(surface.chord, dtype=float)
    d = np.diff(p, axis=0)
    cd = chord_directions(surface, len(p))
    cdm = 0.5 * (cd[1:] + cd[:-1])
    span = np.linalg.norm(d - np.sum(d * cdm, axis=1, keepdims=True) * cdm, axis=1)
    return float(np.sum(0.5 * (c[1:] + c[:-1]) * span))


def rectangular_wing(
    span: float,
    chord: float,
    m: int,
    n: int,
    mirror: bool = False,
    spacing: str = "uniform",
    span_spacing: str = "uniform",
    pitch: float = 0.0,
    pivot_chord: float = 0.25,
    name: str = "wing",
) -> SurfaceGrid:
    """A rigid flat rectangular wing of span b and chord c with m x n rings, leading edge on
    x = 0, at rest; nose-up ``pitch`` (rad) about the spanwise line at ``pivot_chord``.

    ``mirror=True`` models the starboard half (y in [0, b/2], n rings) with its image in y = 0;
    otherwise y in [-b/2, b/2]. ``span_spacing='cosine'`` clusters strips at the tips.
    """
    if int(m) < 1:
        raise CaseError("m", m, "an integer >= 1 (chordwise panels)")
    if int(n) < 1:
        raise CaseError("n", n, "an integer >= 1 (spanwise panels)")
    if not np.isfinite(chord) or chord <= 0:
        raise CaseError("chord", chord, "a chord > 0 (m)")
    if not np.isfinite(span) or span <= 0:
        raise CaseError("span", span, "a span > 0 (m)")
    xi = ring_fractions(chordwise_fractions(int(m), spacing))
    s = np.arange(n + 1) / n
    if span_spacing == "cosine":
        eta = 0.5 * (1 - np.cos(np.pi * s)) if not mirror else np.sin(0.5 * np.pi * s)
    elif span_spacing == "uniform":
        eta = s
    else:
        raise CaseError("span_spacing", span_spacing, "'uniform' or 'cosine'")
    y = 0.5 * span * eta if mirror else span * (eta - 0.5)
    x = (xi - pivot_chord) * chord
    cp, sp = np.cos(pitch), np.sin(pitch)
    zeta = np.zeros((m + 1, n + 1, 3))
    zeta[:, :, 0] = (pivot_chord * chord + x * cp)[:, None]
    zeta[:, :, 1] = y[None, :]
    zeta[:, :, 2] = (-x * sp)[:, None]
    area = chord * (0.5 * span if mirror else span)
    return SurfaceGrid(name, zeta, np.zeros_like(zeta), mirror, area)


def moved(grid: SurfaceGrid, zeta_A: NDArray, zeta_dot_A: NDArray) -> SurfaceGrid:
    """The same surface at new corner positions and velocities."""
    return SurfaceGrid(
        grid.name, zeta_A, zeta_dot_A, grid.mirror, grid.area, grid.span_station, grid.span_weight
    )


def aircraft_grids(
    aircraft,
    pos_A: ArrayLike | None = None,
    R: ArrayLike | None = None,
    vel_A: ArrayLike | None = None,
    omega_A: ArrayLike | None = None,
    deflections: dict[str, float] | None = None,
) -> tuple[SurfaceGrid, ...]:
    """Lattices of every lifting surface of an Aircraft in the given structural state."""
    if len(aircraft.surfaces) == 0:
        raise CaseError("aircraft.surfaces", [], "at least one lifting surface")
    p0 = aircraft.structure.node_pos_A
    return tuple(
        surface_grid(s, p0, pos_A, R, vel_A, omega_A, deflections) for s in aircraft.surfaces
    )
