"""Reference-loading terms of the linear UVLM: linearising about a lifting lattice (Gamma_0 != 0).

About a steady reference (lattice zeta_0 at rest in the stream V e, bound strengths Gamma_0 =
V gamma_0 with the frozen wake carrying the trailing-edge strengths), the terms of the nonlinear
UVLM that multiply Gamma_0 are

  normal wash  w = V [ dn . (e + u_0(c)) + n . (du_0/dc dc + du_0/dzeta dzeta) ]     (Eq. 7),
  forces       f_s = rho g_s (v_s x l_s) with v_s = V e + u(mid_s) - zeta_dot_mid:
               df_s = rho dg_s (v_0 x l) + rho g0_s (dv_s x l + v_0 x dl),
               dv_s = U_b dGamma + U_w dGamma* + V du_0/dzeta dzeta - dzeta_dot_mid,

u_0 = V u(gamma_0) the velocity induced by the reference bound and wake rings (images
included), du_0/dzeta from ``velocity_geometry_jacobian``: the bound rings move with the lattice,
the wake's first row with the trailing edge, and wake row d where the trailing edge was d steps
earlier (a prescribed wake convects the shed geometry unchanged, Eq. 5), so the wake geometry is
a pure delay of the trailing-edge motion, like its strengths (Eq. 8). A wake frozen beyond its
first row instead would tie a free aircraft to its wake: a rigid heave or plunge would feel a
spurious stiffness, and the steady limit would not be the steady solution. Every
matrix is per unit V (gamma_0 = Gamma_0 / V), so one model serves every speed at a fixed
reference shape, as for the unloaded model. The gust contribution rho g0 (u_gust x l) to the
forces is not included (its lift is second order; gusts enter through the normal wash).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import scipy.linalg
import scipy.sparse as sp
from numba import njit
from numpy.typing import NDArray

from flexwing.aero.biot_savart import induced_velocity, velocity_geometry_jacobian
from flexwing.aero.lattice import SurfaceGrid, cross, in_mirror_plane, ring_segments
from flexwing.aero.system import BoundSystem, Wake, bound_velocity_aic, wake_velocity_aic
from flexwing.model.parts import skew

FLIP = np.array([1.0, -1.0, 1.0])
CHUNK_BYTES = 256e6  # memory of one block of the geometric jacobian


@dataclass
class LoadingTerms:
    """Per-unit-V reference-loading matrices (sizes as in LinearUVLM): ``gamma0`` (R,),
    ``B_disp`` (R, 3P) the complete geometric normal-wash derivative, ``F_gamma`` (3P, R) and
    ``F_wake`` (3P, W) per unit rho V Gamma, ``F_disp`` (3P, 3P) per unit rho V^2 dzeta,
    ``F_vel`` (3P, 3P) per unit rho V dzeta_dot, ``f0`` (3P,) reference nodal forces per unit
    rho V^2; the wake-geometry terms: ``te_points`` (n_tp,) the lattice points of the trailing
    edges, ``B_wake_geom`` (K, R, 3 n_tp) and ``F_wake_geom`` (K, 3P, 3 n_tp) the normal wash
    and the nodal forces (per unit V and rho V^2) per unit displacement of the trailing edge
    d = 1..K steps ago (the wake row shed then, Eq. 5 with a prescribed wake)."""

    gamma0: NDArray
    B_disp: NDArray
    F_gamma: NDArray
    F_wake: NDArray
    F_disp: NDArray
    F_vel: NDArray
    f0: NDArray
    te_points: NDArray
    B_wake_geom: NDArray
    F_wake_geom: NDArray


@dataclass
class _Vortices:
    """All vortex segments of the reference (bound, wake, images) with their strengths and the
    movable points their ends ride on (columns 0..P-1 the lattice, P..2P-1 its mirror image)."""

    a: NDArray
    b: NDArray
    gamma: NDArray
    col_a: NDArray
    col_b: NDArray
    bound_index: NDArray  # (n_bound_segments,) position of each real bound segment, -1 if dropped


def _add(parts: list, a, b, g, ca, cb, mirror: bool, in_plane: NDArray, image_col) -> NDArray:
    """Append segments (and, mirrored, their images, whose ends ride on ``image_col(col)``) to
    ``parts``; returns the kept mask (segments in the mirror plane cancel with their images)."""
    keep = ~in_plane if mirror else np.ones(len(a), bool)
    parts.append((a[keep], b[keep], g[keep], ca[keep], cb[keep]))
    if mirror:
        parts.append(
            (b[keep] * FLIP, a[keep] * FLIP, g[keep], image_col(cb[keep]), image_col(ca[keep]))
        )
    return keep


@dataclass(frozen=True)
class _Columns:
    """Movable points of the linearisation: the lattice (P points, columns 0..P-1), its image
    (P..2P-1) and, for every wake delay d = 1..K, the wake grid row d (the trailing edge of d
    steps ago: n_tp trailing-edge points, then their images)."""

    P: int
    n_tp: int
    K: int

    @property
    def n(self) -> int:
        return 2 * self.P + 2 * self.K * self.n_tp

    def image(self, c: NDArray) -> NDArray:
        wake = c >= 2 * self.P
        return np.where(c < 0, -1, np.where(wake, c + self.n_tp, c + self.P))

    def wake(self, d: NDArray, tp: NDArray) -> NDArray:
        return 2 * self.P + (d - 1) * 2 * self.n_tp + tp

    @property
    def n_folded(self) -> int:
        return self.P + self.K * self.n_tp

    def folded(self, c: NDArray) -> tuple[NDArray, NDArray]:
        """Columns with the images folded onto their points (lattice 0..P-1, then wake row d's
        n_tp trailing-edge points), and whether each rides on the image (x_image = S x)."""
        P, t = self.P, self.n_tp
        w = c - 2 * P
        image = np.where(c < 2 * P, (c >= P) & (c < 2 * P), (w % (2 * t)) >= t)
        out = np.where(c < 2 * P, c % P, P + (w // (2 * t)) * t + w % t)
        return np.where(c < 0, -1, out), image & (c >= 0)

    def split(self, J: NDArray) -> tuple[NDArray, NDArray]:
        """Folded (E, 3, n_folded, 3) -> lattice (E, 3, P, 3) and wake (E, 3, K, n_tp, 3)."""
        P = self.P
        return J[:, :, :P], J[:, :, P:].reshape(J.shape[0], 3, self.K, self.n_tp, 3)


def _vortices(
    system: BoundSystem,
    grids: Sequence[SurfaceGrid],
    wake_z: Sequence[NDArray],
    pt_off: NDArray,
    gamma0: NDArray,
    seg_nodes: tuple[NDArray, NDArray],
    cols: _Columns,
    tp_off: NDArray,
) -> _Vortices:
    parts: list = []
    count = 0
    bound_index = []
    a_idx, b_idx = seg_nodes
    s0 = 0
    for k, g in enumerate(grids):
        m, n = g.shape
        segs = ring_segments(g.zeta_A, offset=int(system.offsets[k]))
        ns = len(segs)
        gs = segs.strengths(gamma0)
        keep = _add(
            parts, segs.a, segs.b, gs, a_idx[s0 : s0 + ns], b_idx[s0 : s0 + ns], g.mirror,
            in_mirror_plane(segs), cols.image,
        )  # fmt: skip
        idx = np.full(ns, -1)
        idx[keep] = count + np.arange(keep.sum())
        bound_index.append(idx)
        count += keep.sum() * (2 if g.mirror else 1)
        s0 += ns
        # wake: row 0 on the trailing edge, row d where the trailing edge was d steps ago
        zw = wake_z[k]
        K = zw.shape[0] - 1
        gw = np.broadcast_to(gamma0[system.te_rings(k)], (K, n))
        wsegs = ring_segments(zw)
        wa, wb = segment_nodes(K, n)
        te_pt = int(pt_off[k]) + m * (n + 1)

        def col(q, te_pt=te_pt, n=n, k=k):
            r, j = q // (n + 1), q % (n + 1)
            return np.where(r == 0, te_pt + j, cols.wake(r, tp_off[k] + j))

        keep = _add(
            parts, wsegs.a, wsegs.b, wsegs.strengths(gw), col(wa), col(wb), g.mirror,
            in_mirror_plane(wsegs), cols.image,
        )  # fmt: skip
        count += keep.sum() * (2 if g.mirror else 1)
    cat = [np.concatenate(x) for x in zip(*parts, strict=True)]
    return _Vortices(*cat, np.concatenate(bound_index))


def _jacobians(points, vort: _Vortices, cols: _Columns, skip, core_radius, reduce):
    """``reduce(rows, Jx, J_lattice, J_wake)`` over chunks of evaluation points (the full
    jacobian of a large lattice with a long wake does not fit in memory)."""
    per_point = 9 * cols.n_folded * 8
    chunk = max(1, int(CHUNK_BYTES // per_point))
    col_a, image_a = cols.folded(vort.col_a)
    col_b, image_b = cols.folded(vort.col_b)
    for start in range(0, len(points), chunk):
        rows = np.arange(start, min(start + chunk, len(points)))
        sk = None if skip is None else skip[rows]
        Jx, Jg = velocity_geometry_jacobian(
            points[rows], vort.a, vort.b, vort.gamma, col_a, col_b, cols.n_folded, sk,
            core_radius, image_a, image_b,
        )  # fmt: skip
        lat, wake = cols.split(Jg)
        reduce(rows, Jx, lat, wake)


@lru_cache(maxsize=64)
def segment_nodes(m: int, n: int, offset: int = 0) -> tuple[NDArray, NDArray]:
    """Grid points a, b of every segment of ``ring_segments`` on an (m, n) ring grid (spanwise
    lines, then chordwise), point (i, j) at offset + i (n + 1) + j (read-only: kept for the
    next model, a function of m, n and offset alone)."""
    i, j = np.meshgrid(np.arange(m + 1), np.arange(n), indexing="ij")
    a_s, b_s = i * (n + 1) + j, i * (n + 1) + j + 1
    i, j = np.meshgrid(np.arange(m), np.arange(n + 1), indexing="ij")
    a_c, b_c = i * (n + 1) + j, (i + 1) * (n + 1) + j
    a = offset + np.concatenate([a_s.ravel(), a_c.ravel()])
    b = offset + np.concatenate([b_s.ravel(), b_c.ravel()])
    return _read_only(a), _read_only(b)


def _read_only(x: NDArray) -> NDArray:
    x.flags.writeable = False
    return x


def ring_corners(
    grids: Sequence[SurfaceGrid], ring_offsets: NDArray, pt_off: NDArray
) -> tuple[NDArray, NDArray]:
    """(ring, point) index pairs of the four corners of every bound ring (4 R each)."""
    shapes = tuple(g.shape for g in grids)
    return _ring_corners(shapes, tuple(map(int, ring_offsets)), tuple(map(int, pt_off)))


@lru_cache(maxsize=16)
def _ring_corners(shapes: tuple, ring_offsets: tuple, pt_off: tuple) -> tuple[NDArray, NDArray]:
    """``ring_corners`` from the grids' shapes and offsets alone (kept between models)."""
    rings, points = [], []
    for k, (m, n) in enumerate(shapes):
        ii, jj = np.meshgrid(np.arange(m), np.arange(n), indexing="ij")
        ring = ring_offsets[k] + (ii * n + jj).ravel()
        for di in (0, 1):
            for dj in (0, 1):
                rings.append(ring)
                points.append(pt_off[k] + ((ii + di) * (n + 1) + jj + dj).ravel())
    return _read_only(np.concatenate(rings)), _read_only(np.concatenate(points))


def _cross_cols(J: NDArray, l: NDArray, g: NDArray) -> NDArray:
    """g (-[l x]) J = g (J x l) column by column: J (E, 3, ...) with l (E, 3), g (E,); one
    pass over J (``_scaled_cross``: the numpy form made four passes and three temporaries the
    size of J, ~5 ms a call on the SFW wake columns), the same products in the same order. J
    as given: the lattice columns are a slice, compiled for its layout once rather than copied
    at every call (a copy took a 102 MB chunk's call from 17.5 to 31-70 ms)."""
    out = np.empty(J.shape)
    E = J.shape[0]
    _scaled_cross(J.reshape(E, 3, -1), np.ascontiguousarray(l, dtype=float),
                  np.ascontiguousarray(g, dtype=float), out.reshape(E, 3, -1))  # fmt: skip
    return out


@njit(cache=True)
def _scaled_cross(J, l, g, out):
    """out[e, :, m] = g[e] (J[e, :, m] x l[e]) for J, out (E, 3, M)."""
    for e in range(J.shape[0]):
        l0, l1, l2, ge = l[e, 0], l[e, 1], l[e, 2], g[e]
        for m in range(J.shape[2]):
            j0, j1, j2 = J[e, 0, m], J[e, 1, m], J[e, 2, m]
            out[e, 0, m] = ge * (j1 * l2 - j2 * l1)
            out[e, 1, m] = ge * (j2 * l0 - j0 * l2)
            out[e, 2, m] = ge * (j0 * l1 - j1 * l0)


@njit(cache=True)
def _cross_to_ends(J, l, g, a, b, out):
    """out[d, 3 a_e + r, t] += g_e (J[e, :, d, t] x l_e)_r / 2, and likewise at b_e: each
    segment's wake-geometry force half to each end node, in one pass over J (E, 3, K, T) without
    the (3E, K T) products (``_cross_cols`` then the sparse half-to-ends matrix, 7.5 ms of the
    SFW model's 26 ms force jacobian); the same products, summed over e in the same order. Delay
    by delay (d outermost): out[d] (SFW: 170 kB) stays in cache while every segment adds to it,
    where segment by segment swept all of out (7 MB) once a segment (3.1 -> 2.6 ms a call)."""
    for d in range(J.shape[2]):
        for e in range(J.shape[0]):
            l0, l1, l2, ge = l[e, 0], l[e, 1], l[e, 2], g[e]
            ra, rb = 3 * a[e], 3 * b[e]
            for t in range(J.shape[3]):
                j0, j1, j2 = J[e, 0, d, t], J[e, 1, d, t], J[e, 2, d, t]
                v0 = 0.5 * (ge * (j1 * l2 - j2 * l1))
                v1 = 0.5 * (ge * (j2 * l0 - j0 * l2))
                v2 = 0.5 * (ge * (j0 * l1 - j1 * l0))
                out[d, ra, t] += v0
                out[d, ra + 1, t] += v1
                out[d, ra + 2, t] += v2
                out[d, rb, t] += v0
                out[d, rb + 1, t] += v1
                out[d, rb + 2, t] += v2


def steady_gamma(system: BoundSystem, e: NDArray, A, A_wake, te, wake_source) -> NDArray:
    """Steady bound strengths per unit speed with every wake ring at its trailing-edge ring's
    strength: (A + A* C_te) gamma_0 = -n . e."""
    R, W = system.n_rings, A_wake.shape[1]
    C_te = sp.csr_matrix((np.ones(W), (np.arange(W), te[wake_source])), shape=(W, R))
    return scipy.linalg.solve(A + (C_te.T @ A_wake.T).T, -(system.normal_A @ e))


def reference_loading(
    system: BoundSystem,
    grids: Sequence[SurfaceGrid],
    wake_z: Sequence[NDArray],
    pt_off: NDArray,
    e: NDArray,
    A: NDArray,
    A_wake: NDArray,
    te: NDArray,
    wake_source: NDArray,
    S_b: sp.csr_matrix,
    S_w: sp.csr_matrix,
    seg_nodes: tuple[NDArray, NDArray],
    normal_derivative,
    core_radius: float,
    gamma0: NDArray | None = None,
) -> LoadingTerms:
    """The loading terms (module docstring) about the steady solution of the model's wake."""
    R, W, P = system.n_rings, A_wake.shape[1], int(pt_off[-1])
    if gamma0 is None:  # the caller may have solved it already (linear_uvlm does)
        gamma0 = steady_gamma(system, e, A, A_wake, te, wake_source)
    gw0 = gamma0[te[wake_source]]
    tp_sizes = [g.shape[1] + 1 for g in grids]
    tp_off = np.concatenate([[0], np.cumsum(tp_sizes)]).astype(np.int64)
    te_points = np.concatenate(
        [
            int(pt_off[k]) + g.shape[0] * (g.shape[1] + 1) + np.arange(g.shape[1] + 1)
            for k, g in enumerate(grids)
        ]  # fmt: skip
    )
    cols = _Columns(P, int(tp_off[-1]), max(z.shape[0] - 1 for z in wake_z))
    vort = _vortices(system, grids, wake_z, pt_off, gamma0, seg_nodes, cols, tp_off)
    a_idx, b_idx = seg_nodes
    # normal wash at the collocation points
    c = system.colloc_A
    nrm = system.normal_A
    u_c = induced_velocity(c, vort.a, vort.b, vort.gamma, core_radius)
    Bn = np.zeros((R, P, 3))
    Bw = np.zeros((cols.K, R, cols.n_tp, 3))

    def normalwash(rows, Jx, lat, wake):
        Bn[rows] = np.einsum("ri,ripc->rpc", nrm[rows], lat)
        Bw[:, rows] = np.einsum("ri,ridtc->drtc", nrm[rows], wake)
        Bx[rows] = 0.25 * np.einsum("ri,ric->rc", nrm[rows], Jx)

    Bx = np.zeros((R, 3))
    _jacobians(c, vort, cols, None, core_radius, normalwash)
    ring, p = ring_corners(grids, system.offsets, pt_off)
    np.add.at(Bn, (ring, p), Bx[ring])
    e_eff = e[None, :] + u_c
    blocks = []
    for k, g in enumerate(grids):
        ek = e_eff[system.offsets[k] : system.offsets[k + 1]].reshape(*g.shape, 3)
        blocks.append(normal_derivative(g.zeta_A, ek, int(pt_off[k]), P))
    B_disp = sp.vstack(blocks).toarray() + Bn.reshape(R, 3 * P)
    # forces on the bound segments
    segs = system.segments
    mid = 0.5 * (segs.a + segs.b)
    lvec = segs.b - segs.a
    ns = len(mid)
    u_m = induced_velocity(mid, vort.a, vort.b, vort.gamma, core_radius)
    v0 = e[None, :] + u_m  # a segment induces nothing at its own mid-point
    gf = S_b @ gamma0 + S_w @ gw0  # net strengths (trailing edge with the wake's first row)
    Ub = bound_velocity_aic(system, mid, core_radius)  # (ns, 3, R)
    wakes = [Wake(z, np.zeros((z.shape[0] - 1, z.shape[1] - 1)), g.mirror)
             for z, g in zip(wake_z, grids, strict=True)]  # fmt: skip
    Uw = wake_velocity_aic(wakes, mid, core_radius)  # (ns, 3, W)
    v0xl = cross(v0, lvec)
    MG = v0xl[:, :, None] * S_b.toarray()[:, None, :] + _cross_cols(Ub, lvec, gf)
    MW = v0xl[:, :, None] * S_w.toarray()[:, None, :] + _cross_cols(Uw, lvec, gf)
    D3 = _half_to_ends_csc(a_idx, b_idx, P)
    F_disp = np.zeros((3 * P, 3 * P))
    F_wg = np.zeros((cols.K, 3 * P, 3 * cols.n_tp))

    def forces(rows, Jx, lat, wake):
        e_ = np.arange(len(rows))
        lat[e_, :, a_idx[rows]] += 0.5 * Jx
        lat[e_, :, b_idx[rows]] += 0.5 * Jx
        g = gf[rows]
        MD = _cross_cols(lat, lvec[rows], g)
        Sv = g[:, None, None] * skew(v0[rows])
        MD[e_, :, b_idx[rows]] += Sv
        MD[e_, :, a_idx[rows]] -= Sv
        Dc = D3[:, (3 * rows[:, None] + np.arange(3)).ravel()]
        F_disp[:] += Dc @ MD.reshape(3 * len(rows), 3 * P)
        _cross_to_ends(wake.reshape(len(rows), 3, cols.K, -1), np.ascontiguousarray(lvec[rows]),
                       g, a_idx[rows], b_idx[rows], F_wg)  # fmt: skip

    _jacobians(mid, vort, cols, vort.bound_index, core_radius, forces)
    MV = np.zeros((ns, 3, P, 3))
    rows = np.arange(ns)
    Sl = 0.5 * gf[:, None, None] * skew(lvec)
    MV[rows, :, a_idx] += Sl
    MV[rows, :, b_idx] += Sl
    f0 = D3 @ (gf[:, None] * v0xl).ravel()
    return LoadingTerms(
        gamma0=gamma0,
        B_disp=B_disp,
        F_gamma=D3 @ MG.reshape(3 * ns, R),
        F_wake=D3 @ MW.reshape(3 * ns, W),
        F_disp=F_disp,
        F_vel=D3 @ MV.reshape(3 * ns, 3 * P),
        f0=f0,
        te_points=te_points,
        B_wake_geom=Bw.reshape(cols.K, R, 3 * cols.n_tp),
        F_wake_geom=F_wg,
    )


def _half_to_ends_csc(a_idx: NDArray, b_idx: NDArray, P: int) -> sp.csc_matrix:
    """``_half_to_ends`` as CSC, kept between models by the end nodes' values (a function of
    the lattice's topology alone, rebuilt per speed before: ~1.5 ms of an SFW model)."""
    a, b = np.ascontiguousarray(a_idx, np.int64), np.ascontiguousarray(b_idx, np.int64)
    return _half_to_ends_by_key(a.tobytes(), b.tobytes(), int(P))


@lru_cache(maxsize=8)
def _half_to_ends_by_key(a: bytes, b: bytes, P: int) -> sp.csc_matrix:
    D = _half_to_ends(np.frombuffer(a, np.int64), np.frombuffer(b, np.int64), P).tocsc()
    for x in (D.data, D.indices, D.indptr):
        x.flags.writeable = False
    return D


def _half_to_ends(a_idx: NDArray, b_idx: NDArray, P: int) -> sp.csr_matrix:
    """(3P, 3 ns): each segment's force vector half to each end node."""
    ns = len(a_idx)
    cols = (3 * np.arange(ns)[:, None] + np.arange(3)).ravel()
    ra = (3 * a_idx[:, None] + np.arange(3)).ravel()
    rb = (3 * b_idx[:, None] + np.arange(3)).ravel()
    vals = np.full(2 * len(cols), 0.5)
    return sp.csr_matrix(
        (vals, (np.concatenate([ra, rb]), np.concatenate([cols, cols]))), shape=(3 * P, 3 * ns)
    )
