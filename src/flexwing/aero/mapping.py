"""Displacement and load transfer between the beam and a lifting surface's lattice.

Every lattice column j lies between the stations s and s + 1 of its surface with weight w
(``SurfaceGrid.span_station``, ``span_weight``); each grid point is rigidly attached to both
stations through the deformed sections,

    zeta_ij = (1 - w_j) (x_s + R_s o_si) + w_j (x_s+1 + R_s+1 o_s+1,i),            (1)

o the reference offset of the point from the beam node. The virtual motion of (1) is
delta zeta = (1 - w)(dx_s + dtheta_s x R_s o_s) + w (...)_s+1, so the loads that do the same
virtual work as the grid forces f_ij are

    F_n = sum (1 - w) f,   M_n = sum (1 - w) (R_s o_s) x f   (and w, R_s+1 o_s+1 for s + 1),  (2)

which conserves work exactly: sum f . delta zeta = F . delta x + M . delta theta.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from flexwing.aero.lattice import section_offsets, surface_grid
from flexwing.model.parts import LiftingSurface, skew
from flexwing.structure.assembly import BeamState, all_real
from flexwing.structure.frame_kernels import (
    grid_points_kernel,
    grid_velocities_kernel,
    transfer_kernel,
)


@dataclass(frozen=True)
class SurfaceMap:
    """Attachment of a surface's grid to the beam: for every column j the two beam nodes
    ``node_a[j]``, ``node_b[j]`` with weights 1 - w, w, and the reference offsets
    ``offset_a``, ``offset_b`` (M+1, N+1, 3) of the grid points from those nodes, frame A."""

    name: str
    node_a: NDArray[np.int64]
    node_b: NDArray[np.int64]
    weight: NDArray[np.float64]
    offset_a: NDArray[np.float64]
    offset_b: NDArray[np.float64]

    @property
    def shape(self) -> tuple[int, int]:
        """(M + 1, N + 1): grid points chordwise and spanwise."""
        return self.offset_a.shape[:2]


def surface_map(
    surface: LiftingSurface, node_pos0_A: NDArray, deflections: dict[str, float] | None = None
) -> SurfaceMap:
    """The attachment (1) of ``surface`` built on the same stations as the aerodynamic lattice."""
    ref = surface_grid(surface, node_pos0_A, deflections=deflections)
    nodes = np.asarray(surface.nodes, dtype=np.int64)
    off = section_offsets(surface, np.asarray(node_pos0_A, float), deflections)  # (ns, M+1, 3)
    s = ref.span_station
    return SurfaceMap(
        name=surface.name,
        node_a=nodes[s],
        node_b=nodes[s + 1],
        weight=ref.span_weight.astype(float),
        offset_a=np.ascontiguousarray(off[s].transpose(1, 0, 2)),
        offset_b=np.ascontiguousarray(off[s + 1].transpose(1, 0, 2)),
    )


def aircraft_maps(aircraft, deflections: dict[str, float] | None = None) -> tuple[SurfaceMap, ...]:
    """The attachment of every lifting surface of an Aircraft."""
    p0 = aircraft.structure.node_pos_A
    return tuple(surface_map(s, p0, deflections) for s in aircraft.surfaces)


def _arms(smap: SurfaceMap, R: NDArray) -> tuple[NDArray, NDArray]:
    """Deformed offsets R_s o_s and R_s+1 o_s+1 (M+1, N+1, 3)."""
    ra = np.einsum("jab,ijb->ija", R[smap.node_a], smap.offset_a)
    rb = np.einsum("jab,ijb->ija", R[smap.node_b], smap.offset_b)
    return ra, rb


def grid_points(smap: SurfaceMap, state: BeamState) -> NDArray:
    """Grid points zeta (M+1, N+1, 3) of the deformed surface, Eq. (1) (a compiled loop: 8
    numpy calls of ~30 us a surface were most of a coupled pass's lattice)."""
    m = smap
    return grid_points_kernel(state.R, state.pos_A, m.node_a, m.node_b, m.weight, m.offset_a,
                              m.offset_b)  # fmt: skip


def grid_velocities(smap: SurfaceMap, state: BeamState, dq: NDArray) -> NDArray:
    """Linearised motion delta zeta (M+1, N+1, 3) of the grid for nodal (dx, dtheta) (6N,)
    (a compiled loop)."""
    d = np.ascontiguousarray(np.asarray(dq, float).reshape(-1, 6))
    m = smap
    return grid_velocities_kernel(state.R, d, m.node_a, m.node_b, m.weight, m.offset_a, m.offset_b)


def lattice_limited_scale(
    maps: tuple[SurfaceMap, ...], state: BeamState, shape: NDArray, beam_factor: float,
    peak_m: float,
) -> float:  # fmt: skip
    """The drawing factor ``beam_factor`` of a mode shape (6N,) about ``state``, made smaller
    where the grid points' linearised motion (Eq. 1) would exceed ``peak_m`` (m): a torsion
    mode turns the chords, barely moving the beam nodes."""
    peak = max((np.abs(grid_velocities(m, state, shape)).max() for m in maps), default=0.0)
    return min(beam_factor, peak_m / peak) if peak > 0 else beam_factor


def transfer_loads(smap: SurfaceMap, state: BeamState, node_forces_A: NDArray) -> NDArray:
    """Nodal forces and moments (6 n_nodes,) equivalent in work to the grid forces, Eq. (2);
    complex forces (a complex step) stay complex: the dtype follows the input."""
    f = np.asarray(node_forces_A)
    f = f.astype(np.result_type(f, float), copy=False)
    R = state.R
    if all_real(R, f):  # the compiled loop over the grid points
        out = np.zeros((len(state.pos_A), 6))
        m = smap
        transfer_kernel(R, m.node_a, m.node_b, m.weight, m.offset_a, m.offset_b, f, out)
        return out.ravel()
    return transfer_matrix(smap, state) @ f.ravel()  # a complex state: T_f of Eq. (2)


def transfer_matrix(smap: SurfaceMap, state: BeamState) -> sp.csr_matrix:
    """T_f (6 n_nodes, 3 P) of Eq. (2), ``transfer_loads(f) = T_f f.ravel()``; T_f^T maps nodal
    (dx, dtheta) to the grid motion of ``grid_velocities`` (work conjugate)."""
    ra, rb = _arms(smap, state.R)
    npts = ra.shape[0] * ra.shape[1]
    w = np.broadcast_to(smap.weight[None, :], ra.shape[:2]).ravel()
    rows, cols, vals = [], [], []
    for node, wt, arm in ((smap.node_a, 1 - w, ra), (smap.node_b, w, rb)):
        nd = np.broadcast_to(node[None, :], ra.shape[:2]).ravel()
        blk = np.concatenate(
            [np.broadcast_to(np.eye(3), (npts, 3, 3)), skew(arm).reshape(npts, 3, 3)], axis=1
        )
        r = 6 * nd[:, None, None] + np.arange(6)[None, :, None]  # (P, 6, 1): force, moment
        c = 3 * np.arange(npts)[:, None, None] + np.arange(3)[None, None, :]  # (P, 1, 3)
        rows.append(np.broadcast_to(r, blk.shape).ravel())
        cols.append(np.broadcast_to(c, blk.shape).ravel())
        vals.append((wt[:, None, None] * blk).ravel())
    shape = (6 * len(state.pos_A), 3 * npts)
    return sp.csr_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape
    )
