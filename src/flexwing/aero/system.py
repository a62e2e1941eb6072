"""The bound lattice of all surfaces as one system of unknowns, and its wake.

Unknowns are the bound ring strengths of every surface, flattened surface by surface, ring
(i, j) at offset + i N + j. Wake rings are numbered the same way in their own vector.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from flexwing.aero.biot_savart import (
    grid_normalwash_influence,
    lattice_induced_velocity,
    lattice_normalwash_influence,
    ring_grids,
    velocity_influence,
)
from flexwing.aero.lattice import (
    Segments,
    SurfaceGrid,
    collocation_points,
    in_mirror_plane,
    ring_geometry,
    ring_segments,
    with_images,
)


@dataclass(frozen=True)
class BoundSystem:
    """Collocation points, normals, areas and segments of the bound rings of all surfaces."""

    grids: tuple[SurfaceGrid, ...]
    offsets: NDArray[np.int64]  # (n_surf + 1,) first unknown of each surface
    colloc_A: NDArray[np.float64]  # (R, 3)
    colloc_vel_A: NDArray[np.float64]  # (R, 3) velocity of the collocation points
    normal_A: NDArray[np.float64]  # (R, 3)
    area: NDArray[np.float64]  # (R,)
    segments: Segments  # bound segments, no images

    @cached_property
    def segments_all(self) -> Segments:
        """The bound segments with the images of mirrored surfaces: built when first asked (a
        coupled pass's lattice on the vertex-shared kernels never asks)."""
        parts = self._surface_segments()
        return Segments.concat(
            [with_images(s, g.mirror) for s, g in zip(parts, self.grids, strict=True)]
        )

    @cached_property
    def n_segments_all(self) -> int:
        """len(segments_all) without building it: in-plane segments and their images cancel."""
        parts = self._surface_segments()
        return sum(
            2 * int(np.count_nonzero(~in_mirror_plane(s))) if g.mirror else len(s)
            for s, g in zip(parts, self.grids, strict=True)
        )

    def _surface_segments(self) -> list[Segments]:
        """``segments`` surface by surface (ring_segments order within each)."""
        s, out, start = self.segments, [], 0
        for g in self.grids:
            m, n = g.shape
            stop = start + (m + 1) * n + m * (n + 1)
            out.append(Segments(s.a[start:stop], s.b[start:stop], s.ring[start:stop],
                                s.sign[start:stop]))  # fmt: skip
            start = stop
        return out

    @property
    def n_rings(self) -> int:
        return int(self.offsets[-1])

    def split(self, flat: NDArray) -> tuple[NDArray, ...]:
        """Per-surface (M, N) arrays from a flat vector of ring values."""
        return tuple(
            flat[self.offsets[k] : self.offsets[k + 1]].reshape(g.shape)
            for k, g in enumerate(self.grids)
        )

    def te_rings(self, k: int) -> NDArray[np.int64]:
        """Global unknowns of the trailing-edge rings of surface k (N,)."""
        m, n = self.grids[k].shape
        return self.offsets[k] + (m - 1) * n + np.arange(n)


def build_system(grids: Sequence[SurfaceGrid]) -> BoundSystem:
    """Gather the ring geometry of all surfaces."""
    grids = tuple(grids)
    sizes = [g.n_rings for g in grids]
    offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    geometry = [ring_geometry(g.zeta_A) for g in grids]  # (colloc, normal, area) a surface
    colloc = np.concatenate([c.reshape(-1, 3) for c, _, _ in geometry])
    cvel = np.concatenate([collocation_points(g.zeta_dot_A).reshape(-1, 3) for g in grids])
    normal = np.concatenate([nrm.reshape(-1, 3) for _, nrm, _ in geometry])
    area = np.concatenate([a.ravel() for _, _, a in geometry])
    segs = [ring_segments(g.zeta_A, offset=int(offsets[k])) for k, g in enumerate(grids)]
    return BoundSystem(grids, offsets, colloc, cvel, normal, area, Segments.concat(segs))


# segment-point evaluations from which the bound AIC is built by the vertex-shared grid kernel
# (below biot_savart.GRID_ABOVE, the general lattice call's choice). Re-measured after the
# segment list's runs and column spans (24 Dec, threads = 1, min of 21 CPU interleaved, load
# 4.8-5.6): the list ahead below ~3.5e5, SFW default 320 x 696 (2.2e5) 0.313-0.320 ms against
# 0.349-0.367 by the grid (equal to 3.4e-15 of max |A|), 8 x 32 (1.4e5) 0.20 against 0.22,
# 10 x 32 mirrored (4.3e5) 0.57-0.59 against 0.63-0.65; even (0.86-1.11) from 10 x 40 (3.4e5)
# to 16 x 64 (2.2e6). Was 2e5 (SFW 1.23 by the list against 1.03 ms, the Zen 3 machine)
BOUND_GRID_ABOVE = 400_000


def bound_aic(system: BoundSystem, core_radius: float, out: NDArray | None = None) -> NDArray:
    """Normal-wash influence of the bound rings on their collocation points, A in Eq. (3);
    ``out``: an (R, R) float64 buffer to fill instead of a new matrix (a caller rebuilding A
    step after step, ``biot_savart.influence_out``)."""
    zetas, mirrors = [g.zeta_A for g in system.grids], [g.mirror for g in system.grids]
    if len(system.colloc_A) * system.n_segments_all >= BOUND_GRID_ABOVE:
        grids = ring_grids(zetas, mirrors, core_radius)
        return grid_normalwash_influence(
            system.colloc_A, system.normal_A, grids, system.n_rings, out
        )
    return lattice_normalwash_influence(
        system.colloc_A, system.normal_A, zetas, mirrors, system.n_rings, core_radius,
        segments=system.segments_all, out=out,
    )  # fmt: skip


def bound_velocity_aic(system: BoundSystem, points: NDArray, core_radius: float) -> NDArray:
    """Full-velocity influence of the bound rings at points, A_U in Eq. (5): (P, 3, R)."""
    s = system.segments_all
    return velocity_influence(points, s.a, s.b, s.ring, s.sign, system.n_rings, core_radius)


@dataclass
class Wake:
    """Wake rings of one surface: corners (Mw+1, N+1, 3) (row 0 on the shedding line) and
    strengths (Mw, N)."""

    zeta_A: NDArray[np.float64]
    gamma: NDArray[np.float64]
    mirror: bool = False


def wake_segments(wakes: Sequence[Wake]) -> tuple[Segments, NDArray]:
    """Segments (with images) of all wakes and their net circulations."""
    parts, gam = [], []
    for w in wakes:
        s = ring_segments(w.zeta_A)
        g = s.strengths(w.gamma)
        if w.mirror:
            keep = ~in_mirror_plane(s)
            s = Segments(s.a[keep], s.b[keep], s.ring[keep], s.sign[keep])
            parts += [s, s.mirrored()]
            gam += [g[keep], g[keep]]
        else:
            parts.append(s)
            gam.append(g)
    if not parts:
        return Segments.concat([]), np.zeros(0)
    return Segments.concat(parts), np.concatenate(gam)


def wake_aic(
    system: BoundSystem, wakes: Sequence[Wake], core_radius: float, out: NDArray | None = None
) -> NDArray:
    """Normal-wash influence of the wake rings on the collocation points, A* in Eq. (3):
    (R, sum of Mw N), wake rings numbered wake by wake, row-major; ``out`` as ``bound_aic``."""
    zetas, mirrors = [w.zeta_A for w in wakes], [w.mirror for w in wakes]
    n_cols = sum(w.gamma.size for w in wakes)
    return lattice_normalwash_influence(
        system.colloc_A, system.normal_A, zetas, mirrors, n_cols, core_radius, out=out
    )


def wake_velocity_aic(wakes: Sequence[Wake], points: NDArray, core_radius: float) -> NDArray:
    """Full-velocity influence of the wake rings at points, A*_U in Eq. (5): (P, 3, sum Mw N),
    wake rings numbered wake by wake, row-major (as ``wake_aic``)."""
    parts, offset = [], 0
    for w in wakes:
        parts.append(with_images(ring_segments(w.zeta_A, offset=offset), w.mirror))
        offset += w.gamma.size
    s = Segments.concat(parts)
    return velocity_influence(points, s.a, s.b, s.ring, s.sign, offset, core_radius)


def wake_aic_on_te(
    system: BoundSystem, wakes: Sequence[Wake], core_radius: float, out: NDArray | None = None
) -> NDArray:
    """Normal wash of wakes whose every ring carries its trailing-edge ring's strength (the
    steady Kutta condition), as columns of the bound unknowns (R, R); ``out`` as ``bound_aic``."""
    cols = [np.broadcast_to(system.te_rings(k), w.gamma.shape) for k, w in enumerate(wakes)]
    zetas, mirrors = [w.zeta_A for w in wakes], [w.mirror for w in wakes]
    return lattice_normalwash_influence(
        system.colloc_A, system.normal_A, zetas, mirrors, system.n_rings, core_radius, cols,
        out=out,
    )  # fmt: skip


def induced_by_all(
    points: NDArray,
    system: BoundSystem,
    gamma: NDArray,
    wakes: Sequence[Wake],
    core_radius: float,
    bound: bool = True,
) -> NDArray:
    """Velocity induced at points (P, 3) by the bound rings (strengths gamma, flat) and wakes."""
    zetas = [w.zeta_A for w in wakes]
    mirrors = [w.mirror for w in wakes]
    gammas = [w.gamma for w in wakes]
    if bound:
        zetas = [g.zeta_A for g in system.grids] + zetas
        mirrors = [g.mirror for g in system.grids] + mirrors
        gammas = list(system.split(np.asarray(gamma, dtype=float))) + gammas
    return lattice_induced_velocity(points, zetas, mirrors, gammas, core_radius)
