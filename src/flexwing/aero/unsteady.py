"""Unsteady vortex-lattice stepper: first-order explicit time stepping, Eqs. (3)-(5).

From step k to k + 1, with the lattice zeta^{k+1} and its velocities given:

  Eq. (5)  the wake convects: zeta*^{k+1} = C_zeta zeta^{k+1} + C*_zeta zeta*^k
           + dt (A_U Gamma^k + A*_U Gamma*^k) + dt U_ext^k   (the induced terms for a free wake
           only; a prescribed wake moves with the external flow), its first row on the
           trailing edge and its last row dropped;
  Eq. (4)  the wake strengths shift: Gamma*^{k+1} = C_Gamma Gamma^k + C*_Gamma Gamma*^k
           (the trailing-edge rings' strengths are shed into the first wake row);
  Eq. (3)  A(zeta) Gamma^{k+1} = -(A*(zeta, zeta*) Gamma*^{k+1} + w^{k+1}), with w the normal
           wash of the external flow minus the lattice velocity at the collocation points.

A is LU-factorised once per bound geometry and reused while the geometry does not change.
Within one step (the sub-iterations of a coupled step call ``step`` from the same state with
trial lattices) the wake behind its first row does not change: its rows are convected and
shed once per state. The velocity it induces at the collocation points and bound-segment
mid-points is the sum of three parts: its first EVERY_PASS_ROWS rows' (evaluated every pass,
the first on the trial trailing edge), its rows within FAR_WAKE_NEAR_CHORDS (the middle tier)
and the distant rows behind them, each tier reused while the points have moved so little that
the change it neglects is provably small. By the Biot-Savart law, a segment of strength Gamma
and length l at distance >= r from a point has a velocity gradient there of at most
Gamma l / (2 pi r^3) (the kernel r / |r|^3 has gradient norm 2 / |r|^3), so points moved by
at most delta change a tier's velocity by at most

    delta sum_s |Gamma_s| l_s / (2 pi (r_s - delta)^3),

r_s a lower bound of segment s's distance from the points it was evaluated at ((d_a + d_b -
l_s) / 2, d_a and d_b its ends' distances from their nearest points, or from the points'
front along the wake); the reuse holds while the two tiers' bounds summed stay below
FAR_WAKE_RTOL of the relative wind at the collocation points (the normal-wash scale; else the
tier with the larger bound is evaluated anew). With FAR_FIELD the distant rows are evaluated
by the far-field expansion of aero.far_field instead, and its proven error bound at the points
(at most FAR_FIELD_SHARE of the budget) counts against FAR_WAKE_RTOL with the reuse bounds.
Each tier's front segments go with the part before it (whose rear segments they nearly
cancel), so a reused tier carries only the small
gradient of shed and trailing vorticity.

The LU of the bound AIC is reused likewise while the lattice's shape has changed so little
since it was factorised that the change of A it neglects, 3 max |grad d zeta| (the strain of
the lattice's motion along its panel sides: a rigid translation leaves A as it is), stays below
BOUND_RTOL (within the passes from one state; an unchanged lattice keeps its LU across steps,
as before). The velocity the bound rings induce at the segment mid-points (the Joukowski
forces) is summed directly on every pass's lattice.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
import scipy.linalg
import scipy.spatial
from numpy.typing import NDArray

from flexwing.aero.biot_savart import (
    RingPacking,
    grid_induced_velocity,
    grid_induced_velocity_mixed,
    induced_velocity,
)
from flexwing.aero.far_field import far_field_velocity
from flexwing.aero.forces import AeroLoads, joukowski_loads
from flexwing.aero.lattice import SurfaceGrid, check_core_radius, in_mirror_plane, ring_segments
from flexwing.aero.steady import solve_steady
from flexwing.aero.system import (
    BoundSystem,
    Wake,
    bound_aic,
    build_system,
    induced_by_all,
    wake_aic_on_te,
    wake_segments,
)
from flexwing.errors import CaseError

Flow = Callable[[NDArray, float], NDArray]

# the distant wake's induced velocity is reused while the bound of the module docstring on its
# neglected change is below this fraction of the relative wind: 0.1 of the coupling tolerance
# of coupling.dynamic and coupling.body_frame_dynamic (1e-6 relative load change between
# sub-iterations), so the reuse adds at most a tenth of the error the coupling already accepts
FAR_WAKE_RTOL = 0.1 * 1e-6
# the middle tier of the wake (module docstring), in chords of the surface: the distant rows'
# gradient bound falls with about the cube of the distance (SFW default mesh, 30 m/s, the bound
# at the sub-iterations' largest motion, 4.7e-6 m: 4.9e-5 m/s behind 0.5 chord, 1.4e-5 behind 1,
# 3.6e-6 behind 2, 2.1e-6 behind 3, against FAR_WAKE_RTOL of the wind, 3.0e-6; the bound is
# 10-20 times the true change there), so the distant rows are evaluated once a step
FAR_WAKE_NEAR_CHORDS = 3.0
# the distant rows' velocity by the far-field expansion of aero.far_field (its bound at every
# point at most FAR_FIELD_SHARE of FAR_WAKE_RTOL of the wind; the reuse bound takes the rest)
# instead of the direct sum. Off: it is no faster (docs/performance.md, "Far-field expansion of
# the distant wake": R&D 8 x 32 distant tier 9.5-10.4 ms against 11.7 direct, but the reuse
# test's smaller share costs as much in middle-tier sums; SFW default 20.8 against 7.1)
FAR_FIELD = False
FAR_FIELD_SHARE = 0.5
# the distant rows' velocity with float32 terms (biot_savart.grid_induced_velocity_mixed) at the
# points where its proven error bound is within MIXED_SHARE of FAR_WAKE_RTOL of the wind, float64
# at the others. An allowance of its own, not taken from the reuse test's (which then decides as
# with the float64 sum): the two together at most 1.35 FAR_WAKE_RTOL, 0.135 of the coupling
# tolerance. (Charged against the reuse test instead, the SFW free-flight history moved by 1.2e-4
# of its motion at the 1e-6 tolerance, the edge of what two runs may differ by.) R&D 8 x 32 gust
# case, 120 steps: the bound at most 1.8e-6 m/s, when the gust is in the distant rows, against
# an allowance of 2.1e-6, and 30-90 times the true error, 1.8e-8; the distant tier 9.6-10.9 ->
# 7.7-8.8 ms a call
MIXED_PRECISION = True
MIXED_SHARE = 0.35
# points probed first (those nearest the distant rows along the wake): if more than a quarter
# of them exceed the allowance, the distant rows are summed in float64 at every point (SFW
# default mesh at 30 m/s: the float32 pass then the float64 one at most points was slower
# than float64 alone, docs/performance.md)
MIXED_PROBE = 16
# segment-point evaluations of the distant rows below which they are summed in float64 all the
# same: the float32 copies of the segment constants cost ~0.1 ms of numpy calls
MIXED_ABOVE = 1_000_000
# segment-point evaluations of the distant rows below which they are summed directly all the
# same: the trees and moments cost more than the sum (R&D 8 x 32: 808 x 5,568, 4.5e6)
FAR_FIELD_ABOVE = 1_000_000
# the wake's first rows, evaluated every pass (the first on the trial trailing edge). The
# second holds most of the middle tier's gradient bound (R&D 8 x 32 gust case, a step's second
# pass: row 1 4.6-8.8e-6 m/s, rows 2-24 together 1.0-2.3e-6, against FAR_WAKE_RTOL of the wind,
# 6e-6), but evaluating it every pass (0.9 ms a pass) costs more than the middle tier's
# re-evaluations it saves (90 steps: 0.24 a step of 5.7 ms, 2.6 passes a step), so 1
EVERY_PASS_ROWS = 1
# the bound AIC's LU is reused while the lattice's shape changes by less than this (module
# docstring): the sub-iterations of a coupled step move the R&D wing 8 x 32 by ~5e-9 m at the
# tip (strain ~4e-8), consecutive steps by ~4e-5 m (strain ~3e-4, refactorised); the reuse
# moves the converged tip history by far less than the coupling tolerance (1e-6 of the loads;
# tests/coupling/test_coupled_step_reuse.py)
BOUND_RTOL = 1e-6
# the bound rings' velocity at the segment mid-points is summed directly every pass, by the
# vertex-shared grid kernel (its packing kept) from this many segment-point evaluations; below,
# by induced_by_all (the segment list below biot_savart.GRID_ABOVE, so no higher than it).
# Re-measured 24 Dec (threads = 1, min of 15 CPU interleaved, load 6-6.5, the Zen 5 machine):
# the list ahead wherever measured, R&D 8 x 32, 552 mid-points x 1088 segments (6.0e5),
# 0.61-0.74 ms against 0.95-1.08 (equal to 8e-16); R&D default 8 x 20 (2.4e5) 0.29-0.32 against
# 0.51-0.53; a bent 8 x 48 mirrored (1.3e6) 1.30-1.36 against 1.72-1.75, 0.85 of it cambered.
# Was 4e5 (R&D 8 x 32 1.5 ms by the grid against 2.0 by the list, the Zen 3 machine)
MID_GRID_ABOVE = 1_000_000


@dataclass(frozen=True)
class UVLMOptions:
    """Options of the stepper.

    ``core_radius`` (m) of every vortex segment; ``free_wake``: convect the wake with the local
    velocity (Eq. 5) instead of the external flow only; ``wake_length_chords``: the wake kept,
    in chords of each surface (older rings dropped); ``gamma_dot_order``: 1 for the backward
    difference (Gamma^{k+1} - Gamma^k)/dt, 2 for the second-order backward difference;
    ``ref_point_A`` for moments.
    """

    rho: float = 1.225
    core_radius: float = 1e-6
    free_wake: bool = False
    wake_length_chords: float = 10.0
    gamma_dot_order: int = 2
    ref_point_A: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass
class UVLMState:
    """The aerodynamic state at time t: bound lattice, bound strengths (flat, surface by
    surface, ring (i, j) at i N + j), their rate, and the wakes (corners and strengths)."""

    t: float
    step: int
    grids: tuple[SurfaceGrid, ...]
    gamma: NDArray[np.float64]
    gamma_prev: NDArray[np.float64]
    gamma_dot: NDArray[np.float64]
    wakes: list[Wake] = field(default_factory=list)
    t_prev: float = float("nan")  # time of gamma_prev

    @property
    def Gamma(self) -> tuple[NDArray, ...]:
        """Bound strengths per surface (M, N)."""
        return build_system(self.grids).split(self.gamma)

    @property
    def Gamma_dot(self) -> tuple[NDArray, ...]:
        """dGamma/dt per surface (M, N)."""
        return build_system(self.grids).split(self.gamma_dot)

    @property
    def Gamma_wake(self) -> tuple[NDArray, ...]:
        return tuple(w.gamma for w in self.wakes)

    @property
    def zeta_wake(self) -> tuple[NDArray, ...]:
        return tuple(w.zeta_A for w in self.wakes)


def panel_length(grid: SurfaceGrid) -> float:
    """Mean chordwise ring length c / M of a surface (m): the default wake panel ds = V dt."""
    z = grid.zeta_A
    return float(np.mean(np.linalg.norm(z[-1] - z[0], axis=-1))) / grid.shape[0]


def wake_rows(wake_chords: float, chord_m: float, panel_m: float) -> int:
    """Wake rows kept: ceil(chords c / (V dt)), not raised by round-off above a whole number."""
    return max(1, int(np.ceil(wake_chords * chord_m / panel_m - 1e-9)))


def surface_chord(grid: SurfaceGrid) -> float:
    z = grid.zeta_A
    return float(np.mean(np.linalg.norm(z[-1] - z[0], axis=-1)))


class UVLM:
    """The unsteady stepper for a set of surfaces in an external flow.

    ``flow(points_A, t)`` gives the external velocity (free stream plus gusts) in frame A.
    ``dt`` defaults to c / (M V): a wake panel as long as a bound panel (c / M the mean
    chordwise panel length of the first surface, V the relative speed at its trailing edge).
    """

    def __init__(
        self,
        grids: Sequence[SurfaceGrid] | SurfaceGrid,
        flow: Flow,
        dt: float | None = None,
        options: UVLMOptions | None = None,
        t0: float = 0.0,
    ):
        if isinstance(grids, SurfaceGrid):
            grids = (grids,)
        self.grids0 = tuple(grids)
        self.flow = flow
        self.options = UVLMOptions() if options is None else options
        self.t0 = float(t0)
        check_core_radius(self.options.core_radius)
        if not np.isfinite(self.options.rho) or self.options.rho <= 0:
            raise CaseError("options.rho", self.options.rho, "an air density > 0 (kg/m3)")
        if self.options.gamma_dot_order not in (1, 2):
            raise CaseError("options.gamma_dot_order", self.options.gamma_dot_order, "1 or 2")
        if not np.isfinite(self.options.wake_length_chords) or self.options.wake_length_chords <= 0:
            raise CaseError(
                "options.wake_length_chords", self.options.wake_length_chords, "a length > 0"
            )
        self.V_te = [self._te_relative_velocity(g, self.t0) for g in self.grids0]
        speed = [float(np.mean(np.linalg.norm(v, axis=1))) for v in self.V_te]
        panel = [panel_length(g) for g in self.grids0]
        if dt is None:
            if speed[0] <= 0:
                raise CaseError("flow", "no relative flow at the trailing edge", "a speed > 0")
            dt = panel[0] / speed[0]
        if not np.isfinite(dt) or dt <= 0:
            raise CaseError("dt", dt, "a time step > 0 (s)")
        for k, (s, h) in enumerate(zip(speed, panel, strict=True)):
            if s * dt < 1e-3 * h:
                raise CaseError(
                    "dt",
                    dt,
                    f"a time step whose wake panel V dt = {s * dt:.3g} m on surface "
                    f"'{self.grids0[k].name}' is not degenerate (>= 1e-3 of its panel "
                    f"chord {h:.3g} m)",
                )
        self.dt = float(dt)
        self.n_wake = [
            wake_rows(self.options.wake_length_chords, surface_chord(g), s * dt)
            for g, s in zip(self.grids0, speed, strict=True)
        ]
        self._lu_grids: tuple[SurfaceGrid, ...] = ()
        self._lu_shape: _ShapeRef | None = None  # the factorised lattice's sides and gaps
        self._lu = None
        self._lu_state: UVLMState | None = None  # the state last stepped from with the LU
        self._far: _FarWake | None = None  # the far wake of the last state stepped from
        self._system: BoundSystem | None = None  # the system of the last lattice stepped to
        # the packings of the bound lattice (the mid-point velocity, each pass) and of the
        # distant wake rows (once a step): their topology kept over passes and steps
        self._far_packing = RingPacking(self.options.core_radius)
        self._mid_packing = RingPacking(self.options.core_radius)
        # wake rows behind the first evaluated every pass (FAR_WAKE_NEAR_CHORDS)
        self.near_rows = max(
            int(np.ceil(FAR_WAKE_NEAR_CHORDS * surface_chord(g) / (s * self.dt)))
            for g, s in zip(self.grids0, speed, strict=True)
        )

    def _te_relative_velocity(self, grid: SurfaceGrid, t: float) -> NDArray:
        te = grid.zeta_A[-1]
        return self.flow(te, t) - grid.zeta_dot_A[-1]

    # -----------------------------------------------------------------------------------------

    def _factor(self, system: BoundSystem, state: UVLMState):
        """The LU of the bound AIC: reused for an unchanged lattice, and within the passes from
        one ``state`` while the lattice's shape barely changes (BOUND_RTOL), so that a step's
        answer does not depend on the steps before it (a resumed run repeats them bit for bit)."""
        reuse = self._lu is not None and (
            _identical(self._lu_grids, system.grids)
            or (self._lu_state is state
                and 3.0 * self._lu_shape.change(system.grids, BOUND_RTOL / 3.0) <= BOUND_RTOL)
        )  # fmt: skip
        if not reuse:
            self._lu = scipy.linalg.lu_factor(
                bound_aic(system, self.options.core_radius), overwrite_a=True
            )
            self._lu_grids = tuple(replace(g, zeta_A=g.zeta_A.copy()) for g in system.grids)
            self._lu_shape = _ShapeRef(self._lu_grids)
        self._lu_state = state
        return self._lu

    def _bound_at_mid(self, system: BoundSystem, mid: NDArray, gamma: NDArray) -> NDArray:
        """Velocity the bound rings of strengths gamma induce at the segment mid-points: summed
        directly every pass, by the vertex-shared kernel from MID_GRID_ABOVE evaluations."""
        core = self.options.core_radius
        if len(mid) * system.n_segments_all < MID_GRID_ABOVE:
            return induced_by_all(mid, system, gamma, [], core)
        grids = self._mid_packing(
            [g.zeta_A for g in system.grids], [g.mirror for g in system.grids], core
        )
        return grid_induced_velocity(mid, grids, system.split(gamma))

    def initial_state(self, start: str = "rest") -> UVLMState:
        """State at t0 with a wake of n_wake rows laid along the relative flow at the trailing
        edge. ``start='rest'``: zero circulation (an impulsive start); ``'steady'``: the steady
        solution with that wake."""
        system = build_system(self.grids0)
        wakes = []
        for g, v, n in zip(self.grids0, self.V_te, self.n_wake, strict=True):
            rows = np.arange(n + 1)[:, None, None] * self.dt * v[None]
            wakes.append(Wake(g.zeta_A[-1][None] + rows, np.zeros((n, g.shape[1])), g.mirror))
        gamma = np.zeros(system.n_rings)
        if start == "steady":
            V = self.flow(system.colloc_A, self.t0)
            gamma = _solve_steady_field(system, wakes, V, self.options.core_radius)
        elif start != "rest":
            raise CaseError("start", start, "'rest' or 'steady'")
        return UVLMState(
            self.t0, 0, self.grids0, gamma, gamma.copy(), np.zeros_like(gamma), wakes, self.t0
        )

    def step(
        self,
        state: UVLMState,
        grids: Sequence[SurfaceGrid] | None = None,
        t: float | None = None,
    ) -> tuple[UVLMState, AeroLoads]:
        """Advance from state (step k) to step k + 1 with the lattice ``grids`` (positions and
        velocities at k + 1; default: unchanged) at time t (default state.t + dt)."""
        grids = state.grids if grids is None else tuple(grids)
        _check_same_lattice(state.grids, grids)
        t_new = state.t + self.dt if t is None else float(t)
        dt = t_new - state.t
        if not dt > 0:
            raise CaseError("t", t_new, f"a time after the state's t = {state.t}")
        opt = self.options
        far = self._far_wake(state, dt)
        wakes = far.attached(grids)
        near = [Wake(w.zeta_A[:2], w.gamma[:1], w.mirror) for w in wakes]
        system = build_system(grids)
        self._system = system  # the next step's old system (its state's lattice)
        lu = self._factor(system, state)
        mid = 0.5 * (system.segments.a + system.segments.b)
        n_c = len(system.colloc_A)
        wind = self.flow(system.colloc_A, t_new) - system.colloc_vel_A
        points = np.concatenate([system.colloc_A, mid])
        v_wake = far.velocity(points, wind, opt.core_radius, wakes)  # the whole wake's
        v_ext = wind + v_wake[:n_c]
        rhs = -np.einsum("ri,ri->r", v_ext, system.normal_A)
        gamma = scipy.linalg.lu_solve(lu, rhs, check_finite=False)
        gamma_dot = gamma_rate(gamma, state, dt, opt.gamma_dot_order)
        v_mid = self._bound_at_mid(system, mid, gamma) + v_wake[n_c:]
        loads = joukowski_loads(
            system, gamma, near, self.flow, t_new, opt.rho, opt.core_radius, gamma_dot,
            opt.ref_point_A, v_mid,
        )  # fmt: skip
        new = UVLMState(t_new, state.step + 1, grids, gamma, state.gamma, gamma_dot, wakes, state.t)
        return new, loads

    def _far_wake(self, state: UVLMState, dt: float) -> _FarWake:
        """The wake of ``state`` convected and shed (Eqs. (4)-(5)) but for its new first corner
        row (the trailing edge of the trial lattice): once per state and step size."""
        if self._far is None or self._far.state is not state or self._far.dt != dt:
            last = self._system
            old_system = last if last is not None and last.grids is state.grids else None
            old_system = build_system(state.grids) if old_system is None else old_system
            wakes = self._convect(state, old_system, None, dt)
            self._far = _FarWake(state, old_system, dt, wakes, 1 + self.near_rows,
                                 packing=self._far_packing)  # fmt: skip
        return self._far

    def _convect(
        self, state: UVLMState, old_system: BoundSystem, grids: Sequence[SurfaceGrid], dt: float
    ) -> list[Wake]:
        """Eqs. (4)-(5): shed the trailing-edge strengths and move the wake one step."""
        pts = [w.zeta_A[:-1].reshape(-1, 3) for w in state.wakes]
        flat = np.concatenate(pts)
        vel = self.flow(flat, state.t)
        if self.options.free_wake:
            vel = vel + induced_by_all(
                flat, old_system, state.gamma, state.wakes, self.options.core_radius
            )
        wakes, start = [], 0
        for k, w in enumerate(state.wakes):
            n = len(pts[k])
            moved = (flat[start : start + n] + dt * vel[start : start + n]).reshape(
                w.zeta_A[:-1].shape
            )
            start += n
            te = moved[:1] if grids is None else grids[k].zeta_A[-1][None]
            zeta_w = np.concatenate([te, moved])
            g_te = state.gamma[old_system.te_rings(k)]
            gamma_w = np.concatenate([g_te[None], w.gamma[:-1]])
            wakes.append(Wake(zeta_w, gamma_w, w.mirror))
        return wakes


@dataclass
class _FarWake:
    """The wake of a state convected over dt, with the velocity its rows behind the first
    induce at the points asked: the rows within FAR_WAKE_NEAR_CHORDS evaluated every time, the
    distant rows' reused while the bound of the module docstring holds. ``wakes`` carry a
    placeholder first corner row (replaced by ``attached``)."""

    state: UVLMState
    system: BoundSystem  # of state
    dt: float
    wakes: list[Wake]
    split: int  # the first distant row
    # per tier ("mid", "distant"): the points, the velocity there, delta -> its gradient bound
    cache: dict = field(default_factory=dict)
    base: dict = field(default_factory=dict)  # per tier: the first points, the bound about them
    # (and "tree": the nearest-point tree of the points the bounds were built at)
    segments: dict = field(default_factory=dict)  # front_segments of a row, built once
    far_error: float = 0.0  # the bound on the cached distant velocity's expansion error
    packing: RingPacking | None = None  # the distant rows' ring packing (kept by the solver)

    def attached(self, grids: Sequence[SurfaceGrid]) -> list[Wake]:
        """The wakes with their first corner row on the trailing edges of ``grids``."""
        return [
            Wake(np.concatenate([g.zeta_A[-1][None], w.zeta_A[1:]]), w.gamma, w.mirror)
            for g, w in zip(grids, self.wakes, strict=True)
        ]

    def rows(self, first: int, last: int | None) -> list[Wake]:
        """The wakes' rings first..last - 1 (those that have any)."""
        return _rows(self.wakes, first, last)

    def velocity(
        self, points: NDArray, wind: NDArray, core_radius: float, wakes: Sequence[Wake]
    ) -> NDArray:
        """Velocity induced at points (P, 3) by ``wakes`` (these wakes attached to the trial
        lattice): the first EVERY_PASS_ROWS rows and the next one's front segments evaluated;
        the rows within FAR_WAKE_NEAR_CHORDS (the middle) and the distant rows each reused
        while the sum of their bounds (module docstring) holds, the one with the larger bound
        evaluated anew until it does."""
        split = self.split
        near = min(EVERY_PASS_ROWS, split)
        f1, fs = self.front_segments(near), self.front_segments(split)
        rows, g = wake_segments(_rows(wakes, 0, near))  # row 0 on the trial trailing edge
        a, b = np.concatenate([rows.a, f1[0]]), np.concatenate([rows.b, f1[1]])
        g = np.concatenate([g, f1[2]])
        keep = g != 0.0
        v = induced_velocity(points, a[keep], b[keep], g[keep], core_radius)
        budget = FAR_WAKE_RTOL * float(np.abs(wind).max())
        err = {"mid": self._error("mid", points), "distant": self._error("distant", points)}
        # the distant velocity's expansion error (its bound at the points it was evaluated at)
        while err["mid"] + err["distant"] + self.far_error > budget:
            tier = max(err, key=err.get)
            first, last, fronts = (near, split, (f1, fs)) if tier == "mid" else (split, None, (fs,))
            if tier == "distant" and self._far_field_pays(points):
                fresh = self._far_field(points, FAR_FIELD_SHARE * budget, core_radius)
            elif tier == "distant" and self._mixed_pays(points):
                fresh = self._mixed(points, MIXED_SHARE * budget, core_radius)
                self.far_error = 0.0  # the float32 error has its own allowance (MIXED_SHARE)
            else:
                fresh = self._direct(points, first, last, fronts, core_radius)
                self.far_error = 0.0 if tier == "distant" else self.far_error
            self.cache[tier] = (points.copy(), fresh, self._bound(tier, points, first, last,
                                                                  core_radius))  # fmt: skip
            err[tier] = 0.0
        return v + self.cache["mid"][1] + self.cache["distant"][1]

    def _direct(self, points, first, last, fronts, core_radius) -> NDArray:
        """The velocity of rows first..last - 1 summed directly, the first line's out and the
        next tier's front in (``fronts``)."""
        fresh = induced_by_all(points, self.system, self.state.gamma, self.rows(first, last),
                               core_radius, False)  # fmt: skip
        a, b = np.concatenate([f[0] for f in fronts]), np.concatenate([f[1] for f in fronts])
        g = np.concatenate([(-1.0 if k == 0 else 1.0) * f[2] for k, f in enumerate(fronts)])
        return fresh + induced_velocity(points, a, b, g, core_radius)

    def _mixed_pays(self, points: NDArray) -> bool:
        """MIXED_PRECISION on and the distant rows' sum above MIXED_ABOVE evaluations."""
        if not MIXED_PRECISION:
            return False
        n = sum(w.gamma[self.split :].size * (2 if w.mirror else 1) for w in self.wakes)
        return 2 * len(points) * n >= MIXED_ABOVE  # a ring's ~2 segments

    def _mixed(self, points: NDArray, allowance: float, core_radius: float) -> NDArray:
        """The distant rows' velocity but for their front line with float32 terms where their
        proven error bound is within ``allowance`` at a point (biot_savart's (M1)-(M4); float64
        at the others)."""
        rows = self.rows(self.split, None)
        self.packing = self.packing or RingPacking(core_radius)
        grids = self.packing([w.zeta_A for w in rows], [w.mirror for w in rows], core_radius)
        # the probe: the points nearest the distant rows along the wake (the largest bounds)
        e = sum(w.zeta_A[-1].mean(0) - w.zeta_A[0].mean(0) for w in rows)
        ahead = points @ e
        k = min(MIXED_PROBE, len(points))
        probe = np.argpartition(-ahead, k - 1)[:k]
        fresh, _ = grid_induced_velocity_mixed(
            points, grids, [w.gamma for w in rows], allowance, drop_front=True, probe=probe
        )
        return fresh

    def _far_field_pays(self, points: NDArray) -> bool:
        """FAR_FIELD on and the distant rows' direct sum above FAR_FIELD_ABOVE evaluations."""
        if not FAR_FIELD:
            return False
        if "far" not in self.segments:
            self.segments["far"] = _distant_segments(self.wakes, self.split)
        _, _, g, images = self.segments["far"]
        return len(points) * len(g) * (2 if images else 1) >= FAR_FIELD_ABOVE

    def _far_field(self, points: NDArray, budget: float, core_radius: float) -> NDArray:
        """The distant rows' velocity but for their front line by the far-field expansion
        (aero.far_field, its bound within ``budget`` at every point, kept in far_error)."""
        a, b, g, images = self.segments["far"]
        fresh, bound = far_field_velocity(points, a, b, g, budget, core_radius, images=images)
        self.far_error = float(bound.max(initial=0.0))
        return fresh

    def _bound(self, tier, points, first, last, core_radius) -> Callable[[float], float]:
        """A tier's gradient bound about points: built once per state at the tier's first
        points P0 (distances to them), then shifted: within delta of points is within delta +
        max |points - P0| of P0."""
        if tier not in self.base:  # built when first asked: a one-pass step never asks
            p0, built = points.copy(), []

            def bound0(delta: float) -> float:
                if not built:
                    built.append(gradient_bound(p0, self.wakes, first, last, 10.0 * core_radius,
                                                self._tree(p0)))  # fmt: skip
                return built[0](delta)

            self.base[tier] = (p0, bound0)
        p0, bound0 = self.base[tier]
        shift = float(np.linalg.norm(points - p0, axis=1).max())
        return lambda delta: bound0(delta + shift)

    def _tree(self, points: NDArray) -> scipy.spatial.cKDTree:
        """The nearest-point tree of points: the tiers first asked at the same points share
        one."""
        if "tree" not in self.base or not np.array_equal(self.base["tree"][0], points):
            self.base["tree"] = (points, scipy.spatial.cKDTree(points))
        return self.base["tree"][1]

    def _error(self, tier: str, points: NDArray) -> float:
        """The bound on the change of a tier's cached velocity at points (inf: none cached)."""
        if tier not in self.cache or self.cache[tier][0].shape != points.shape:
            return np.inf
        ref, _, bound = self.cache[tier]
        moved = float(np.linalg.norm(points - ref, axis=1).max())
        return 0.0 if moved == 0.0 else moved * bound(moved)

    @property
    def points(self) -> NDArray | None:
        """Where the distant rows' velocity was last evaluated."""
        return self.cache["distant"][0] if "distant" in self.cache else None

    @property
    def v(self) -> NDArray | None:
        """The distant rows' velocity there (but for their front segments)."""
        return self.cache["distant"][1] if "distant" in self.cache else None

    @property
    def gradient(self) -> Callable[[float], float] | None:
        """delta -> the bound on the distant rows' velocity gradient within delta of points."""
        return self.cache["distant"][2] if "distant" in self.cache else None

    def front_segments(self, split: int) -> tuple[NDArray, NDArray, NDArray]:
        """(a, b, Gamma) of the spanwise segments in front of wake row ``split`` (images
        included): evaluated with the rows before, whose rear segments they nearly cancel, so
        that the rows behind have the small gradient of shed and trailing vorticity only.
        Built once per row."""
        if split not in self.segments:
            self.segments[split] = self._front_segments(split)
        return self.segments[split]

    def _front_segments(self, split: int) -> tuple[NDArray, NDArray, NDArray]:
        a, b, g = [], [], []
        for w in self.wakes:
            if len(w.gamma) > split:
                line, strength = w.zeta_A[split], w.gamma[split]
                a, b, g = a + [line[:-1]], b + [line[1:]], g + [strength]
                if w.mirror:  # the image: reflected and reversed, as Segments.mirrored
                    a, b, g = a + [line[1:] * _FLIP_Y], b + [line[:-1] * _FLIP_Y], g + [strength]
        if not g:
            return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0)
        return np.concatenate(a), np.concatenate(b), np.concatenate(g)


_FLIP_Y = np.array([1.0, -1.0, 1.0])


def _distant_segments(wakes: Sequence[Wake], split: int) -> tuple[NDArray, NDArray, NDArray, bool]:
    """(a, b, Gamma, images) of the wakes' segments behind row ``split``'s front line (net
    strengths, those of zero strength left out): the distant tier as ``_FarWake.velocity``
    sums it, rows split.. less their front line. ``images``: every wake is mirrored and the
    segments' images in y = 0 are to be added (aero.far_field, Eq. F9); else the images of
    the mirrored ones are in the list."""
    a, b, g, mirrored = [], [], [], []
    for w in wakes:
        if len(w.gamma) <= split:
            continue
        zeta = w.zeta_A[split:]
        segs = ring_segments(zeta)
        strength = segs.strengths(w.gamma[split:])
        keep = strength != 0.0
        keep[: zeta.shape[1] - 1] = False  # the front line (spanwise segments come first)
        if w.mirror:
            keep &= ~in_mirror_plane(segs)
        a, b, g = a + [segs.a[keep]], b + [segs.b[keep]], g + [strength[keep]]
        mirrored.append(w.mirror)
    if not g:
        return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), False
    if all(mirrored):
        return np.concatenate(a), np.concatenate(b), np.concatenate(g), True
    # the images of the mirrored ones: reflected and reversed, as Segments.mirrored
    a_img = [bk * _FLIP_Y for bk, m in zip(b, mirrored, strict=True) if m]
    b_img = [ak * _FLIP_Y for ak, m in zip(a, mirrored, strict=True) if m]
    g_img = [gk for gk, m in zip(g, mirrored, strict=True) if m]
    return np.concatenate(a + a_img), np.concatenate(b + b_img), np.concatenate(g + g_img), False


# corner rows of the distant wake given their nearest-point distance (a tree query, ~1 us a
# corner); those behind, where the bound's terms are small, take the gap along the wake
_NEAREST_ROWS = 8


def _rows(wakes: Sequence[Wake], first: int, last: int | None) -> list[Wake]:
    """The wakes' rings first..last - 1 (those that have any)."""
    return [
        Wake(w.zeta_A[first : None if last is None else last + 1], w.gamma[first:last], w.mirror)
        for w in wakes
        if len(w.gamma[first:last])
    ]


def gradient_bound(
    points: NDArray,
    wakes: Sequence[Wake],
    first: int,
    last: int | None,
    r_floor: float,
    tree: scipy.spatial.cKDTree | None = None,
) -> Callable[[float], float]:
    """delta -> the bound on |grad u| within delta of points (P, 3) of the velocity u that the
    wakes' rings first..last - 1 induce, their first line out and the next ring's front line in
    (module docstring): sum_s |Gamma_s| l_s / (2 pi (r_s - delta)^3); inf where a segment comes
    within r_floor (the vortex core, where the singular law does not bound the kernel);
    ``tree`` the points' nearest-point tree if the caller has it."""
    wakes = [w for w in wakes if len(w.gamma[first:last])]
    if not wakes:
        return lambda delta: 0.0
    tree = scipy.spatial.cKDTree(points) if tree is None else tree
    # the wake's downstream direction: a lower bound of any distance is the gap along it,
    # (x - p) . e >= x . e - max p . e; the nearest rows take the nearest-point distance
    e = sum(w.zeta_A[-1].mean(0) - w.zeta_A[first].mean(0) for w in wakes)
    e = e / max(float(np.linalg.norm(e)), 1e-300)
    front = float((points @ e).max())
    dist, weight = [], []
    for w in wakes:
        gamma, zeta_w = w.gamma[first:last], w.zeta_A[first : None if last is None else last + 1]
        rear = w.gamma[last] if last is not None and len(w.gamma) > last else 0.0 * gamma[0]
        # segment strengths: differences of the ring strengths across each line
        g_span = np.abs(np.diff(np.vstack([0.0 * rear, gamma, rear]), axis=0))
        g_span[0] = 0.0  # the first line: evaluated with the rows before
        # a zero ring either side of each row (np.pad's result, without its overhead)
        padded = np.zeros((gamma.shape[0], gamma.shape[1] + 2), gamma.dtype)
        padded[:, 1:-1] = gamma
        g_chord = np.abs(np.diff(padded, axis=1))
        # the segments' lengths, the same for the image in y = 0 (a sign of y apart)
        lengths = {ax: _side_lengths(zeta_w, ax) for ax in (1, 0)}
        for zeta in (zeta_w, zeta_w * _FLIP_Y) if w.mirror else (zeta_w,):
            d = zeta @ e - front
            near = zeta[:_NEAREST_ROWS]
            d[:_NEAREST_ROWS] = tree.query(near.reshape(-1, 3))[0].reshape(near.shape[:2])
            for ax, g in ((1, g_span), (0, g_chord)):
                length = lengths[ax]
                ends = d[:, :-1] + d[:, 1:] if ax == 1 else d[:-1] + d[1:]
                # |p - x| >= (d(a) + d(b) - l) / 2 for x on a segment a b of length l
                dist.append((0.5 * (ends - length)).ravel())
                weight.append((g * length).ravel() / (2.0 * np.pi))
    if not weight:
        return lambda delta: 0.0
    dist, weight = np.concatenate(dist), np.concatenate(weight)
    keep = weight > 0.0
    dist, weight = dist[keep], weight[keep]

    def bound(delta: float) -> float:
        r = dist - delta
        if r.size and r.min() <= r_floor:
            return np.inf
        return float(np.sum(weight / r**3))

    return bound


def _side_lengths(x: NDArray, ax: int) -> NDArray:
    """|x_b - x_a| along axis ax (0 or 1) of a grid (M, N, 3): np.linalg.norm(np.diff(x, axis=ax),
    axis=-1) with the same squares summed in the same order (bit for bit), at 0.4 of its cost."""
    s = x[1:] - x[:-1] if ax == 0 else x[:, 1:] - x[:, :-1]
    sx, sy, sz = s[..., 0], s[..., 1], s[..., 2]
    return np.sqrt(sx * sx + sy * sy + sz * sz)


def _identical(ref: Sequence[SurfaceGrid], grids: Sequence[SurfaceGrid]) -> bool:
    return all(np.array_equal(a.zeta_A, b.zeta_A) for a, b in zip(ref, grids, strict=True))


class _ShapeRef:
    """A factorised lattice's geometry, for the change of the bound AIC's geometry from it: the
    smaller of the strain of the lattice's motion d zeta (``strain``) and that of d zeta less
    its best-fit rigid motion (``_deformation``: a rigidly moving lattice keeps A, the normal
    wash being invariant under a common rotation and translation of points, normals and
    rings). Its panel sides are computed once (a factorisation's later passes each ask), and
    the distances between its surfaces' corners while they total at most GAP_KEPT values, else
    by blocks each pass (``_gap_strain``: no corners x corners matrix of large surfaces, 57 MB
    for two of 2,700 corners)."""

    def __init__(self, ref: tuple[SurfaceGrid, ...]):
        self.ref = ref
        self.x0 = np.concatenate([g.zeta_A.reshape(-1, 3) for g in ref])
        self.inv_sides = [
            tuple(1.0 / np.maximum(_side_lengths(g.zeta_A, ax), 1e-300)
                  for ax in (0, 1))
            for g in ref
        ]  # fmt: skip
        self.side_min = min(1.0 / float(inv.max()) for pair in self.inv_sides for inv in pair)
        ends = np.cumsum([0] + [g.zeta_A[..., 0].size for g in ref])
        self.slices = [slice(a, b) for a, b in zip(ends[:-1], ends[1:], strict=True)]
        self.inv_gap2: dict[tuple[int, int], list[NDArray]] = {}  # kept blocks, pairs k < j
        kept = 0
        for k, part_k in enumerate(self.slices):
            for j, part_j in enumerate(self.slices[k + 1 :], start=k + 1):
                xa, xb = self.x0[part_k], self.x0[part_j]
                kept += len(xa) * len(xb)
                if kept <= GAP_KEPT:
                    self.inv_gap2[k, j] = [_inv_gap2(xa[b], xb, self.side_min) for b in _blocks(xa)]

    def change(self, grids: Sequence[SurfaceGrid], limit: float | None = None) -> float:
        """The smaller of the two strains (class docstring); with a ``limit`` (the caller's
        test) the fit is made only where the motion's own strain exceeds it, and each strain
        returned as soon as it does."""
        x1 = np.concatenate([g.zeta_A.reshape(-1, 3) for g in grids])
        cap = np.inf if limit is None else limit
        out = self.strain(x1 - self.x0, cap)
        if out <= (0.0 if limit is None else limit):
            return out
        return min(out, self.strain(_deformation(self.ref, self.x0, x1), cap))

    def strain(self, d_all: NDArray, limit: float = np.inf) -> float:
        """The strain of the corners' motion d_all (flat, surface by surface) along the panel
        sides of each surface, max |d zeta_a - d zeta_b| / |zeta_a - zeta_b| (0 for a
        translation); between the corners of different surfaces the same ratio; relative to a
        mirror image 2 |d zeta_y| over the shortest side. Returned as soon as it exceeds
        ``limit`` (the pairs between surfaces cost most)."""
        out = 0.0
        for g0, part, inv in zip(self.ref, self.slices, self.inv_sides, strict=True):
            d = d_all[part].reshape(g0.zeta_A.shape)
            for ax in (0, 1):
                out = max(out, float((_side_lengths(d, ax)
                                      * inv[ax]).max()))  # fmt: skip
            if g0.mirror:
                out = max(out, 2.0 * float(np.abs(d[..., 1]).max()) / self.side_min)
        for k, part_k in enumerate(self.slices):
            for j, part_j in enumerate(self.slices[k + 1 :], start=k + 1):
                if out > limit:
                    return out
                x_pair, d_pair = (self.x0[part_k], self.x0[part_j]), (d_all[part_k], d_all[part_j])
                kept = self.inv_gap2.get((k, j))
                out = max(out, _gap_strain(x_pair, d_pair, self.side_min, limit, kept))
        return out


GAP_BLOCK = 256  # corners of one surface a block of _gap_strain: (256, Q) temporaries
# corner pairs between surfaces whose 1 / distance^2 a _ShapeRef keeps (4 MB; SFW: 0.07 MB)
GAP_KEPT = 2**19


def _blocks(x: NDArray) -> list[slice]:
    return [slice(i, i + GAP_BLOCK) for i in range(0, len(x), GAP_BLOCK)]


def _inv_gap2(xa: NDArray, xb: NDArray, floor: float) -> NDArray:
    """1 / |x_a - x_b|^2 (P, Q), the distance floored at ``floor`` (shared corners coincide)."""
    gap2 = _squared_distances(xa, xb)
    return np.divide(1.0, np.maximum(gap2, floor**2, out=gap2), out=gap2)


def _gap_strain(x_pair, d_pair, floor: float, limit: float = np.inf, kept=None) -> float:
    """max |d_a - d_b| / max(|x_a - x_b|, floor) over the corners a of one surface and b of
    another, by blocks of GAP_BLOCK corners a (no (P, Q) matrix; ``kept``: the blocks'
    ``_inv_gap2`` computed before); returned as soon as it exceeds ``limit``."""
    (xa, xb), (da, db) = x_pair, d_pair
    out = 0.0
    for n, block in enumerate(_blocks(xa)):
        inv_gap2 = _inv_gap2(xa[block], xb, floor) if kept is None else kept[n]
        d2 = _squared_distances(da[block], db)
        d2 *= inv_gap2  # in place: three (GAP_BLOCK, Q) arrays at most
        out = max(out, float(np.sqrt(d2.max())))
        if out > limit:
            return out
    return out


def _squared_distances(a: NDArray, b: NDArray) -> NDArray:
    """|a_i - b_j|^2 (P, Q) by one product: |a|^2 + |b|^2 - 2 a . b (clipped at 0; round-off
    1e-16 of the squares, far below the floors it is compared with)."""
    out = np.einsum("ij,ij->i", a, a)[:, None] + np.einsum("ij,ij->i", b, b)[None, :]
    out -= 2.0 * (a @ b.T)
    return np.maximum(out, 0.0, out=out)


def _deformation(ref: Sequence[SurfaceGrid], x0: NDArray, x1: NDArray) -> NDArray:
    """The corners' motion x0 -> x1 (flat) less the best-fit rigid motion of the whole lattice
    (Kabsch: the rotation R and translation t minimising |x1 - (R x0 + t)|), as R^T e in
    ref's frame (A(x1) = A(x0 + R^T e)); with a mirror image the rotation is about y and the
    translation in x-z (the motions that keep the mirror plane)."""
    axes = [0, 2] if any(g.mirror for g in ref) else [0, 1, 2]
    p, q = x0[:, axes], x1[:, axes]
    p, q = p - p.mean(axis=0), q - q.mean(axis=0)
    u, _, vt = np.linalg.svd(p.T @ q)
    if np.linalg.det(u @ vt) < 0.0:  # a reflection: the nearest rotation instead
        u[:, -1] = -u[:, -1]
    out = x1 - x0
    out[:, axes] = q @ (u @ vt).T - p  # q ~ p @ (u @ vt): R^T e = q R - p
    return out


def gamma_rate(gamma: NDArray, state: UVLMState, dt: float, order: int) -> NDArray:
    """dGamma/dt at the new step: backward difference, or the variable-step second-order
    backward difference [(1 + 2 r)/(1 + r) G1 - (1 + r) G0 + r^2/(1 + r) G-1] / dt,
    r = dt / dt_prev (3/2, -2, 1/2 for a constant step)."""
    if order == 1 or state.step < 1 or not state.t > state.t_prev:
        return (gamma - state.gamma) / dt
    r = dt / (state.t - state.t_prev)
    return (
        (1 + 2 * r) / (1 + r) * gamma - (1 + r) * state.gamma + r * r / (1 + r) * state.gamma_prev
    ) / dt


def _check_same_lattice(old: Sequence[SurfaceGrid], new: Sequence[SurfaceGrid]) -> None:
    if len(old) != len(new):
        raise CaseError("grids", len(new), f"{len(old)} surfaces, as in the state")
    for k, (a, b) in enumerate(zip(old, new, strict=True)):
        if a.zeta_A.shape != b.zeta_A.shape or b.zeta_dot_A.shape != b.zeta_A.shape:
            raise CaseError(
                f"grids[{k}].zeta_A", b.zeta_A.shape, f"the state's lattice shape {a.zeta_A.shape}"
            )


def _solve_steady_field(system, wakes, V_colloc, core_radius) -> NDArray:
    """Steady solution for an external flow given at the collocation points."""
    if np.allclose(V_colloc, V_colloc[0]):
        return solve_steady(system, wakes, V_colloc[0], core_radius)
    # a non-uniform field: same matrix, right-hand side from the local velocities
    A = bound_aic(system, core_radius) + wake_aic_on_te(system, wakes, core_radius)
    rhs = -np.einsum("ri,ri->r", V_colloc - system.colloc_vel_A, system.normal_A)
    gamma = scipy.linalg.solve(A, rhs)
    for k, w in enumerate(wakes):
        w.gamma[:] = gamma[system.te_rings(k)][None, :]
    return gamma


def lattice_motion(grid: SurfaceGrid, zeta_A: NDArray, zeta_dot_A: NDArray) -> SurfaceGrid:
    """The surface at new corner positions and velocities (for a prescribed motion)."""
    return replace(grid, zeta_A=np.asarray(zeta_A, float), zeta_dot_A=np.asarray(zeta_dot_A, float))
