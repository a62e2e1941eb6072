"""Reference-loading terms of the linear UVLM: linearising about a lifting lattice (Gamma_0 != 0).

About a steady reference (lattice zeta_0 at rest in the stream V e, bound strengths Gamma_0 =
V gamma_0 with the frozen wake carrying the trailing-edge strengths), the terms of the nonlinear
UVLM that multiply Gamma_0 are

  normal wash  w = V [ dn . (e + u_0(c)) + n . (du_0/dc dc + du_0/dzeta dzeta) ]     (Eq. 7),
  forces       f_s = rho g_s (v_s x l_s) with v_s = V e + u(mid_s) - zeta_dot_mid:
               df_s = rho dg_s (v_0 x l) + rho g0_s (dv_s x l + v_0 x dl),
               dv_s = U_b dGamma + U_w dGamma* + V du_0/dzeta dzeta - dzeta_dot_mid,

u_0 = V u(gamma_0) the velocity induced by the reference bound and wake rings (images
included), du_0/dzeta from ``velocity_geometry_jacobian`` (the bound rings move with the lattice,
the wake's first row with the trailing edge, later wake rows are frozen as in Eq. 8). Every
matrix is per unit V (gamma_0 = Gamma_0 / V), so one model serves every speed at a fixed
reference shape, as for the unloaded model. The gust contribution rho g0 (u_gust x l) to the
forces is not included (its lift is second order; gusts enter through the normal wash).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.sparse as sp
from numpy.typing import NDArray

from flexwing.aero.biot_savart import induced_velocity, velocity_geometry_jacobian
from flexwing.aero.lattice import SurfaceGrid, in_mirror_plane, ring_segments
from flexwing.aero.system import BoundSystem, Wake, bound_velocity_aic, wake_velocity_aic

FLIP = np.array([1.0, -1.0, 1.0])


@dataclass
class LoadingTerms:
    """Per-unit-V reference-loading matrices (sizes as in LinearUVLM): ``gamma0`` (R,),
    ``B_disp`` (R, 3P) the complete geometric normal-wash derivative, ``F_gamma`` (3P, R) and
    ``F_wake`` (3P, W) per unit rho V Gamma, ``F_disp`` (3P, 3P) per unit rho V^2 dzeta,
    ``F_vel`` (3P, 3P) per unit rho V dzeta_dot, ``f0`` (3P,) reference nodal forces per unit
    rho V^2."""

    gamma0: NDArray
    B_disp: NDArray
    F_gamma: NDArray
    F_wake: NDArray
    F_disp: NDArray
    F_vel: NDArray
    f0: NDArray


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


def _add(parts: list, a, b, g, ca, cb, mirror: bool, in_plane: NDArray, P: int) -> NDArray:
    """Append segments (and, mirrored, their images riding on columns + P) to ``parts``;
    returns the kept mask (segments in the mirror plane cancel with their images)."""
    keep = ~in_plane if mirror else np.ones(len(a), bool)
    parts.append((a[keep], b[keep], g[keep], ca[keep], cb[keep]))
    if mirror:
        img_b = np.where(cb[keep] >= 0, cb[keep] + P, -1)
        img_a = np.where(ca[keep] >= 0, ca[keep] + P, -1)
        parts.append((b[keep] * FLIP, a[keep] * FLIP, g[keep], img_b, img_a))
    return keep


def _vortices(
    system: BoundSystem,
    grids: Sequence[SurfaceGrid],
    wake_z: Sequence[NDArray],
    pt_off: NDArray,
    gamma0: NDArray,
    seg_nodes: tuple[NDArray, NDArray],
) -> _Vortices:
    P = int(pt_off[-1])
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
            in_mirror_plane(segs), P,
        )  # fmt: skip
        idx = np.full(ns, -1)
        idx[keep] = count + np.arange(keep.sum())
        bound_index.append(idx)
        count += keep.sum() * (2 if g.mirror else 1)
        s0 += ns
        # frozen wake: row 0 rides on the trailing edge, later rows are fixed
        zw = wake_z[k]
        K = zw.shape[0] - 1
        gw = np.broadcast_to(gamma0[system.te_rings(k)], (K, n))
        wsegs = ring_segments(zw)
        wa, wb = segment_nodes(K, n)
        te_pt = int(pt_off[k]) + m * (n + 1)

        def col(q, te_pt=te_pt, n=n):
            return np.where(q < n + 1, te_pt + q, -1)

        keep = _add(
            parts, wsegs.a, wsegs.b, wsegs.strengths(gw), col(wa), col(wb), g.mirror,
            in_mirror_plane(wsegs), P,
        )  # fmt: skip
        count += keep.sum() * (2 if g.mirror else 1)
    cat = [np.concatenate(x) for x in zip(*parts, strict=True)]
    return _Vortices(*cat, np.concatenate(bound_index))


def segment_nodes(m: int, n: int, offset: int = 0) -> tuple[NDArray, NDArray]:
    """Grid points a, b of every segment of ``ring_segments`` on an (m, n) ring grid (spanwise
    lines, then chordwise), point (i, j) at offset + i (n + 1) + j."""
    i, j = np.meshgrid(np.arange(m + 1), np.arange(n), indexing="ij")
    a_s, b_s = i * (n + 1) + j, i * (n + 1) + j + 1
    i, j = np.meshgrid(np.arange(m), np.arange(n + 1), indexing="ij")
    a_c, b_c = i * (n + 1) + j, (i + 1) * (n + 1) + j
    a = offset + np.concatenate([a_s.ravel(), a_c.ravel()])
    b = offset + np.concatenate([b_s.ravel(), b_c.ravel()])
    return a, b


def ring_corners(
    grids: Sequence[SurfaceGrid], ring_offsets: NDArray, pt_off: NDArray
) -> tuple[NDArray, NDArray]:
    """(ring, point) index pairs of the four corners of every bound ring (4 R each)."""
    rings, points = [], []
    for k, g in enumerate(grids):
        m, n = g.shape
        ii, jj = np.meshgrid(np.arange(m), np.arange(n), indexing="ij")
        ring = ring_offsets[k] + (ii * n + jj).ravel()
        for di in (0, 1):
            for dj in (0, 1):
                rings.append(ring)
                points.append(pt_off[k] + ((ii + di) * (n + 1) + jj + dj).ravel())
    return np.concatenate(rings), np.concatenate(points)


def _fold_images(J: NDArray, P: int) -> NDArray:
    """(E, 3, 2P, 3) derivatives on the lattice and its image -> (E, 3, P, 3) on the lattice:
    x_image = S x, so d/dx = d/dx_image S."""
    return J[:, :, :P] + J[:, :, P:] * FLIP


def _cross_cols(J: NDArray, l: NDArray) -> NDArray:
    """(-[l x]) J = J x l column by column: J (E, 3, ...) with l (E, 3)."""
    Jm = np.moveaxis(J, 1, -1)
    lb = l.reshape(l.shape[0], *([1] * (Jm.ndim - 2)), 3)
    return np.moveaxis(np.cross(Jm, lb), -1, 1)


def _skew(v: NDArray) -> NDArray:
    """[v x] (E, 3, 3)."""
    S = np.zeros((len(v), 3, 3))
    S[:, 0, 1], S[:, 0, 2] = -v[:, 2], v[:, 1]
    S[:, 1, 0], S[:, 1, 2] = v[:, 2], -v[:, 0]
    S[:, 2, 0], S[:, 2, 1] = -v[:, 1], v[:, 0]
    return S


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
) -> LoadingTerms:
    """The loading terms (module docstring) about the steady solution of the frozen-wake model."""
    R, W, P = system.n_rings, A_wake.shape[1], int(pt_off[-1])
    # steady reference: (A + A* C_te) gamma_0 = -n . e
    C_te = sp.csr_matrix((np.ones(W), (np.arange(W), te[wake_source])), shape=(W, R))
    gamma0 = scipy.linalg.solve(A + (C_te.T @ A_wake.T).T, -(system.normal_A @ e))
    gw0 = gamma0[te[wake_source]]
    vort = _vortices(system, grids, wake_z, pt_off, gamma0, seg_nodes)
    a_idx, b_idx = seg_nodes
    # normal wash at the collocation points
    c = system.colloc_A
    u_c = induced_velocity(c, vort.a, vort.b, vort.gamma, core_radius)
    Jx, Jg = velocity_geometry_jacobian(
        c, vort.a, vort.b, vort.gamma, vort.col_a, vort.col_b, 2 * P, None, core_radius
    )
    Jg = _fold_images(Jg, P)
    nrm = system.normal_A
    Bn = np.einsum("ri,ripc->rpc", nrm, Jg)
    nJx = 0.25 * np.einsum("ri,ric->rc", nrm, Jx)
    ring, p = ring_corners(grids, system.offsets, pt_off)
    np.add.at(Bn, (ring, p), nJx[ring])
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
    skip = vort.bound_index
    u_m = induced_velocity(mid, vort.a, vort.b, vort.gamma, core_radius)
    # a segment's own mid-point sees no self-induction (the cut-off core), as in the stepper
    v0 = e[None, :] + u_m
    gf = S_b @ gamma0 + S_w @ gw0  # net strengths (trailing edge with the wake's first row)
    Ub = bound_velocity_aic(system, mid, core_radius)  # (ns, 3, R)
    wakes = [Wake(z, np.zeros((z.shape[0] - 1, z.shape[1] - 1)), g.mirror)
             for z, g in zip(wake_z, grids, strict=True)]  # fmt: skip
    Uw = wake_velocity_aic(wakes, mid, core_radius)  # (ns, 3, W)
    v0xl = np.cross(v0, lvec)
    MG = v0xl[:, :, None] * S_b.toarray()[:, None, :] + gf[:, None, None] * _cross_cols(Ub, lvec)
    MW = v0xl[:, :, None] * S_w.toarray()[:, None, :] + gf[:, None, None] * _cross_cols(Uw, lvec)
    Jx, Jg = velocity_geometry_jacobian(
        mid, vort.a, vort.b, vort.gamma, vort.col_a, vort.col_b, 2 * P, skip, core_radius
    )
    J = _fold_images(Jg, P)
    rows = np.arange(ns)
    J[rows, :, a_idx] += 0.5 * Jx
    J[rows, :, b_idx] += 0.5 * Jx
    MD = gf[:, None, None, None] * _cross_cols(J, lvec)
    Sv = gf[:, None, None] * _skew(v0)
    MD[rows, :, b_idx] += Sv
    MD[rows, :, a_idx] -= Sv
    MV = np.zeros((ns, 3, P, 3))
    Sl = 0.5 * gf[:, None, None] * _skew(lvec)
    MV[rows, :, a_idx] += Sl
    MV[rows, :, b_idx] += Sl
    D3 = _half_to_ends(a_idx, b_idx, P)
    f0 = D3 @ (gf[:, None] * v0xl).ravel()
    return LoadingTerms(
        gamma0=gamma0,
        B_disp=B_disp,
        F_gamma=D3 @ MG.reshape(3 * ns, R),
        F_wake=D3 @ MW.reshape(3 * ns, W),
        F_disp=D3 @ MD.reshape(3 * ns, 3 * P),
        F_vel=D3 @ MV.reshape(3 * ns, 3 * P),
        f0=f0,
    )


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
