"""Linear UVLM on a frozen reference geometry with a prescribed, frozen wake (Eqs. 7-8).

About a reference lattice zeta_0 at rest in a uniform stream V e (zero reference loading,
Gamma_0 = 0: the wing at zero incidence, as for the Ricketts & Doggett flutter), one step
k -> k + 1 of the nonlinear stepper (aero/unsteady.py) linearises to

  Eq. (8)  Gamma*_{k+1} = C_Gamma Gamma_k + C*_Gamma Gamma*_k   (TE strengths shed into wake row
           0, row r into row r + 1, the last row dropped),
  Eq. (7)  A Gamma_{k+1} + A* Gamma*_{k+1} + w_{k+1} = 0,
           w = V e . dn(dzeta) - n_0 . dzeta_dot_c + n_0 . u_gust     (normal wash, R),
  forces   f = rho V D_s [(e x l_0) (S_b Gamma + S_w Gamma*)] + rho D_r (S n)_0 Gamma_dot,
           Gamma_dot_{k+1} = (Gamma_{k+1} - Gamma_k) / dt            (order 1), or
                           = (3 Gamma_{k+1} - 4 Gamma_k + Gamma_{k-1}) / (2 dt)  (order 2),

with D_s, D_r the half-to-each-end / quarter-to-each-corner distribution of the segment and ring
forces onto the grid nodes (aero/forces.py). The wake rows lie at zeta_TE + r ds e, ds = V dt the
wake panel (default: the bound panel chord c / M); every matrix above depends on the geometry and
ds only, never on V, so one model serves every speed (V and dt = ds / V enter as scalars).

Reference loading: about a lifting reference (incidence, camber, a deformed lattice with its
frozen wake along e) the derivatives of rho Gamma (V x l) with respect to the segment geometry,
the segment velocities and the induced velocities, and the dependence of A and A* on the
geometry, multiply Gamma_0 and are added by linear/loading.py: B_disp becomes the complete
geometric normal-wash derivative, F_gamma / F_wake use the reference relative velocity
V e + u_0 and the induced-velocity change, and F_disp (per unit rho V^2 dzeta) and F_vel (per
unit rho V dzeta_dot) are the direct force terms. With Gamma_0 = 0 they vanish and are skipped.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray

from flexwing.aero.biot_savart import lattice_normalwash_influence
from flexwing.aero.lattice import SurfaceGrid, in_mirror_plane
from flexwing.aero.system import BoundSystem, bound_aic, build_system
from flexwing.aero.unsteady import panel_length, surface_chord, wake_rows
from flexwing.errors import CaseError
from flexwing.linear import loading
from flexwing.linear.statespace import DiscreteStateSpace

LOADED_TOL = 1e-10  # |gamma_0| per unit speed (m) below which the reference does not lift


def gamma_dot_filter(z: complex | NDArray, order: int) -> complex | NDArray:
    """g(z) with Gamma_dot = g(z) Gamma / dt in the z-domain (backward difference of ``order``)."""
    zi = 1.0 / z
    if order == 1:
        return 1.0 - zi
    return 0.5 * (3.0 - 4.0 * zi + zi * zi)


@dataclass
class LinearUVLM:
    """The speed-independent matrices of the linear UVLM about a frozen lattice.

    Sizes: R bound rings, W wake rings, P grid points (all surfaces, flattened surface by surface,
    point (i, j) of surface k at ``point_offsets[k] + i (N + 1) + j``), 3P lattice coordinates.
    ``A`` (R, R) bound AIC and its LU; ``A_wake`` (R, W); ``wake_delay`` (W,) steps since the
    ring was shed (row r: r + 1); ``wake_source`` (W,) index into ``te`` (the trailing-edge bound
    rings, n_te) of the ring whose strength it carries; ``B_disp`` (R, 3P) e . dn per unit
    dzeta; ``B_vel`` (R, 3P) n_0 . dzeta_dot_c; ``normal`` (R, 3) for gust inputs; ``F_gamma``
    (3P, R) and ``F_wake`` (3P, W) nodal forces per unit rho V Gamma; ``F_gamma_dot`` (3P, R) per
    unit rho Gamma_dot.
    """

    system: BoundSystem
    V_dir_A: NDArray
    ds: float
    core_radius: float
    gamma_dot_order: int
    A: NDArray
    lu: tuple
    A_wake: NDArray
    wake_zeta_A: tuple[NDArray, ...]
    wake_delay: NDArray[np.int64]
    wake_source: NDArray[np.int64]
    te: NDArray[np.int64]
    B_disp: sp.csr_matrix
    B_vel: sp.csr_matrix
    normal: NDArray
    F_gamma: sp.csr_matrix
    F_wake: sp.csr_matrix
    F_gamma_dot: sp.csr_matrix
    point_offsets: NDArray[np.int64]
    F_disp: sp.csr_matrix
    F_vel: sp.csr_matrix
    gamma0: NDArray
    f0: NDArray
    te_points: NDArray[np.int64]
    B_wake_geom: NDArray
    F_wake_geom: NDArray

    @property
    def loaded(self) -> bool:
        """True when the model carries the reference-loading terms (Gamma_0 != 0)."""
        return bool(np.any(self.gamma0))

    @property
    def n_rings(self) -> int:
        return self.system.n_rings

    @property
    def n_wake(self) -> int:
        return len(self.wake_delay)

    @property
    def n_points(self) -> int:
        return int(self.point_offsets[-1])

    @property
    def shift(self) -> tuple[sp.csr_matrix, sp.csr_matrix]:
        """Eq. (8): (C_Gamma (W, R), C*_Gamma (W, W)), sparse."""
        W, R = self.n_wake, self.n_rings
        first = np.nonzero(self.wake_delay == 1)[0]
        C_g = sp.csr_matrix(
            (np.ones(len(first)), (first, self.te[self.wake_source[first]])), shape=(W, R)
        )
        # ring with delay d + 1 takes the strength of the ring with delay d and the same source
        pairs = zip(self.wake_source.tolist(), self.wake_delay.tolist(), strict=True)
        key = {sd: i for i, sd in enumerate(pairs)}
        later = np.nonzero(self.wake_delay > 1)[0]
        prev = [key[(int(self.wake_source[i]), int(self.wake_delay[i]) - 1)] for i in later]
        C_w = sp.csr_matrix((np.ones(len(later)), (later, prev)), shape=(W, W))
        return C_g, C_w

    def normalwash(self, V: float, dzeta: NDArray, dzeta_dot: NDArray, u_gust=None) -> NDArray:
        """w (R,) of Eq. (7) for lattice increments (3P,) and gust velocities (R, 3)."""
        w = V * (self.B_disp @ dzeta) - self.B_vel @ dzeta_dot
        if u_gust is not None:
            w = w + np.einsum("ri,ri->r", self.normal, np.asarray(u_gust, float))
        return w

    def forces(self, V, rho, gamma, gamma_wake, gamma_dot) -> NDArray:
        """Nodal lattice forces (3P,): linearised Joukowski plus rho Gamma_dot S n."""
        return rho * V * (self.F_gamma @ gamma + self.F_wake @ gamma_wake) + rho * (
            self.F_gamma_dot @ gamma_dot
        )

    def state_space(self, V: float, rho: float = 1.0) -> DiscreteStateSpace:
        """Eqs. (7)-(8) as x(k+1) = A x(k) + B u(k), y(k) = C x(k): states (Gamma, Gamma*,
        Gamma_dot[, Gamma_prev]); inputs u(k) = (dzeta, dzeta_dot (3P each), gust velocities at the
        collocation points (3R)) of step k + 1; outputs the nodal lattice forces (3P).

        About a lifting reference the forces also depend on the lattice motion directly
        (F_disp, F_vel) and the normal wash and forces on the trailing edge's past motion (the
        wake geometry): the states then also hold the last input (dzeta_k, dzeta_dot_k) and the
        trailing-edge displacements of the last K steps ("te_lag"), so that y(k) = C x(k)
        remains the force at step k."""
        R, W, P3 = self.n_rings, self.n_wake, 3 * self.n_points
        dt = self.ds / V
        two = self.gamma_dot_order == 2
        K, nte = (len(self.B_wake_geom), 3 * len(self.te_points)) if self.loaded else (0, 0)
        sizes = [R, W, R] + ([R] if two else [])
        n_aero = int(np.sum(sizes))
        if self.loaded:
            sizes += [2 * P3] + [nte] * K  # last input, trailing-edge history
        off = np.concatenate([[0], np.cumsum(sizes)])
        N = int(off[-1])
        iG, iW, iD = (slice(off[k], off[k + 1]) for k in range(3))
        C_g, C_w = self.shift
        Ew = np.zeros((W, N))
        Ew[:, iG] = C_g.toarray()
        Ew[:, iW] = C_w.toarray()
        G = scipy.linalg.lu_solve(self.lu, self.A_wake)
        gust = sp.csr_matrix(
            (self.normal.ravel(), (np.repeat(np.arange(R), 3), np.arange(3 * R))), shape=(R, 3 * R)
        )
        Bw = sp.hstack([V * self.B_disp, -self.B_vel, gust]).toarray()
        A = np.zeros((N, N))
        B = np.zeros((N, Bw.shape[1]))
        A[iW] = Ew
        A[iG] = -G @ Ew
        B[iG] = -scipy.linalg.lu_solve(self.lu, Bw)
        c1 = 1.5 / dt if two else 1.0 / dt
        A[iD] = c1 * A[iG]
        B[iD] = c1 * B[iG]
        A[iD, iG] -= (2.0 if two else 1.0) / dt * np.eye(R)
        if two:
            iP = slice(off[3], off[4])
            A[iD, iP] += 0.5 / dt * np.eye(R)
            A[iP, iG] = np.eye(R)
        C = np.zeros((P3, N))
        C[:, iG] = rho * V * self.F_gamma.toarray()
        C[:, iW] = rho * V * self.F_wake.toarray()
        C[:, iD] = rho * self.F_gamma_dot.toarray()
        blocks = ["Gamma", "Gamma_wake", "Gamma_dot"] + (["Gamma_prev"] if two else [])
        names = [f"{b}_{i}" for b, m in zip(blocks, sizes[: len(blocks)], strict=True)
                 for i in range(m)]  # fmt: skip
        xyz = [f"{c}{p}" for p in range(self.n_points) for c in "xyz"]
        if self.loaded:
            self._loaded_blocks(A, B, C, off[len(blocks)], n_aero, K, nte, V, rho, c1)
            names += [f"dzeta_{s}_k" for s in xyz] + [f"dzeta_dot_{s}_k" for s in xyz]
            names += [f"te_lag{d}_{i}" for d in range(1, K + 1) for i in range(nte)]
        inputs = [f"dzeta_{s}" for s in xyz] + [f"dzeta_dot_{s}" for s in xyz]
        inputs += [f"gust_{c}_{i}" for i in range(R) for c in "xyz"]
        outputs = [f"f_{s}" for s in xyz]
        D = np.zeros((P3, B.shape[1]))
        return DiscreteStateSpace(A, B, C, D, dt, names, inputs, outputs, {"V": V, "rho": rho})

    def _loaded_blocks(self, A, B, C, u0, n_aero, K, nte, V, rho, c1) -> None:
        """The last-input and trailing-edge-history states of ``state_space`` (lifting
        reference): rows and columns from ``u0`` on; the aerodynamic rows take the wake
        geometry of the trailing edge d steps before k + 1."""
        P3 = 3 * self.n_points
        te = (3 * self.te_points[:, None] + np.arange(3)).ravel()
        iG = slice(0, self.n_rings)
        iD = slice(self.n_rings + self.n_wake, 2 * self.n_rings + self.n_wake)
        u_z, u_zd = slice(u0, u0 + P3), slice(u0 + P3, u0 + 2 * P3)
        lag = [u0 + 2 * P3 + j * nte for j in range(K)]
        B[u0 : u0 + 2 * P3, : 2 * P3] = np.eye(2 * P3)  # the last input
        if K:
            A[lag[0] : lag[0] + nte, u_z.start + te] = np.eye(nte)  # te(dzeta_k)
        for j in range(1, K):
            A[lag[j] : lag[j] + nte, lag[j - 1] : lag[j - 1] + nte] = np.eye(nte)
        for d in range(1, K + 1):  # wash at k + 1 from the trailing edge at k + 1 - d
            X = -V * scipy.linalg.lu_solve(self.lu, self.B_wake_geom[d - 1])
            cols = u_z.start + te if d == 1 else np.arange(lag[d - 2], lag[d - 2] + nte)
            A[iG, cols] += X
            A[iD, cols] += c1 * X
            c0 = lag[d - 1]  # force at k from the trailing edge at k - d
            C[:, c0 : c0 + nte] += rho * V * V * self.F_wake_geom[d - 1]
        C[:, u_z] += rho * V * V * self.F_disp.toarray()
        C[:, u_zd] += rho * V * self.F_vel.toarray()

    def simulate(
        self,
        V: float,
        rho: float,
        dzeta: NDArray,
        dzeta_dot: NDArray,
        u_gust: NDArray | None = None,
    ) -> tuple[NDArray, NDArray]:
        """Step Eqs. (7)-(8) from rest for lattice increments (n_steps, 3P) given at steps
        1..n (dt = ds / V); returns nodal forces (n_steps, 3P) and bound strengths (n_steps, R).
        The first step uses the first-order Gamma_dot, as the nonlinear stepper does."""
        dt = self.ds / V
        C_g, C_w = self.shift
        R, W = self.n_rings, self.n_wake
        g, gp, gw = np.zeros(R), np.zeros(R), np.zeros(W)
        out_f, out_g = [], []
        dzeta = np.asarray(dzeta, float)
        te = (3 * self.te_points[:, None] + np.arange(3)).ravel()
        K = len(self.B_wake_geom)
        for k in range(len(dzeta)):
            gw = C_g @ g + C_w @ gw
            ug = None if u_gust is None else u_gust[k]
            w = self.normalwash(V, dzeta[k], dzeta_dot[k], ug)
            f_geom = 0.0
            for d in range(1, min(K, k) + 1):  # the wake rows shed d steps ago
                te_d = dzeta[k - d, te]
                w = w + V * (self.B_wake_geom[d - 1] @ te_d)
                f_geom = f_geom + rho * V * V * (self.F_wake_geom[d - 1] @ te_d)
            rhs = -(self.A_wake @ gw + w)
            g_new = scipy.linalg.lu_solve(self.lu, rhs)
            if self.gamma_dot_order == 2 and k >= 1:
                gd = (3 * g_new - 4 * g + gp) / (2 * dt)
            else:
                gd = (g_new - g) / dt
            gp, g = g, g_new
            f = self.forces(V, rho, g, gw, gd)
            if self.loaded:
                f = f + rho * V * (V * (self.F_disp @ dzeta[k]) + self.F_vel @ dzeta_dot[k])
                f = f + f_geom
            out_f.append(f)
            out_g.append(g)
        return np.array(out_f), np.array(out_g)


# ---------------------------------------------------------------------------------------------
# construction


def _normal_derivative(zeta: NDArray, e: NDArray, offset: int, n_pts: int) -> sp.coo_matrix:
    """Sparse (rings, 3 n_pts): e . dn of every ring for corner increments, n = c / |c|,
    c = d1 x d2: e . dn = [(e_perp x d1) . dd2 - (e_perp x d2) . dd1] / |c|; e (3,) or one
    vector per ring (M, N, 3)."""
    m, n = zeta.shape[0] - 1, zeta.shape[1] - 1
    e = np.broadcast_to(np.asarray(e, float), (m, n, 3))
    d1 = zeta[1:, 1:] - zeta[:-1, :-1]
    d2 = zeta[:-1, 1:] - zeta[1:, :-1]
    c = np.cross(d1, d2)
    cn = np.linalg.norm(c, axis=-1, keepdims=True)
    nrm = c / cn
    ep = e - np.sum(nrm * e, axis=-1, keepdims=True) * nrm
    g1 = -np.cross(ep, d2) / cn  # coefficient of dd1
    g2 = np.cross(ep, d1) / cn  # coefficient of dd2
    ii, jj = np.meshgrid(np.arange(m), np.arange(n), indexing="ij")
    ring = (ii * n + jj).ravel()
    pid = lambda a, b: offset + (a * (n + 1) + b).ravel()  # noqa: E731
    # d1 = z[i+1, j+1] - z[i, j]; d2 = z[i, j+1] - z[i+1, j]
    terms = [
        (pid(ii + 1, jj + 1), g1.reshape(-1, 3)),
        (pid(ii, jj), -g1.reshape(-1, 3)),
        (pid(ii, jj + 1), g2.reshape(-1, 3)),
        (pid(ii + 1, jj), -g2.reshape(-1, 3)),
    ]
    rows, cols, vals = [], [], []
    for p, coef in terms:
        for c3 in range(3):
            rows.append(ring)
            cols.append(3 * p + c3)
            vals.append(coef[:, c3])
    return sp.coo_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
        shape=(m * n, 3 * n_pts),
    )


def _corner_average(zeta: NDArray, normal: NDArray, offset: int, n_pts: int) -> sp.coo_matrix:
    """Sparse (rings, 3 n_pts): n_0 . dzeta_dot at the ring centre (mean of the corners)."""
    m, n = zeta.shape[0] - 1, zeta.shape[1] - 1
    ii, jj = np.meshgrid(np.arange(m), np.arange(n), indexing="ij")
    ring = (ii * n + jj).ravel()
    nr = normal.reshape(-1, 3)
    rows, cols, vals = [], [], []
    for di in (0, 1):
        for dj in (0, 1):
            p = offset + ((ii + di) * (n + 1) + jj + dj).ravel()
            for c3 in range(3):
                rows.append(ring)
                cols.append(3 * p + c3)
                vals.append(0.25 * nr[:, c3])
    return sp.coo_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
        shape=(m * n, 3 * n_pts),
    )


def full_csr(x: NDArray) -> sp.csr_matrix:
    """A dense matrix that is all but full (the loaded reference's terms: 99 % nonzero) as CSR
    with every entry stored: no scan for its zeros (6 ms of an SFW model's 70), the products
    unchanged (a stored zero adds 0)."""
    m, n = x.shape
    indices = np.tile(np.arange(n, dtype=np.int32), m)
    indptr = np.arange(0, m * n + 1, n, dtype=np.int32 if m * n < 2**31 else np.int64)
    return sp.csr_matrix((np.ascontiguousarray(x, float).ravel(), indices, indptr), shape=(m, n))


def _half_to_ends_exl(e: NDArray, lvec: NDArray, a_idx: NDArray, b_idx: NDArray, P: int):
    """Sparse (3P, ns): e x l of every bound segment, half to each end node (the unloaded
    forces per unit rho V Gamma of the segment, Eq. 7)."""
    ns = len(lvec)
    exl = np.cross(e[None, :], lvec)  # (ns, 3)
    rows = np.concatenate([3 * a_idx[:, None] + np.arange(3), 3 * b_idx[:, None] + np.arange(3)])
    cols = np.concatenate([np.broadcast_to(np.arange(ns)[:, None], (ns, 3))] * 2)
    vals = np.concatenate([0.5 * exl, 0.5 * exl])
    return sp.csr_matrix((vals.ravel(), (rows.ravel(), cols.ravel())), shape=(3 * P, ns))


def linear_uvlm(
    grids: Sequence[SurfaceGrid],
    V_dir_A: ArrayLike = (1.0, 0.0, 0.0),
    wake_chords: float = 10.0,
    ds: float | None = None,
    core_radius: float = 1e-6,
    gamma_dot_order: int = 2,
    reference_loading: bool | None = None,
) -> LinearUVLM:
    """Build the linear UVLM of Eqs. (7)-(8) about the lattice ``grids`` (reference, at rest).

    ``wake_chords``: wake length in chords of each surface (rows ceil(chords c / ds), as in the
    nonlinear stepper); ``ds``: wake panel V dt (default c / M of the first surface);
    ``reference_loading``: include the terms of a lifting reference (linear/loading.py) — None
    decides from the steady solution (included when the reference lifts), False leaves them out
    (the zero-loading model)."""
    grids = tuple(grids)
    if gamma_dot_order not in (1, 2):
        raise CaseError("gamma_dot_order", gamma_dot_order, "1 or 2")
    e = np.asarray(V_dir_A, float)
    e = e / np.linalg.norm(e)
    system = build_system(grids)
    ds = panel_length(grids[0]) if ds is None else float(ds)
    if not ds > 0:
        raise CaseError("ds", ds, "a wake panel length > 0 (m)")
    R = system.n_rings
    A = bound_aic(system, core_radius)
    lu = scipy.linalg.lu_factor(A)
    pt_sizes = [g.zeta_A.shape[0] * g.zeta_A.shape[1] for g in grids]
    pt_off = np.concatenate([[0], np.cumsum(pt_sizes)]).astype(np.int64)
    P = int(pt_off[-1])
    # frozen wake, Eq. (8)
    te_list = [system.te_rings(k) for k in range(len(grids))]
    te = np.concatenate(te_list)
    te_off = np.concatenate([[0], np.cumsum([len(t) for t in te_list])])
    wake_z, delay, source = [], [], []
    w_off = 0
    for k, g in enumerate(grids):
        K = wake_rows(wake_chords, surface_chord(g), ds)
        n = g.shape[1]
        zw = g.zeta_A[-1][None] + (np.arange(K + 1) * ds)[:, None, None] * e[None, None, :]
        wake_z.append(zw)
        r, j = np.meshgrid(np.arange(K), np.arange(n), indexing="ij")
        delay.append((r + 1).ravel())
        source.append(te_off[k] + j.ravel())
        w_off += K * n
    A_wake = lattice_normalwash_influence(
        system.colloc_A, system.normal_A, wake_z, [g.mirror for g in grids], w_off, core_radius
    )
    # normal wash
    Bv = []
    for k, g in enumerate(grids):
        nrm = system.normal_A[system.offsets[k] : system.offsets[k + 1]]
        Bv.append(_corner_average(g.zeta_A, nrm, int(pt_off[k]), P))
    B_vel = sp.vstack(Bv).tocsr()
    # forces: segment strengths S_b Gamma + S_w Gamma*, times rho V (e x l), half to each end
    segs_b = system.segments
    ns = len(segs_b)
    plane = in_mirror_plane(segs_b)
    keep = np.ones(ns)
    seg_start = 0
    a_idx, b_idx, te_seg, te_src = [], [], [], []
    for k, g in enumerate(grids):
        m, n = g.shape
        a, b = loading.segment_nodes(m, n, int(pt_off[k]))
        a_idx.append(a)
        b_idx.append(b)
        if g.mirror:
            blk = slice(seg_start, seg_start + len(a))
            keep[blk] = np.where(plane[blk], 0.0, 1.0)
        te_seg.append(seg_start + m * n + np.arange(n))
        te_src.append(np.arange(n))
        seg_start += len(a)
    a_idx, b_idx = np.concatenate(a_idx), np.concatenate(b_idx)
    S_b = sp.csr_matrix(
        (
            np.concatenate([segs_b.sign[:, 0], segs_b.sign[:, 1]]) * np.tile(keep, 2),
            (np.tile(np.arange(ns), 2), np.concatenate([segs_b.ring[:, 0], segs_b.ring[:, 1]])),
        ),
        shape=(ns, R),
    )
    # wake row 0 of surface k, column j, is wake ring w_first[k] + j
    cols_w, rows_w = [], []
    w_first = 0
    for k, g in enumerate(grids):
        n = g.shape[1]
        rows_w.append(te_seg[k])
        cols_w.append(w_first + np.arange(n))
        w_first += len(delay[k])
    rows_w, cols_w = np.concatenate(rows_w), np.concatenate(cols_w)
    S_w = sp.csr_matrix((keep[rows_w], (rows_w, cols_w)), shape=(ns, w_off))
    # rho Gamma_dot S n, a quarter to each corner: the transpose of the corner average, times S
    F_gamma_dot = (B_vel.T @ sp.diags(system.area)).tocsr()
    F_disp = sp.csr_matrix((3 * P, 3 * P))
    F_vel = sp.csr_matrix((3 * P, 3 * P))
    gamma0, f0 = np.zeros(R), np.zeros(3 * P)
    te_points = np.zeros(0, np.int64)
    B_wg, F_wg = np.zeros((0, R, 0)), np.zeros((0, 3 * P, 0))
    terms = None
    if reference_loading is not False:
        src = np.concatenate(source)
        g0 = loading.steady_gamma(system, e, A, A_wake, te, src)
        lifting = np.max(np.abs(g0)) > LOADED_TOL * panel_length(grids[0])
        if reference_loading or lifting:
            terms = loading.reference_loading(
                system, grids, wake_z, pt_off, e, A, A_wake, te, src, S_b, S_w,
                (a_idx, b_idx), _normal_derivative, core_radius, g0,
            )  # fmt: skip
    if terms is None:  # the zero-loading terms (a loaded reference's replace them)
        B_disp = sp.vstack(
            [_normal_derivative(g.zeta_A, e, int(pt_off[k]), P) for k, g in enumerate(grids)]
        ).tocsr()
        D_seg = _half_to_ends_exl(e, segs_b.b - segs_b.a, a_idx, b_idx, P)
        F_gamma, F_wake = (D_seg @ S_b).tocsr(), (D_seg @ S_w).tocsr()
    else:
        B_disp, F_gamma, F_wake = map(full_csr, (terms.B_disp, terms.F_gamma, terms.F_wake))
        F_disp, F_vel = full_csr(terms.F_disp), sp.csr_matrix(terms.F_vel)
        gamma0, f0 = terms.gamma0, terms.f0
        te_points, B_wg, F_wg = terms.te_points, terms.B_wake_geom, terms.F_wake_geom
    return LinearUVLM(
        system=system,
        V_dir_A=e,
        ds=ds,
        core_radius=float(core_radius),
        gamma_dot_order=int(gamma_dot_order),
        A=A,
        lu=lu,
        A_wake=A_wake,
        wake_zeta_A=tuple(wake_z),
        wake_delay=np.concatenate(delay).astype(np.int64),
        wake_source=np.concatenate(source).astype(np.int64),
        te=te.astype(np.int64),
        B_disp=B_disp,
        B_vel=B_vel,
        normal=system.normal_A.copy(),
        F_gamma=F_gamma,
        F_wake=F_wake,
        F_gamma_dot=F_gamma_dot,
        point_offsets=pt_off,
        F_disp=F_disp,
        F_vel=F_vel,
        gamma0=gamma0,
        f0=f0,
        te_points=te_points.astype(np.int64),
        B_wake_geom=B_wg,
        F_wake_geom=F_wg,
    )


def flatten_grids(fields: Sequence[NDArray]) -> NDArray:
    """Per-surface (M+1, N+1, 3) arrays -> one (3P,) vector in the model's point order."""
    return np.concatenate([np.asarray(f, float).reshape(-1) for f in fields])
