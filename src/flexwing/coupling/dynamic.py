"""Dynamic aeroelastic simulation: the nonlinear beam in its frame A (``structure.body_frame``:
held at rest for a clamped wing, free with the rigid-body rows for a free-flying aircraft) and
the UVLM stepper marched together in time; one driver for both (``coupled_step``,
``march_coupled``).

One step t_k -> t_k+1 = t_k + dt, strongly coupled (block Gauss-Seidel sub-iterations):

    F <- predictor of the lattice forces at k+1 (linear extrapolation of F_k-1, F_k)
    repeat
        (q, y, a)_k+1 = Newmark step of the beam under the transferred loads T_f(q) F
        zeta_k+1, zeta_dot_k+1 = the lattice on the deformed, moving beam (aero.mapping,
                                 plus the hinge rates of moving control surfaces)
        G, UVLM_k+1 = UVLM step from UVLM_k on that lattice at t_k+1 (sheds and convects wake)
        r = G - F;  stop when |r| <= tol max(|G|, f_ref)
        F <- G + W c,  c = argmin |V c + r|   (IQN-ILS, Degroote et al. 2009: V, W the
                       differences of r and G over this step's and the last 4 steps' passes)

The beam's Newton iterations of a step share one factorised tangent (modified Newton,
refreshed when the residual stalls: the tangent is dominated by M / (beta dt^2) and barely
changes within a step), and each sub-iteration starts from the previous one's end state
corrected by its linear response to the load change (``body_frame.load_response``). The UVLM
convects the wake once per step and reuses the far wake's induced velocity while the lattice
barely moves (aero.unsteady).

Weakly coupled: one pass with F = F_k (the loads lag one step). The transfer T_f is the
conservative one of aero.mapping (Eq. 2), evaluated at the trial beam state inside the
Newton iterations (follower moments, with their tangent ``transfer_tangent``). What free flight
adds (``CoupledRun.frame`` None): the rigid-body rows of the beam step, the flow seen in the
moving A (``FrameFlow``), gravity in G, and the flight states in the records; the trim start
and thrust are set up by ``coupling.body_frame_dynamic``, on the same set-up and march
(``check_run``, ``coupled_run``, ``run_parameters``, ``run_coupled``; ``run.march.resume_point``).

Runs: ``run.march`` streams the histories to HDF5 (io.history), checkpoints hold everything
needed to continue bit-for-bit (beam state, velocities, accelerations, UVLM state, load
predictor, histories), written atomically every ``checkpoint_every`` steps, at the end, and on
failure.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from flexwing.aero import unsteady
from flexwing.aero.forces import joukowski_loads, wind_axes
from flexwing.aero.gust import Gust, free_stream, one_minus_cosine_gust, sharp_edged_gust
from flexwing.aero.lattice import SurfaceGrid, aircraft_grids, moved
from flexwing.aero.mapping import SurfaceMap, aircraft_maps, grid_points, grid_velocities
from flexwing.aero.mapping import transfer_loads as _transfer_surface
from flexwing.aero.system import Wake, build_system
from flexwing.aero.unsteady import UVLM, UVLMOptions, UVLMState
from flexwing.errors import CaseError, ConvergenceError
from flexwing.model.digest import physics_digest, sampled
from flexwing.model.parts import Aircraft
from flexwing.run.march import (
    MarchFiles,
    StepFailed,
    march,
    resume_point,
    step_count,
)
from flexwing.structure.assembly import BeamState, reference_state, sectional_loads
from flexwing.structure.body_frame import (
    BodyFrameState,
    FrameGravity,
    FrameMarch,
    NewtonStepFailed,
    advance_halving,
    attached_dofs_free,
    carried_arrays,
    carried_from,
    centre_of_mass_A,
    frame_arrays,
    frame_at_rest,
    frame_march_from,
    initial_accelerations,
    initial_from_inertial,
    load_response,
    make_frame_problem,
    make_frame_step,
    start_state,
)
from flexwing.threads import blas_threads

FlowField = Callable[[NDArray, float], NDArray]
PrescribedMotion = Callable[[float], tuple[BeamState, NDArray]]


# ---------------------------------------------------------------------------------------------
# inputs


@dataclass(frozen=True)
class MarchSettings:
    """The keywords every coupled run takes (``simulate_aeroelastic`` and
    ``simulate_free_flight_aeroelastic``). ``coupling`` 'strong' (load iterations to
    ``tol_coupling``, at most ``max_subiterations``, the first pass relaxed by ``relaxation``; a
    failed beam step halved at most ``max_halvings`` times) or 'weak'; ``alpha_newmark`` the
    Newmark damping; ``uvlm_options`` default a 10-chord wake at the run's rho; ``monitors``
    name -> node (default the case's [[monitors]], else the tip of the first surface).
    ``out_h5``: histories streamed to this HDF5 file (flushed every ``flush_every`` steps),
    checkpoints every ``checkpoint_every`` steps to ``checkpoint_path`` (default
    ``<out_h5>.checkpoint.h5``, written atomically); ``resume=True`` goes on from the checkpoint
    and reproduces an uninterrupted run exactly."""

    coupling: str = "strong"
    alpha_newmark: float = 0.01
    uvlm_options: UVLMOptions | None = None
    tol_coupling: float = 1e-6
    max_subiterations: int = 30
    relaxation: float = 1.0
    max_halvings: int = 4
    monitors: Mapping[str, int] | None = None
    out_h5: str | Path | None = None
    checkpoint_every: int = 100
    checkpoint_path: str | Path | None = None
    resume: bool = False
    flush_every: int = 10


@dataclass(frozen=True)
class GustSpec:
    """A gust by name: ``kind`` '1-cos' (length L, m) or 'sharp', ``amplitude`` (m/s) along
    ``direction_A``; the front at p . V/|V| = x0 at t = 0 (default: the most upstream point of
    the lattice, so the gust reaches the leading edge at t = 0+)."""

    kind: str
    amplitude: float
    length: float = 0.0
    x0: float | None = None
    direction_A: tuple[float, float, float] = (0.0, 0.0, 1.0)

    def flow(self, V_inf_A: NDArray, grids: tuple[SurfaceGrid, ...]) -> Gust:
        """The external flow (free stream plus this gust)."""
        V = np.asarray(V_inf_A, float)
        x0 = self.x0
        if x0 is None:
            x0 = min(float((g.zeta_A @ (V / np.linalg.norm(V))).min()) for g in grids)
        if self.kind in ("1-cos", "1-cosine", "one_minus_cosine"):
            return one_minus_cosine_gust(V, self.length, self.amplitude, self.direction_A, x0)
        if self.kind in ("sharp", "sharp-edged"):
            return sharp_edged_gust(V, self.amplitude, self.direction_A, x0)
        raise CaseError("gust.kind", self.kind, "'1-cos' or 'sharp'")

    def to_dict(self) -> dict:
        return {
            "kind": self.kind,
            "amplitude": self.amplitude,
            "length": self.length,
            "x0": self.x0,
            "direction_A": list(self.direction_A),
        }


def parse_gust(text: str) -> GustSpec:
    """'1-cos:length=2,amplitude=0.5[,x0=-1]' or 'sharp:amplitude=0.1' -> GustSpec."""
    kind, _, rest = text.partition(":")
    keys: dict[str, float] = {}
    for item in filter(None, (s.strip() for s in rest.split(","))):
        k, sep, v = item.partition("=")
        if not sep:
            raise CaseError("--gust", text, "TYPE:key=value,... (e.g. 1-cos:length=2,amplitude=1)")
        try:
            keys[k.strip()] = float(v)
        except ValueError:
            raise CaseError(f"--gust {k.strip()}", v, "a number") from None
    unknown = set(keys) - {"length", "amplitude", "x0"}
    if unknown:
        raise CaseError("--gust", sorted(unknown), "keys among length, amplitude, x0")
    if "amplitude" not in keys:
        raise CaseError("--gust", text, "an amplitude=... (m/s)")
    kind = kind.strip().lower()
    if kind in ("1-cos", "1-cosine") and keys.get("length", 0.0) <= 0:
        raise CaseError("--gust length", keys.get("length"), "a gust length > 0 (m)")
    return GustSpec(kind, keys["amplitude"], keys.get("length", 0.0), keys.get("x0"))


# ---------------------------------------------------------------------------------------------
# the result


@dataclass
class AeroelasticHistory:
    """Time histories of a coupled run (SI, frame A; step 0 is the initial state).

    ``monitors[name]`` (T, 3) nodal displacements; ``tip_displacement`` (T, 3) of the last node
    of the first surface; ``root_loads_B`` (T, 6) sectional [N; M] of the root element, frame B;
    ``CL`` (T,) on the reference area (mirror images excluded, as in the steady VLM);
    ``force_A``, ``moment_A`` (T, 3) aerodynamic totals; per step ``subiterations``, the final
    ``coupling_residual`` (relative load change) and ``newton_iterations``. Free-flying
    structures: ``rigid_velocity`` (T, 6) beta = (v_A, omega_A) of frame A and ``quaternion``
    (T, 4) its attitude chi (zeros and (1, 0, 0, 0) when clamped). ``final`` the last state
    (BodyFrameState), ``final_velocity`` (6N,) its inertial nodal velocities in A;
    ``wall_time_s`` the march's wall time. A free flight's result adds its flight rows
    (coupling.body_frame_dynamic.FreeFlightAeroelasticResult).
    """

    time_s: NDArray[np.float64]
    monitors: dict[str, NDArray[np.float64]]
    tip_displacement: NDArray[np.float64]
    root_loads_B: NDArray[np.float64]
    CL: NDArray[np.float64]
    force_A: NDArray[np.float64]
    moment_A: NDArray[np.float64]
    subiterations: NDArray[np.int64]
    coupling_residual: NDArray[np.float64]
    newton_iterations: NDArray[np.int64]
    rigid_velocity: NDArray[np.float64]
    quaternion: NDArray[np.float64]
    final: BodyFrameState
    final_velocity: NDArray[np.float64]
    final_uvlm: UVLMState | None = field(default=None, repr=False)
    dt: float = 0.0
    speed: float = 0.0
    coupling: str = "strong"
    converged: bool = True
    wall_time_s: float = 0.0
    message: str = ""
    files: dict[str, str] = field(default_factory=dict)

    @property
    def final_state(self) -> BeamState:
        """The beam at the end of the run, relative to A."""
        return self.final.eta

    def to_dict(self, names: Mapping[str, str] | None = None) -> dict:
        """JSON-ready: "time_s" and one list of [x, y, z] per monitor (keyed by ``names``,
        monitor name -> output name; default the monitor's own name), plus the loads."""
        names = dict(names or {})
        out: dict = {"time_s": self.time_s.tolist()}
        for m, v in self.monitors.items():
            out[names.get(m, m)] = v.tolist()
        out["tip_displacement_m"] = self.tip_displacement.tolist()
        out["root_loads_B"] = self.root_loads_B.tolist()
        out["CL"] = self.CL.tolist()
        out["subiterations"] = self.subiterations.tolist()
        out["speed_ms"] = self.speed
        out["dt_s"] = self.dt
        out["coupling"] = self.coupling
        out["message"] = self.message
        return out


# the per-step records of every coupled run (streamed to HDF5): name -> trailing shape
LOAD_RECORDS = {
    "tip_displacement": (3,),
    "root_loads_B": (6,),
    "CL": (),
    "force_A": (3,),
    "moment_A": (3,),
    "subiterations": (),
    "coupling_residual": (),
    "newton_iterations": (),
}
# ... of ``simulate_aeroelastic``: beta and chi of a free structure's frame A
RECORDS = {"time_s": (), **LOAD_RECORDS, "rigid_velocity": (6,), "quaternion": (4,)}


# ---------------------------------------------------------------------------------------------
# the coupled problem


@dataclass
class _Coupled:
    """Everything a step needs that does not change during the run."""

    aircraft: Aircraft
    grids0: tuple[SurfaceGrid, ...]
    uvlm: UVLM
    prob: object  # structure.body_frame._Problem
    controls: dict[str, Callable[[float], float]]
    maps0: tuple[SurfaceMap, ...]
    q_ref: float
    area: float
    lift_dir: NDArray
    f_ref: float
    monitors: dict[str, int] = field(default_factory=dict)
    f_dead: NDArray | float = 0.0  # gravity (6N,)
    _maps_cache: dict = field(default_factory=dict)
    _maps_at: dict = field(default_factory=dict)  # t -> maps(t)
    _jumps_at: dict = field(default_factory=dict)  # t -> _deflection_jumps(t)

    def deflections(self, t: float) -> dict[str, float]:
        return {name: float(f(t)) for name, f in self.controls.items()}

    def maps(self, t: float) -> tuple[SurfaceMap, ...]:
        """The lattice attachment with the control surfaces deflected as at time t (the last
        few times' kept: a step asks for the same t some 50 times)."""
        if not self.controls:
            return self.maps0
        at = self._maps_at.get(t)
        if at is None:
            at = self._maps_at[t] = self._maps_of(t)
        return at

    def _maps_of(self, t: float) -> tuple[SurfaceMap, ...]:
        d = self.deflections(t)
        key = tuple(sorted(d.items()))
        if key not in self._maps_cache:
            if len(self._maps_cache) > 8:
                self._maps_cache.clear()
            self._maps_cache[key] = aircraft_maps(self.aircraft, d)
        return self._maps_cache[key]

    def lattice(self, state: BeamState, y: NDArray, t: float) -> tuple[SurfaceGrid, ...]:
        """Grid positions and velocities on the beam (q, y) at t, hinge rates included."""
        maps = self.maps(t)
        jump = self._jumps(t) if self.controls else False
        grids = []
        for k, (smap, g0) in enumerate(zip(maps, self.grids0, strict=True)):
            zeta = grid_points(smap, state)
            zdot = grid_velocities(smap, state, y)
            if self.controls:
                zdot = zdot + self._hinge_velocity(k, state, t, jump, zeta)
            grids.append(moved(g0, zeta, zdot))
        return tuple(grids)

    def _previous_step_time(self, t: float) -> float:
        """t - dt, as the driver computes the previous step time (k dt)."""
        dt = self.uvlm.dt
        n = round(t / dt)
        return (n - 1) * dt if abs(t / dt - n) < 1e-6 else t - dt

    def new_step(self) -> None:
        """Forget the deflections kept by time: a history may change between steps (a
        controller in ``on_step`` appends its next command), never within one."""
        self._maps_at.clear()
        self._jumps_at.clear()

    def _jumps(self, t: float) -> bool:
        """_deflection_jumps(t), kept for the last few t (every pass of a step asks it)."""
        if t not in self._jumps_at:
            self._jumps_at[t] = self._deflection_jumps(t)
        return self._jumps_at[t]

    def _deflection_jumps(self, t: float) -> bool:
        """Whether the deflection history jumps or ramps faster than the step resolves, next to
        t or within the step that ends at t: the rate at t (centred over dt / 1000) far from the
        one-step difference centred on t, or the one-step difference over (t - dt, t] far from
        the rate at t - dt/2 (for a smooth input both pairs agree to O(dt^2) against the largest
        of the four rates of every control surface)."""
        dt = self.uvlm.dt
        names = sorted(self.controls)

        def d(time: float) -> NDArray:
            values = self.deflections(time)
            return np.array([values[n] for n in names])

        def rate(time: float) -> NDArray:
            h = 1e-3 * dt
            return (d(time + h) - d(time - h)) / (2 * h)

        fine, mid = rate(t), rate(t - 0.5 * dt)
        back = (d(t) - d(self._previous_step_time(t))) / dt
        centred = (d(t + 0.5 * dt) - d(t - 0.5 * dt)) / dt
        size = max(float(np.abs(v).max()) for v in (fine, mid, back, centred))
        tol = 0.5 * size + 1e-12
        return float(np.abs(fine - centred).max()) > tol or float(np.abs(back - mid).max()) > tol

    def _hinge_velocity(
        self, k: int, state: BeamState, t: float, jump: bool, zeta: NDArray
    ) -> NDArray:
        """Grid velocity of surface k from moving control surfaces at step time t: the rate of
        the deflection history (centred difference over dt / 1000), or, where the history jumps
        (``_deflection_jumps``), the lattice's displacement over the step that ends at t,
        (zeta(t) - zeta(t - dt)) / dt, so a step input adds its jump once, in the step that
        contains it. ``zeta``: the grid points of surface k at t."""
        dt = self.uvlm.dt

        def points(time: float) -> NDArray:
            return grid_points(self.maps(time)[k], state)

        def held(t0: float, t1: float) -> bool:  # the same deflections: the same maps object
            return self.maps(t0)[k] is self.maps(t1)[k]

        if jump:
            t0 = self._previous_step_time(t)
            if held(t0, t):  # zeta - zeta: exactly +0 (the points not mapped again)
                return np.zeros_like(zeta)
            return (zeta - points(t0)) / dt
        h = 1e-3 * dt
        if held(t - h, t + h):
            return np.zeros_like(zeta)
        return (points(t + h) - points(t - h)) / (2 * h)

    def transfer(self, state: BeamState, F: NDArray, t: float) -> NDArray:
        return transfer_lattice_loads(self.maps(t), state, F)

    def transfer_tangent(self, state: BeamState, F: NDArray, t: float) -> sp.csr_matrix:
        return transfer_tangent(self.maps(t), state, F)

    def loads(self, F: NDArray) -> _LatticeLoads:
        """The beam's external load model (t, state) -> (f, K) under lattice forces F."""
        return _LatticeLoads(self, F)


@dataclass(frozen=True)
class _LatticeLoads:
    """Transferred lattice forces F plus the dead weight: ``(t, state) -> (f, K)``, and
    ``forces(t, state)`` alone (a modified Newton iteration needs no tangent)."""

    cp: _Coupled
    F: NDArray

    def forces(self, t: float, state: BeamState) -> NDArray:
        return self.cp.transfer(state, self.F, t) + self.cp.f_dead

    def __call__(self, t: float, state: BeamState) -> tuple[NDArray, sp.csr_matrix]:
        return self.forces(t, state), self.cp.transfer_tangent(state, self.F, t)


def transfer_lattice_loads(maps: tuple[SurfaceMap, ...], state: BeamState, F: NDArray) -> NDArray:
    """Nodal loads (6N,) from the flat lattice forces F of all surfaces (aero.mapping Eq. 2)."""
    out = np.zeros(6 * len(state.pos_A))
    start = 0
    for smap in maps:
        n = int(np.prod(smap.shape)) * 3
        out += _transfer_surface(smap, state, F[start : start + n].reshape(*smap.shape, 3))
        start += n
    return out


def transfer_tangent(maps: tuple[SurfaceMap, ...], state: BeamState, F: NDArray) -> sp.csr_matrix:
    """d(transferred loads)/dq at fixed lattice forces: the moments M = sum w (R o) x f follow
    the sections, dM/dtheta = sum w [f]x [R o]x = sum w (a f^T - (f . a) I), a = R o."""
    N = len(state.pos_A)
    blocks = np.zeros((N, 3, 3))
    R = state.R
    start = 0
    for smap in maps:
        n = int(np.prod(smap.shape)) * 3
        f = F[start : start + n].reshape(*smap.shape, 3)
        start += n
        w = smap.weight[None, :, None, None]
        for node, wt, off in ((smap.node_a, 1 - w, smap.offset_a), (smap.node_b, w, smap.offset_b)):
            a = np.einsum("jab,ijb->ija", R[node], off)
            fa = np.einsum("ijc,ijc->ij", f, a)[..., None, None]
            blk = np.einsum("ija,ijb->ijab", a, f) - fa * np.eye(3)
            cols = np.broadcast_to(node[None, :], f.shape[:2]).ravel()
            np.add.at(blocks, cols, (wt * blk).reshape(-1, 3, 3))
    idx = 6 * np.arange(N)[:, None, None] + 3
    rows = np.broadcast_to(idx + np.arange(3)[:, None], blocks.shape).ravel()
    cols = np.broadcast_to(idx + np.arange(3)[None, :], blocks.shape).ravel()
    return sp.csr_matrix((blocks.ravel(), (rows, cols)), shape=(6 * N, 6 * N))


def _flat_forces(node_forces: tuple[NDArray, ...]) -> NDArray:
    return np.concatenate([np.asarray(f).ravel() for f in node_forces])


def _initial_loads(cp: _Coupled, st: UVLMState) -> tuple[NDArray, NDArray, NDArray]:
    """Lattice forces of the initial aerodynamic state (no dGamma/dt), flat, total and moment."""
    system = build_system(st.grids)
    opt = cp.uvlm.options
    ld = joukowski_loads(
        system, st.gamma, st.wakes, cp.uvlm.flow, st.t, opt.rho, opt.core_radius, None,
        opt.ref_point_A,
    )  # fmt: skip
    return _flat_forces(ld.node_forces_A), ld.force_A, ld.moment_A


class FrameFlow:
    """The external flow in A for the UVLM, u_A = C_AG V_air_G(x_G) - v_A - omega_A x p
    (coupling.body_frame_dynamic Eq. (1)), with frame A's motion registered per time level
    (t_n and the trial t_n+1): the flow a free structure's lattice sees in its moving frame."""

    def __init__(self, air_velocity_G: NDArray, wind_G: FlowField | None = None):
        self.air_velocity_G = np.asarray(air_velocity_G, float)
        self.wind_G = wind_G
        self._frames: dict[float, tuple[NDArray, NDArray, NDArray, NDArray]] = {}

    def set(self, t: float, state: BodyFrameState) -> None:
        """Register frame A at time t (C_GA, v_A, omega_A, pos_G); keeps the last few levels."""
        if len(self._frames) > 6:
            for key in sorted(self._frames)[:-3]:
                del self._frames[key]
        self._frames[float(t)] = (state.C_GA, state.beta[:3].copy(), state.beta[3:].copy(),
                                  np.asarray(state.pos_G, float).copy())  # fmt: skip

    def frame(self, t: float) -> tuple[NDArray, NDArray, NDArray, NDArray]:
        exact = self._frames.get(float(t))
        if exact is not None:
            return exact
        keys = np.array(list(self._frames))
        k = int(np.argmin(np.abs(keys - t)))
        if abs(keys[k] - t) > 1e-9 * max(1.0, abs(t)):
            raise CaseError("t", t, f"a time level of frame A registered ({sorted(keys)})")
        return self._frames[float(keys[k])]

    def __call__(self, points_A: NDArray, t: float) -> NDArray:
        C, v_A, omega_A, pos_G = self.frame(t)
        p = np.asarray(points_A, float)
        flat = p.reshape(-1, 3)
        air_G = np.broadcast_to(self.air_velocity_G, flat.shape)
        if self.wind_G is not None:
            air_G = air_G + self.wind_G(pos_G + flat @ C.T, t)
        out = air_G @ C - v_A - _spin_cross(omega_A, flat)
        return out.reshape(p.shape)


def _spin_cross(w: NDArray, p: NDArray) -> NDArray:
    """w x p for a 3-vector w and points p (n, 3): np.cross's products and differences in its
    order (the same bits) without its ~40 us of argument handling."""
    out = np.empty_like(p)
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    out[:, 0] = w[1] * z - w[2] * y
    out[:, 1] = w[2] * x - w[0] * z
    out[:, 2] = w[0] * y - w[1] * x
    return out


@dataclass
class CoupledMarch(FrameMarch):
    """The marching state after step k (what a checkpoint holds besides the histories): the
    structure's march in frame A (structure.body_frame.FrameMarch: k, state, a_rel, beta_dot),
    the UVLM state and the lattice forces."""

    uv: UVLMState = field()  # required here (field(): not FrameMarch's default None)
    F: NDArray  # lattice forces at k (flat)
    F_prev: NDArray  # at k - 1 (= F at k = 0)
    secants: tuple[tuple[NDArray, NDArray], ...] = ()  # IQN-ILS (V, W) of the last steps


def coupled_arrays(m: CoupledMarch) -> dict[str, NDArray]:
    """The marching state as named float arrays (exact round trip through HDF5)."""
    n = len(m.F)
    V = np.hstack([v for v, _ in m.secants]) if m.secants else np.zeros((n, 0))
    W = np.hstack([w for _, w in m.secants]) if m.secants else np.zeros((n, 0))
    counts = np.array([v.shape[1] for v, _ in m.secants], dtype=np.int64)
    return {**frame_arrays(m), "F": m.F, "F_prev": m.F_prev, **uvlm_arrays(m.uv),
            "secant_V": V, "secant_W": W, "secant_counts": counts}  # fmt: skip


def _secants_from(a: Mapping[str, NDArray]) -> tuple[tuple[NDArray, NDArray], ...]:
    """The IQN-ILS secant pairs of a checkpoint (none in one written before they were kept)."""
    if "secant_counts" not in a:
        return ()
    V, W = np.asarray(a["secant_V"]), np.asarray(a["secant_W"])
    ends = np.cumsum(np.asarray(a["secant_counts"], dtype=np.int64))
    return tuple((V[:, e - c : e], W[:, e - c : e])
                 for c, e in zip(np.asarray(a["secant_counts"]), ends, strict=True))  # fmt: skip


def coupled_march_from(a: Mapping[str, NDArray], grids0: tuple[SurfaceGrid, ...]) -> CoupledMarch:
    """Inverse of coupled_arrays on the reference lattices ``grids0``."""
    return CoupledMarch(**vars(frame_march_from(a)) | {"uv": uvlm_from_arrays(a, grids0)},
                        F=np.asarray(a["F"]), F_prev=np.asarray(a["F_prev"]),
                        secants=_secants_from(a))  # fmt: skip


@dataclass
class CoupledRun:
    """Everything a coupled step needs that does not change during the run. ``frame``: the
    prescribed motion of A (``frame_at_rest`` for a clamped wing) or None (free flight, the
    rigid rows solved); ``flow_frame``: the FrameFlow that follows a free A; ``march`` the
    coupling iteration."""

    cp: _Coupled
    prob: object
    mask: NDArray
    dt: float
    march: MarchSettings
    predictor: str
    grav: FrameGravity = field(default_factory=lambda: FrameGravity(None))
    frame: Callable | None = None
    flow_frame: FrameFlow | None = None
    motion: PrescribedMotion | None = None  # a given beam motion (the aerodynamic chain alone)
    frame_velocity_G: NDArray = field(default_factory=lambda: np.zeros(3))
    tip: int = 0
    root_element: int = 0


# IQN-ILS: the secant pairs of this many past steps join the current step's (R&D 8 x 32 gust
# case, 120 steps: 4 -> 2.99 sub-iterations a step, 16 -> 2.57, 20 -> 2.45, 32 -> 2.44; the
# tip history moves by 8e-8 of its amplitude, within the 1e-6 coupling tolerance)
SECANT_STEPS = 20
# least-squares cut-off: (nearly) dependent secants contribute nothing; on the Gram matrix
# (secant_coefficients) eigenvalues below this of the largest are left out: singular values
# below 1e-6 of the largest, four orders above the Gram matrix's round-off (1e-16 of it)
SECANT_RCOND = 1e-12


def coupled_iterations(
    F0: NDArray,
    solve: Callable[[NDArray, int, list[float]], tuple[object, object, NDArray]],
    f_ref: float,
    strong: bool,
    tol: float,
    max_sub: int,
    relaxation: float,
    past: tuple[tuple[NDArray, NDArray], ...] = (),
):
    """Interface quasi-Newton iterations on the lattice loads, IQN-ILS (Degroote, Bathe &
    Vierendeels 2009) with the secants of past steps: ``solve(F, it, history) -> (payload,
    loads, G)`` advances structure and UVLM under the trial loads F and returns the new loads
    G = H(F); with r = G - F, the differences V = [r_i+1 - r_i], W = [G_i+1 - G_i] of this
    step's iterates and of ``past`` (pairs (V, W) newest first) give F <- G + W c, c the least
    squares solution of V c = -r (the first pass without secants: F <- F + relaxation r);
    until |G - F| <= tol max(|G|, f_ref) (one pass when not ``strong``). Returns (payload,
    loads, G, sub-iterations, residual, secants: this step's pair first, then ``past``)."""
    F = F0
    history: list[float] = []
    sec = _Secants(len(F0), max_sub - 1, past) if strong else None
    r_prev = G_prev = None
    for it in range(1, max_sub + 1):
        payload, loads, G = solve(F, it, history)
        r = G - F
        rn = float(np.linalg.norm(r)) / max(float(np.linalg.norm(G)), f_ref)
        history.append(rn)
        if not np.isfinite(rn):
            raise StepFailed("non-finite aerodynamic loads", history)
        if sec is None:
            return payload, loads, G, it, rn, ()
        if r_prev is not None:
            sec.add(r - r_prev, G - G_prev)
        if rn <= tol:
            return payload, loads, G, it, rn, sec.pairs()
        r_prev, G_prev = r, G
        F = G + sec.update(r) if sec.n_cols else F + relaxation * r
    raise StepFailed(
        f"the load sub-iterations did not converge in {max_sub} iterations "
        f"(relative load change {history[-1]:.3e} > {tol:.1e})",
        history,
    )


class _Secants:
    """The IQN-ILS secants of one step in a preallocated matrix: this step's columns (newest
    first) in front of the past steps', which are stacked, unit-scaled and multiplied into
    their Gram matrix once a step (not once a pass)."""

    def __init__(self, n: int, cap: int, past: tuple[tuple[NDArray, NDArray], ...]):
        n_past = sum(v.shape[1] for v, _ in past)
        self.cap, self.k = cap, 0  # this step's columns sit in cap - k .. cap - 1
        self.V, self.W = np.empty((n, cap + n_past)), np.empty((n, cap + n_past))
        if past:
            self.V[:, cap:] = np.hstack([v for v, _ in past])
            self.W[:, cap:] = np.hstack([w for _, w in past])
        self.past = past
        self.scale = np.ones(cap + n_past)
        self.scale[cap:] = _column_norms(self.V[:, cap:])
        self.Vs = np.empty_like(self.V)  # the unit-scaled columns
        self.Vs[:, cap:] = self.V[:, cap:] / self.scale[cap:]
        self.gram = np.zeros((cap + n_past, cap + n_past))
        self.gram[cap:, cap:] = self.Vs[:, cap:].T @ self.Vs[:, cap:]

    @property
    def n_cols(self) -> int:
        return self.k + self.V.shape[1] - self.cap

    def add(self, dr: NDArray, dG: NDArray) -> None:
        """This step's next secant pair (r_i+1 - r_i, G_i+1 - G_i), newest first."""
        self.k += 1
        j = self.cap - self.k
        self.V[:, j], self.W[:, j] = dr, dG
        self.scale[j] = _column_norms(dr[:, None])[0]
        self.Vs[:, j] = dr / self.scale[j]
        row = self.Vs[:, j] @ self.Vs[:, j:]
        self.gram[j, j:], self.gram[j:, j] = row, row

    def update(self, r: NDArray) -> NDArray:
        """W c with c = argmin |V c + r| (secant_coefficients on the Gram matrix kept)."""
        j = self.cap - self.k
        Vs = self.Vs[:, j:]
        c = _gram_solve(self.gram[j:, j:], Vs.T @ -r) / self.scale[j:]
        return self.W[:, j:] @ c

    def pairs(self) -> tuple[tuple[NDArray, NDArray], ...]:
        """This step's pair (copied out of the matrix) first, then the past steps', at most
        SECANT_STEPS."""
        j = self.cap - self.k
        mine = ((self.V[:, j : self.cap].copy(), self.W[:, j : self.cap].copy()),) if self.k else ()
        return (mine + tuple(self.past))[:SECANT_STEPS]


def _column_norms(V: NDArray) -> NDArray:
    """Column norms, 1 for a zero column (it gets no weight either way)."""
    scale = np.linalg.norm(V, axis=0)
    scale[scale == 0.0] = 1.0
    return scale


def _gram_solve(gram: NDArray, rhs: NDArray) -> NDArray:
    """The least-squares coefficients from the Gram matrix of unit-scaled secants, its
    directions of eigenvalue below SECANT_RCOND of the largest left out."""
    w, Q = np.linalg.eigh(gram)
    keep = w > SECANT_RCOND * max(float(w[-1]), 0.0)
    Qk = Q[:, keep]
    return Qk @ ((Qk.T @ rhs) / w[keep])


def secant_coefficients(V: NDArray, r: NDArray) -> NDArray:
    """c = argmin |V c + r| (IQN-ILS) by the normal equations of V's unit-scaled columns, their
    directions of eigenvalue below SECANT_RCOND of the largest left out: the Gram matrix of the
    few secants costs a tenth of an SVD of the tall V (3072 x 40: 0.2 against 2 ms)."""
    scale = _column_norms(V)
    Vs = V / scale
    return _gram_solve(Vs.T @ Vs, Vs.T @ -r) / scale


def _given_motion(run: CoupledRun, m: CoupledMarch, t1: float):
    """The beam at t1 from a prescribed motion (BeamState, y) in A at rest."""
    eta1, y1 = run.motion(t1)
    st = BodyFrameState(eta1, np.asarray(y1, float), np.zeros(6), m.state.chi, m.state.pos_G)
    return st, m.a_rel, m.beta_dot, 0


def coupled_step(run: CoupledRun, m: CoupledMarch):
    """One step k -> k + 1 (module docstring): the body-frame Newmark step of the structure
    (frame A prescribed, or free) and the UVLM step, iterated on the lattice loads."""
    cp, prob, dt = run.cp, run.prob, run.dt
    t, t1 = m.k * dt, (m.k + 1) * dt
    cp.new_step()
    prob.extra_loads = cp.loads(m.F)  # the loads at t_n (the free rigid rows' impulse)
    step = make_frame_step(prob, run.grav, m.state, m.a_rel, m.beta_dot, dt, run.mask, t, run.frame)
    strong = run.march.coupling == "strong" and run.motion is None
    F0 = 2.0 * m.F - m.F_prev if run.march.coupling == "strong" and m.k > 0 else m.F.copy()
    newton = 0
    last: list = []  # the previous sub-iteration's end state and loads: the next Newton start

    def solve(F: NDArray, it: int, history: list[float]):
        nonlocal newton
        if run.motion is not None:
            state1, a1, bd1, its = _given_motion(run, m, t1)
        else:
            prob.extra_loads = cp.loads(F)
            guess = None
            if last and step.factor:  # its linear response to the change of the loads
                df = cp.transfer(last[0].eta, F - last[1], t1)
                guess = load_response(prob, step, last[0].eta, last[0].beta, t1, df)
            elif last:
                guess = (last[0].eta, last[0].beta)
            try:
                state1, a1, bd1, its, _ = advance_halving(
                    prob, step, run.grav, t1, run.march.max_halvings, run.predictor, guess
                )
            except NewtonStepFailed as fail:
                raise StepFailed(
                    f"the beam's Newton iterations failed at sub-iteration {it}",
                    history + list(fail.history),
                ) from None
            last[:] = [state1, F]
        newton += its
        if run.flow_frame is not None:
            run.flow_frame.set(t1, state1)
        uv1, loads = cp.uvlm.step(m.uv, cp.lattice(state1.eta, state1.eta_dot, t1), t1)
        return (state1, a1, bd1, uv1), loads, _flat_forces(loads.node_forces_A)

    ms = run.march
    (state1, a1, bd1, uv1), loads, G, it, rn, secants = coupled_iterations(
        F0, solve, cp.f_ref, strong, ms.tol_coupling, ms.max_subiterations, ms.relaxation,
        m.secants,
    )  # fmt: skip
    return CoupledMarch(m.k + 1, state1, a1, bd1, uv1, G, m.F, secants), loads, it, rn, newton


def uvlm_arrays(uv: UVLMState) -> dict[str, NDArray]:
    """The UVLM marching state as named float arrays (exact round trip through HDF5)."""
    out = {
        "uv_t": np.array(uv.t), "uv_step": np.array(uv.step), "uv_t_prev": np.array(uv.t_prev),
        "gamma": uv.gamma, "gamma_prev": uv.gamma_prev, "gamma_dot": uv.gamma_dot,
    }  # fmt: skip
    for j, (g, w) in enumerate(zip(uv.grids, uv.wakes, strict=True)):
        out[f"zeta_{j}"] = g.zeta_A
        out[f"zeta_dot_{j}"] = g.zeta_dot_A
        out[f"wake_zeta_{j}"] = w.zeta_A
        out[f"wake_gamma_{j}"] = w.gamma
    return out


def uvlm_from_arrays(a: Mapping[str, NDArray], grids0: tuple[SurfaceGrid, ...]) -> UVLMState:
    """Inverse of uvlm_arrays on the reference lattices ``grids0``."""
    grids = tuple(
        moved(g, np.asarray(a[f"zeta_{j}"]), np.asarray(a[f"zeta_dot_{j}"]))
        for j, g in enumerate(grids0)
    )
    wakes = [
        Wake(np.asarray(a[f"wake_zeta_{j}"]), np.asarray(a[f"wake_gamma_{j}"]), g.mirror)
        for j, g in enumerate(grids0)
    ]
    return UVLMState(
        float(a["uv_t"]), int(a["uv_step"]), grids, np.asarray(a["gamma"]),
        np.asarray(a["gamma_prev"]), np.asarray(a["gamma_dot"]), wakes, float(a["uv_t_prev"]),
    )  # fmt: skip


def _root_element(aircraft: Aircraft) -> int:
    s = aircraft.structure
    clamped = set(np.asarray(s.clamped_nodes, dtype=int).tolist())
    for e, (n1, n2) in enumerate(np.asarray(s.elements)):
        if int(n1) in clamped or int(n2) in clamped:
            return e
    return 0


def euler_angles(C_GA: NDArray) -> NDArray:
    """(roll, pitch, yaw) (rad) of C_GA = R_z(yaw) R_y(pitch) R_x(roll)."""
    pitch = -np.arcsin(np.clip(C_GA[2, 0], -1.0, 1.0))
    return np.array([np.arctan2(C_GA[2, 1], C_GA[2, 2]), pitch, np.arctan2(C_GA[1, 0], C_GA[0, 0])])


def coupled_record(run: CoupledRun, m: CoupledMarch, force, moment, sub, res, newton) -> dict:
    """One row of the histories at step m.k; a free run adds the flight states (positions in
    the earth frame: G shifted by frame_velocity_G t)."""
    cp, st = run.cp, m.state
    s = cp.aircraft.structure
    u = st.eta.displacement(s)
    force = np.asarray(force, float)
    row = {
        "time_s": m.k * run.dt,
        "tip_displacement": u[run.tip].copy(),
        "root_loads_B": sectional_loads(s, st.eta)[run.root_element],
        "CL": float(force @ cp.lift_dir) / (cp.q_ref * cp.area),
        "force_A": force,
        "moment_A": np.asarray(moment, float),
        "subiterations": int(sub),
        "coupling_residual": float(res),
        "newton_iterations": int(newton),
        "rigid_velocity": st.beta.copy(),
        "beta": st.beta.copy(),
        "quaternion": st.chi.copy(),
        "monitors": {name: u[n].copy() for name, n in cp.monitors.items()},
    }
    if run.frame is None:  # free flight: attitude and positions
        shift = run.frame_velocity_G * m.k * run.dt
        C = st.C_GA
        row["euler_deg"] = np.degrees(euler_angles(C))
        # the CG from the inertial bodies' momenta (mass_properties' to round-off, 0.07 ms
        # against 0.8 ms of assembling the mass matrix)
        row["cg_pos_G"] = st.pos_G + C @ centre_of_mass_A(run.prob.bodies, st.eta) + shift
        row["frame_pos_G"] = st.pos_G + shift
    return row


def march_coupled(run: CoupledRun, m: CoupledMarch, n_steps: int, rows: list, files: MarchFiles,
                  what: str, on_step=None, progress: bool = False) -> CoupledMarch:  # fmt: skip
    """March the coupled run to the end (run.march): ``what`` names the step in the error."""
    dt = run.dt

    def failure(m: CoupledMarch, fail: StepFailed, where) -> ConvergenceError:
        return ConvergenceError(
            f"{what} step {m.k + 1} (t = {m.k * dt:.6g} -> {(m.k + 1) * dt:.6g} s) "
            f"failed: {fail.why}",
            fail.history, step=m.k + 1, time_s=m.k * dt,
            state=m.state.eta if run.frame is not None else m.state,
            velocity=m.state.eta_dot, checkpoint=str(where) if where else None,
        )  # fmt: skip

    return march(
        m, n_steps, dt, lambda m: coupled_step(run, m),
        lambda m, ld, *diag: coupled_record(run, m, ld.force_A, ld.moment_A, *diag),
        lambda m: {**coupled_arrays(m), **carried_arrays(run.prob)},  # the carried tangent too
        rows, run.cp.monitors, files, failure, on_step, progress,
        "aeroelastic" if run.frame is not None else "free flight",
    )  # fmt: skip


def coupled_start(run: CoupledRun, initial: BodyFrameState):
    """Step 0: the UVLM's steady solution on the initial lattice (the run's flow and options),
    its loads, the initial accelerations; returns the march and its first history row."""
    cp, s = run.cp, run.cp.aircraft.structure
    initial = start_state(s, initial, run.mask, run.frame)
    if run.flow_frame is not None:
        run.flow_frame.set(0.0, initial)
    uv = UVLM(cp.lattice(initial.eta, initial.eta_dot, 0.0), cp.uvlm.flow, dt=run.dt,
              options=cp.uvlm.options)  # fmt: skip
    uv0 = uv.initial_state("steady")
    F, force, moment = _initial_loads(cp, uv0)
    run.prob.extra_loads = cp.loads(F)
    if run.motion is not None:
        a_rel, beta_dot = np.zeros(s.n_dof), np.zeros(6)
    else:
        a_rel, beta_dot = initial_accelerations(run.prob, run.grav, initial, 0.0, run.frame)
    m = CoupledMarch(0, initial, a_rel, beta_dot, uv0, F, F)
    return m, coupled_record(run, m, force, moment, 0, 0.0, 0)


def _initial_beam(
    aircraft: Aircraft, initial, speed: float, alpha_deg: float, rho: float, gravity_A
) -> BeamState:
    s = aircraft.structure
    if isinstance(initial, BeamState):
        return initial
    if initial == "undeformed":
        return reference_state(s)
    if initial == "static":
        if s.is_free:
            return reference_state(s)
        from flexwing.coupling.static import static_aeroelastic

        return static_aeroelastic(aircraft, speed, alpha_deg, rho, gravity_A=gravity_A).state
    raise CaseError("initial", initial, "'static', 'undeformed' or a BeamState")


def check_run(aircraft: Aircraft, coupling: str, speed: float, rho: float, t_end: float) -> None:
    """The inputs of every coupled run, checked before any work."""
    if coupling not in ("strong", "weak"):
        raise CaseError("coupling", coupling, "'strong' or 'weak'")
    if not (np.isfinite(speed) and speed > 0):
        raise CaseError("speed", speed, "a speed > 0 (m/s)")
    if not (np.isfinite(rho) and rho > 0):
        raise CaseError("rho", rho, "an air density > 0 (kg/m3)")
    if not (np.isfinite(t_end) and t_end > 0):
        raise CaseError("t_end", t_end, "a simulated time > 0 (s)")
    if not aircraft.surfaces:
        raise CaseError("aircraft.surfaces", [], "at least one lifting surface")


def run_parameters(aircraft: Aircraft, histories: Mapping[str, Callable], speed, dt, rho,
                   ms: MarchSettings, gust, options, **more) -> dict:  # fmt: skip
    """What a resumed run must share with its checkpoint (JSON values): the case's structure
    and surfaces and the control ``histories`` (``model``: model.digest), the flow, step, damping,
    coupling, gust and wake of every coupled run, and ``more`` (what the run adds)."""
    return {
        "speed_ms": float(speed),
        "dt_s": float(dt),
        "rho": float(rho),
        "alpha_newmark": float(ms.alpha_newmark),
        "coupling": ms.coupling,
        "gust": gust.to_dict() if isinstance(gust, GustSpec) else repr(gust),
        "wake_length_chords": float(options.wake_length_chords),
        "free_wake": bool(options.free_wake),
        # the distant wake's multipole expansion (unsteady.FAR_FIELD): a run checkpointed with
        # it is not resumed without it, nor the other way (older checkpoints lack the key: not
        # compared, io.history.check_parameters)
        "far_field": bool(unsteady.FAR_FIELD),
        # and its float32 terms (unsteady.MIXED_PRECISION): a resume with them switched would not
        # reproduce the uninterrupted run (older checkpoints lack the key: not compared)
        "mixed_precision": bool(unsteady.MIXED_PRECISION),
        **more,
        # the histories sampled at the steps (a changed step: reported as dt_s, check_parameters)
        "model": physics_digest(
            aircraft.structure, aircraft.surfaces, {k: sampled(f, dt) for k, f in histories.items()}
        ),  # fmt: skip
    }


def check_controls(aircraft: Aircraft, controls, field: str = "control_history") -> None:
    """Every named control surface exists on the aircraft."""
    names = {cs.name for surf in aircraft.surfaces for cs in surf.control_surfaces}
    for name in controls:
        if name not in names:
            raise CaseError(f"{field}[{name!r}]", name, f"a control surface in {names}")


def air_options(uvlm_options: UVLMOptions | None, rho: float) -> UVLMOptions:
    """The UVLM options at density rho (default a 10-chord wake)."""
    from dataclasses import replace

    opts = uvlm_options or UVLMOptions(rho=rho, wake_length_chords=10.0)
    return opts if opts.rho == rho else replace(opts, rho=float(rho))


def coupled_run(
    aircraft: Aircraft,
    flow,
    dt,
    opts: UVLMOptions,
    speed: float,
    lift_dir,
    controls: dict,
    free,
    ms: MarchSettings,
    monitors: dict,
    **run,
) -> CoupledRun:
    """The coupled problem on the reference lattice (controls as at t = 0): UVLM, the beam's
    step problem on the unknown DOFs ``free``, the load transfer; the coupling iteration of
    ``ms``; ``run`` the other CoupledRun options (predictor, frame, ...)."""
    s = aircraft.structure
    deflect0 = {k: float(f(0.0)) for k, f in controls.items()}
    grids_ref = aircraft_grids(aircraft, deflections=deflect0 or None)
    uvlm = UVLM(grids_ref, flow, dt=dt, options=opts)
    prob = make_frame_problem(s, free, ms.alpha_newmark, None, None, 1e-9, 1e-10, 20)
    # modified Newton: the tangent barely changes within a step (M / (beta dt^2) dominates),
    # nor over one step: each step starts on the last one's factor (a slow contraction or a
    # failure refreshes it; the clamped gust case's tip history moves by 4e-10 of its amplitude)
    prob.reuse_tangent = True
    prob.reuse_across_steps = True
    q = 0.5 * opts.rho * speed**2
    area = float(sum(g.area for g in grids_ref))
    cp = _Coupled(
        aircraft, grids_ref, uvlm, prob, controls, aircraft_maps(aircraft, deflect0 or None),
        q, area, lift_dir, 1e-8 * q * area, dict(monitors),
    )  # fmt: skip
    mask = np.zeros(s.n_dof)
    mask[free] = 1.0
    tip = int(np.asarray(aircraft.surfaces[0].nodes)[-1])
    return CoupledRun(cp, prob, dt=uvlm.dt, mask=mask, march=ms, tip=tip,
                      root_element=_root_element(aircraft), **run)  # fmt: skip


def resumed(saved: dict, params: dict, run: CoupledRun, n_steps: int, t_end: float):
    """The march and history rows of a checkpoint, after checking its parameters."""
    from flexwing.io import history as hio

    hio.check_parameters(saved["parameters"], params)
    m = coupled_march_from(saved["arrays"], run.cp.grids0)
    carried_from(run.prob, saved["arrays"])
    if m.k > n_steps:
        raise CaseError("t_end", t_end, f"a time beyond the checkpoint's t = {m.k * run.dt:.6g} s")
    if run.flow_frame is not None:
        run.flow_frame.set(m.k * run.dt, m.state)
    return m, saved["rows"]


def run_monitors(aircraft: Aircraft, monitors: Mapping[str, int] | None) -> dict[str, int]:
    """Monitored nodes: the given ones, else the case's [[monitors]], else the tip of the first
    surface; every node checked against the structure."""
    s = aircraft.structure
    mons = dict(monitors) if monitors is not None else dict(aircraft.monitors)
    if not mons:
        mons = {"tip": int(np.asarray(aircraft.surfaces[0].nodes)[-1])}
    for name, node in mons.items():
        if not 0 <= int(node) < s.n_nodes:
            raise CaseError(f"monitors[{name!r}]", node, f"a node index in [0, {s.n_nodes})")
    return {str(k): int(v) for k, v in mons.items()}


def run_coupled(run: CoupledRun, plan: MarchFiles, saved: dict | None, start, t_end: float,
                what: str, how: str, on_step, progress: bool, result):  # fmt: skip
    """Resume from the checkpoint ``saved`` or start from ``start()`` (the initial
    BodyFrameState; ``on_step`` called at k = 0 too), march to t_end (``what`` names the step)
    and return ``result(rows, m)`` with its wall time, files and message (steps, sub-iterations
    and wall time of this part of the run; ``how`` the coupling and formulation)."""
    n_steps = step_count(t_end, run.dt)
    with blas_threads(1):  # the start's dense solves too (steady VLM LU, accelerations)
        if saved is not None:
            m, rows = resumed(saved, plan.parameters, run, n_steps, t_end)
        else:
            m, row = coupled_start(run, start())
            rows = [row]
            if on_step is not None:
                on_step(0, 0.0, m.state, m.uv)
        k0, wall0 = m.k, time.perf_counter()
        m = march_coupled(run, m, n_steps, rows, plan, what, on_step, progress)
    wall = time.perf_counter() - wall0
    res = result(rows, m)
    res.wall_time_s = wall
    res.message = (
        f"{m.k - k0} {what} steps of dt = {run.dt:.4g} s ({how}), "
        f"{int(res.subiterations[k0 + 1 :].sum())} sub-iterations, {wall:.2f} s wall"
    )
    if plan.out_h5 is not None:
        res.files["history"] = str(plan.out_h5)
    if plan.checkpoint is not None:
        res.files["checkpoint"] = str(plan.checkpoint)
    return res


def history_fields(run: CoupledRun, rows: list[dict], m: CoupledMarch, records, speed) -> dict:
    """The AeroelasticHistory fields of a finished march: its history rows (``records``) as
    arrays, the final state and its inertial nodal velocities (eta_dot + Phi beta)."""
    from flexwing.structure.body_frame import absolute_velocity
    from flexwing.structure.modal import rigid_body_modes

    col = {k: np.asarray([r[k] for r in rows]) for k in records}
    mon = {name: np.asarray([r["monitors"][name] for r in rows]) for name in run.cp.monitors}
    st = m.state
    Phi = rigid_body_modes(run.cp.aircraft.structure, st.eta)
    return dict(
        time_s=col["time_s"].astype(float),
        monitors=mon,
        tip_displacement=col["tip_displacement"],
        root_loads_B=col["root_loads_B"],
        CL=col["CL"].astype(float),
        force_A=col["force_A"],
        moment_A=col["moment_A"],
        subiterations=col["subiterations"].astype(np.int64),
        coupling_residual=col["coupling_residual"].astype(float),
        newton_iterations=col["newton_iterations"].astype(np.int64),
        rigid_velocity=col["beta" if "beta" in records else "rigid_velocity"],  # free flight: beta
        quaternion=col["quaternion"],
        final=st,
        final_velocity=absolute_velocity(Phi, st.eta_dot, st.beta),
        final_uvlm=m.uv,
        dt=run.dt,
        speed=float(speed),
        coupling=run.march.coupling,
    )


def simulate_aeroelastic(
    aircraft: Aircraft,
    speed: float,
    t_end: float,
    dt: float | None = None,
    alpha_deg: float = 0.0,
    rho: float = 1.0,
    gust: GustSpec | FlowField | None = None,
    control_history: Mapping[str, Callable[[float], float]] | None = None,
    *,
    initial: str | BeamState = "static",
    initial_velocity: NDArray | None = None,
    gravity_A: NDArray | None = None,
    progress: bool = True,
    prescribed: PrescribedMotion | None = None,
    on_step: Callable[[int, float, BeamState, UVLMState], None] | None = None,
    **march: Any,
) -> AeroelasticHistory:
    """Nonlinear dynamic aeroelastic time history from t = 0 to t_end (module docstring).

    ``speed`` (m/s) and ``alpha_deg`` (deg) the free stream in frame A, ``rho`` (kg/m3);
    ``dt`` default the UVLM's c / (M V); ``gust`` a GustSpec or a full flow field
    ``(points_A, t) -> velocity_A``; ``control_history`` name -> (t -> deflection, rad,
    trailing edge down); ``gravity_A`` e.g. (0, 0, -9.81) adds the dead weight. ``initial``:
    'static' (static aeroelastic equilibrium), 'undeformed', or a BeamState (with
    ``initial_velocity`` (6N,)); the UVLM starts from the steady solution on that lattice.
    A clamped structure is frame A held at rest; a free one flies in its frame A (attached at
    the node nearest A's origin, A = G at t = 0, the air blowing at V through G, gravity
    fixed in G), its ``rigid_velocity`` beta and ``quaternion`` chi recorded.
    ``prescribed(t) -> (BeamState, y)`` replaces the beam solve by a given motion (the
    aerodynamic chain alone). ``march``: the MarchSettings keywords (coupling, damping, UVLM
    options, monitors, files, resume). ``on_step(k, t, state, uvlm_state)`` is called
    after every step (and at k = 0). A step whose sub-iterations or Newton iterations do not
    converge raises ConvergenceError(step=..., checkpoint=...) after saving the last good state.
    """
    ms = MarchSettings(**march)
    check_run(aircraft, ms.coupling, speed, rho, t_end)
    s = aircraft.structure
    opts = air_options(ms.uvlm_options, rho)
    V_inf_A = free_stream(speed, np.radians(alpha_deg)).V_inf_A
    controls = dict(control_history or {})
    check_controls(aircraft, controls)
    if gust is None:
        flow: FlowField = free_stream(speed, np.radians(alpha_deg))
    elif isinstance(gust, GustSpec):
        deflect0 = {k: float(f(0.0)) for k, f in controls.items()}
        flow = gust.flow(V_inf_A, aircraft_grids(aircraft, deflections=deflect0 or None))
    else:
        flow = gust
    flow_frame = None
    if s.is_free:  # the lattice flies with A through the air of the fixed frame G
        flow = flow_frame = FrameFlow(np.zeros(3), flow)
        flow_frame.set(0.0, BodyFrameState(reference_state(s), np.zeros(s.n_dof), np.zeros(6),
                                           np.array([1.0, 0.0, 0.0, 0.0])))  # fmt: skip
    ckpt, saved, dt = resume_point(ms.out_h5, ms.checkpoint_path, ms.resume, RECORDS, dt)
    free = attached_dofs_free(s, None)
    run = coupled_run(
        aircraft, flow, dt, opts, speed, wind_axes(V_inf_A)[2], controls, free, ms,
        run_monitors(aircraft, ms.monitors), predictor="velocity" if s.is_free else "newmark",
        flow_frame=flow_frame, frame=None if s.is_free else frame_at_rest, motion=prescribed,
    )  # fmt: skip
    g = None if gravity_A is None else [float(x) for x in gravity_A]
    params = run_parameters(aircraft, controls, speed, run.dt, rho, ms, gust, opts, gravity_A=g,
                            alpha_deg=float(alpha_deg))  # fmt: skip
    if gravity_A is not None and s.is_free:
        run.grav = FrameGravity(np.asarray(gravity_A, float))
    elif gravity_A is not None:
        from flexwing.coupling.static import gravity_loads

        run.cp.f_dead = gravity_loads(s, gravity_A)
    beam_on_step = None
    if on_step is not None:

        def beam_on_step(k, t, st, uv):  # the callers' (k, t, BeamState, uv)
            on_step(k, t, st.eta, uv)

    def start() -> BodyFrameState:
        eta0 = _initial_beam(aircraft, initial, speed, alpha_deg, rho, gravity_A)
        y0 = np.zeros(s.n_dof) if initial_velocity is None else np.asarray(initial_velocity, float)
        if prescribed is not None:
            eta0, y0 = prescribed(0.0)
        if s.is_free:
            ref = int(np.setdiff1d(np.arange(s.n_nodes), free // 6)[0])
            return initial_from_inertial(s, y0, ref, eta0)
        return BodyFrameState(eta0, np.asarray(y0, float) * run.mask, np.zeros(6),
                              np.array([1.0, 0.0, 0.0, 0.0]))  # fmt: skip

    return run_coupled(
        run, MarchFiles(ms.out_h5, ckpt, RECORDS, params, ms.checkpoint_every, ms.flush_every),
        saved, start, t_end, "coupled", ms.coupling, beam_on_step, progress,
        lambda rows, m: AeroelasticHistory(**history_fields(run, rows, m, RECORDS, speed)),
    )  # fmt: skip
