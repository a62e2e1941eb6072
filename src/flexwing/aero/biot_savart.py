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

from contextlib import contextmanager

import numba
import numpy as np
from numba import njit, prange

FOUR_PI_INV = 1.0 / (4.0 * np.pi)
_TINY = 1e-30
ON_LINE = 1e-20  # |r1 x r2|^2 / |r0|^4 below which a point is on the segment's line
_FM = {"reassoc", "contract", "arcp", "nsz"}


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


SERIAL_BELOW = 200_000  # segment-point evaluations below which a call runs on one thread


@contextmanager
def _threads_for(work: int):
    """Run small calls on one thread: waking the thread pool costs more than the work."""
    if work >= SERIAL_BELOW:
        yield
        return
    n = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        yield
    finally:
        numba.set_num_threads(n)


def split_xyz(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Contiguous x, y, z columns of an (n, 3) array."""
    x = np.asarray(x, dtype=np.float64)
    return (
        np.ascontiguousarray(x[:, 0]),
        np.ascontiguousarray(x[:, 1]),
        np.ascontiguousarray(x[:, 2]),
    )


@njit(parallel=True, cache=True, fastmath=_FM)
def _induced_velocity(px, py, pz, ax, ay, az, bx, by, bz, gamma, core2):
    n_p = px.shape[0]
    n_s = ax.shape[0]
    out = np.zeros((n_p, 3))
    for i in prange(n_p):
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
    return out


@njit(parallel=True, cache=True, fastmath=_FM)
def _normalwash_influence(
    px, py, pz, nx, ny, nz, ax, ay, az, bx, by, bz, ring, sign, n_rings, core2
):
    n_p = px.shape[0]
    n_s = ax.shape[0]
    out = np.zeros((n_p, n_rings))
    for i in prange(n_p):
        w = np.empty(n_s)
        for s in range(n_s):
            k, cx, cy, cz = _segment_factor(
                px[i], py[i], pz[i], ax[s], ay[s], az[s], bx[s], by[s], bz[s], core2
            )
            w[s] = k * (cx * nx[i] + cy * ny[i] + cz * nz[i])
        for s in range(n_s):
            out[i, ring[s, 0]] += sign[s, 0] * w[s]
            out[i, ring[s, 1]] += sign[s, 1] * w[s]
    return out


@njit(parallel=True, cache=True, fastmath=_FM)
def _velocity_influence(px, py, pz, ax, ay, az, bx, by, bz, ring, sign, n_rings, core2):
    n_p = px.shape[0]
    n_s = ax.shape[0]
    out = np.zeros((n_p, 3, n_rings))
    for i in prange(n_p):
        vx = np.empty(n_s)
        vy = np.empty(n_s)
        vz = np.empty(n_s)
        for s in range(n_s):
            k, cx, cy, cz = _segment_factor(
                px[i], py[i], pz[i], ax[s], ay[s], az[s], bx[s], by[s], bz[s], core2
            )
            vx[s] = k * cx
            vy[s] = k * cy
            vz[s] = k * cz
        for s in range(n_s):
            for c in range(2):
                r = ring[s, c]
                g = sign[s, c]
                out[i, 0, r] += g * vx[s]
                out[i, 1, r] += g * vy[s]
                out[i, 2, r] += g * vz[s]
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
    with _threads_for(len(points) * len(a)):
        return _induced_velocity(
            *split_xyz(points),
            *split_xyz(a),
            *split_xyz(b),
            np.ascontiguousarray(gamma, dtype=np.float64),
            float(core_radius) ** 2,
        )


def normalwash_influence(
    points: np.ndarray,
    normals: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    ring: np.ndarray,
    sign: np.ndarray,
    n_rings: int,
    core_radius: float,
) -> np.ndarray:
    """Normal-wash influence matrix A (P, R): A[i, r] = v_r(p_i) . n_i for unit ring strengths.

    Each segment s belongs to rings ring[s, 0], ring[s, 1] with orientation sign[s, c] (0 for
    none), so every segment is evaluated once per point.
    """
    if len(a) == 0:
        return np.zeros((len(points), n_rings))
    with _threads_for(len(points) * len(a)):
        return _normalwash_influence(
            *split_xyz(points),
            *split_xyz(normals),
            *split_xyz(a),
            *split_xyz(b),
            np.ascontiguousarray(ring, dtype=np.int64),
            np.ascontiguousarray(sign, dtype=np.float64),
            int(n_rings),
            float(core_radius) ** 2,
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
    with _threads_for(len(points) * len(a)):
        return _velocity_influence(
            *split_xyz(points),
            *split_xyz(a),
            *split_xyz(b),
            np.ascontiguousarray(ring, dtype=np.int64),
            np.ascontiguousarray(sign, dtype=np.float64),
            int(n_rings),
            float(core_radius) ** 2,
        )


# ---------------------------------------------------------------------------------------------
# geometric derivatives of the induced velocity (for linearising about a loaded lattice)


@njit(inline="always")
def _segment_derivatives(r1, r2, core2):
    """(dv/dr1, dv/dr2) (3, 3) of the unit-circulation velocity v = f (r1 x r2),
    f = r0 . (r1/|r1| - r2/|r2|) / (4 pi |r1 x r2|^2), r0 = r1 - r2 (the regular, uncored law).

    On the segment's line outside it (|r1 x r2| -> 0) the limit f -> (|r1| + |r2|) / (8 pi
    |r1|^2 |r2|^2) is used and the (r1 x r2) grad f term vanishes; a point inside the core of a
    non-collinear segment gives zero (the cored velocity is flat there to first order)."""
    d1 = np.zeros((3, 3))
    d2 = np.zeros((3, 3))
    r0 = r1 - r2
    n1 = np.sqrt(r1[0] ** 2 + r1[1] ** 2 + r1[2] ** 2)
    n2 = np.sqrt(r2[0] ** 2 + r2[1] ** 2 + r2[2] ** 2)
    l2 = r0[0] ** 2 + r0[1] ** 2 + r0[2] ** 2
    if n1 < 1e-300 or n2 < 1e-300 or l2 < 1e-300:
        return d1, d2
    c = np.cross(r1, r2)
    c2 = c[0] ** 2 + c[1] ** 2 + c[2] ** 2
    collinear = c2 <= 1e-24 * (n1 * n2) ** 2
    if collinear:
        if np.dot(r1, r2) <= 0.0:  # on the segment itself: no self-induction
            return d1, d2
        f = (n1 + n2) / (8.0 * np.pi * n1 * n1 * n2 * n2)
        gf1 = np.zeros(3)
        gf2 = np.zeros(3)
    else:
        if c2 < max(core2, 1e-12 * l2) * l2:
            return d1, d2
        h1 = r1 / n1
        h2 = r2 / n2
        g = np.dot(r0, h1 - h2)
        f = g * FOUR_PI_INV / c2
        dg1 = (h1 - h2) + (r0 - np.dot(r0, h1) * h1) / n1
        dg2 = -(h1 - h2) - (r0 - np.dot(r0, h2) * h2) / n2
        dc1 = 2.0 * np.cross(r2, c)
        dc2 = 2.0 * np.cross(c, r1)
        gf1 = FOUR_PI_INV * (dg1 / c2 - g * dc1 / (c2 * c2))
        gf2 = FOUR_PI_INV * (dg2 / c2 - g * dc2 / (c2 * c2))
    # d(r1 x r2) = dr1 x r2 + r1 x dr2 = -[r2 x] dr1 + [r1 x] dr2
    for i in range(3):
        for j in range(3):
            d1[i, j] = c[i] * gf1[j]
            d2[i, j] = c[i] * gf2[j]
    d1[0, 1] += f * r2[2]
    d1[0, 2] -= f * r2[1]
    d1[1, 0] -= f * r2[2]
    d1[1, 2] += f * r2[0]
    d1[2, 0] += f * r2[1]
    d1[2, 1] -= f * r2[0]
    d2[0, 1] -= f * r1[2]
    d2[0, 2] += f * r1[1]
    d2[1, 0] += f * r1[2]
    d2[1, 2] -= f * r1[0]
    d2[2, 0] -= f * r1[1]
    d2[2, 1] += f * r1[0]
    return d1, d2


@njit(parallel=True, cache=True)
def _velocity_geometry_jacobian(pts, a, b, gamma, col_a, col_b, skip, n_cols, core2):
    n_p = pts.shape[0]
    n_s = a.shape[0]
    jx = np.zeros((n_p, 3, 3))
    jp = np.zeros((n_p, 3, n_cols, 3))
    for i in prange(n_p):
        for s in range(n_s):
            if s == skip[i] or gamma[s] == 0.0:
                continue
            d1, d2 = _segment_derivatives(pts[i] - a[s], pts[i] - b[s], core2)
            g = gamma[s]
            for r in range(3):
                for c in range(3):
                    jx[i, r, c] += g * (d1[r, c] + d2[r, c])
            ca = col_a[s]
            cb = col_b[s]
            if ca >= 0:
                for r in range(3):
                    for c in range(3):
                        jp[i, r, ca, c] -= g * d1[r, c]
            if cb >= 0:
                for r in range(3):
                    for c in range(3):
                        jp[i, r, cb, c] -= g * d2[r, c]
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
) -> tuple[np.ndarray, np.ndarray]:
    """Derivatives of the velocity u(p_i) induced by segments a->b of circulation gamma.

    Returns ``(J_p, J_g)``: J_p (P, 3, 3) = du(p_i)/dp_i, and J_g (P, 3, n_cols, 3) =
    du(p_i)/d(x_k), x_k the movable points the segment ends are attached to (segment s has its
    start on point ``col_a[s]`` and its end on ``col_b[s]``; -1 for a fixed end). ``skip[i]``:
    a segment left out for point i (the segment whose own mid-point p_i is).
    """
    points = np.atleast_2d(np.asarray(points, dtype=np.float64))
    skip = np.full(len(points), -1, np.int64) if skip is None else np.asarray(skip, np.int64)
    if len(a) == 0:
        return np.zeros((len(points), 3, 3)), np.zeros((len(points), 3, n_cols, 3))
    with _threads_for(len(points) * len(a)):
        return _velocity_geometry_jacobian(
            np.ascontiguousarray(points),
            np.ascontiguousarray(a, dtype=np.float64),
            np.ascontiguousarray(b, dtype=np.float64),
            np.ascontiguousarray(gamma, dtype=np.float64),
            np.ascontiguousarray(col_a, dtype=np.int64),
            np.ascontiguousarray(col_b, dtype=np.int64),
            skip,
            int(n_cols),
            float(core_radius) ** 2,
        )
