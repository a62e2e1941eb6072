"""Steady vortex-lattice solution with a long fixed wake aligned with the free stream.

Every wake ring carries the strength of its trailing-edge ring (steady Kutta condition), so
Eq. (3) becomes (A + A* C) Gamma = -(V - zeta_dot) . n with a single unknown per bound ring.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from flexwing.aero.biot_savart import lattice_normalwash_influence
from flexwing.aero.forces import AeroLoads, joukowski_loads, trefftz_drag, wind_axes
from flexwing.aero.gust import free_stream_A
from flexwing.aero.krylov import block_jacobi, gmres
from flexwing.aero.lattice import SurfaceGrid, aircraft_grids, check_core_radius
from flexwing.aero.system import BoundSystem, Wake, build_system
from flexwing.errors import CaseError
from flexwing.threads import blas_threads


@dataclass
class SteadyResult:
    """Steady VLM result. Coefficients use q = rho V^2 / 2, the modelled planform area S (for a
    mirrored half model S is the half area, so coefficients are those of the full wing) and
    c_ref; CM is the pitching moment about ``ref_point_A`` (nose up positive, axis +y).

    ``CDi`` is the induced drag from the Trefftz plane; ``CDi_joukowski`` the near-field drag
    from the 3-D Joukowski forces. ``spanwise_lift[k]`` lift per unit span (N/m) of each strip
    of surface k at ``span_y[k]``, ``cl_local[k]`` its section lift coefficient.
    """

    CL: float
    CDi: float
    CDi_joukowski: float
    CY: float
    CM: float
    e: float
    S: float
    c_ref: float
    b_ref: float
    q: float
    force_A: NDArray
    moment_A: NDArray
    ref_point_A: NDArray
    gamma: tuple[NDArray, ...]
    spanwise_lift: tuple[NDArray, ...]
    span_y: tuple[NDArray, ...]
    cl_local: tuple[NDArray, ...]
    loads: AeroLoads = field(repr=False)
    surface_names: tuple[str, ...] = ()
    warnings: list[str] = field(default_factory=list)  # outside the VLM (aero.validity)

    def to_dict(self) -> dict:
        """Plain JSON-ready summary: coefficients and spanwise distributions."""
        return {
            "CL": self.CL,
            "CDi": self.CDi,
            "CDi_joukowski": self.CDi_joukowski,
            "CY": self.CY,
            "CM": self.CM,
            "e": self.e,
            "S": self.S,
            "c_ref": self.c_ref,
            "b_ref": self.b_ref,
            "ref_point_A": self.ref_point_A.tolist(),
            "force_A": self.force_A.tolist(),
            "spanwise_lift": {
                name: {"y": y.tolist(), "lift_per_span": lift.tolist(), "cl": cl.tolist()}
                for name, y, lift, cl in zip(
                    self.surface_names, self.span_y, self.spanwise_lift, self.cl_local, strict=True
                )
            },
            "warnings": list(self.warnings),
        }


def steady_wakes(system: BoundSystem, V_rel_A: NDArray, length: float) -> list[Wake]:
    """One wake ring row per surface from the trailing edge to ``length`` downstream."""
    dhat = V_rel_A / np.linalg.norm(V_rel_A)
    wakes = []
    for grid in system.grids:
        te = grid.zeta_A[-1]
        zw = np.stack([te, te + length * dhat])
        wakes.append(Wake(zw, np.zeros((1, grid.shape[1])), grid.mirror))
    return wakes


# above this many rings the steady system is solved by GMRES, below by one LU (measured at
# load 12, CPU s: 1024 rings LU 0.030 against GMRES 0.03; 2048 rings LU 0.24 against 0.07)
KRYLOV_ABOVE = 1024
# relative residual ||b - A Gamma|| / ||b||: Gamma is within cond(A) x 1e-10 of the direct
# solve's; cond is 46 on the uniform 16 x 128 wing, 2e3-4e3 with cosine spacing (32 x 80, 8 x 160
# mirrored), and the measured gaps are 1.6e-11 to 3.4e-11 of the largest Gamma on all three; the
# loads, linear in Gamma, move as little: far below the lattice's discretisation error (> 1e-4)
STEADY_RTOL = 1e-10
KRYLOV_MAX_ITER = 200
# unknowns per block-Jacobi block, whole spanwise strips (16 x 128 at 1e-10: 256 -> 21
# iterations, 0.014 s to factor; 512 -> 17 iterations, 0.03 s; 128 -> 24)
STRIP_BLOCK = 256


def steady_aic(
    system: BoundSystem, wakes: Sequence[Wake], core_radius: float, out: NDArray | None = None
) -> NDArray:
    """A + A* C of Eq. (3) in one pass: the bound rings and the wakes whose rings carry their
    trailing-edge ring's strength (columns ``te_rings``), one (R, R) matrix allocated once, or
    filled into ``out`` (a caller solving again and again: no fresh pages to fault in)."""
    zetas = [g.zeta_A for g in system.grids] + [w.zeta_A for w in wakes]
    mirrors = [g.mirror for g in system.grids] + [w.mirror for w in wakes]
    cols = [system.offsets[k] + np.arange(g.n_rings).reshape(g.shape)
            for k, g in enumerate(system.grids)]  # fmt: skip
    cols += [np.broadcast_to(system.te_rings(k), w.gamma.shape) for k, w in enumerate(wakes)]
    return lattice_normalwash_influence(
        system.colloc_A, system.normal_A, zetas, mirrors, system.n_rings, core_radius, cols,
        out=out,
    )  # fmt: skip


def strip_blocks(system: BoundSystem, size: int | None = None) -> list[tuple[int, int, int]]:
    """Groups of adjacent spanwise strips (surface k, strips j0..j1 - 1: whole chordwise
    columns), at most ``size`` (default STRIP_BLOCK) unknowns a group, at least one strip: the
    block-Jacobi blocks."""
    size = STRIP_BLOCK if size is None else int(size)
    blocks = []
    for k, g in enumerate(system.grids):
        m, n = g.shape
        per = max(1, size // m)
        blocks += [(k, j0, min(n, j0 + per)) for j0 in range(0, n, per)]
    return blocks


def strip_diagonal_blocks(A: NDArray, system: BoundSystem) -> list[tuple[NDArray, NDArray]]:
    """(unknowns, A[unknowns, unknowns]) of each ``strip_blocks`` group, cut from a strided view
    of A as (m, n, m, n) (4x cheaper than gathering with np.ix_)."""
    out = []
    for k, j0, j1 in strip_blocks(system):
        (m, n), o = system.grids[k].shape, int(system.offsets[k])
        grid_A = A[o : o + m * n, o : o + m * n].reshape(m, n, m, n)
        idx = (o + np.arange(m)[:, None] * n + np.arange(j0, j1)[None, :]).ravel()
        out.append((idx, grid_A[:, j0:j1, :, j0:j1].reshape(len(idx), len(idx))))
    return out


def solve_steady(
    system: BoundSystem,
    wakes: Sequence[Wake],
    V_inf_A: NDArray,
    core_radius: float,
    aic_out: NDArray | None = None,
) -> NDArray:
    """Bound strengths (flat) with every wake ring carrying its trailing-edge ring's strength;
    fills the wakes' strengths in place. Above KRYLOV_ABOVE rings by GMRES to STEADY_RTOL
    (ConvergenceError with its residual history if it does not get there), else by LU.
    ``aic_out``: an (R, R) float64 buffer the AIC is built in (``steady_aic``); it is
    overwritten (the LU factorises in it), so it is scratch kept from solve to solve."""
    A = steady_aic(system, wakes, core_radius, out=aic_out)
    rhs = -np.einsum("ri,ri->r", V_inf_A[None, :] - system.colloc_vel_A, system.normal_A)
    if system.n_rings > KRYLOV_ABOVE:
        with blas_threads(1):  # ~50 small BLAS calls: two threads on a busy machine wait 7x
            precond = block_jacobi(strip_diagonal_blocks(A, system))
            gamma, _ = gmres(lambda x: A @ x, rhs, precond, STEADY_RTOL, KRYLOV_MAX_ITER)
    else:
        gamma = scipy.linalg.solve(A, rhs, overwrite_a=True, check_finite=False)  # one-shot
    for k, w in enumerate(wakes):
        w.gamma[:] = gamma[system.te_rings(k)][None, :]
    return gamma


def _reference_span(system: BoundSystem, dhat: NDArray) -> float:
    b = 0.0
    for g in system.grids:
        le = g.zeta_A[0]
        y = le[:, 1]
        width = y.max() - y.min()
        b += 2 * max(abs(y.max()), abs(y.min())) if g.mirror else width
    return b


def steady_rigid(
    grids: Sequence[SurfaceGrid] | SurfaceGrid,
    speed: float,
    alpha: float,
    rho: float = 1.225,
    beta: float = 0.0,
    core_radius: float = 1e-6,
    wake_length: float | None = None,
    ref_point_A: ArrayLike = (0.0, 0.0, 0.0),
    c_ref: float | None = None,
    b_ref: float | None = None,
    aic_out: NDArray | None = None,
) -> SteadyResult:
    """Steady VLM of fixed lattices in the free stream V (cos a cos b, -sin b, sin a cos b) (A).

    ``alpha``, ``beta`` in rad; ``wake_length`` (m, default 1000 reference spans);
    ``core_radius`` (m); ``c_ref`` default S / b_ref; ``b_ref`` default the (mirrored) span;
    S counts mirror images for c_ref and the aspect ratio b^2 / S in e = CL^2 / (pi AR CDi).
    ``aic_out``: scratch (R, R) float64 buffer for the AIC (``solve_steady``), for a caller
    solving the same lattice size again and again (a coupled iteration, a tangent's columns).
    """
    if isinstance(grids, SurfaceGrid):
        grids = (grids,)
    if not np.isfinite(speed) or speed <= 0:
        raise CaseError("speed", speed, "a flight speed > 0 (m/s)")
    if not np.isfinite(rho) or rho <= 0:
        raise CaseError("rho", rho, "an air density > 0 (kg/m3)")
    core = check_core_radius(core_radius)
    V = speed * free_stream_A(alpha, beta)
    system = build_system(grids)
    dhat, side, lift = wind_axes(V)
    b = _reference_span(system, dhat) if b_ref is None else float(b_ref)
    L_w = 1000.0 * b if wake_length is None else float(wake_length)
    if L_w <= 0:
        raise CaseError("wake_length", wake_length, "a wake length > 0 (m)")
    wakes = steady_wakes(system, V, L_w)
    gamma = solve_steady(system, wakes, V, core, aic_out)

    def flow(points, t):
        return np.broadcast_to(V, points.shape)

    ref = np.asarray(ref_point_A, dtype=float)
    loads = joukowski_loads(system, gamma, wakes, flow, 0.0, rho, core, None, ref)
    q = 0.5 * rho * speed**2
    S = float(sum(g.area for g in grids))
    S_full = float(sum(g.area * (2 if g.mirror else 1) for g in grids))
    c = S_full / b if c_ref is None else float(c_ref)
    F = loads.force_A
    CL = float(F @ lift / (q * S))
    CDj = float(F @ dhat / (q * S))
    CY = float(F @ side / (q * S))
    CM = float(loads.moment_A[1] / (q * S * c))
    D_tr, _ = trefftz_drag(system, gamma, V, rho)
    CDi = D_tr / (q * S)
    AR = b**2 / S_full
    e = CL**2 / (np.pi * AR * CDi) if CDi > 0 else float("nan")
    span_y, lift_dist, cl_loc = [], [], []
    for k, g in enumerate(grids):
        le = g.zeta_A[0]
        dy = np.diff(le, axis=0)
        width = np.linalg.norm(dy - (dy @ dhat)[:, None] * dhat, axis=1)
        lpp = loads.strip_forces_A[k] @ lift / width
        chord = np.linalg.norm(g.zeta_A[-1] - g.zeta_A[0], axis=1)
        chord = 0.5 * (chord[1:] + chord[:-1])
        span_y.append(0.5 * (le[1:, 1] + le[:-1, 1]))
        lift_dist.append(lpp)
        cl_loc.append(lpp / (q * chord))
    return SteadyResult(
        CL=CL,
        CDi=float(CDi),
        CDi_joukowski=CDj,
        CY=CY,
        CM=CM,
        e=float(e),
        S=S,
        c_ref=c,
        b_ref=b,
        q=q,
        force_A=F,
        moment_A=loads.moment_A,
        ref_point_A=ref,
        gamma=system.split(gamma),
        spanwise_lift=tuple(lift_dist),
        span_y=tuple(span_y),
        cl_local=tuple(cl_loc),
        loads=loads,
        surface_names=tuple(g.name for g in grids),
    )


def rigid_steady_analysis(
    aircraft,
    speed_ms: float,
    alpha_deg: float,
    rho: float = 1.225,
    beta_deg: float = 0.0,
    ref_point_A: ArrayLike = (0.0, 0.0, 0.0),
) -> SteadyResult:
    """Steady rigid VLM of an Aircraft's lifting surfaces on the undeformed beam.

    CLI: ``flexwing aero CASE --rigid --speed V --alpha DEG [--json]`` calls
    ``flexwing.aero.rigid_steady_analysis(aircraft, speed_ms=V, alpha_deg=DEG, rho=1.225)`` and
    prints ``result.to_dict()`` (keys "CL", "CDi", "CM", "spanwise_lift", ...). CDi from the
    Trefftz plane; CM about ``ref_point_A`` (default the origin of frame A) on c_ref = S / b.
    """
    for name, v in (("speed_ms", speed_ms), ("alpha_deg", alpha_deg), ("rho", rho)):
        if not np.isfinite(v):
            raise CaseError(name, v, "a finite number")
    from flexwing.aero.validity import incidence_warnings

    grids = aircraft_grids(aircraft)
    alpha, beta = np.radians(alpha_deg), np.radians(beta_deg)
    result = steady_rigid(grids, speed_ms, alpha, rho, beta=beta, ref_point_A=ref_point_A)
    result.warnings = incidence_warnings(grids, free_stream_A(alpha, beta))
    return result
