"""Biot-Savart law for straight vortex segments with a cut-off core; compiled kernels.

A segment from a to b with circulation Gamma induces at p (Katz & Plotkin, Eq. 10.115)

    v = Gamma / (4 pi) * (r1 x r2) / |r1 x r2|^2 * r0 . (r1/|r1| - r2/|r2|),

r0 = b - a, r1 = p - a, r2 = p - b. The cut-off core replaces |r1 x r2|^2 = d^2 |r0|^2 (d the
distance of p from the segment's line) by max(d^2, r_c^2) |r0|^2, so the velocity falls linearly
to zero inside the core radius r_c instead of growing as 1/d (a Rankine core). Cores smaller than
1e-6 of the segment length are raised to it, and a point within 1e-10 |r0| of the segment's line
(the segment's own mid-point, where the force is evaluated) sees exactly zero, not the round-off
of its distance amplified by 1 / r_c^2.

Segments are passed as structure-of-arrays (ax, ay, az, bx, by, bz) so that the inner loop over
segments vectorises. ``fastmath`` is limited to reassociation, contraction and reciprocal
approximation flags (no nnan/ninf): results change at round-off level only.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from numba import njit, prange
from numpy.typing import NDArray

from flexwing.aero.lattice import Segments, ring_segments, with_images
from flexwing.aero.parallel import claim, claim_block, claims, output_claims
from flexwing.threads import numba_threads_for

FOUR_PI_INV = 1.0 / (4.0 * np.pi)
_TINY = 1e-30
ON_LINE = 1e-20  # |r1 x r2|^2 / |r0|^4 below which a point is on the segment's line
_FM = {"reassoc", "contract", "arcp", "nsz"}
# without reassoc where a prange body has no sum to vectorise: numba runs the body it compiled
# in the process, a later process the copy re-optimised for its cache, and reassoc lets the
# two orders differ (tests/aero/test_cache_determinism.py)
_FM_ORDERED = {"contract", "arcp", "nsz"}


@njit(inline="always", fastmath=_FM)
def _segment_factor(px, py, pz, ax, ay, az, bx, by, bz, core2):
    """Return (k, cx, cy, cz): v = Gamma * k * (r1 x r2) for a unit-circulation segment."""
    r1x = px - ax
    r1y = py - ay
    r1z = pz - az
    r2x = px - bx
    r2y = py - by
    r2z = pz - bz
    r0x = r1x - r2x
    r0y = r1y - r2y
    r0z = r1z - r2z
    cx = r1y * r2z - r1z * r2y
    cy = r1z * r2x - r1x * r2z
    cz = r1x * r2y - r1y * r2x
    c2 = cx * cx + cy * cy + cz * cz
    l2 = r0x * r0x + r0y * r0y + r0z * r0z
    n1 = np.sqrt(r1x * r1x + r1y * r1y + r1z * r1z) + _TINY
    n2 = np.sqrt(r2x * r2x + r2y * r2y + r2z * r2z) + _TINY
    den = max(c2, max(core2, 1e-12 * l2) * l2) + _TINY
    d1 = r0x * r1x + r0y * r1y + r0z * r1z
    d2 = r0x * r2x + r0y * r2y + r0z * r2z
    # r0 . (r1/|r1| - r2/|r2|) / den with a single division
    k = FOUR_PI_INV * (d1 * n2 - d2 * n1) / (n1 * n2 * den)
    if c2 < ON_LINE * l2 * l2:  # on the line to round-off: no induction (not core noise)
        k = 0.0
    return k, cx, cy, cz


# the law for one segment and point, for compiled callers of other modules (aero.far_field's
# direct sums)
segment_factor = _segment_factor

JACOBIAN_COST = 12  # plain evaluations one geometric-derivative evaluation costs (measured)


def split_xyz(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Contiguous x, y, z columns of an (n, 3) array."""
    x = np.asarray(x, dtype=np.float64)
    return (
        np.ascontiguousarray(x[:, 0]),
        np.ascontiguousarray(x[:, 1]),
        np.ascontiguousarray(x[:, 2]),
    )


@njit(parallel=True, cache=True, fastmath=_FM)
def _induced_velocity(px, py, pz, ax, ay, az, bx, by, bz, gamma, core2, slots, block, counter):
    """(P, 3) velocity at the points, ``block`` points a claim (``parallel.claim``)."""
    n_p = px.shape[0]
    n_s = ax.shape[0]
    out = np.zeros((n_p, 3))
    for _ in prange(slots):  # one slot a thread (numba's static schedule)
        i0, i1 = claim(counter, block, n_p)
        while i0 < n_p:
            for i in range(i0, i1):
                vx = 0.0
                vy = 0.0
                vz = 0.0
                for s in range(n_s):
                    k, cx, cy, cz = _segment_factor(
                        px[i], py[i], pz[i], ax[s], ay[s], az[s], bx[s], by[s], bz[s], core2
                    )
                    k *= gamma[s]
                    vx += k * cx
                    vy += k * cy
                    vz += k * cz
                out[i, 0] = vx
                out[i, 1] = vy
                out[i, 2] = vz
            i0, i1 = claim(counter, block, n_p)
    return out


@njit(cache=True)
def _ring_runs(ring, sign, n_cols):
    """The scatter A[i, ring[s, c]] += sign[s, c] w[s] (s, then c = 0, 1) as runs: (first
    segment, first column, length) of consecutive segments adding one sign into consecutive
    columns, in the order they open, and their signs. An entry joins its slot's open run only
    if its column's last entry is in a run opened before that one, so every column receives
    its terms in the scatter's order: the same sums, bit for bit. Entries of sign 0 (no ring)
    are left out: they added 0 w to a column, which changes no bit of a sum started at +0 while
    w is finite."""
    n_s = ring.shape[0]
    runs = np.empty((2 * n_s, 3), np.int64)
    run_sign = np.empty(2 * n_s)
    opened_by = np.full(n_cols, -1, np.int64)  # key 2 s + c opening the run of a column's last
    open_run = np.full(2, -1, np.int64)
    n_runs = 0
    for s in range(n_s):
        for c in range(2):
            g = sign[s, c]
            if g == 0.0:
                open_run[c] = -1
                continue
            col = ring[s, c]
            if col < 0 or col >= n_cols:
                raise ValueError("ring: a column outside 0 .. n_rings - 1")
            q = open_run[c]
            if not (q >= 0 and runs[q, 0] + runs[q, 2] == s and runs[q, 1] + runs[q, 2] == col
                    and run_sign[q] == g and opened_by[col] < 2 * runs[q, 0] + c):  # fmt: skip
                q = n_runs
                n_runs += 1
                runs[q, 0], runs[q, 1], runs[q, 2], run_sign[q] = s, col, 0, g
                open_run[c] = q
            runs[q, 2] += 1
            opened_by[col] = 2 * runs[q, 0] + c
    return runs[:n_runs], run_sign[:n_runs]


@njit(inline="always")
def _add_runs(row, w, runs, run_sign):
    """row = the scatter of w by ``_ring_runs``: each run one contiguous (vectorised) sweep."""
    row[:] = 0.0
    for q in range(runs.shape[0]):
        s0, c0, n = runs[q, 0], runs[q, 1], runs[q, 2]
        g = run_sign[q]
        if n == 1:  # a lone entry (rings in no order): no views to make
            row[c0] += g * w[s0]
            continue
        dst = row[c0 : c0 + n]  # views: the indexed form neither vectorises nor overlaps
        src = w[s0 : s0 + n]
        for t in range(n):
            dst[t] += g * src[t]


@njit(parallel=True, cache=True, fastmath=_FM_ORDERED)
def _normalwash_influence(px, py, pz, nx, ny, nz, ax, ay, az, bx, by, bz, ring, sign, core2, out,
                          slots, edges, counter):  # fmt: skip
    """Fill out (P, R), the blocks of rows ``edges`` claimed (``parallel.claim_block``), the
    washes' scratch once a thread; each point's washes added into its row by runs
    (``_ring_runs``)."""
    n_s = ax.shape[0]
    n_p = px.shape[0]
    runs, run_sign = _ring_runs(ring, sign, out.shape[1])
    for _ in prange(slots):  # one slot a thread (numba's static schedule)
        w = np.empty(n_s)
        i0, i1 = claim_block(counter, edges)
        while i0 < n_p:
            for i in range(i0, i1):
                for s in range(n_s):
                    k, cx, cy, cz = _segment_factor(
                        px[i], py[i], pz[i], ax[s], ay[s], az[s], bx[s], by[s], bz[s], core2
                    )
                    w[s] = k * (cx * nx[i] + cy * ny[i] + cz * nz[i])
                _add_runs(out[i], w, runs, run_sign)
            i0, i1 = claim_block(counter, edges)
    return out


@njit(parallel=True, cache=True, fastmath=_FM)
def _velocity_influence(px, py, pz, ax, ay, az, bx, by, bz, ring, sign, n_rings, core2, slots,
                        block, counter):  # fmt: skip
    """(P, 3, R), ``block`` points a claim, the velocities' scratch once a thread; added into
    each component's row by runs (``_ring_runs``)."""
    n_p = px.shape[0]
    n_s = ax.shape[0]
    out = np.empty((n_p, 3, n_rings))
    runs, run_sign = _ring_runs(ring, sign, n_rings)
    for _ in prange(slots):  # one slot a thread (numba's static schedule)
        vx = np.empty(n_s)
        vy = np.empty(n_s)
        vz = np.empty(n_s)
        i0, i1 = claim(counter, block, n_p)
        while i0 < n_p:
            for i in range(i0, i1):
                for s in range(n_s):
                    k, cx, cy, cz = _segment_factor(
                        px[i], py[i], pz[i], ax[s], ay[s], az[s], bx[s], by[s], bz[s], core2
                    )
                    vx[s] = k * cx
                    vy[s] = k * cy
                    vz[s] = k * cz
                _add_runs(out[i, 0], vx, runs, run_sign)
                _add_runs(out[i, 1], vy, runs, run_sign)
                _add_runs(out[i, 2], vz, runs, run_sign)
            i0, i1 = claim(counter, block, n_p)
    return out


def induced_velocity(
    points: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    gamma: np.ndarray,
    core_radius: float,
) -> np.ndarray:
    """Velocity (P, 3) induced at points by segments a->b (S, 3) of circulation gamma (S,)."""
    points = np.atleast_2d(points)
    if len(a) == 0 or len(points) == 0:
        return np.zeros((len(points), 3))
    with numba_threads_for(len(points) * len(a)):
        return _induced_velocity(
            *split_xyz(points),
            *split_xyz(a),
            *split_xyz(b),
            np.ascontiguousarray(gamma, dtype=np.float64),
            float(core_radius) ** 2,
            *claims(len(points), len(a)),
        )


def _ring_sign_views(ring: NDArray, sign: NDArray) -> tuple[NDArray, NDArray]:
    """Read-only contiguous int64 ring and float64 sign views: the kernels take one type of each
    whether a lattice's kept (read-only) or a joined (writeable) list, so compile once."""
    views = []
    for x, dtype in ((ring, np.int64), (sign, np.float64)):
        v = np.ascontiguousarray(x, dtype=dtype).view()
        v.flags.writeable = False
        views.append(v)
    return views[0], views[1]


def influence_out(out: NDArray | None, n_points: int, n_cols: int) -> NDArray:
    """The (n_points, n_cols) float64 matrix a normal-wash kernel fills: the caller's ``out``
    (a buffer reused call after call: no fresh pages to fault in and zero, 12.7 ms of the
    84 MB wake matrix of ``bench_kernels.py``) or a new one."""
    if out is None:
        return np.empty((n_points, n_cols))  # numpy's (huge-page) allocation: filled by the kernel
    if (
        not isinstance(out, np.ndarray)
        or out.shape != (n_points, n_cols)
        or out.dtype != np.float64
        or not out.flags.c_contiguous
        or not out.flags.writeable
    ):
        got = (f"{type(out).__name__} {getattr(out, 'shape', '')} "
               f"{getattr(out, 'dtype', '')}").strip()  # fmt: skip
        raise ValueError(f"out: got {got}; expected a writeable C-contiguous float64 array of "
                         f"shape ({n_points}, {n_cols})")  # fmt: skip
    return out


def normalwash_influence(
    points: np.ndarray,
    normals: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    ring: np.ndarray,
    sign: np.ndarray,
    n_rings: int,
    core_radius: float,
    out: NDArray | None = None,
) -> np.ndarray:
    """Normal-wash influence matrix A (P, R): A[i, r] = v_r(p_i) . n_i for unit ring strengths.

    Each segment s belongs to rings ring[s, 0], ring[s, 1] with orientation sign[s, c] (0 for
    none), so every segment is evaluated once per point. ``out``: a (P, R) float64 buffer to
    fill and return instead of a new matrix (``influence_out``).
    """
    fresh = out is None  # a new matrix: claimed in huge pages (``parallel.output_claims``)
    out = influence_out(out, len(points), int(n_rings))
    if len(a) == 0:
        out[:] = 0.0
        return out
    with numba_threads_for(len(points) * len(a)):
        return _normalwash_influence(
            *split_xyz(points),
            *split_xyz(normals),
            *split_xyz(a),
            *split_xyz(b),
            *_ring_sign_views(ring, sign),
            float(core_radius) ** 2,
            out,
            *output_claims(out, len(a), fresh),
        )


def velocity_influence(
    points: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    ring: np.ndarray,
    sign: np.ndarray,
    n_rings: int,
    core_radius: float,
) -> np.ndarray:
    """Full-velocity influence A_U (P, 3, R): velocity at p_i induced by unit ring r."""
    if len(a) == 0:
        return np.zeros((len(points), 3, n_rings))
    with numba_threads_for(len(points) * len(a)):
        return _velocity_influence(
            *split_xyz(points),
            *split_xyz(a),
            *split_xyz(b),
            *_ring_sign_views(ring, sign),
            int(n_rings),
            float(core_radius) ** 2,
            *claims(len(points), len(a)),
        )


# ---------------------------------------------------------------------------------------------
# geometric derivatives of the induced velocity (for linearising about a loaded lattice)


@njit(inline="always")
def _segment_derivatives(r1x, r1y, r1z, r2x, r2y, r2z, core2, d1, d2):
    """Fill d1 = dv/dr1, d2 = dv/dr2 (3, 3) of the unit-circulation velocity v = f (r1 x r2),
    f = r0 . (r1/|r1| - r2/|r2|) / (4 pi |r1 x r2|^2), r0 = r1 - r2 (the regular, uncored law);
    False (d1, d2 untouched) where both are zero. In scalars: no allocation per evaluation.

    On the segment's line outside it (|r1 x r2| -> 0) the limit f -> (|r1| + |r2|) / (8 pi
    |r1|^2 |r2|^2) is used and the (r1 x r2) grad f term vanishes; a point inside the core of a
    non-collinear segment gives zero (the cored velocity is flat there to first order)."""
    r0x = r1x - r2x
    r0y = r1y - r2y
    r0z = r1z - r2z
    n1 = np.sqrt(r1x**2 + r1y**2 + r1z**2)
    n2 = np.sqrt(r2x**2 + r2y**2 + r2z**2)
    l2 = r0x**2 + r0y**2 + r0z**2
    if n1 < 1e-300 or n2 < 1e-300 or l2 < 1e-300:
        return False
    cx = r1y * r2z - r1z * r2y
    cy = r1z * r2x - r1x * r2z
    cz = r1x * r2y - r1y * r2x
    c2 = cx**2 + cy**2 + cz**2
    if c2 <= 1e-24 * (n1 * n2) ** 2:  # collinear
        if r1x * r2x + r1y * r2y + r1z * r2z <= 0.0:  # on the segment itself: no self-induction
            return False
        f = (n1 + n2) / (8.0 * np.pi * n1 * n1 * n2 * n2)
        g1x = g1y = g1z = g2x = g2y = g2z = 0.0
    else:
        if c2 < max(core2, 1e-12 * l2) * l2:
            return False
        i1, i2, ic = 1.0 / n1, 1.0 / n2, 1.0 / c2  # three divisions, not twenty
        h1x, h1y, h1z = r1x * i1, r1y * i1, r1z * i1
        h2x, h2y, h2z = r2x * i2, r2y * i2, r2z * i2
        hx, hy, hz = h1x - h2x, h1y - h2y, h1z - h2z
        g = r0x * hx + r0y * hy + r0z * hz
        f = g * FOUR_PI_INV * ic
        p1 = r0x * h1x + r0y * h1y + r0z * h1z
        p2 = r0x * h2x + r0y * h2y + r0z * h2z
        # grad f = (dg / c2 - g dc / c2^2) / (4 pi), dc1 = 2 r2 x c, dc2 = 2 c x r1
        q = 2.0 * g * ic * ic
        g1x = FOUR_PI_INV * ((hx + (r0x - p1 * h1x) * i1) * ic - q * (r2y * cz - r2z * cy))
        g1y = FOUR_PI_INV * ((hy + (r0y - p1 * h1y) * i1) * ic - q * (r2z * cx - r2x * cz))
        g1z = FOUR_PI_INV * ((hz + (r0z - p1 * h1z) * i1) * ic - q * (r2x * cy - r2y * cx))
        g2x = FOUR_PI_INV * ((-hx - (r0x - p2 * h2x) * i2) * ic - q * (cy * r1z - cz * r1y))
        g2y = FOUR_PI_INV * ((-hy - (r0y - p2 * h2y) * i2) * ic - q * (cz * r1x - cx * r1z))
        g2z = FOUR_PI_INV * ((-hz - (r0z - p2 * h2z) * i2) * ic - q * (cx * r1y - cy * r1x))
    # d(r1 x r2) = dr1 x r2 + r1 x dr2 = -[r2 x] dr1 + [r1 x] dr2
    d1[0, 0] = cx * g1x
    d1[0, 1] = cx * g1y + f * r2z
    d1[0, 2] = cx * g1z - f * r2y
    d1[1, 0] = cy * g1x - f * r2z
    d1[1, 1] = cy * g1y
    d1[1, 2] = cy * g1z + f * r2x
    d1[2, 0] = cz * g1x + f * r2y
    d1[2, 1] = cz * g1y - f * r2x
    d1[2, 2] = cz * g1z
    d2[0, 0] = cx * g2x
    d2[0, 1] = cx * g2y - f * r1z
    d2[0, 2] = cx * g2z + f * r1y
    d2[1, 0] = cy * g2x + f * r1z
    d2[1, 1] = cy * g2y
    d2[1, 2] = cy * g2z - f * r1x
    d2[2, 0] = cz * g2x - f * r1y
    d2[2, 1] = cz * g2y + f * r1x
    d2[2, 2] = cz * g2z
    return True


@njit(parallel=True, cache=True)
def _velocity_geometry_jacobian(
    pts, a, b, gamma, col_a, col_b, flip_a, flip_b, skip, n_cols, core2
):
    n_p = pts.shape[0]
    n_s = a.shape[0]
    jx = np.zeros((n_p, 3, 3))
    jp = np.zeros((n_p, 3, n_cols, 3))
    for i in prange(n_p):  # every point sees every segment: equal cost per point
        d1 = np.empty((3, 3))  # scratch per point, not per evaluation
        d2 = np.empty((3, 3))
        px, py, pz = pts[i, 0], pts[i, 1], pts[i, 2]
        sx = np.zeros((3, 3))
        for s in range(n_s):
            g = gamma[s]
            if s == skip[i] or g == 0.0:
                continue
            if not _segment_derivatives(
                px - a[s, 0], py - a[s, 1], pz - a[s, 2],
                px - b[s, 0], py - b[s, 1], pz - b[s, 2], core2, d1, d2,
            ):  # fmt: skip
                continue
            for r in range(3):
                for c in range(3):
                    sx[r, c] += g * (d1[r, c] + d2[r, c])
            ca = col_a[s]
            cb = col_b[s]
            if ca >= 0:  # an end on a mirror image: x_image = (x, -y, z), d/dx = d/dx_image S
                fy = -g if flip_a[s] else g
                for r in range(3):
                    jp[i, r, ca, 0] -= g * d1[r, 0]
                    jp[i, r, ca, 1] -= fy * d1[r, 1]
                    jp[i, r, ca, 2] -= g * d1[r, 2]
            if cb >= 0:
                fy = -g if flip_b[s] else g
                for r in range(3):
                    jp[i, r, cb, 0] -= g * d2[r, 0]
                    jp[i, r, cb, 1] -= fy * d2[r, 1]
                    jp[i, r, cb, 2] -= g * d2[r, 2]
        jx[i] = sx
    return jx, jp


def velocity_geometry_jacobian(
    points: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    gamma: np.ndarray,
    col_a: np.ndarray,
    col_b: np.ndarray,
    n_cols: int,
    skip: np.ndarray | None = None,
    core_radius: float = 1e-6,
    image_a: np.ndarray | None = None,
    image_b: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Derivatives of the velocity u(p_i) induced by segments a->b of circulation gamma.

    Returns ``(J_p, J_g)``: J_p (P, 3, 3) = du(p_i)/dp_i, and J_g (P, 3, n_cols, 3) =
    du(p_i)/d(x_k), x_k the movable points the segment ends are attached to (segment s has its
    start on point ``col_a[s]`` and its end on ``col_b[s]``; -1 for a fixed end). ``skip[i]``:
    a segment left out for point i (the segment whose own mid-point p_i is). ``image_a[s]``
    (``image_b[s]``): the start (end) rides on the mirror image (x, -y, z) of its point, so its
    derivative is folded onto the point (column y negated).
    """
    points = np.atleast_2d(np.asarray(points, dtype=np.float64))
    skip = np.full(len(points), -1, np.int64) if skip is None else np.asarray(skip, np.int64)
    if len(a) == 0:
        return np.zeros((len(points), 3, 3)), np.zeros((len(points), 3, n_cols, 3))
    no = np.zeros(len(a), np.bool_)
    with numba_threads_for(JACOBIAN_COST * len(points) * len(a)):
        return _velocity_geometry_jacobian(
            np.ascontiguousarray(points),
            np.ascontiguousarray(a, dtype=np.float64),
            np.ascontiguousarray(b, dtype=np.float64),
            np.ascontiguousarray(gamma, dtype=np.float64),
            np.ascontiguousarray(col_a, dtype=np.int64),
            np.ascontiguousarray(col_b, dtype=np.int64),
            no if image_a is None else np.ascontiguousarray(image_a, dtype=np.bool_),
            no if image_b is None else np.ascontiguousarray(image_b, dtype=np.bool_),
            skip,
            int(n_cols),
            float(core_radius) ** 2,
        )


# ---------------------------------------------------------------------------------------------
# ring grids: vertex-shared evaluation (same law, same core, one square root per vertex)
#
# On an (M, N) grid of rings every vertex ends up to four segments. Per target point the vector
# r = p - x_v and |r| are formed once per vertex; each segment then takes its two ends' values,
# so a segment costs one division and about half a square root instead of two. Segments are
# ordered as ``lattice.ring_segments``: spanwise on lines i = 0..M, then chordwise on j = 0..N,
# each spanwise line padded by a zero-weight pseudo-segment (i, N) -> (i + 1, 0), so that a
# grid's spanwise and its chordwise segments are each one stretch of vertices: two long
# vectorised loops a grid, not 2M + 1 short ones (1.16x on the 16 x 64 + 160-row benchmark).


@dataclass(frozen=True)
class RingGrids:
    """Vertices of ring grids (an image in y = 0 is a grid of its own) and their segments in
    ``ring_segments`` order (spanwise lines padded, ``_pad_spanwise``), with the per-segment
    constants of ``_segment_factor``."""

    vx: NDArray[np.float64]  # (V,) vertices of all grids, row-major per grid
    vy: NDArray[np.float64]
    vz: NDArray[np.float64]
    layout: NDArray[np.int64]  # (G, 5): first vertex, M, N, first segment, first ring
    r0x: NDArray[np.float64]  # (S,) b - a
    r0y: NDArray[np.float64]
    r0z: NDArray[np.float64]
    core_den: NDArray[np.float64]  # (S,) max(r_c^2, 1e-12 |r0|^2) |r0|^2
    on_line: NDArray[np.float64]  # (S,) ON_LINE |r0|^4
    weight: NDArray[np.float64]  # (S,) 1; -1 on an image (segments run reversed); 0 in y = 0
    ring_col: NDArray[np.int64]  # (rings of all grids,) column each ring's strength goes to
    row_col: NDArray[np.int64]  # (ring rows of all grids,) column of a row's first ring when
    # the row's rings sit on consecutive columns, else -1
    source: NDArray[np.int64]  # (G,) the grid given to ``ring_grids`` each packed grid is
    n_plain: int  # segments the segment-list kernel evaluates for the same lattice

    @property
    def n_segments(self) -> int:
        return len(self.r0x)


def ring_grids(
    zetas: Sequence[NDArray],
    mirrors: Sequence[bool],
    core_radius: float,
    ring_cols: Sequence[NDArray] | None = None,
) -> RingGrids:
    """Pack grids of ring corners (M+1, N+1, 3) (with their images when mirrored) for the
    vertex-shared kernels; ``ring_cols[k]`` (M, N): the column of each ring (default: numbered
    grid by grid, row-major)."""
    core2 = float(core_radius) ** 2
    verts, layout, segs, wts, cols, rows, source = [], [], [], [], [], [], []
    nv = ns = nr = col0 = n_plain = 0
    for k, (zeta, mirror) in enumerate(zip(zetas, mirrors, strict=True)):
        zeta = np.asarray(zeta, dtype=np.float64)
        m, n = zeta.shape[0] - 1, zeta.shape[1] - 1
        if ring_cols is None:
            col = col0 + np.arange(m * n)
            col0 += m * n
        else:
            col = np.asarray(ring_cols[k], dtype=np.int64).ravel()
        keep = _off_mirror_plane(zeta) if mirror else np.ones((2 * m + 1) * n + m)
        n_plain += int(keep.sum()) * (2 if mirror else 1)
        row_col = _row_columns(col, m, n)
        for (z, sides), w in zip(_images(zeta, mirror), (1.0, -1.0), strict=False):
            verts.append(z)
            layout.append((nv, m, n, ns, nr))
            segs.append(sides)
            wts.append(_pad_spanwise(w * keep, m, n))
            cols.append(col)
            rows.append(row_col)
            source.append(k)
            nv += (m + 1) * (n + 1)
            ns += (2 * m + 1) * (n + 1)
            nr += m * n
    v = np.concatenate(verts) if verts else np.zeros((0, 3))
    r0 = np.concatenate(segs) if segs else np.zeros((0, 3))
    l2 = np.einsum("si,si->s", r0, r0)
    return RingGrids(
        *split_xyz(v),
        np.array(layout, dtype=np.int64).reshape(-1, 5),
        *split_xyz(r0),
        np.maximum(core2, 1e-12 * l2) * l2,
        ON_LINE * l2 * l2,
        np.concatenate(wts) * (l2 > 0.0) if wts else np.zeros(0),  # a point has no induction
        np.concatenate(cols).astype(np.int64) if cols else np.zeros(0, np.int64),
        np.concatenate(rows).astype(np.int64) if rows else np.zeros(0, np.int64),
        np.array(source, dtype=np.int64),
        n_plain,
    )


def _images(zeta: NDArray, mirror: bool) -> list[tuple[NDArray, NDArray]]:
    """(vertices (V, 3), padded sides b - a) of a grid of corners and, when mirrored, of its
    image in y = 0 (``ring_grids``' order)."""
    side_span, side_chord = zeta[:, 1:] - zeta[:, :-1], zeta[1:] - zeta[:-1]  # b - a
    out = [(zeta.reshape(-1, 3), _padded_sides(side_span, side_chord))]
    if mirror:
        flip = [1.0, -1.0, 1.0]
        sides = _padded_sides(side_span * flip, side_chord * flip)
        out.append(((zeta * flip).reshape(-1, 3), sides))
    return out


class RingPacking:
    """``ring_grids`` (default ring columns) of lattices of one topology asked again and again
    (a step's passes, a run's steps): the layout, columns and weights packed once and kept
    while the grids' shapes and mirrors, their segments in y = 0 and their zero-length ones
    are unchanged; the geometry packed each call as ``ring_grids`` packs it (the same arrays,
    bit for bit). A call at another ``core_radius`` (m) packs anew for it: the packed cores
    are the radius's."""

    def __init__(self, core_radius: float):
        self.core2 = float(core_radius) ** 2
        self.core_radius = core_radius
        self.key: tuple | None = None  # shapes, mirrors and the y = 0 segments packed for
        self.grids: RingGrids | None = None
        self.has_length: NDArray | None = None  # the packed segments' |b - a| > 0

    def __call__(self, zetas: Sequence[NDArray], mirrors: Sequence[bool],
                 core_radius: float | None = None) -> RingGrids:  # fmt: skip
        if core_radius is not None and core_radius != self.core_radius:
            self.__init__(core_radius)
        zetas = [np.asarray(z, dtype=np.float64) for z in zetas]
        key = tuple(
            (z.shape, bool(m), _off_mirror_plane(z).tobytes() if m else b"")
            for z, m in zip(zetas, mirrors, strict=True)
        )
        images = [p for z, m in zip(zetas, mirrors, strict=True) for p in _images(z, m)]
        v = np.concatenate([p[0] for p in images]) if images else np.zeros((0, 3))
        r0 = np.concatenate([p[1] for p in images]) if images else np.zeros((0, 3))
        l2 = np.einsum("si,si->s", r0, r0)
        has_length = l2 > 0.0
        if key != self.key or not np.array_equal(has_length, self.has_length):
            self.grids = ring_grids(zetas, mirrors, self.core_radius)
            self.key, self.has_length = key, has_length
            return self.grids
        return replace(
            self.grids,
            vx=np.ascontiguousarray(v[:, 0]),
            vy=np.ascontiguousarray(v[:, 1]),
            vz=np.ascontiguousarray(v[:, 2]),
            r0x=np.ascontiguousarray(r0[:, 0]),
            r0y=np.ascontiguousarray(r0[:, 1]),
            r0z=np.ascontiguousarray(r0[:, 2]),
            core_den=np.maximum(self.core2, 1e-12 * l2) * l2,
            on_line=ON_LINE * l2 * l2,
        )


def _off_mirror_plane(zeta: NDArray) -> NDArray:
    """1.0 for each of a grid's segments (``ring_segments`` order) off the plane y = 0, else
    0.0: ``lattice.in_mirror_plane`` from the corners, without building the segment list."""
    first = max(np.abs(zeta[:, :-1]).max(initial=0.0), np.abs(zeta[:-1]).max(initial=0.0))
    on = np.abs(zeta[..., 1]) <= 1e-12 * max(1.0, float(first))  # as in_mirror_plane's scale
    span = on[:, :-1] & on[:, 1:]
    chord = on[:-1] & on[1:]
    return (~np.concatenate([span.reshape(-1), chord.reshape(-1)])).astype(float)


def _padded_sides(side_span: NDArray, side_chord: NDArray) -> NDArray:
    """The sides b - a of a grid's spanwise (M+1, N, 3) and chordwise (M, N+1, 3) segments in
    ``_pad_spanwise`` order (a zero after each spanwise line), written in one array."""
    (m1, n, _), (m, n1, _) = side_span.shape, side_chord.shape
    out = np.empty((m1 * n1 + m * n1, 3))
    span = out[: m1 * n1].reshape(m1, n1, 3)
    span[:, :n] = side_span
    span[:, n] = 0.0
    out[m1 * n1 :] = side_chord.reshape(-1, 3)
    return out


def _pad_spanwise(x: NDArray, m: int, n: int) -> NDArray:
    """Per-segment values in ``ring_segments`` order with a zero after each spanwise line's n
    (the pseudo-segment (r, n) -> (r + 1, 0), weight 0): the spanwise lines then run on as one
    stretch of vertices, like the chordwise ones."""
    x = np.asarray(x, dtype=np.float64)
    span = x[: (m + 1) * n].reshape(m + 1, n, *x.shape[1:])
    pad = np.zeros((m + 1, 1, *x.shape[1:]))
    return np.concatenate([np.concatenate([span, pad], axis=1).reshape(-1, *x.shape[1:]),
                           x[(m + 1) * n :]])  # fmt: skip


def _row_columns(col: NDArray, m: int, n: int) -> NDArray:
    """Per ring row, the column of its first ring if the row's rings are on consecutive
    columns, else -1."""
    grid = np.asarray(col, dtype=np.int64).reshape(m, n)
    if n == 0:
        return np.zeros(m, np.int64)
    run = np.all(grid == grid[:, :1] + np.arange(n), axis=1)
    return np.where(run, grid[:, 0], -1)


@njit(inline="always", fastmath=_FM)
def _vertex_vectors(px, py, pz, vx, vy, vz, rx, ry, rz, rn):
    """r = p - x_v and |r| (+ tiny, as _segment_factor) for every vertex."""
    for v in range(vx.shape[0]):
        x = px - vx[v]
        y = py - vy[v]
        z = pz - vz[v]
        rx[v] = x
        ry[v] = y
        rz[v] = z
        rn[v] = np.sqrt(x * x + y * y + z * z) + _TINY


@njit(inline="always", fastmath=_FM)
def _shared_factor(r1x, r1y, r1z, n1, r2x, r2y, r2z, n2, core_den, on_line, gk):
    """(k, r1 x r2) of ``_segment_factor`` from the ends' precomputed vectors and norms, k
    scaled by gk (the segment's circulation / (4 pi)). With r0 = r1 - r2, t = r1 . r2,
    r0 . (r1/|r1| - r2/|r2|) = (|r1| + |r2|)(|r1||r2| - t) / (|r1||r2|) and |r1 x r2|^2 =
    (|r1||r2| - t)(|r1||r2| + t), so outside the core k = (|r1| + |r2|) / (|r1||r2| (|r1||r2|
    + t)), the classical form: no r0 and one dot product (19 multiply-type operations a
    segment in the assembly, not 23: 1.13x), and no cancellation far away."""
    cx = r1y * r2z - r1z * r2y
    cy = r1z * r2x - r1x * r2z
    cz = r1x * r2y - r1y * r2x
    c2 = cx * cx + cy * cy + cz * cz
    nn = n1 * n2
    t = r1x * r2x + r1y * r2y + r1z * r2z
    outside = c2 >= core_den
    num = (n1 + n2) * (1.0 if outside else nn - t)
    den = nn * (nn + t if outside else core_den) + _TINY
    k = gk * num / den
    k = 0.0 if c2 < on_line else k  # on the line to round-off: no induction (not core noise)
    return k, cx, cy, cz


# A row is evaluated a sweep of SWEEP segments at a time in the classical form outside the core
# without its selects (a compare, two blends and the on-line mask: 4 of 23 multiply-pipe
# operations a vector, 1.2x); the segments whose core holds the point are flagged and, in a
# sweep that has one, added by ``_shared_factor`` itself: the old kernel's value, segment for
# segment (a flat wake's points on its chordwise lines flag every sweep of its chordwise
# stretch: a scan of SWEEP flags and the few flagged segments, not a second pass).
SWEEP = 512


@njit(inline="always", fastmath=_FM)
def _outside_factor(r1x, r1y, r1z, n1, r2x, r2y, r2z, n2, core_den, gk):
    """(k, r1 x r2, flag) of ``_shared_factor`` outside the core: k = 0 and flag 1 where the
    point is inside it (|r1 x r2|^2 < core_den), the outside form unchanged."""
    cx = r1y * r2z - r1z * r2y
    cy = r1z * r2x - r1x * r2z
    cz = r1x * r2y - r1y * r2x
    inside = cx * cx + cy * cy + cz * cz < core_den
    nn = n1 * n2
    t = r1x * r2x + r1y * r2y + r1z * r2z
    k = gk * (n1 + n2) / (nn * (nn + t) + _TINY)
    return (0.0 if inside else k), cx, cy, cz, (1.0 if inside else 0.0)


@njit(inline="always", fastmath=_FM)
def _flagged(flag, idx):
    """Indices of the nonzero flags in idx[:n]; returns n (a scalar loop: few are set)."""
    n = 0
    for j in range(flag.shape[0]):
        if flag[j] != 0.0:
            idx[n] = j
            n += 1
    return n


@njit(inline="always", fastmath=_FM)
def _factor_at(r1x, r1y, r1z, n1, r2x, r2y, r2z, n2, core_den, on_line, gk, j):
    """``_shared_factor`` of segment j of a sweep's views."""
    return _shared_factor(
        r1x[j], r1y[j], r1z[j], n1[j], r2x[j], r2y[j], r2z[j], n2[j], core_den[j], on_line[j], gk[j]
    )


@njit(inline="always", fastmath=_FM)
def _sweep_velocity(r1x, r1y, r1z, n1, r2x, r2y, r2z, n2, core_den, gk, flag):
    """Sum of k_j (r1 x r2)_j over a sweep outside the cores (``_outside_factor``), flag[j]
    set for the others; returns the sum and the number flagged."""
    ux = 0.0
    uy = 0.0
    uz = 0.0
    hits = 0.0
    for j in range(gk.shape[0]):
        k, cx, cy, cz, f = _outside_factor(
            r1x[j], r1y[j], r1z[j], n1[j], r2x[j], r2y[j], r2z[j], n2[j], core_den[j], gk[j]
        )
        flag[j] = f
        hits += f
        ux += k * cx
        uy += k * cy
        uz += k * cz
    return ux, uy, uz, hits


@njit(fastmath=_FM)  # the rare path as a call, not inlined at each sweep: 0.7x the compile
def _cored_velocity(r1x, r1y, r1z, n1, r2x, r2y, r2z, n2, core_den, on_line, gk, flag, idx):
    """Sum of k_j (r1 x r2)_j (``_shared_factor``) over a sweep's flagged segments."""
    ux = 0.0
    uy = 0.0
    uz = 0.0
    for q in range(_flagged(flag, idx)):
        k, cx, cy, cz = _factor_at(r1x, r1y, r1z, n1, r2x, r2y, r2z, n2, core_den, on_line, gk,
                                   idx[q])  # fmt: skip
        ux += k * cx
        uy += k * cy
        uz += k * cz
    return ux, uy, uz


@njit(inline="always", fastmath=_FM)
def _row_velocity(r1x, r1y, r1z, n1, r2x, r2y, r2z, n2, core_den, on_line, gk, flag, idx):
    """Sum over a row of segments a_j -> b_j (row views of their ends' vectors) of
    k_j (r1 x r2)_j (``_shared_factor``), a sweep at a time (flag, idx: SWEEP scratch)."""
    ux = 0.0
    uy = 0.0
    uz = 0.0
    for j0 in range(0, gk.shape[0], SWEEP):
        j1 = min(j0 + SWEEP, gk.shape[0])
        x, y, z, hits = _sweep_velocity(
            r1x[j0:j1], r1y[j0:j1], r1z[j0:j1], n1[j0:j1],
            r2x[j0:j1], r2y[j0:j1], r2z[j0:j1], n2[j0:j1], core_den[j0:j1], gk[j0:j1], flag,
        )  # fmt: skip
        if hits > 0.0:
            cx, cy, cz = _cored_velocity(
                r1x[j0:j1], r1y[j0:j1], r1z[j0:j1], n1[j0:j1],
                r2x[j0:j1], r2y[j0:j1], r2z[j0:j1], n2[j0:j1],
                core_den[j0:j1], on_line[j0:j1], gk[j0:j1], flag[: j1 - j0], idx,
            )  # fmt: skip
            x += cx
            y += cy
            z += cz
        ux += x
        uy += y
        uz += z
    return ux, uy, uz


@njit(inline="always", fastmath=_FM)
def _grid_row(rx, ry, rz, rn, a, b, s, e, core_den, on_line, gk, flag, idx):
    """Velocity sum of segments s..s+e with ends a.. -> b.. (views: the loop vectorises)."""
    return _row_velocity(
        rx[a : a + e], ry[a : a + e], rz[a : a + e], rn[a : a + e],
        rx[b : b + e], ry[b : b + e], rz[b : b + e], rn[b : b + e],
        core_den[s : s + e], on_line[s : s + e], gk[s : s + e], flag, idx,
    )  # fmt: skip


@njit(inline="always", fastmath=_FM)
def _grid_point(rx, ry, rz, rn, layout, core_den, on_line, gk, flag, idx):
    """Velocity of all packed grids at one point (vertex vectors rx.. filled): per grid one
    stretch of spanwise segments (r, j) -> (r, j + 1), padded lines, and one of chordwise
    (r, j) -> (r + 1, j) (``_stretch``)."""
    ux = 0.0
    uy = 0.0
    uz = 0.0
    for g in range(layout.shape[0]):
        for chordwise in range(2):  # a loop, not two inlined copies: compiled in 0.6x the time
            b, s, e = _stretch(layout, g, chordwise)
            x, y, z = _grid_row(rx, ry, rz, rn, layout[g, 0], b, s, e, core_den, on_line, gk,
                                flag, idx)  # fmt: skip
            ux += x
            uy += y
            uz += z
    return ux, uy, uz


@njit(inline="always")
def _stretch(layout, g, chordwise):
    """(first end vertex, first segment, length) of grid g's spanwise stretch (r, j) ->
    (r, j + 1), padded lines, or (chordwise = 1) of its chordwise one (r, j) -> (r + 1, j);
    both start at the grid's first vertex."""
    v0, m, n, s0 = layout[g, 0], layout[g, 1], layout[g, 2], layout[g, 3]
    span = (m + 1) * (n + 1) - 1
    if chordwise:
        return v0 + n + 1, s0 + span + 1, m * (n + 1)
    return v0 + 1, s0, span


@njit(parallel=True, cache=True, fastmath=_FM)
def _grid_induced_velocity(px, py, pz, vx, vy, vz, layout, core_den, on_line, gk, slots, block,
                           counter):  # fmt: skip
    """(P, 3) velocity at the points; each of ``slots`` threads claims ``block`` points at a
    time from ``counter`` (``parallel.claim``), its scratch allocated once."""
    n_p = px.shape[0]
    n_v = vx.shape[0]
    out = np.zeros((n_p, 3))
    for _ in prange(slots):  # one slot a thread (numba's static schedule)
        rx = np.empty(n_v)
        ry = np.empty(n_v)
        rz = np.empty(n_v)
        rn = np.empty(n_v)
        flag = np.empty(SWEEP)
        idx = np.empty(SWEEP, np.int64)
        i0, i1 = claim(counter, block, n_p)
        while i0 < n_p:
            for i in range(i0, i1):
                _vertex_vectors(px[i], py[i], pz[i], vx, vy, vz, rx, ry, rz, rn)
                ux, uy, uz = _grid_point(rx, ry, rz, rn, layout, core_den, on_line, gk, flag, idx)
                out[i, 0] = ux
                out[i, 1] = uy
                out[i, 2] = uz
            i0, i1 = claim(counter, block, n_p)
    return out


@njit(inline="always", fastmath=_FM)
def _row_washes(rx, ry, rz, rn, a, b, s, e, core_den, on_line, gk, ex, ey, ez, w, flag, idx):
    """Normal washes w[j] = k_j (r1 x r2)_j . e (``_shared_factor``) of the segments s + j with
    ends a + j -> b + j, j < e, a sweep at a time (as ``_row_velocity``)."""
    for j0 in range(0, e, SWEEP):
        j1 = min(j0 + SWEEP, e)
        _wash_views(
            rx[a + j0 : a + j1], ry[a + j0 : a + j1], rz[a + j0 : a + j1], rn[a + j0 : a + j1],
            rx[b + j0 : b + j1], ry[b + j0 : b + j1], rz[b + j0 : b + j1], rn[b + j0 : b + j1],
            core_den[s + j0 : s + j1], on_line[s + j0 : s + j1], gk[s + j0 : s + j1],
            ex, ey, ez, w[j0:j1], flag[: j1 - j0], idx,
        )  # fmt: skip


@njit(inline="always", fastmath=_FM)
def _wash_views(r1x, r1y, r1z, n1, r2x, r2y, r2z, n2, core_den, on_line, gk,
                ex, ey, ez, w, flag, idx):  # fmt: skip
    """``_row_washes`` of one sweep on views: indices from 0 need no wrap-around test, so the
    loop vectorises with plain loads (offset indices made it gather, 3x slower); outside the
    cores first (``_outside_factor``), then the flagged segments by ``_shared_factor``."""
    hits = 0.0
    for j in range(w.shape[0]):
        k, cx, cy, cz, f = _outside_factor(
            r1x[j], r1y[j], r1z[j], n1[j], r2x[j], r2y[j], r2z[j], n2[j], core_den[j], gk[j]
        )
        flag[j] = f
        hits += f
        w[j] = k * (cx * ex + cy * ey + cz * ez)
    if hits > 0.0:
        for q in range(_flagged(flag, idx)):
            j = idx[q]
            k, cx, cy, cz = _factor_at(r1x, r1y, r1z, n1, r2x, r2y, r2z, n2, core_den, on_line,
                                       gk, j)  # fmt: skip
            w[j] = k * (cx * ex + cy * ey + cz * ez)


@njit(inline="always", fastmath=_FM)
def _add_ring_washes(lead, trail, chord_right, chord_left, dst):
    """dst[j] += wash of ring j of a row: + lead[j] - trail[j] + chord_right[j] - chord_left[j]
    (views from 0: vectorises)."""
    for j in range(dst.shape[0]):
        dst[j] += lead[j] - trail[j] + chord_right[j] - chord_left[j]


@njit(inline="always", fastmath=_FM)
def _set_ring_washes(lead, trail, chord_right, chord_left, dst):
    """``_add_ring_washes`` for a row whose columns no grid before has written: a store."""
    for j in range(dst.shape[0]):
        dst[j] = lead[j] - trail[j] + chord_right[j] - chord_left[j]


@njit(parallel=True, cache=True, fastmath=_FM)
def _grid_normalwash(
    px, py, pz, normals, vx, vy, vz, layout, core_den, on_line, gk,
    ring_col, row_col, first, out, slots, edges, counter,
):  # fmt: skip
    """Fill out (P, n_cols), a point's row at a time (``_point_washes``), each of ``slots``
    threads a block of rows (``edges``) at a time claimed from ``counter``
    (``parallel.claim_block``)."""
    n_v = vx.shape[0]
    n_p = px.shape[0]
    for _ in prange(slots):  # one slot a thread (numba's static schedule)
        rx = np.empty(n_v)
        ry = np.empty(n_v)
        rz = np.empty(n_v)
        rn = np.empty(n_v)
        w = np.empty(gk.shape[0])
        flag = np.empty(SWEEP)
        idx = np.empty(SWEEP, np.int64)
        i0, i1 = claim_block(counter, edges)
        while i0 < n_p:
            for i in range(i0, i1):
                _point_washes(px[i], py[i], pz[i], normals[i, 0], normals[i, 1], normals[i, 2],
                              vx, vy, vz, layout, core_den, on_line, gk, ring_col, row_col,
                              first, rx, ry, rz, rn, w, flag, idx, out[i])  # fmt: skip
            i0, i1 = claim_block(counter, edges)
    return out


@njit(inline="always", fastmath=_FM)
def _point_washes(px, py, pz, ex, ey, ez, vx, vy, vz, layout, core_den, on_line, gk, ring_col,
                  row_col, first, rx, ry, rz, rn, w, flag, idx, row):  # fmt: skip
    """One point p's row of the normal-wash matrix (normal e): each segment's wash once (two
    stretches a grid, as ``_grid_point``), then each ring's four, a row of rings at a time
    (``_ring_rows``)."""
    _vertex_vectors(px, py, pz, vx, vy, vz, rx, ry, rz, rn)
    if first.sum() == 0:
        row[:] = 0.0
    q_row = 0
    for g in range(layout.shape[0]):
        m, n, s0 = layout[g, 1], layout[g, 2], layout[g, 3]
        for chordwise in range(2):  # a loop, not two inlined copies (as _grid_point)
            b, s, e = _stretch(layout, g, chordwise)
            _row_washes(rx, ry, rz, rn, layout[g, 0], b, s, e, core_den, on_line,
                        gk, ex, ey, ez, w[s:], flag, idx)  # fmt: skip
        _ring_rows(w, s0, s0 + (m + 1) * (n + 1), m, n, layout[g, 4], q_row, ring_col, row_col,
                   first[g], row)  # fmt: skip
        q_row += m


@njit(inline="always", fastmath=_FM)
def _ring_rows(w, s0, sc, m, n, q0, q_row, ring_col, row_col, first, row):
    """Ring washes of a grid's m rows of n rings into row: ring (r, j) = + span (r, j) - span
    (r + 1, j) + chord (r, j + 1) - chord (r, j); stored where first, else added. A grid whose
    rows all sit on consecutive columns runs one branch-free loop of rows (the test hoisted out
    by hand: 1.33x the whole kernel on the benchmark's wake, same sums)."""
    if m > 0 and row_col[q_row : q_row + m].min() >= 0:
        if first:
            for r in range(m):
                lead, trail, chord, c0 = _ring_row_views(w, s0, sc, n, r, row_col[q_row + r])
                _set_ring_washes(lead, trail, chord[1:], chord, row[c0 : c0 + n])
        else:
            for r in range(m):
                lead, trail, chord, c0 = _ring_row_views(w, s0, sc, n, r, row_col[q_row + r])
                _add_ring_washes(lead, trail, chord[1:], chord, row[c0 : c0 + n])
        return
    for r in range(m):
        lead, trail, chord, c0 = _ring_row_views(w, s0, sc, n, r, row_col[q_row + r])
        if c0 >= 0 and first:  # the row's rings on consecutive columns: contiguous
            _set_ring_washes(lead, trail, chord[1:], chord, row[c0 : c0 + n])
        elif c0 >= 0:
            _add_ring_washes(lead, trail, chord[1:], chord, row[c0 : c0 + n])
        else:
            for j in range(n):
                c = ring_col[q0 + r * n + j]
                wash = lead[j] - trail[j] + chord[j + 1] - chord[j]
                row[c] = wash if first else row[c] + wash


@njit(inline="always")
def _ring_row_views(w, s0, sc, n, r, c0):
    """Views of ring row r's washes: its leading and trailing spanwise lines (n each), its
    chordwise segments (n + 1), and c0 (the column of its first ring) passed through."""
    lead = w[s0 + r * (n + 1) : s0 + r * (n + 1) + n]
    trail = w[s0 + (r + 1) * (n + 1) : s0 + (r + 1) * (n + 1) + n]
    chord = w[sc + r * (n + 1) : sc + (r + 1) * (n + 1)]
    return lead, trail, chord, c0


def grid_induced_velocity(points: NDArray, grids: RingGrids, gamma: Sequence[NDArray]) -> NDArray:
    """Velocity (P, 3) induced at points by ring grids of strengths gamma[k] (M, N) (one per
    grid given to ``ring_grids``; an image carries its grid's): Eq. (10.115) summed per ring."""
    points = np.atleast_2d(points)
    g = _segment_strengths(grids, gamma)
    if grids.n_segments == 0 or len(points) == 0:
        return np.zeros((len(points), 3))
    with numba_threads_for(len(points) * grids.n_plain):
        return _grid_induced_velocity(
            *split_xyz(points), grids.vx, grids.vy, grids.vz, grids.layout,
            grids.core_den, grids.on_line, FOUR_PI_INV * grids.weight * g,
            *claims(len(points), grids.n_plain),
        )  # fmt: skip


def _segment_strengths(grids: RingGrids, gamma: Sequence[NDArray]) -> NDArray:
    """Net circulation of every packed segment: the difference of the rings either side."""
    out, done = [], {}  # an image carries its grid's strengths: each grid's computed once
    for (_, m, n, _, _), k in zip(grids.layout, grids.source, strict=True):
        if k in done:
            out.append(done[k])
            continue
        G = np.zeros((m + 2, n + 2))
        G[1:-1, 1:-1] = np.asarray(gamma[k], dtype=np.float64).reshape(m, n)
        span = G[1:, 1:-1] - G[:-1, 1:-1]  # line i: + ring (i, j) - ring (i - 1, j)
        chord = G[1:-1, :-1] - G[1:-1, 1:]  # line j: + ring (i, j - 1) - ring (i, j)
        done[k] = _pad_spanwise(np.concatenate([span.ravel(), chord.ravel()]), m, n)
        out.append(done[k])
    return np.concatenate(out) if out else np.zeros(0)


# ---------------------------------------------------------------------------------------------
# mixed precision: the vertex-shared velocity in float32 (8 AVX2 lanes, not 4), each segment's
# term accumulated per point in float64, with an a-posteriori bound on its error
#
# Unit roundoff u = 2^-24; every float32 operation rounds with relative error <= u (an FMA once),
# a dot product of 3 within gamma_3 |x||y| (any order), a cross product's components within
# gamma_2 (|ab| + |cd|). With r1, r2 the float64 vertex vectors of a segment's ends rounded to
# float32 (relative u), r0 = b - a its float64 side rounded (u), c = r0 x r1 (= r1 x r2 exactly),
# t = r1 . r2, nn = |r1||r2|, k0 = (|r1| + |r2|) / (nn (nn + t)) (``_shared_factor``'s classical
# form, no core) and g the segment's circulation / (4 pi) rounded (u), to first order in u:
#
#   (M1) |r1|' = |r1| (1 + a), |a| <= 3.5 u;   |c' - c| <= (2 + 2 sqrt 2) u |r0| |r1|;
#        |t' - t| <= 5 u nn;   nn' = nn (1 + b), |b| <= 8 u;
#   (M2) with t' >= 0 (so t >= -5 u nn, nn + t >= (1 - 5 u) nn): (nn + t)' within 14 u, the
#        denominator nn (nn + t) within 23 u, the numerator within 4.5 u, k0' within 28.5 u, and
#        g k0 within 31.5 u;
#   (M3) the term |(g k0 c)' - g k0 c| <= |g| k0 (31.5 u |c'| + |c' - c|) <= 36.4 u |g| k0 |r0| |r1|
#        (|c| <= |r0||r1|); its conversion to float64 is exact and the float64 sum's error, about
#        1e-16 n of the sum of |terms|, is 1e-8 of that at n = 1e5 terms;
#   (M4) the float64 kernel's core (``_shared_factor``) changes a segment's term only where
#        |c|^2 < core_den = max(r_c^2, 1e-12 |r0|^2) |r0|^2 (the on-line zero included), where the
#        cored term is smaller than the plain one, so by at most |g| k0 |c| < |g| k0 sqrt(core_den).
#
#   (M5) the terms are added four at a time in float32 before the float64 sum: within gamma_3
#        of their |terms|, each at most |g| k0 |r0| |r1| (1 + 37 u), so 3 / 40 of the sum below.
#
# So at each point |v' - v| <= (1 + 3/40) sum_s k0_s |g_s| |r0_s| (e_rel |r1_s| + rho), e_rel =
# F32_TERM_ERR (40 u: the 36.4 of (M3) with room for the second-order terms) and rho the largest
# sqrt(core_den) / |r0| (so C_s of (M4) <= rho |g_s| |r0_s|); the kernel sums it in float32 from
# its own k0', |r1|' (within 35 u) over n terms (gamma_n), so the bound returned is that sum
# times (1 + 3/40 + 64 u + 2 n u). A point where some weighted segment has t' < 0 (the point
# sees it at more than 90 degrees: (M2) fails) or where a value is not finite is summed in
# float64 (``grid_induced_velocity_mixed``), as is one whose bound exceeds the caller's
# allowance. (The model assumes no underflow: float32's normal range starts at
# 1.2e-38, far below the terms of a lattice in metres.)
U32 = 2.0**-24
F32_TERM_ERR = 40.0 * U32
_FM32 = {"reassoc", "contract", "nsz"}  # no arcp: IEEE divisions and square roots (M2)


@njit(inline="always", fastmath=_FM32)
def _vertex_vectors32(px, py, pz, vx, vy, vz, rx, ry, rz, rn):
    """r = p - x_v in float64 rounded to float32, and |r| in float32, for every vertex."""
    for v in range(vx.shape[0]):
        rx[v] = np.float32(px - vx[v])
        ry[v] = np.float32(py - vy[v])
        rz[v] = np.float32(pz - vz[v])
    for v in range(vx.shape[0]):  # a float32 loop of its own: 8 lanes (with the above, 4)
        rn[v] = np.sqrt(rx[v] * rx[v] + ry[v] * ry[v] + rz[v] * rz[v])


@njit(inline="always", fastmath=_FM32)
def _terms32(r1x, r1y, r1z, n1, r2x, r2y, r2z, n2, r0x, r0y, r0z, gk, el, e_rel, rho, tx, ty, tz):
    """The float32 terms g k0 (r0 x r1) of a sweep of segments (views from 0) into tx, ty, tz
    (a loop of float32 only: 8 lanes), with the error bound's sum sum k0 |g| |r0| (e_rel |r1| +
    rho) (el = |g| |r0|) and the count of terms with t' el < 0 (the bound's premise t' >= 0
    broken where a segment has weight)."""
    err = np.float32(0.0)
    bad = np.float32(0.0)
    for j in range(gk.shape[0]):
        ax = r1x[j]
        ay = r1y[j]
        az = r1z[j]
        nn = n1[j] * n2[j]
        t = ax * r2x[j] + ay * r2y[j] + az * r2z[j]
        k0 = (n1[j] + n2[j]) / (nn * (nn + t))
        g = gk[j] * k0
        tx[j] = g * (r0y[j] * az - r0z[j] * ay)
        ty[j] = g * (r0z[j] * ax - r0x[j] * az)
        tz[j] = g * (r0x[j] * ay - r0y[j] * ax)
        err += k0 * el[j] * (e_rel * n1[j] + rho)
        bad += np.float32(1.0) if t * el[j] < np.float32(0.0) else np.float32(0.0)
    return err, bad


@njit(inline="always", fastmath=_FM32)
def _sum64(tx, ty, tz):
    """The float32 terms summed in float64, four at a time added in float32 first ((M5): a
    float32 loop of a quarter of the length, then the float64 one)."""
    h = tx.shape[0] // 4
    ux = 0.0
    uy = 0.0
    uz = 0.0
    x0, x1, x2, x3 = tx[:h], tx[h : 2 * h], tx[2 * h : 3 * h], tx[3 * h : 4 * h]  # views from 0
    y0, y1, y2, y3 = ty[:h], ty[h : 2 * h], ty[2 * h : 3 * h], ty[3 * h : 4 * h]
    z0, z1, z2, z3 = tz[:h], tz[h : 2 * h], tz[2 * h : 3 * h], tz[3 * h : 4 * h]
    for j in range(h):
        ux += np.float64((x0[j] + x1[j]) + (x2[j] + x3[j]))
        uy += np.float64((y0[j] + y1[j]) + (y2[j] + y3[j]))
        uz += np.float64((z0[j] + z1[j]) + (z2[j] + z3[j]))
    for j in range(4 * h, tx.shape[0]):
        ux += np.float64(tx[j])
        uy += np.float64(ty[j])
        uz += np.float64(tz[j])
    return ux, uy, uz


@njit(inline="always", fastmath=_FM32)
def _row_velocity32(rx, ry, rz, rn, a, b, s, e, r0x, r0y, r0z, gk, el, e_rel, rho, tx, ty, tz):
    """Velocity sum (float64), error bound sum and broken premises of segments s..s+e with
    ends a.. -> b.., a sweep at a time (as ``_row_velocity``)."""
    ux = 0.0
    uy = 0.0
    uz = 0.0
    err = 0.0
    bad = 0.0
    for j0 in range(0, e, SWEEP):
        m = min(SWEEP, e - j0)
        p, q, u = a + j0, b + j0, s + j0
        de, db = _terms32(
            rx[p : p + m], ry[p : p + m], rz[p : p + m], rn[p : p + m],
            rx[q : q + m], ry[q : q + m], rz[q : q + m], rn[q : q + m],
            r0x[u : u + m], r0y[u : u + m], r0z[u : u + m], gk[u : u + m], el[u : u + m],
            e_rel, rho, tx[:m], ty[:m], tz[:m],
        )  # fmt: skip
        x, y, z = _sum64(tx[:m], ty[:m], tz[:m])
        ux += x
        uy += y
        uz += z
        err += np.float64(de)
        bad += np.float64(db)
    return ux, uy, uz, err, bad


@njit(parallel=True, cache=True, fastmath=_FM32)
def _grid_induced_velocity32(px, py, pz, vx, vy, vz, layout, r0x, r0y, r0z, gk, el, e_rel, rho):
    """``_grid_induced_velocity`` in float32 terms (the block comment above): (P, 3) velocity,
    (P,) float32 sum of the error bound's terms and (P,) count of broken premises."""
    n_p = px.shape[0]
    n_v = vx.shape[0]
    out = np.zeros((n_p, 3))
    err = np.zeros(n_p)
    bad = np.zeros(n_p)
    for i in prange(n_p):
        rx = np.empty(n_v, np.float32)
        ry = np.empty(n_v, np.float32)
        rz = np.empty(n_v, np.float32)
        rn = np.empty(n_v, np.float32)
        _vertex_vectors32(px[i], py[i], pz[i], vx, vy, vz, rx, ry, rz, rn)
        tx = np.empty(SWEEP, np.float32)
        ty = np.empty(SWEEP, np.float32)
        tz = np.empty(SWEEP, np.float32)
        ux = 0.0
        uy = 0.0
        uz = 0.0
        e = 0.0
        nb = 0.0
        for g in range(layout.shape[0]):
            for chordwise in range(2):
                b, s, n = _stretch(layout, g, chordwise)
                x, y, z, de, db = _row_velocity32(rx, ry, rz, rn, layout[g, 0], b, s, n, r0x, r0y,
                                                  r0z, gk, el, e_rel, rho, tx, ty, tz)  # fmt: skip
                ux += x
                uy += y
                uz += z
                e += de
                nb += db
        out[i, 0] = ux
        out[i, 1] = uy
        out[i, 2] = uz
        err[i] = e
        bad[i] = nb
    return out, err, bad


def grid_induced_velocity_mixed(
    points: NDArray,
    grids: RingGrids,
    gamma: Sequence[NDArray],
    allowance: float,
    drop_front: bool = False,
    probe: NDArray | None = None,
    probe_share: float = 0.25,
) -> tuple[NDArray, NDArray]:
    """``grid_induced_velocity`` with float32 terms where their proven error bound (block
    comment above, (M1)-(M5)) is within ``allowance`` (m/s) at a point, float64 at the others;
    returns the velocity (P, 3) and the bound at each point (0 where float64 was used).
    ``drop_front``: without each grid's first spanwise line (a tier whose front line goes with
    the rows before it). ``probe``: indices of points evaluated first (the caller's likeliest
    to fail); if more than ``probe_share`` of them fall back, all points are summed in float64
    (a float32 pass and a float64 one over most points would cost more than float64 alone)."""
    points = np.atleast_2d(np.asarray(points, dtype=np.float64))
    g = _segment_strengths(grids, gamma)
    if grids.n_segments == 0 or len(points) == 0:
        return np.zeros((len(points), 3)), np.zeros(len(points))
    gk = FOUR_PI_INV * grids.weight * g
    if drop_front:
        for _, _, n, s0, _ in grids.layout:
            gk[s0 : s0 + n] = 0.0
    r0 = np.sqrt(grids.r0x**2 + grids.r0y**2 + grids.r0z**2)
    abs_gk = np.abs(gk)
    # (M3), (M4): E_s = e_rel |g| |r0|, C_s = |g| sqrt(core_den) <= rho |g| |r0|
    rho = float(np.max(np.sqrt(grids.core_den) / np.maximum(r0, 1e-300), initial=0.0))
    f32 = np.float32
    consts = (
        *(x.astype(f32) for x in (grids.r0x, grids.r0y, grids.r0z, gk, abs_gk * r0)),
        f32(F32_TERM_ERR),
        f32(rho * (1.0 + 2.0 * U32)),
    )
    px, py, pz = split_xyz(points)
    v, bound = np.empty((len(points), 3)), np.zeros(len(points))
    todo = np.ones(len(points), np.bool_)  # points left for float32
    if probe is not None and len(probe):
        probe = np.unique(np.asarray(probe, dtype=np.int64))
        ok = _mixed_pass(px, py, pz, grids, consts, allowance, probe, v, bound)
        todo[probe] = False
        if np.mean(~ok) > probe_share:
            todo[:], bound[:] = False, 0.0
            return _float64_pass(px, py, pz, grids, gk, np.arange(len(points)), v), bound
        if not ok.all():
            _float64_pass(px, py, pz, grids, gk, probe[~ok], v)
    idx = np.flatnonzero(todo)
    if len(idx):
        ok = _mixed_pass(px, py, pz, grids, consts, allowance, idx, v, bound)
        if not ok.all():
            _float64_pass(px, py, pz, grids, gk, idx[~ok], v)
    return v, bound


def _mixed_pass(px, py, pz, grids, consts, allowance, idx, v, bound) -> NDArray:
    """The float32 kernel at points idx into v and bound; returns, per point, whether its
    premise holds, its values are finite and its bound is within ``allowance`` (else its bound
    is set to 0: the caller sums it in float64)."""
    with numba_threads_for(len(idx) * grids.n_plain):
        vi, err, bad = _grid_induced_velocity32(px[idx], py[idx], pz[idx], grids.vx, grids.vy,
                                                grids.vz, grids.layout, *consts)  # fmt: skip
    b = err * (1.0 + 3.0 / 40.0 + 64.0 * U32 + 2.0 * grids.n_segments * U32)
    ok = (bad == 0.0) & np.isfinite(b) & np.isfinite(vi).all(axis=1) & (b <= allowance)
    v[idx], bound[idx] = vi, np.where(ok, b, 0.0)
    return ok


def _float64_pass(px, py, pz, grids, gk, idx, v) -> NDArray:
    """``_grid_induced_velocity`` at points idx into v (returned)."""
    with numba_threads_for(len(idx) * grids.n_plain):
        v[idx] = _grid_induced_velocity(px[idx], py[idx], pz[idx], grids.vx, grids.vy,
                                        grids.vz, grids.layout, grids.core_den, grids.on_line,
                                        gk, *claims(len(idx), grids.n_plain))  # fmt: skip
    return v


def grid_normalwash_influence(
    points: NDArray, normals: NDArray, grids: RingGrids, n_cols: int, out: NDArray | None = None
) -> NDArray:
    """Normal-wash influence (P, n_cols) of unit-strength rings of packed grids (their columns
    ``ring_col``), as ``normalwash_influence`` on the same lattice's segments; ``out``: a
    buffer to fill instead of a new matrix (``influence_out``)."""
    points = np.atleast_2d(points)
    if len(grids.ring_col) and not 0 <= grids.ring_col.min() <= grids.ring_col.max() < n_cols:
        raise ValueError(f"n_cols: got {n_cols}; expected more than the largest ring column "
                         f"{grids.ring_col.max()}")  # fmt: skip
    fresh = out is None  # a new matrix: claimed in huge pages (``parallel.output_claims``)
    out = influence_out(out, len(points), n_cols)
    if grids.n_segments == 0 or len(points) == 0:
        out[:] = 0.0
        return out
    with numba_threads_for(len(points) * grids.n_plain):
        return _grid_normalwash(
            *split_xyz(points), np.ascontiguousarray(normals, dtype=np.float64),
            grids.vx, grids.vy, grids.vz, grids.layout,
            grids.core_den, grids.on_line, FOUR_PI_INV * grids.weight, grids.ring_col,
            grids.row_col, _first_writers(grids, n_cols), out,
            *output_claims(out, grids.n_plain, fresh),
        )  # fmt: skip


def _first_writers(grids: RingGrids, n_cols: int) -> NDArray:
    """Per packed grid, 1 where its rings are the first to reach their columns, one ring a
    column, if those grids together write every column exactly once (then the kernel stores
    and need not zero the row first, 1.06x: an image and a wake on the trailing-edge columns
    add after their grid); else all 0 (zero the row, every grid adds)."""
    first = np.zeros(len(grids.layout), np.int64)
    seen = np.zeros(n_cols, np.bool_)
    covered = np.zeros(n_cols, np.int64)  # rings of first writers a column
    for g, (_, m, n, _, q0) in enumerate(grids.layout):
        cols = grids.ring_col[q0 : q0 + m * n]
        rings = np.bincount(cols, minlength=n_cols)
        if rings.max(initial=0) <= 1 and not seen[cols].any():
            first[g] = 1
            covered += rings
        seen[cols] = True
    return first if (covered == 1).all() else np.zeros_like(first)


# below this many evaluations the segment list is faster: packing the grids costs ~0.1 ms a
# grid in numpy calls (measured: SFW 10 x 4 with wake, 0.11 ms list against 0.31 ms grid); since
# the padded stretches the grid kernel is ahead from ~4e5 (velocity at 1000 points of two 20-wide
# wakes, threads = 1: 3.7e5 evaluations 1.39 -> 1.26 ms, 1e6 3.6 -> 2.9, 2e6 6.7 -> 5.1, 4.6e6
# 15.4 -> 10.5; equal to 4e-14)
GRID_ABOVE = 1_000_000


def _grid_segment_count(zetas: Sequence[NDArray], mirrors: Sequence[bool]) -> int:
    """Segments of ring grids (M+1, N+1, 3), images included."""
    total = 0
    for z, mirror in zip(zetas, mirrors, strict=True):
        m, n = z.shape[0] - 1, z.shape[1] - 1
        total += ((m + 1) * n + m * (n + 1)) * (2 if mirror else 1)
    return total


def _grid_segments(zetas, mirrors, ring_cols=None) -> Segments:
    """The segment list of ring grids (with images), rings numbered as ``ring_grids``."""
    parts, off = [], 0
    for k, (z, mirror) in enumerate(zip(zetas, mirrors, strict=True)):
        idx = None if ring_cols is None else ring_cols[k]
        parts.append(with_images(ring_segments(z, ring_index=idx, offset=off), mirror))
        off += (z.shape[0] - 1) * (z.shape[1] - 1)
    return Segments.concat(parts)


def lattice_normalwash_influence(
    points: NDArray,
    normals: NDArray,
    zetas: Sequence[NDArray],
    mirrors: Sequence[bool],
    n_cols: int,
    core_radius: float,
    ring_cols: Sequence[NDArray] | None = None,
    segments: Segments | None = None,
    out: NDArray | None = None,
) -> NDArray:
    """Normal-wash influence (P, n_cols) of unit rings of grids ``zetas`` (columns as
    ``ring_grids``): the vertex-shared kernel above GRID_ABOVE evaluations, else the segment
    list (``segments`` if the caller has it); ``out``: a (P, n_cols) float64 buffer to fill
    and return instead of a new matrix (a caller building it step after step)."""
    if len(points) * _grid_segment_count(zetas, mirrors) >= GRID_ABOVE:
        grids = ring_grids(zetas, mirrors, core_radius, ring_cols)
        return grid_normalwash_influence(points, normals, grids, n_cols, out)
    s = _grid_segments(zetas, mirrors, ring_cols) if segments is None else segments
    return normalwash_influence(points, normals, s.a, s.b, s.ring, s.sign, n_cols, core_radius, out)


def lattice_induced_velocity(
    points: NDArray,
    zetas: Sequence[NDArray],
    mirrors: Sequence[bool],
    gammas: Sequence[NDArray],
    core_radius: float,
) -> NDArray:
    """Velocity (P, 3) induced by ring grids ``zetas`` of strengths ``gammas`` (M, N): the
    vertex-shared kernel above GRID_ABOVE evaluations, else the segment list."""
    points = np.atleast_2d(points)
    if len(points) * _grid_segment_count(zetas, mirrors) >= GRID_ABOVE:
        return grid_induced_velocity(points, ring_grids(zetas, mirrors, core_radius), gammas)
    s = _grid_segments(zetas, mirrors)
    flat = [np.asarray(g, dtype=np.float64).ravel() for g in gammas]
    g = s.strengths(np.concatenate(flat) if flat else np.zeros(0))
    keep = g != 0.0
    return induced_velocity(points, s.a[keep], s.b[keep], g[keep], core_radius)
