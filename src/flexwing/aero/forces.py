"""Aerodynamic loads: 3-D Joukowski force on every bound segment plus the unsteady term.

    F_seg = rho Gamma_seg (V x l),      F_ring = rho (dGamma/dt) S n,

V the total velocity of the fluid relative to the segment at its mid-point (external flow and
gust, minus the lattice velocity, plus the velocity induced by all bound and wake rings), l the
segment vector, Gamma_seg its net circulation (the trailing-edge segment carries the difference
between the trailing-edge ring and the first wake ring). Segment forces go half to each end,
ring forces a quarter to each corner, so the loads are forces on the lattice grid nodes.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from flexwing.aero.lattice import cross, in_mirror_plane
from flexwing.aero.system import BoundSystem, Wake, induced_by_all

Flow = Callable[[NDArray, float], NDArray]


@dataclass
class AeroLoads:
    """Loads on the lattice, frame A.

    ``node_forces_A[k]`` (M+1, N+1, 3) forces on the grid nodes of surface k (N);
    ``strip_forces_A[k]`` (N, 3) force on each spanwise strip; ``force_A`` (3,) total force and
    ``moment_A`` (3,) total moment about ``ref_point_A``.
    """

    node_forces_A: tuple[NDArray, ...]
    strip_forces_A: tuple[NDArray, ...]
    force_A: NDArray
    moment_A: NDArray
    ref_point_A: NDArray

    def coefficients(self, V_inf_A: ArrayLike, rho: float, S: float, c_ref: float) -> dict:
        """CL, CD, CY in wind axes of V_inf_A and CM (about +y, nose up) on q = rho V^2 / 2."""
        d, side, lift = wind_axes(V_inf_A)
        q = 0.5 * rho * float(np.dot(V_inf_A, V_inf_A))
        F = self.force_A
        return {
            "CL": float(F @ lift) / (q * S),
            "CD": float(F @ d) / (q * S),
            "CY": float(F @ side) / (q * S),
            "CM": float(self.moment_A[1]) / (q * S * c_ref),
        }


def segment_strengths_with_wake(
    system: BoundSystem, gamma: NDArray, wakes: Sequence[Wake]
) -> NDArray:
    """Net circulation of the bound segments; the trailing-edge line adds the first wake row."""
    g = system.segments.strengths(gamma)
    plane = in_mirror_plane(system.segments)
    start = 0
    for k, grid in enumerate(system.grids):
        m, n = grid.shape
        # spanwise segments of surface k come first in its block: lines i = 0..M, n per line
        te = start + m * n + np.arange(n)
        g[te] += wakes[k].gamma[0] if len(wakes) else 0.0
        block = slice(start, start + (m + 1) * n + m * (n + 1))
        if grid.mirror:  # a segment in the mirror plane cancels with its image: no force
            g[block][plane[block]] = 0.0
        start += (m + 1) * n + m * (n + 1)
    return g


def joukowski_loads(
    system: BoundSystem,
    gamma: NDArray,
    wakes: Sequence[Wake],
    flow: Flow,
    t: float,
    rho: float,
    core_radius: float,
    gamma_dot: NDArray | None = None,
    ref_point_A: ArrayLike = (0.0, 0.0, 0.0),
    induced_mid: NDArray | None = None,
) -> AeroLoads:
    """Forces on the bound lattice from the segment Joukowski forces and rho dGamma/dt S n;
    ``induced_mid``: the velocity bound rings and wakes induce at the segment mid-points, if the
    caller has it."""
    segs = system.segments
    mid = 0.5 * (segs.a + segs.b)
    lvec = segs.b - segs.a
    seg_vel = _segment_lattice_velocity(system)
    if induced_mid is None:
        induced_mid = induced_by_all(mid, system, gamma, wakes, core_radius)
    v = flow(mid, t) - seg_vel + induced_mid
    g = segment_strengths_with_wake(system, gamma, wakes)
    f_seg = rho * g[:, None] * cross(v, lvec)
    f_ring = np.zeros((system.n_rings, 3))
    if gamma_dot is not None:
        f_ring = rho * (gamma_dot * system.area)[:, None] * system.normal_A
    ref = np.asarray(ref_point_A, dtype=float)
    centres = system.colloc_A
    force = f_seg.sum(0) + f_ring.sum(0)
    # the compiled sums and distribution (~0.27 ms of numpy calls a coupled pass)
    moment = _moment_kernel(mid, f_seg, ref) + _moment_kernel(centres, f_ring, ref)
    node_f, strip_f = _distribute(system, f_seg, f_ring)
    return AeroLoads(node_f, strip_f, force, moment, ref)


def _segment_lattice_velocity(system: BoundSystem) -> NDArray:
    parts = []
    for grid in system.grids:
        zd = grid.zeta_dot_A
        span = 0.5 * (zd[:, :-1] + zd[:, 1:]).reshape(-1, 3)
        chord = 0.5 * (zd[:-1, :] + zd[1:, :]).reshape(-1, 3)
        parts += [span, chord]
    return np.concatenate(parts)


@njit(cache=True)
def _moment_kernel(points, f, ref) -> NDArray:
    """sum_k (p_k - ref) x f_k (3,), summed row after row as numpy's ``.sum(0)``."""
    out = np.zeros(3)
    for k in range(points.shape[0]):
        r0, r1, r2 = points[k, 0] - ref[0], points[k, 1] - ref[1], points[k, 2] - ref[2]
        out[0] += r1 * f[k, 2] - r2 * f[k, 1]
        out[1] += r2 * f[k, 0] - r0 * f[k, 2]
        out[2] += r0 * f[k, 1] - r1 * f[k, 0]
    return out


@njit(cache=True)
def _distribute_kernel(fs, fc, fr):
    """One surface's grid-node forces (M+1, N+1, 3), half of each segment's force on each of its
    two end nodes and a quarter of each ring's on each corner, and strip forces (N, 3), the
    spanwise segments' and rings' forces of the strip and half of each chordwise line's."""
    m, n = fr.shape[0], fr.shape[1]
    out = np.zeros((m + 1, n + 1, 3))
    for i in range(m + 1):
        for j in range(n):
            for c in range(3):
                out[i, j, c] += 0.5 * fs[i, j, c]
    for i in range(m + 1):
        for j in range(n):
            for c in range(3):
                out[i, j + 1, c] += 0.5 * fs[i, j, c]
    for shift in (0, 1):
        for i in range(m):
            for j in range(n + 1):
                for c in range(3):
                    out[i + shift, j, c] += 0.5 * fc[i, j, c]
    for di in (0, 1):
        for dj in (0, 1):
            for i in range(m):
                for j in range(n):
                    for c in range(3):
                        out[i + di, j + dj, c] += 0.25 * fr[i, j, c]
    strip, ring_sum, lines = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n + 1, 3))
    for i in range(m + 1):
        strip += fs[i]
    for i in range(m):
        ring_sum += fr[i]
        lines += fc[i]
    strip += ring_sum
    for j in range(n):
        for c in range(3):
            strip[j, c] += 0.5 * (lines[j, c] + lines[j + 1, c])
    return out, strip


def _distribute(
    system: BoundSystem, f_seg: NDArray, f_ring: NDArray
) -> tuple[tuple[NDArray, ...], tuple[NDArray, ...]]:
    """Grid-node and strip forces of every surface (``_distribute_kernel``)."""
    parts = [_distribute_kernel(*blocks) for blocks in _surface_blocks(system, f_seg, f_ring)]
    return tuple(out for out, _ in parts), tuple(strip for _, strip in parts)


def _surface_blocks(system: BoundSystem, f_seg: NDArray, f_ring: NDArray):
    """Per surface: its spanwise-segment (M+1, N, 3), chordwise-segment (M, N+1, 3) and ring
    (M, N, 3) forces."""
    start = 0
    for k, grid in enumerate(system.grids):
        m, n = grid.shape
        ns = (m + 1) * n
        fs = f_seg[start : start + ns].reshape(m + 1, n, 3)
        fc = f_seg[start + ns : start + ns + m * (n + 1)].reshape(m, n + 1, 3)
        fr = f_ring[system.offsets[k] : system.offsets[k + 1]].reshape(m, n, 3)
        start += ns + m * (n + 1)
        yield fs, fc, fr


# ---------------------------------------------------------------------------------------------
# wind axes and coefficients


def wind_axes(V_inf_A: ArrayLike) -> tuple[NDArray, NDArray, NDArray]:
    """Drag (along the free stream), side and lift unit vectors in frame A:
    D = V/|V|, L = D x y normalised, S = L x D."""
    d = np.asarray(V_inf_A, dtype=float)
    d = d / np.linalg.norm(d)
    lift = cross(d, [0.0, 1.0, 0.0])
    lift /= np.linalg.norm(lift)
    side = cross(lift, d)
    return d, side, lift


def trefftz_drag(
    system: BoundSystem, gamma: NDArray, V_inf_A: ArrayLike, rho: float
) -> tuple[float, NDArray]:
    """Induced drag in the Trefftz plane of a steady flat wake along the free stream.

    The trailing vortices of strength Gamma_{j-1} - Gamma_j (trailing-edge rings) leave the
    trailing-edge nodes along V; far downstream they are 2-D point vortices in the plane normal
    to V, whose cross-flow v is twice that at the wing: D = sum_s rho Gamma_s (v_s / 2 x l_s) . V.
    Returns the drag (N) and the far-wake cross-flow at the strip mid-points (for diagnostics).
    """
    dhat = np.asarray(V_inf_A, dtype=float)
    dhat = dhat / np.linalg.norm(dhat)
    pts, tau, gam, lvec, mids = [], [], [], [], []
    for k, grid in enumerate(system.grids):
        g_te = gamma[system.te_rings(k)]
        p = grid.zeta_A[-1]
        t = np.concatenate([[0.0], g_te]) - np.concatenate([g_te, [0.0]])
        pts.append(p)
        tau.append(t)
        if grid.mirror:
            pts.append(p * [1.0, -1.0, 1.0])
            tau.append(-t)
        gam.append(g_te)
        lvec.append(p[1:] - p[:-1])
        mids.append(0.5 * (p[1:] + p[:-1]))
    P = np.concatenate(pts)
    T = np.concatenate(tau)
    G = np.concatenate(gam)
    L = np.concatenate(lvec)
    X = np.concatenate(mids)
    L = L - (L @ dhat)[:, None] * dhat
    r = X[:, None, :] - P[None, :, :]
    r = r - np.einsum("spi,i->sp", r, dhat)[..., None] * dhat
    r2 = np.einsum("spi,spi->sp", r, r)
    r2 = np.where(r2 > 1e-24, r2, np.inf)
    v = np.einsum("p,spi,sp->si", T, cross(dhat, r), 1.0 / (2 * np.pi * r2))
    drag = rho * np.sum(G[:, None] * cross(0.5 * v, L), axis=0) @ dhat
    return float(drag), v
