"""The coupled linear aeroelastic model: linear beam (Newmark) + linear UVLM (Eqs. 7-9).

Coupling (aero/mapping.py, linear at the reference state): lattice motion dzeta = Z q with
Z = T_s Phi, and generalised forces Q = Phi^T T_f f with T_f the conservative load transfer.

Speed scaling (exact). With the wake panel ds = V dt fixed, every aerodynamic matrix is
independent of V: Gamma scales with V, the forces with rho V^2, and dt = ds / V. The model is
built once and evaluated at any (V, rho).

Full-order discrete model (``state_space``): x = (Gamma, Gamma*, Gamma_dot[, Gamma_prev], q, qd).
The algebraic loop (the force at k+1 needs Gamma_{k+1}, which needs the structure at k+1, which
through the implicit Newmark step needs the force at k+1) is closed exactly, without a one-step
lag: the aerodynamic states at k+1 are written as (explicit part from x_k) + (part linear in
s_{k+1} = (q, qd)_{k+1}), substituted into (N), and the 2n x 2n system for s_{k+1} is solved
(a Schur complement on the structural block); the aerodynamic states then follow.

Control surfaces and structural outputs (``state_space(V, rho, controls, outputs)``, linear/
signals.py, docs/state-space.md): the flap's lattice motion Z_delta delta enters like the
structure's Z q, with (delta, delta_dot) inputs at step k + 1; about a lifting reference their
direct and wake-geometry forces need (delta, delta_dot)_k and the delta history as states.

Frequency-domain form (``aero_transfer``, exact, for the eigen-analysis): with x_k = z^k x the
wake is a pure delay, Gamma*_r = z^-(r+1) Gamma_TE, so Eq. (7) reads (A + U(z) P) Gamma = -w with
U(z) P of rank n_te (trailing-edge columns). Woodbury with the factorised A gives
Q = rho V^2 H(z) q, H an n x n matrix costing O(W (n_te + n)) per z once A^-1 A*, A^-1 B Z are
precomputed; the eigenvalues are then the roots of the n x n nonlinear problem
T(z) = M (V/ds)^2 / s(z) + C (V/ds) p(z)/s(z) + K - rho V^2 H(z) (analysis/stability.py).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray

from flexwing.aero.lattice import aircraft_grids
from flexwing.aero.mapping import aircraft_maps, transfer_matrix
from flexwing.errors import CaseError
from flexwing.linear.beam import (
    LinearBeam,
    linear_beam,
    newmark_matrices,
    newmark_pz,
)
from flexwing.linear.signals import (
    control_input_names,
    control_surface_lattice_maps,
    control_surface_names,
    control_transfer_moments,
    node_displacement_output,
    output_names,
    root_load_output,
)
from flexwing.linear.statespace import DiscreteStateSpace
from flexwing.linear.uvlm import LinearUVLM, gamma_dot_filter, linear_uvlm
from flexwing.model.parts import Aircraft, skew
from flexwing.structure.assembly import BeamState, reference_state


def coupling_matrices(
    aircraft: Aircraft,
    state: BeamState,
    Phi: NDArray,
    uvlm: LinearUVLM,
    deflections: dict[str, float] | None = None,
    maps: tuple | None = None,
) -> tuple[NDArray, NDArray]:
    """Z = T_s Phi (3P, n) and Phi^T T_f (n, 3P) = Z^T, with T_s = T_f^T the work-conjugate
    motion of the sparse load transfer T_f (``transfer_matrix``, Eq. (2) of aero/mapping.py);
    ``maps``: ``aircraft_maps(aircraft, deflections)`` when the caller has them."""
    maps = aircraft_maps(aircraft, deflections) if maps is None else maps
    T_f = sp.hstack([transfer_matrix(m, state) for m in maps], format="csc")
    Z = np.asarray(T_f.T @ Phi)
    assert Z.shape[0] == 3 * uvlm.n_points
    return Z, np.ascontiguousarray(Z.T)


def transfer_stiffness(
    aircraft: Aircraft,
    state: BeamState,
    node_forces: NDArray,
    deflections: dict[str, float] | None = None,
    maps: tuple | None = None,
) -> sp.csr_matrix:
    """d(T_f f_0)/d eta (6N, 6N) at fixed lattice forces f_0 (3P,): the moment arms of Eq. (2)
    of aero/mapping.py turn with the sections, d((R o) x f) = [f x][(R o) x] dtheta
    (``maps`` as for coupling_matrices)."""
    rows, cols, vals = [], [], []
    start = 0
    for m in aircraft_maps(aircraft, deflections) if maps is None else maps:
        npts = m.shape[0] * m.shape[1]
        f = np.asarray(node_forces[3 * start : 3 * (start + npts)]).reshape(*m.shape, 3)
        start += npts
        ra = np.einsum("jab,ijb->ija", state.R[m.node_a], m.offset_a)
        rb = np.einsum("jab,ijb->ija", state.R[m.node_b], m.offset_b)
        w = m.weight[None, :, None, None]
        for node, wt, arm in ((m.node_a, 1 - w, ra), (m.node_b, w, rb)):
            blk = wt * np.einsum("...ij,...jk->...ik", skew(f), skew(arm))  # (M+1, N+1, 3, 3)
            nd = np.broadcast_to(node[None, :], f.shape[:2]).ravel()
            r = 6 * nd[:, None, None] + 3 + np.arange(3)[None, :, None]
            c = 6 * nd[:, None, None] + 3 + np.arange(3)[None, None, :]
            rows.append(np.broadcast_to(r, (len(nd), 3, 3)).ravel())
            cols.append(np.broadcast_to(c, (len(nd), 3, 3)).ravel())
            vals.append(blk.reshape(-1, 3, 3).ravel())
    n = aircraft.structure.n_dof
    return sp.csr_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)
    )


@dataclass
class CoupledModel:
    """Speed-independent pieces of the coupled linear model (see the module docstring).

    X1 = A^-1 B_disp Z, X2 = A^-1 B_vel Z (R, n); G = A^-1 A* (R, W); the force operators
    projected on the structure La = Phi^T T_f F_gamma (n, R), Lw (n, W), Lc (n, R); their
    products with G and X; ``assign`` (W, n_te) the 0/1 map of wake rings to their TE source.
    """

    uvlm: LinearUVLM
    beam: LinearBeam
    Z: NDArray
    TfPhi: NDArray
    alpha: float
    X1: NDArray
    X2: NDArray
    G: NDArray
    La: NDArray
    Lw: NDArray
    Lc: NDArray
    assign: sp.csr_matrix
    pre: dict
    K_load: NDArray | None = None
    C_load: NDArray | None = None
    X1_wake: NDArray | None = None  # (K, R, n): A^-1 (wake-geometry normal wash) Z_TE per delay
    K_wake: NDArray | None = None  # (K, n, n): generalised wake-geometry forces per delay
    control_names: list[str] = field(default_factory=list)
    Z_delta: NDArray | None = None  # (3P, n_cs): lattice motion per radian (signals.py, S1)
    control: dict = field(default_factory=dict)  # control_terms(): the Z_delta counterparts
    aircraft: Aircraft | None = None
    state: BeamState | None = None

    def __post_init__(self):
        n = self.beam.n
        self.K_load = np.zeros((n, n)) if self.K_load is None else self.K_load
        self.C_load = np.zeros((n, n)) if self.C_load is None else self.C_load

    @property
    def ds(self) -> float:
        return self.uvlm.ds

    @property
    def n(self) -> int:
        return self.beam.n

    def dt(self, V: float) -> float:
        """Time step dt = ds / V (a wake panel as long as a bound panel)."""
        return self.ds / V

    # -- frequency domain -------------------------------------------------------------------

    def aero_transfer(self, z: complex) -> NDArray:
        """H(z) (n, n): generalised aerodynamic forces Q = rho V^2 H(z) q, exact (Woodbury)."""
        p, s = newmark_pz(z, self.alpha)
        rt = p / (self.ds * s)  # qd = V rt q
        g = gamma_dot_filter(z, self.uvlm.gamma_dot_order) / self.ds  # Gamma_dot = V g Gamma
        zd = z ** -np.arange(1.0, self.pre["D_all"].shape[0] + 1)
        return self._transfer(zd, rt, g)

    def _transfer_many(self, zs: NDArray) -> NDArray:
        """H(z) (nz, n, n) at every z of ``zs`` (nz,), each step one stacked product."""
        p, s = newmark_pz(zs, self.alpha)
        g = gamma_dot_filter(zs, self.uvlm.gamma_dot_order) / self.ds
        return self._transfer(None, p / (self.ds * s), g, self._flats(zs))

    def _flats(self, zs: NDArray) -> NDArray:
        """The wake sums (nz, cols) of the delay-grouped tensors at every z of ``zs``."""
        K = self.pre["D_all"].shape[0]
        zd = zs[:, None] ** -np.arange(1.0, K + 1)[None, :]
        both = np.concatenate([zd.real, zd.imag]) @ self.pre["D_all"]
        return both[: len(zs)] + 1j * both[len(zs) :]

    def _wake_blocks(self, flat: NDArray, g: NDArray) -> tuple[NDArray, NDArray, NDArray, int]:
        """(P A^-1 U(z), the wake's forces L Y(z), Lw W(z)) stacked over z from the wake sums
        ``flat`` and g (nz, 1, 1); and the column where the loaded reference's terms start."""
        n, nt, nz = self.n, len(self.uvlm.te), len(flat)
        a, b, c = nt * nt, nt * nt + n * nt, nt * nt + 2 * n * nt
        PY = flat[:, :a].reshape(nz, nt, nt)  # P A^-1 U(z)
        LY = flat[:, a:b].reshape(nz, n, nt) + g * flat[:, b:c].reshape(nz, n, nt)
        d = c + n * nt
        return PY, LY, flat[:, c:d].reshape(nz, n, nt), d

    def _transfer(self, zd: NDArray | None, rt, g, flat=None) -> NDArray:
        """H from the wake delays z^-d (d = 1..K), qd / (V q) = rt and Gamma_dot / (V Gamma) = g:
        the wake sums are contractions of the delay-grouped tensors over d. ``flat`` (nz, cols)
        with rt, g (nz,): the stack of H (nz, n, n)."""
        pr = self.pre
        if flat is None:
            D = pr["D_all"]  # (K, cols) real: one BLAS product per part of z^-d
            flat = zd.real @ D + 1j * (zd.imag @ D)
            return self._transfer(None, np.atleast_1d(rt), np.atleast_1d(g), flat[None])[0]
        n, nt, nz = self.n, len(self.uvlm.te), len(flat)
        rt, g = np.asarray(rt)[:, None, None], np.asarray(g)[:, None, None]
        PY, LY, LwW, d = self._wake_blocks(flat, g)
        PX1, LaX1, LcX1, Kz = pr["PX1"], pr["LaX1"], pr["LcX1"], self.K_load
        if d < flat.shape[1]:  # wake geometry of a loaded reference: delayed trailing-edge motion
            e1, e2, e3 = d + nt * n, d + nt * n + n * n, d + nt * n + 2 * n * n
            PX1 = PX1 + flat[:, d:e1].reshape(nz, nt, n)
            LaX1 = LaX1 + flat[:, e1:e2].reshape(nz, n, n)
            LcX1 = LcX1 + flat[:, e2:e3].reshape(nz, n, n)
            Kz = Kz + flat[:, e3:].reshape(nz, n, n)
        PX = PX1 - rt * pr["PX2"]
        LX = LaX1 - rt * pr["LaX2"] + g * (LcX1 - rt * pr["LcX2"])
        return _woodbury_forces(PY, LY, LwW, PX, LX) + Kz + rt * self.C_load

    def input_transfer_many(self, zs: NDArray, X1: NDArray, X2: NDArray, rt: NDArray) -> NDArray:
        """h(z) (nz, n, m): generalised forces Q = rho V^2 h(z) u of m inputs u that move the
        lattice as the structure does (normal wash of ``X1`` u and of ``X2`` u_dot, (R, m), with
        u_dot = V rt u, ``rt`` (nz, m)), about an unloaded reference: H(z)'s Woodbury form with
        the inputs' columns (a flap: control_terms' X1, X2)."""
        if self.uvlm.loaded:
            raise CaseError("reference", "a lifting reference", "an unloaded one (no flap terms)")
        zs = np.atleast_1d(np.asarray(zs, dtype=complex))
        g = (gamma_dot_filter(zs, self.uvlm.gamma_dot_order) / self.ds)[:, None, None]
        PY, LY, LwW, _ = self._wake_blocks(self._flats(zs), g)
        te, rt = self.uvlm.te, np.asarray(rt)[:, None, :]
        PX = X1[te][None] - rt * X2[te][None]
        LX = self.La @ X1 - rt * (self.La @ X2) + g * (self.Lc @ X1 - rt * (self.Lc @ X2))
        return _woodbury_forces(PY, LY, LwW, PX, LX)

    def structural_operator(self, z: complex, V: float) -> NDArray:
        """S(z) = M (V/ds)^2 / s + C (V/ds) p / s + K, the Newmark dynamic stiffness."""
        p, s = newmark_pz(z, self.alpha)
        r = V / self.ds
        b = self.beam
        return b.M * (r * r / s) + b.C * (r * p / s) + b.K

    def dynamic_matrices(self, zs: NDArray, V: float, rho: float) -> NDArray:
        """T(z) (nz, n, n) at several z (one pass over the wake tensors, stacked products)."""
        zs = np.atleast_1d(np.asarray(zs, dtype=complex))
        p, s = newmark_pz(zs, self.alpha)
        r, b = V / self.ds, self.beam
        S = (b.M * (r * r / s)[:, None, None] + b.C * (r * p / s)[:, None, None]) + b.K
        return S - rho * V * V * self._transfer_many(zs)

    def dynamic_matrix(self, z: complex, V: float, rho: float) -> NDArray:
        """T(z) = S(z) - rho V^2 H(z); its roots are eigenvalues of the full discrete model."""
        return self.structural_operator(z, V) - rho * V * V * self.aero_transfer(z)

    def steady_aero_stiffness(self) -> NDArray:
        """H(1): the steady generalised aerodynamic stiffness per unit rho V^2 (z = 1: no motion
        rates, every wake ring at its TE strength)."""
        return self._transfer(np.ones(self.pre["D_all"].shape[0]), 0.0, 0.0).real

    # -- full-order discrete model ----------------------------------------------------------

    def _selected_controls(self, controls: str | Sequence[str] | None) -> list[int]:
        """Column indices into ``Z_delta`` of ``controls`` (None: none, "all": every one)."""
        if controls is None:
            return []
        if isinstance(controls, str) and controls == "all":
            return list(range(len(self.control_names)))
        if isinstance(controls, str):
            controls = [controls]
        known = {c: i for i, c in enumerate(self.control_names)}
        for c in controls:
            if c not in known:
                what = f"one of {self.control_names}" if known else "no control surfaces"
                raise CaseError("controls", c, f"'all' or control surfaces {what}")
        return [known[c] for c in controls]

    def structural_outputs(self, outputs: str | Sequence | None) -> tuple[NDArray, list[str]]:
        """(C_q (n_y, n), names) of output specs (docs/state-space.md): ("displacement", node
        [, prefix]) -> <prefix>_ux.. (m, frame A); ("load", element[, end[, frame[, prefix]]])
        -> <prefix>_Fx.._Mz (N, N m; section_resultant); "clamped": tip of the first surface
        ("tip") and its root element ("root", the root end, frame A)."""
        if outputs is None:
            return np.zeros((0, self.n)), []
        if self.aircraft is None:
            raise CaseError("outputs", outputs, "a model built by coupled_model (aircraft known)")
        st, Phi = self.aircraft.structure, self.beam.Phi
        if isinstance(outputs, str):
            if outputs != "clamped":
                raise CaseError("outputs", outputs, "'clamped' or a list of output specs")
            nodes = np.asarray(self.aircraft.surfaces[0].nodes)
            pair = (st.elements == nodes[0]) | (st.elements == nodes[1])
            root = int(np.nonzero(pair.all(axis=1))[0][0])  # the element of stations 0, 1
            end = 1 if st.elements[root, 0] == nodes[0] else 2
            outputs = [("displacement", int(nodes[-1]), "tip"), ("load", root, end, "A", "root")]
        rows, names = [], []
        for spec in outputs:
            kind, args = (
                (spec[0], tuple(spec[1:])) if isinstance(spec, tuple | list) else (spec, ())
            )
            if kind == "displacement" and len(args) in (1, 2):
                node = int(args[0])
                prefix = args[1] if len(args) == 2 else f"node{node}"
                rows.append(node_displacement_output(st, Phi, node))
                names += output_names(prefix, "displacement")
            elif kind == "load" and 1 <= len(args) <= 4:
                element, end, frame = (tuple(args[:3]) + (1, "A")[len(args) - 1 :])[:3]
                prefix = args[3] if len(args) == 4 else f"element{int(element)}_end{int(end)}"
                rows.append(root_load_output(st, self.state, Phi, int(element), int(end), frame))
                names += output_names(prefix, "load", frame)
            else:
                expected = "('displacement', node[, prefix]) or ('load', element[, end[, frame"
                raise CaseError("outputs", spec, expected + "[, prefix]]])")
        return np.vstack(rows), names

    def state_space(
        self,
        V: float,
        rho: float = 1.0,
        controls: str | Sequence[str] | None = None,
        outputs: str | Sequence | None = None,
    ) -> DiscreteStateSpace:
        """The full-order x(k+1) = A x + B u, y = C x at speed V (Eq. 9), algebraic loop closed
        exactly (module docstring). Inputs at step k + 1: gust velocities (x, y, z) at the
        collocation points, then for ``controls`` (names, or "all") delta_<cs> and
        delta_dot_<cs> (rad, rad/s), entering Eq. (7) as lattice motion Z_delta delta (Eq. S2).
        Outputs: q, qd, the total aerodynamic force (x, y, z), then ``structural_outputs``.
        About a lifting reference the controls add the states delta_<cs>_k, delta_dot_<cs>_k
        (their value at step k, for the direct force) and delta_<cs>_lag<j> (at k - j, for the
        wake geometry), as q_lag<j> does for the structure (docs/state-space.md)."""
        u, b = self.uvlm, self.beam
        R, W, n = u.n_rings, u.n_wake, b.n
        dt = self.dt(V)
        order = u.gamma_dot_order
        nb = 4 if order == 2 else 3
        Kh = 0 if self.K_wake is None else len(self.K_wake)  # q history: wake geometry
        sel = self._selected_controls(controls)
        nc = len(sel)
        cnames = [self.control_names[i] for i in sel]
        ct = {k: v[..., sel] for k, v in self.control.items()}
        c_states = u.loaded and nc > 0
        sizes = [R, W, R] + ([R] if order == 2 else []) + [n, n] + [n] * Kh
        sizes += [2 * nc] + [nc] * Kh if c_states else []
        off = np.concatenate([[0], np.cumsum(sizes)])
        N = int(off[-1])
        iG, iW, iD = slice(off[0], off[1]), slice(off[1], off[2]), slice(off[2], off[3])
        iP = slice(off[3], off[4]) if order == 2 else None
        iS = slice(off[nb], off[nb + 2])
        c0 = int(off[nb + 2 + Kh])  # control states: (delta, delta_dot)_k, then delta lags
        iC = slice(c0, c0 + 2 * nc)
        lag_c = [c0 + 2 * nc + j * nc for j in range(Kh)]  # delta_{k-1}, delta_{k-2}, ...
        C_g, C_w = u.shift
        Ng = 3 * R
        # Gamma*' = Ew x
        Ew = np.zeros((W, N))
        Ew[:, iG] = C_g.toarray()
        Ew[:, iW] = C_w.toarray()
        # Gamma' = Eg x + Es s' + Eu ug + Ed uc ;  -A^-1 (A* Gamma*' + w')
        Eg = -self.G @ Ew
        # wake rows shed d steps before k + 1 sit where the trailing edge was: q_{k+1-d}
        hist = [off[nb]] + [off[nb + 2] + j * n for j in range(Kh)]  # q_k, q_{k-1}, ...
        hist_c = [c0] + lag_c  # delta_k, delta_{k-1}, ...
        Qgeom = np.zeros((n, N))
        for d in range(1, Kh + 1):
            h0 = hist[d - 1]
            Eg[:, h0 : h0 + n] -= V * self.X1_wake[d - 1]
            Qgeom[:, h0 : h0 + n] += rho * V * V * self.K_wake[d - 1]
            if c_states:
                h0 = hist_c[d - 1]
                Eg[:, h0 : h0 + nc] -= V * ct["X1_wake"][d - 1]
                Qgeom[:, h0 : h0 + nc] += rho * V * V * ct["K_wake"][d - 1]
        Es = np.hstack([-V * self.X1, self.X2])
        Ed = np.hstack([-V * ct["X1"], ct["X2"]]) if nc else np.zeros((R, 0))
        Ngust = sp.csr_matrix(
            (u.normal.ravel(), (np.repeat(np.arange(R), 3), np.arange(3 * R))), shape=(R, Ng)
        )
        Eu = -scipy.linalg.lu_solve(u.lu, Ngust.toarray())
        # Gamma_dot' = c1 Gamma' + Dx x
        Dx = np.zeros((R, N))
        if order == 2:
            c1 = 1.5 / dt
            Dx[:, iG] = -2.0 / dt * np.eye(R)
            Dx[:, iP] = 0.5 / dt * np.eye(R)
        else:
            c1 = 1.0 / dt
            Dx[:, iG] = -1.0 / dt * np.eye(R)
        # Q' = rho V (La Gamma' + Lw Gamma*') + rho Lc Gamma_dot'
        LA = rho * V * self.La + rho * c1 * self.Lc
        Qx = LA @ Eg + rho * V * self.Lw @ Ew + rho * self.Lc @ Dx + Qgeom
        direct = np.hstack([rho * V * V * self.K_load, rho * V * self.C_load])  # loaded reference
        direct_c = (
            np.hstack([rho * V * V * ct["K_load"], rho * V * ct["C_load"]])
            if c_states
            else np.zeros((n, 2 * nc))
        )
        Qs = LA @ Es + direct
        Qu = LA @ Eu
        Qd = LA @ Ed + direct_c
        # Q at step k from the current states
        Qcur = np.zeros((n, N))
        Qcur[:, iG] = rho * V * self.La
        Qcur[:, iW] = rho * V * self.Lw
        Qcur[:, iD] = rho * self.Lc
        Qcur[:, iS] = direct
        if c_states:
            Qcur[:, iC] = direct_c
        for d in range(1, Kh + 1):  # the force at k: the trailing edge d steps before k
            h0 = off[nb + 2] + (d - 1) * n
            Qcur[:, h0 : h0 + n] += rho * V * V * self.K_wake[d - 1]
            if c_states:
                Qcur[:, lag_c[d - 1] : lag_c[d - 1] + nc] += rho * V * V * ct["K_wake"][d - 1]
        N0, Na, Nb, Minv = newmark_matrices(b, dt, self.alpha)
        KC = np.hstack([b.K, b.C])
        Sel = np.zeros((2 * n, N))
        Sel[:, iS] = np.eye(2 * n)
        a_cur = Minv @ (Qcur - KC @ Sel)
        # s' = N0 s + Na a + Nb Minv (Qx x + Qs s' + Qu ug + Qd uc - KC s')
        E = np.eye(2 * n) - Nb @ Minv @ (Qs - KC)
        Sx = np.linalg.solve(E, N0 @ Sel + Na @ a_cur + Nb @ Minv @ Qx)
        Su = np.linalg.solve(E, Nb @ Minv @ np.hstack([Qu, Qd]))
        Eud = np.hstack([Eu, Ed])
        A = np.zeros((N, N))
        B = np.zeros((N, Ng + 2 * nc))
        A[iW] = Ew
        A[iG] = Eg + Es @ Sx
        B[iG] = Eud + Es @ Su
        A[iD] = c1 * A[iG] + Dx
        B[iD] = c1 * B[iG]
        if order == 2:
            A[iP, iG] = np.eye(R)
        A[iS] = Sx
        B[iS] = Su
        for j in range(Kh):  # shift the q history
            r0, h0 = off[nb + 2] + j * n, hist[j]
            A[r0 : r0 + n, h0 : h0 + n] = np.eye(n)
        if c_states:
            B[iC, Ng:] = np.eye(2 * nc)
            for j in range(Kh):  # shift the delta history
                A[lag_c[j] : lag_c[j] + nc, hist_c[j] : hist_c[j] + nc] = np.eye(nc)
        # outputs: q, qd, the total lattice force, the structural outputs
        Ftot = np.zeros((3, 3 * u.n_points))
        Ftot[np.tile(np.arange(3), u.n_points), np.arange(3 * u.n_points)] = 1.0
        Cf = np.zeros((3, N))
        Cf[:, iG] = rho * V * (u.F_gamma.T @ Ftot.T).T
        Cf[:, iW] = rho * V * (u.F_wake.T @ Ftot.T).T
        Cf[:, iD] = rho * (u.F_gamma_dot.T @ Ftot.T).T
        if u.loaded:  # the direct and wake-geometry forces of a lifting reference
            q_, qd_ = slice(off[nb], off[nb] + n), slice(off[nb] + n, off[nb + 1] + n)
            Cf[:, q_] += rho * V * V * (Ftot @ (u.F_disp @ self.Z))
            Cf[:, qd_] += rho * V * (Ftot @ (u.F_vel @ self.Z))
            Z_te = trailing_edge_rows(u, self.Z)
            for d in range(1, Kh + 1):
                h0 = off[nb + 2] + (d - 1) * n
                Cf[:, h0 : h0 + n] += rho * V * V * (Ftot @ (u.F_wake_geom[d - 1] @ Z_te))
        if c_states:
            Zc = self.Z_delta[:, sel]
            Cf[:, c0 : c0 + nc] += rho * V * V * (Ftot @ (u.F_disp @ Zc))
            Cf[:, c0 + nc : c0 + 2 * nc] += rho * V * (Ftot @ (u.F_vel @ Zc))
            for d in range(1, Kh + 1):
                Fg = u.F_wake_geom[d - 1] @ ct["Z_te"]
                Cf[:, lag_c[d - 1] : lag_c[d - 1] + nc] += rho * V * V * (Ftot @ Fg)
        Cq, ynames = self.structural_outputs(outputs)
        Cy = np.zeros((len(ynames), N))
        Cy[:, off[nb] : off[nb] + n] = Cq
        C = np.vstack([Sel, Cf, Cy])
        D = np.zeros((C.shape[0], B.shape[1]))
        names = (
            [f"Gamma_{i}" for i in range(R)]
            + [f"Gamma_wake_{i}" for i in range(W)]
            + [f"Gamma_dot_{i}" for i in range(R)]
            + ([f"Gamma_prev_{i}" for i in range(R)] if order == 2 else [])
            + list(b.names)
            + [f"{s}_dot" for s in b.names]
            + [f"{s}_lag{j + 1}" for j in range(Kh) for s in b.names]
        )
        if c_states:
            names += [f"{s}_k" for s in control_input_names(cnames)]
            names += [f"delta_{c}_lag{j + 1}" for j in range(Kh) for c in cnames]
        inputs = [f"gust_{c}_{i}" for i in range(R) for c in "xyz"] + control_input_names(cnames)
        outputs_ = list(b.names) + [f"{s}_dot" for s in b.names] + ["Fx_aero", "Fy_aero", "Fz_aero"]
        info = {"V": V, "rho": rho, "alpha": self.alpha, "gamma_dot_order": order,
                "n_aero_states": int(off[nb]), "n_structural_states": 2 * n,
                "controls": cnames, "n_control_states": N - c0}  # fmt: skip
        return DiscreteStateSpace(A, B, C, D, dt, names, inputs, outputs_ + ynames, info)


def _woodbury_forces(PY: NDArray, LY: NDArray, LwW: NDArray, PX: NDArray, LX: NDArray) -> NDArray:
    """-(LX - LY M + LwW (PX - PY M)), M = (I + PY)^-1 PX: the generalised forces of a normal
    wash (trailing-edge rows PX, direct force LX) with the wake closed by Woodbury (module
    docstring; nz stacked)."""
    Mz = np.linalg.solve(np.eye(PY.shape[-1]) + PY, PX)
    return -(LX - LY @ Mz + LwW @ (PX - PY @ Mz))


def by_delay(X: NDArray, delay: NDArray, source: NDArray, n_te: int) -> NDArray:
    """Group the wake columns of X (rows, W) by delay and TE source: (K, rows, n_te), so that
    X diag(z^-d) S = sum_d z^-d T[d - 1]."""
    T = np.zeros((int(delay.max()), n_te, X.shape[0]), dtype=X.dtype)
    np.add.at(T, (delay - 1, source), X.T)
    return T.transpose(0, 2, 1).copy()


def coupled_model(
    aircraft: Aircraft,
    n_modes: int | None = 20,
    wake_chords: float = 10.0,
    alpha: float = 0.01,
    gamma_dot_order: int = 2,
    state: BeamState | None = None,
    core_radius: float = 1e-6,
    V_dir_A: ArrayLike = (1.0, 0.0, 0.0),
    deflections: dict[str, float] | None = None,
    reference_loading: bool | None = None,
    load_stiffness: sp.spmatrix | NDArray | None = None,
    basis: LinearBeam | None = None,
    controls: Sequence[str] | None = None,
    mass: sp.spmatrix | None = None,
) -> CoupledModel:
    """Build the speed-independent coupled model about ``state`` (default the undeformed
    reference) in the stream along ``V_dir_A`` (default +x of frame A: zero incidence), with the
    control surfaces at ``deflections`` (rad).

    A lifting reference adds the reference-loading terms (linear/loading.py) and the turning of
    the load-transfer arms (``transfer_stiffness``), all per unit rho V^2 as the rest of H(z);
    ``load_stiffness`` (6N, 6N) d F / d eta of other loads at the reference (e.g. a follower
    thrust), subtracted from the structural stiffness. At a fixed reference shape one model
    serves every speed; a reference that changes with speed (a trimmed or statically deformed
    aircraft) needs one model per speed (linear/scheduled.py) on a common ``basis`` (a
    LinearBeam whose shapes are used as generalised coordinates). ``controls``: the control
    surfaces whose lattice maps (signals.py, Eq. S1, about ``deflections``) are kept for
    ``state_space(controls=...)``, default every control surface of the aircraft. ``mass``:
    the mass matrix at ``state`` when the caller has it (as for linear_beam)."""
    state = reference_state(aircraft.structure) if state is None else state
    beam = linear_beam(aircraft.structure, state, n_modes, load_stiffness, basis, mass=mass)
    grids = aircraft_grids(aircraft, pos_A=state.pos_A, R=state.R, deflections=deflections)
    uv = linear_uvlm(
        grids, V_dir_A, wake_chords, core_radius=core_radius, gamma_dot_order=gamma_dot_order,
        reference_loading=reference_loading,
    )  # fmt: skip
    maps = aircraft_maps(aircraft, deflections)  # once for Z and the transfer stiffness
    Z, TfPhi = coupling_matrices(aircraft, state, beam.Phi, uv, deflections, maps)
    X1 = scipy.linalg.lu_solve(uv.lu, uv.B_disp @ Z)
    X2 = scipy.linalg.lu_solve(uv.lu, uv.B_vel @ Z)
    G = scipy.linalg.lu_solve(uv.lu, uv.A_wake)
    La = np.asarray((uv.F_gamma.T @ TfPhi.T).T)
    Lw = np.asarray((uv.F_wake.T @ TfPhi.T).T)
    Lc = np.asarray((uv.F_gamma_dot.T @ TfPhi.T).T)
    n_te = len(uv.te)
    assign = sp.csr_matrix(
        (np.ones(uv.n_wake), (np.arange(uv.n_wake), uv.wake_source)), shape=(uv.n_wake, n_te)
    )
    te = uv.te
    parts = [G[te], La @ G, Lc @ G, Lw]
    grouped = [by_delay(X, uv.wake_delay, uv.wake_source, n_te) for X in parts]
    pre = {
        "D_all": np.concatenate([T.reshape(T.shape[0], -1) for T in grouped], axis=1),
        "PX1": X1[te],
        "PX2": X2[te],
        "LaX1": La @ X1,
        "LaX2": La @ X2,
        "LcX1": Lc @ X1,
        "LcX2": Lc @ X2,
    }
    K_load = C_load = X1w = Kw = None
    if uv.loaded:
        Kt = transfer_stiffness(aircraft, state, uv.f0, deflections, maps)
        K_load = TfPhi @ (uv.F_disp @ Z) + beam.Phi.T @ (Kt @ beam.Phi)
        C_load = TfPhi @ (uv.F_vel @ Z)
        X1w, Kw = wake_geometry_terms(uv, TfPhi, trailing_edge_rows(uv, Z))
        flat = [X1w[:, te], La @ X1w, Lc @ X1w, Kw]  # (K, n, m) by BLAS, not einsum's loops
        extra = np.concatenate([x.reshape(len(x), -1) for x in flat], axis=1)
        Kd = pre["D_all"].shape[0]
        if len(extra) < Kd:
            extra = np.vstack([extra, np.zeros((Kd - len(extra), extra.shape[1]))])
        pre["D_all"] = np.concatenate([pre["D_all"], extra[:Kd]], axis=1)
    names = control_surface_names(aircraft) if controls is None else list(controls)
    if names:
        names, Z_delta = control_surface_lattice_maps(aircraft, state, names, deflections)
    else:  # none kept (a stability study): no lattice to count the points of again
        Z_delta = np.zeros((3 * uv.n_points, 0))
    control = control_terms(aircraft, state, uv, beam.Phi, TfPhi, Z_delta, names, deflections)
    return CoupledModel(
        uv, beam, Z, TfPhi, float(alpha), X1, X2, G, La, Lw, Lc, assign, pre, K_load, C_load,
        X1w, Kw, names, Z_delta, control, aircraft, state,
    )  # fmt: skip


def control_terms(
    aircraft: Aircraft,
    state: BeamState,
    uv: LinearUVLM,
    Phi: NDArray,
    TfPhi: NDArray,
    Z_delta: NDArray,
    names: list[str],
    deflections: dict[str, float] | None = None,
) -> dict[str, NDArray]:
    """The control-surface counterparts of X1, X2, K_load, C_load, X1_wake, K_wake for the
    lattice maps Z_delta (3P, n_cs), per radian (signals.py): ``X1`` = A^-1 B_disp Z_delta,
    ``X2`` = A^-1 B_vel Z_delta (R, n_cs); about a lifting reference ``K_load`` = Phi^T (T_f
    F_disp Z_delta + d(T_f f_0)/d delta) per unit rho V^2, ``C_load`` = TfPhi F_vel Z_delta per
    unit rho V (n, n_cs), ``Z_te`` the trailing-edge rows of Z_delta, ``X1_wake`` (K, R, n_cs)
    and ``K_wake`` (K, n, n_cs) the wake-geometry terms of the flap's trailing-edge motion."""
    out = {
        "X1": scipy.linalg.lu_solve(uv.lu, uv.B_disp @ Z_delta),
        "X2": scipy.linalg.lu_solve(uv.lu, uv.B_vel @ Z_delta),
    }
    if not uv.loaded:
        return out
    if not names:  # no control surface kept (a stability study): zero-width terms, no work
        n, R, nt, K = Phi.shape[1], uv.n_rings, 3 * len(uv.te_points), len(uv.B_wake_geom)
        return {**out, "K_load": np.zeros((n, 0)), "C_load": np.zeros((n, 0)),
                "Z_te": np.zeros((nt, 0)), "X1_wake": np.zeros((K, R, 0)),
                "K_wake": np.zeros((K, n, 0))}  # fmt: skip
    moments = control_transfer_moments(aircraft, state, uv.f0, names, deflections)
    out["K_load"] = TfPhi @ (uv.F_disp @ Z_delta) + Phi.T @ moments
    out["C_load"] = TfPhi @ (uv.F_vel @ Z_delta)
    out["Z_te"] = trailing_edge_rows(uv, Z_delta)
    out["X1_wake"], out["K_wake"] = wake_geometry_terms(uv, TfPhi, out["Z_te"])
    return out


def trailing_edge_rows(uv: LinearUVLM, Z: NDArray) -> NDArray:
    """The rows of a lattice map Z (3P, m) on the trailing-edge points (3 n_tp, m)."""
    return Z[(3 * uv.te_points[:, None] + np.arange(3)).ravel()]


def wake_geometry_terms(uv: LinearUVLM, TfPhi: NDArray, Z_te: NDArray) -> tuple[NDArray, NDArray]:
    """(A^-1 B_wake_geom Z_te (K, R, m), TfPhi F_wake_geom Z_te (K, n, m)): the normal wash and
    the generalised forces of a trailing-edge motion Z_te (3 n_tp, m) d = 1..K steps ago."""
    Wn = uv.B_wake_geom @ Z_te  # (K, R, m)
    X1w = scipy.linalg.lu_solve(uv.lu, Wn.transpose(1, 0, 2).reshape(Wn.shape[1], -1))
    X1w = X1w.reshape(Wn.shape[1], len(Wn), -1).transpose(1, 0, 2)
    return X1w, TfPhi @ (uv.F_wake_geom @ Z_te)  # (K, n, m): a stacked BLAS product
