"""Dynamic aeroelastic simulation: the nonlinear beam (Newmark on the rotation group) and the
UVLM stepper marched together in time, frame A inertial (clamped, or free in A).

One step t_k -> t_k+1 = t_k + dt, strongly coupled (block Gauss-Seidel sub-iterations):

    F <- predictor of the lattice forces at k+1 (linear extrapolation of F_k-1, F_k)
    repeat
        (q, y, a)_k+1 = Newmark step of the beam under the transferred loads T_f(q) F
        zeta_k+1, zeta_dot_k+1 = the lattice on the deformed, moving beam (coupling.mapping,
                                 plus the hinge rates of moving control surfaces)
        G, UVLM_k+1 = UVLM step from UVLM_k on that lattice at t_k+1 (sheds and convects wake)
        r = G - F;  stop when |r| <= tol max(|G|, f_ref)
        F <- F + omega r,   omega by Aitken's dynamic relaxation (Kuettler & Wall 2008)

Weakly coupled: one pass with F = F_k (the loads lag one step). The transfer T_f is the
conservative one of coupling.mapping (Eq. 2), evaluated at the trial beam state inside the
Newton iterations (follower moments, with their tangent ``transfer_tangent``). A free-flying
structure moves in A (inertial here) and the lattice velocities carry its rigid motion; its
mean-axes velocity and attitude quaternion are recorded.

Runs: histories are streamed to HDF5 (coupling.history), checkpoints hold everything needed to
continue bit-for-bit (beam state, velocities, accelerations, UVLM state, load predictor,
histories), written atomically every ``checkpoint_every`` steps, at the end, and on failure.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from flexwing.aero.forces import joukowski_loads, wind_axes
from flexwing.aero.gust import Gust, free_stream, one_minus_cosine_gust, sharp_edged_gust
from flexwing.aero.lattice import SurfaceGrid, aircraft_grids, moved
from flexwing.aero.system import Wake, build_system
from flexwing.aero.unsteady import UVLM, UVLMOptions, UVLMState
from flexwing.coupling.mapping import SurfaceMap, aircraft_maps, grid_points, grid_velocities
from flexwing.coupling.mapping import transfer_loads as _transfer_surface
from flexwing.errors import CaseError, ConvergenceError
from flexwing.model.parts import Aircraft
from flexwing.structure.assembly import (
    BeamState,
    free_dofs,
    reference_state,
    sectional_loads,
)
from flexwing.structure.dynamic import (
    _advance,
    _Problem,
    _quat_mul,
    _StepFailed,
    initial_acceleration,
    mean_axes_velocity,
    newmark_parameters,
)
from flexwing.structure.inertia import inertia_bodies
from flexwing.structure.rotations import quat_from_crv

FlowField = Callable[[NDArray, float], NDArray]
PrescribedMotion = Callable[[float], tuple[BeamState, NDArray]]


# ---------------------------------------------------------------------------------------------
# inputs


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
    structures: ``rigid_velocity`` (T, 6) the mean-axes (v_O, omega) and ``quaternion`` (T, 4)
    the attitude integrated from omega (zeros and (1, 0, 0, 0) when clamped).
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
    final_state: BeamState
    final_velocity: NDArray[np.float64]
    final_uvlm: UVLMState | None = field(default=None, repr=False)
    dt: float = 0.0
    speed: float = 0.0
    coupling: str = "strong"
    converged: bool = True
    message: str = ""
    files: dict[str, str] = field(default_factory=dict)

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


# the per-step records streamed to HDF5: name -> trailing shape
RECORDS = {
    "time_s": (),
    "tip_displacement": (3,),
    "root_loads_B": (6,),
    "CL": (),
    "force_A": (3,),
    "moment_A": (3,),
    "subiterations": (),
    "coupling_residual": (),
    "newton_iterations": (),
    "rigid_velocity": (6,),
    "quaternion": (4,),
}


# ---------------------------------------------------------------------------------------------
# the coupled problem


@dataclass
class _Coupled:
    """Everything a step needs that does not change during the run."""

    aircraft: Aircraft
    grids0: tuple[SurfaceGrid, ...]
    uvlm: UVLM
    prob: _Problem
    controls: dict[str, Callable[[float], float]]
    maps0: tuple[SurfaceMap, ...]
    q_ref: float
    area: float
    lift_dir: NDArray
    f_ref: float
    monitors: dict[str, int] = field(default_factory=dict)
    f_dead: NDArray | float = 0.0  # gravity (6N,)
    _maps_cache: dict = field(default_factory=dict)

    def deflections(self, t: float) -> dict[str, float]:
        return {name: float(f(t)) for name, f in self.controls.items()}

    def maps(self, t: float) -> tuple[SurfaceMap, ...]:
        """The lattice attachment with the control surfaces deflected as at time t."""
        if not self.controls:
            return self.maps0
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
        jump = self._deflection_jumps(t) if self.controls else False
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

        if jump:
            return (zeta - points(self._previous_step_time(t))) / dt
        h = 1e-3 * dt
        return (points(t + h) - points(t - h)) / (2 * h)

    def transfer(self, state: BeamState, F: NDArray, t: float) -> NDArray:
        return transfer_lattice_loads(self.maps(t), state, F)

    def transfer_tangent(self, state: BeamState, F: NDArray, t: float) -> sp.csr_matrix:
        return transfer_tangent(self.maps(t), state, F)

    def loads(self, F: NDArray):
        """The beam's external load model (t, state) -> (f, K) under lattice forces F."""
        return lambda t, state: (
            self.transfer(state, F, t) + self.f_dead,
            self.transfer_tangent(state, F, t),
        )


def transfer_lattice_loads(maps: tuple[SurfaceMap, ...], state: BeamState, F: NDArray) -> NDArray:
    """Nodal loads (6N,) from the flat lattice forces F of all surfaces (coupling.mapping Eq. 2)."""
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


@dataclass
class _March:
    """The marching state at step k (what a checkpoint holds besides the histories)."""

    k: int
    state: BeamState
    y: NDArray
    a: NDArray
    uv: UVLMState
    F: NDArray  # lattice forces at k (flat)
    F_prev: NDArray  # at k - 1 (= F at k = 0)
    beta: NDArray = field(default_factory=lambda: np.zeros(6))  # mean-axes (v_O, omega)
    quat: NDArray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0, 0.0]))


def coupled_iterations(
    F0: NDArray,
    solve: Callable[[NDArray, int, list[float]], tuple[object, object, NDArray]],
    f_ref: float,
    strong: bool,
    tol: float,
    max_sub: int,
    relaxation: float,
):
    """Block Gauss-Seidel on the lattice loads with Aitken relaxation: ``solve(F, it,
    history) -> (payload, loads, G)`` advances structure and UVLM under the trial loads F and
    returns the new loads G; F <- F + omega (G - F) until |G - F| <= tol max(|G|, f_ref) (one
    pass when not ``strong``). Returns (payload, loads, G, sub-iterations, residual)."""
    F = F0
    history: list[float] = []
    omega, r_prev = relaxation, None
    for it in range(1, max_sub + 1):
        payload, loads, G = solve(F, it, history)
        r = G - F
        rn = float(np.linalg.norm(r)) / max(float(np.linalg.norm(G)), f_ref)
        history.append(rn)
        if not np.isfinite(rn):
            raise _CouplingFailed("non-finite aerodynamic loads", history)
        if not strong or rn <= tol:
            return payload, loads, G, it, rn
        if r_prev is not None:
            dr = r - r_prev
            den = float(dr @ dr)
            if den > 0:
                omega = float(np.clip(-omega * float(r_prev @ dr) / den, 0.05, 1.5))
        r_prev = r
        F = F + omega * r
    raise _CouplingFailed(
        f"the load sub-iterations did not converge in {max_sub} iterations "
        f"(relative load change {history[-1]:.3e} > {tol:.1e})",
        history,
    )


def _coupled_step(
    cp: _Coupled,
    m: _March,
    dt: float,
    coupling: str,
    prescribed: PrescribedMotion | None,
    tol: float,
    max_sub: int,
    relaxation: float,
    max_halvings: int,
):
    """One step k -> k + 1 (module docstring); returns the new march, loads, diagnostics."""
    t, t1 = m.k * dt, (m.k + 1) * dt
    F0 = 2.0 * m.F - m.F_prev if coupling == "strong" and m.k > 0 else m.F.copy()
    newton = 0
    last: list = []  # the previous sub-iteration's end state: the next Newton start
    # a free structure's light rotational DOFs: start Newton without the acceleration term
    predictor = "velocity" if cp.aircraft.structure.is_free else "newmark"

    def solve(F: NDArray, it: int, history: list[float]):
        nonlocal newton
        if prescribed is not None:
            state1, y1 = prescribed(t1)
            a1 = m.a
        else:
            cp.prob.extra_loads = cp.loads(F)
            guess = last[0] if last else None
            try:
                state1, y1, a1, its, _ = _advance(
                    cp.prob, t, dt, m.state, m.y, m.a, max_halvings, predictor, guess
                )
            except _StepFailed as fail:
                raise _CouplingFailed(
                    f"the beam's Newton iterations failed at sub-iteration {it}",
                    history + fail.history,
                ) from None
            newton += its
            last[:] = [state1]
        uv1, loads = cp.uvlm.step(m.uv, cp.lattice(state1, y1, t1), t1)
        return (state1, y1, a1, uv1), loads, _flat_forces(loads.node_forces_A)

    strong = coupling == "strong" and prescribed is None
    (state1, y1, a1, uv1), loads, G, it, rn = coupled_iterations(
        F0, solve, cp.f_ref, strong, tol, max_sub, relaxation
    )
    new = _March(m.k + 1, state1, y1, a1, uv1, G, m.F)
    _rigid_motion(cp, m, new, dt)
    return new, loads, it, rn, newton


def _rigid_motion(cp: _Coupled, old: _March, new: _March, dt: float) -> None:
    """Free flight: mean-axes velocity of the new state and the attitude quaternion advanced by
    the mid-step angular velocity, q <- exp(dt omega_mid / 2) q (as structure.dynamic)."""
    if not cp.aircraft.structure.is_free:
        return
    new.beta = mean_axes_velocity(cp.aircraft.structure, cp.prob.bodies, new.state, new.y)
    om = 0.5 * (old.beta[3:] + new.beta[3:])
    q = _quat_mul(quat_from_crv(dt * om), old.quat)
    new.quat = q / np.linalg.norm(q)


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


def _march_arrays(m: _March) -> dict[str, NDArray]:
    """The marching state as named float arrays (exact round trip through HDF5)."""
    out = {
        "k": np.array(m.k), "pos_A": m.state.pos_A, "psi": m.state.psi, "y": m.y, "a": m.a,
        "F": m.F, "F_prev": m.F_prev, "beta": m.beta, "quat": m.quat,
    }  # fmt: skip
    out.update(uvlm_arrays(m.uv))
    return out


def _march_from(a: Mapping[str, NDArray], grids0: tuple[SurfaceGrid, ...]) -> _March:
    """Inverse of _march_arrays on the reference lattices ``grids0``."""
    state = BeamState(np.asarray(a["pos_A"]), np.asarray(a["psi"]))
    return _March(
        int(a["k"]), state, np.asarray(a["y"]), np.asarray(a["a"]), uvlm_from_arrays(a, grids0),
        np.asarray(a["F"]), np.asarray(a["F_prev"]), np.asarray(a["beta"]), np.asarray(a["quat"]),
    )  # fmt: skip


class _CouplingFailed(Exception):
    """A coupled step failed: why, and the residual history (sub-iterations, Newton)."""

    def __init__(self, why: str, history: list[float]):
        super().__init__(why)
        self.why = why
        self.history = history


def _root_element(aircraft: Aircraft) -> int:
    s = aircraft.structure
    clamped = set(np.asarray(s.clamped_nodes, dtype=int).tolist())
    for e, (n1, n2) in enumerate(np.asarray(s.elements)):
        if int(n1) in clamped or int(n2) in clamped:
            return e
    return 0


def _record(cp: _Coupled, m: _March, force: NDArray, moment: NDArray, sub, res, newton) -> dict:
    """One row of the histories at step m.k."""
    s = cp.aircraft.structure
    u = m.state.displacement(s)
    tip = int(np.asarray(cp.aircraft.surfaces[0].nodes)[-1])
    return {
        "time_s": m.k * cp.uvlm.dt,
        "tip_displacement": u[tip],
        "root_loads_B": sectional_loads(s, m.state)[_root_element(cp.aircraft)],
        "CL": float(force @ cp.lift_dir) / (cp.q_ref * cp.area),
        "force_A": np.asarray(force, float),
        "moment_A": np.asarray(moment, float),
        "subiterations": int(sub),
        "coupling_residual": float(res),
        "newton_iterations": int(newton),
        "rigid_velocity": m.beta,
        "quaternion": m.quat,
        "monitors": {name: u[n] for name, n in cp.monitors.items()},
    }


def progress_bar(enabled: bool, total: float, start: float, label: str = "aeroelastic"):
    """A rich progress bar on stderr in simulated time with ETA, or None."""
    if not enabled:
        return None
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    prog = Progress(
        TextColumn(label),
        BarColumn(),
        TextColumn("t = {task.completed:.4f} / {task.total:.4f} s"),
        TextColumn("ETA"),
        TimeRemainingColumn(),
        console=Console(file=sys.stderr),
    )
    prog.start()
    return prog, prog.add_task(label, total=total, completed=start)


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


def _parameters(speed, dt, alpha_deg, rho, alpha_newmark, coupling, gust, options, g) -> dict:
    return {
        "gravity_A": None if g is None else [float(x) for x in g],
        "speed_ms": float(speed),
        "dt_s": float(dt),
        "alpha_deg": float(alpha_deg),
        "rho": float(rho),
        "alpha_newmark": float(alpha_newmark),
        "coupling": coupling,
        "gust": gust.to_dict() if isinstance(gust, GustSpec) else repr(gust),
        "wake_length_chords": float(options.wake_length_chords),
        "free_wake": bool(options.free_wake),
    }


def step_count(t_end: float, dt: float) -> int:
    """Steps of dt to reach t_end: round(t_end / dt) when that lands on t_end, else the next."""
    n = int(round(t_end / dt))
    if n < 1 or abs(n * dt - t_end) > 1e-9 * max(t_end, 1.0):
        n = max(1, int(np.ceil(t_end / dt - 1e-9)))
    return n


@dataclass(frozen=True)
class MarchFiles:
    """Where and how often a coupled march writes: the streamed history (``out_h5``), its
    checkpoint (``checkpoint``), their record layout and run parameters."""

    out_h5: Path | str | None
    checkpoint: Path | None
    records: Mapping[str, tuple]
    parameters: dict
    checkpoint_every: int = 100
    flush_every: int = 10


def march(m, n_steps: int, dt: float, step, record, arrays, rows: list, monitors, files,
          failure, on_step=None, progress: bool = False, label: str = "aeroelastic"):  # fmt: skip
    """March ``m`` (with .k, .state, .uv) to step ``n_steps``: ``step(m) -> (new, loads, sub,
    res, newton)``, ``record(m, loads, sub, res, newton)`` one history row (appended to
    ``rows``), ``arrays(m)`` the checkpoint state. Rows stream to the history file, checkpoints
    are written atomically every ``files.checkpoint_every`` steps and at the end; a failed step
    (``_CouplingFailed``) saves the last good state and raises ``failure(m, fail, where)``.
    Dense work runs on one BLAS thread (small solves: faster, and far faster shared)."""
    from flexwing.analysis.stability import blas_threads
    from flexwing.coupling import history as hio

    f = files
    writer = None
    if f.out_h5 is not None:
        writer = hio.HistoryWriter(f.out_h5, f.records, monitors, f.parameters, rows)
    bar = progress_bar(progress, n_steps * dt, m.k * dt, label)

    def checkpoint(m, **failed):
        return hio.write_checkpoint(
            f.checkpoint, arrays(m), rows, f.parameters, records=f.records, **failed
        )

    with blas_threads(1):
        try:
            while m.k < n_steps:
                try:
                    new, loads, sub, res, newton = step(m)
                except _CouplingFailed as fail:
                    where = None
                    if f.checkpoint is not None:
                        where = checkpoint(m, failed_step=m.k + 1, residuals=fail.history)
                    if writer is not None:
                        writer.flush()
                    raise failure(m, fail, where) from None
                m = new
                row = record(m, loads, sub, res, newton)
                rows.append(row)
                if writer is not None:
                    writer.append(row)
                    if m.k % f.flush_every == 0:
                        writer.flush()
                if f.checkpoint is not None and f.checkpoint_every > 0:
                    if m.k % f.checkpoint_every == 0:
                        checkpoint(m)
                if on_step is not None:
                    on_step(m.k, m.k * dt, m.state, m.uv)
                if bar is not None:
                    bar[0].update(bar[1], completed=m.k * dt)
            if f.checkpoint is not None:
                checkpoint(m)
        finally:
            if bar is not None:
                bar[0].stop()
            if writer is not None:
                writer.close()
    return m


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


def checkpoint_file(
    out_h5: str | Path | None, checkpoint_path: str | Path | None, resume: bool
) -> Path | None:
    """The checkpoint of a run: ``checkpoint_path``, else ``<out_h5>.checkpoint.h5``; a resume
    needs it to exist."""
    ckpt = Path(checkpoint_path) if checkpoint_path is not None else None
    if ckpt is None and out_h5 is not None:
        ckpt = Path(str(out_h5) + ".checkpoint.h5")
    if resume and (ckpt is None or not ckpt.exists()):
        raise CaseError("resume", str(ckpt), "an existing checkpoint file (run without resume)")
    return ckpt


def finish_run(result, what: str, how: str, k0: int, k: int, dt: float, wall: float, out_h5,
               ckpt):  # fmt: skip
    """Message (steps, sub-iterations since step k0, wall time) and files of a finished run."""
    subs = result.subiterations[k0 + 1 :]
    result.message = (
        f"{k - k0} {what} steps of dt = {dt:.4g} s ({how}), {int(subs.sum())} sub-iterations, "
        f"{wall:.2f} s wall"
    )
    if out_h5 is not None:
        result.files["history"] = str(out_h5)
    if ckpt is not None:
        result.files["checkpoint"] = str(ckpt)
    return result


def simulate_aeroelastic(
    aircraft: Aircraft,
    speed: float,
    t_end: float,
    dt: float | None = None,
    alpha_deg: float = 0.0,
    rho: float = 1.0,
    gust: GustSpec | FlowField | None = None,
    control_history: Mapping[str, Callable[[float], float]] | None = None,
    alpha_newmark: float = 0.01,
    coupling: str = "strong",
    monitors: Mapping[str, int] | None = None,
    initial: str | BeamState = "static",
    initial_velocity: NDArray | None = None,
    gravity_A: NDArray | None = None,
    out_h5: str | Path | None = None,
    checkpoint_every: int = 100,
    checkpoint_path: str | Path | None = None,
    resume: bool = False,
    progress: bool = True,
    uvlm_options: UVLMOptions | None = None,
    prescribed: PrescribedMotion | None = None,
    on_step: Callable[[int, float, BeamState, UVLMState], None] | None = None,
    tol_coupling: float = 1e-6,
    max_subiterations: int = 30,
    relaxation: float = 1.0,
    max_halvings: int = 4,
    flush_every: int = 10,
) -> AeroelasticHistory:
    """Nonlinear dynamic aeroelastic time history from t = 0 to t_end (module docstring).

    ``speed`` (m/s) and ``alpha_deg`` (deg) the free stream in frame A, ``rho`` (kg/m3);
    ``dt`` default the UVLM's c / (M V); ``gust`` a GustSpec or a full flow field
    ``(points_A, t) -> velocity_A``; ``control_history`` name -> (t -> deflection, rad,
    trailing edge down); ``gravity_A`` e.g. (0, 0, -9.81) adds the dead weight. ``initial``:
    'static' (static aeroelastic equilibrium), 'undeformed', or a BeamState (with
    ``initial_velocity`` (6N,)); the UVLM starts from the steady solution on that lattice.
    ``prescribed(t) -> (BeamState, y)`` replaces the beam solve by a given motion (the
    aerodynamic chain alone). ``out_h5``: histories streamed to this HDF5 file (flushed every
    ``flush_every`` steps), checkpoints every ``checkpoint_every`` steps to ``checkpoint_path``
    (default ``<out_h5>.checkpoint.h5``); ``resume=True`` goes on from the checkpoint and
    reproduces an uninterrupted run exactly. ``on_step(k, t, state, uvlm_state)`` is called
    after every step (and at k = 0). A step whose sub-iterations or Newton iterations do not
    converge raises ConvergenceError(step=..., checkpoint=...) after saving the last good state.
    """
    from flexwing.coupling import history as hio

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
    s = aircraft.structure
    opts = uvlm_options or UVLMOptions(rho=rho, wake_length_chords=10.0)
    if opts.rho != rho:
        from dataclasses import replace

        opts = replace(opts, rho=float(rho))
    V_inf_A = free_stream(speed, np.radians(alpha_deg)).V_inf_A
    controls = dict(control_history or {})
    names = {cs.name for surf in aircraft.surfaces for cs in surf.control_surfaces}
    for name in controls:
        if name not in names:
            raise CaseError(f"control_history[{name!r}]", name, f"a control surface in {names}")
    deflect0 = {k: float(f(0.0)) for k, f in controls.items()}
    grids_ref = aircraft_grids(aircraft, deflections=deflect0 or None)
    if gust is None:
        flow: FlowField = free_stream(speed, np.radians(alpha_deg))
    elif isinstance(gust, GustSpec):
        flow = gust.flow(V_inf_A, grids_ref)
    else:
        flow = gust
    ckpt = checkpoint_file(out_h5, checkpoint_path, resume)
    saved = hio.read_checkpoint(ckpt) if resume else None
    if dt is None and saved is not None:
        dt = saved["parameters"]["dt_s"]
    uvlm = UVLM(grids_ref, flow, dt=dt, options=opts)
    dt = uvlm.dt
    params = _parameters(speed, dt, alpha_deg, rho, alpha_newmark, coupling, gust, opts, gravity_A)
    gamma_nm, beta_nm = newmark_parameters(alpha_newmark)
    prob = _Problem(
        s, inertia_bodies(s), free_dofs(s), None, None, gamma_nm, beta_nm, 1e-9, 1e-10, 20
    )
    _, _, lift = wind_axes(V_inf_A)
    area = float(sum(g.area for g in grids_ref))
    q = 0.5 * rho * speed**2
    cp = _Coupled(
        aircraft, grids_ref, uvlm, prob, controls, aircraft_maps(aircraft, deflect0 or None),
        q, area, lift, 1e-8 * q * area,
    )  # fmt: skip
    cp.monitors = run_monitors(aircraft, monitors)
    if gravity_A is not None:
        from flexwing.coupling.static import gravity_loads

        cp.f_dead = gravity_loads(s, gravity_A)

    n_steps = step_count(t_end, dt)
    if saved is not None:
        hio.check_parameters(saved["parameters"], params)
        m = _march_from(saved["arrays"], grids_ref)
        rows = saved["rows"]
        if m.k > n_steps:
            raise CaseError("t_end", t_end, f"a time beyond the checkpoint's t = {m.k * dt:.6g} s")
    else:
        state0 = _initial_beam(aircraft, initial, speed, alpha_deg, rho, gravity_A)
        y0 = np.zeros(s.n_dof) if initial_velocity is None else np.asarray(initial_velocity, float)
        if prescribed is not None:
            state0, y0 = prescribed(0.0)
        mask = np.zeros(s.n_dof)
        mask[prob.free] = 1.0
        y0 = y0 * mask
        uvlm0 = UVLM(cp.lattice(state0, y0, 0.0), flow, dt=dt, options=opts)
        uv0 = uvlm0.initial_state("steady")
        F0, force0, moment0 = _initial_loads(cp, uv0)
        prob.extra_loads = cp.loads(F0)
        a0 = (
            np.zeros(s.n_dof)
            if prescribed is not None
            else initial_acceleration(prob, state0, y0, 0.0)
        )
        m = _March(0, state0, y0, a0, uv0, F0, F0)
        if s.is_free:
            m.beta = mean_axes_velocity(s, prob.bodies, state0, y0)
        rows = [_record(cp, m, force0, moment0, 0, 0.0, 0)]
        if on_step is not None:
            on_step(0, 0.0, m.state, m.uv)

    t_wall = time.perf_counter()
    k0 = m.k

    def step(m: _March):
        return _coupled_step(
            cp, m, dt, coupling, prescribed, tol_coupling, max_subiterations, relaxation,
            max_halvings,
        )  # fmt: skip

    def failure(m: _March, fail: _CouplingFailed, where) -> ConvergenceError:
        return ConvergenceError(
            f"coupled step {m.k + 1} (t = {m.k * dt:.6g} -> {(m.k + 1) * dt:.6g} s) "
            f"failed: {fail.why}",
            fail.history, step=m.k + 1, time_s=m.k * dt, state=m.state, velocity=m.y,
            checkpoint=str(where) if where else None,
        )  # fmt: skip

    plan = MarchFiles(out_h5, ckpt, RECORDS, params, checkpoint_every, flush_every)
    m = march(
        m, n_steps, dt, step, lambda m, ld, *diag: _record(cp, m, ld.force_A, ld.moment_A, *diag),
        _march_arrays, rows, cp.monitors, plan, failure, on_step, progress, "aeroelastic",
    )  # fmt: skip
    wall = time.perf_counter() - t_wall
    hist = _history(rows, cp.monitors, m, dt, speed, coupling)
    return finish_run(hist, "coupled", coupling, k0, m.k, dt, wall, out_h5, ckpt)


def _history(rows: list[dict], monitors, m: _March, dt, speed, coupling) -> AeroelasticHistory:
    col = {k: np.asarray([r[k] for r in rows]) for k in RECORDS}
    mon = {name: np.asarray([r["monitors"][name] for r in rows]) for name in monitors}
    return AeroelasticHistory(
        time_s=col["time_s"].astype(float),
        monitors=mon,
        tip_displacement=col["tip_displacement"],
        root_loads_B=col["root_loads_B"],
        CL=col["CL"],
        force_A=col["force_A"],
        moment_A=col["moment_A"],
        subiterations=col["subiterations"].astype(np.int64),
        coupling_residual=col["coupling_residual"],
        newton_iterations=col["newton_iterations"].astype(np.int64),
        rigid_velocity=col["rigid_velocity"],
        quaternion=col["quaternion"],
        final_state=m.state,
        final_velocity=m.y,
        final_uvlm=m.uv,
        dt=dt,
        speed=speed,
        coupling=coupling,
    )
