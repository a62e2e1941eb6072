"""Free-flight dynamic aeroelasticity in the moving body frame A (Simpson & Palacios 2015,
Eqs. (1)-(5)): the beam of ``structure.body_frame`` (eta relative to A, beta = (v_A, omega_A),
quaternion chi) marched together with the UVLM of ``aero.unsteady``, the UVLM solved in A.

The aerodynamics in A. A point p fixed in A moves through the air with v_A + omega_A x p; the
external flow the UVLM sees in A is therefore

    u_A(p, t) = C_AG V_air_G(x_G) - v_A - omega_A x p,        x_G = pos_G + C_GA p,      (1)

and the lattice velocities ``zeta_dot`` are the relative ones (the eta_dot part, plus the hinge
rates of moving control surfaces), so the normal wash of Eq. (3) and the Joukowski forces get
the full relative velocity u - (v_A + omega_A x zeta + zeta_dot_rel). The wake is kept in A
coordinates and convected by the stepper's Eq. (5) with the flow (1): a wake point fixed in the
air has d r_A/dt = C_AG V_air_G - v_A - omega_A x r_A, and explicit Euler of this is the
inertial-frame convection to O(dt), the order of the stepper's own convection; it keeps the
stepper unchanged and the bound lattice fixed in A (its LU factor changes only with the
deformation). Loads: the lattice forces (in A) are transferred to the nodes conservatively
(coupling.mapping Eq. 2) and enter body_frame's external loads, so they act on the structural
rows and, through Phi^T f, on the rigid-body rows of Eq. (1).

One step t_n -> t_n+1 (strong coupling, block Gauss-Seidel, Aitken relaxation as
``coupling.dynamic``): the rigid rows integrate (1 - gamma) F_n + gamma F_n+1 over the step, so
the step starts from the loads F_n; then repeat { body-frame Newmark step under the trial loads
F; frame A at t_n+1 into (1); lattice on eta_n+1; UVLM step; F <- relaxed update } until the
relative load change is below ``tol_coupling``. Weak coupling: one pass with F = F_n.

Inertial frame: ``inertial_frame='trim'`` (default) is G translating with the trimmed flight
velocity (a Galilean change: the air blows at V through G and beta starts at zero);
``'earth'`` is G fixed to the ground (still air, v_A = -V along the path at trim). The two are
the same physics, but the moving-frame integrator does not reproduce the boost exactly: over
0.4 s of an elevon pulse at 30 m/s the pitch histories differ by 4.3 % of the motion (3.8 %
with centred sections, so not only the sectional-offset inertia of docs/body-frame.md; 1.3 %
at dt = 0.005 s: a discretisation error that grows with the speed of A), and the 'trim' frame
is the one that agrees with the inertial-frame ``coupling.dynamic`` run (pitch 1.4 % against
4.2 % for 'earth'). Positions are reported in the earth frame in both cases.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from flexwing.aero.forces import wind_axes
from flexwing.aero.lattice import aircraft_grids
from flexwing.aero.unsteady import UVLM, UVLMOptions, UVLMState
from flexwing.analysis.mass import mass_properties
from flexwing.coupling.dynamic import _Coupled, _flat_forces, _initial_loads
from flexwing.coupling.mapping import aircraft_maps
from flexwing.coupling.trim import G, TrimResult, trim
from flexwing.errors import CaseError, ConvergenceError
from flexwing.model.parts import Aircraft
from flexwing.structure.assembly import BeamState, reference_state
from flexwing.structure.body_frame import (
    BodyFrameState,
    _advance,
    _check_attached,
    _Gravity,
    _make_problem,
    _make_step,
    _StepFailed,
    default_reference_node,
    initial_accelerations,
)
from flexwing.structure.rotations import quat_to_rot, rot_to_quat

WindField = Callable[[NDArray, float], NDArray]  # (points_G (n, 3), t) -> air velocity in G


@dataclass
class FreeFlightAeroelasticResult:
    """Time histories of a free-flight aeroelastic run (SI; step 0 is the initial state).

    ``beta`` (T, 6) (v_A, omega_A) in A relative to the inertial frame G; ``chi`` (T, 4);
    ``euler_deg`` (T, 3) roll, pitch, yaw of C_GA (z-y-x; pitch positive nose up, x_A pointing
    aft); ``cg_pos_G`` and ``frame_pos_G`` (T, 3) in the earth frame; ``tip_displacement_A``
    (T, 3) relative to A; ``force_A``, ``moment_A`` (T, 3) aerodynamic totals in A, the moment
    about A's origin; ``force_G`` (T, 3) = C_GA force_A; per step the coupling sub-iterations,
    final relative load change and Newton iterations.
    """

    time_s: NDArray[np.float64]
    beta: NDArray[np.float64]
    chi: NDArray[np.float64]
    euler_deg: NDArray[np.float64]
    cg_pos_G: NDArray[np.float64]
    frame_pos_G: NDArray[np.float64]
    tip_displacement_A: NDArray[np.float64]
    force_A: NDArray[np.float64]
    moment_A: NDArray[np.float64]
    force_G: NDArray[np.float64]
    subiterations: NDArray[np.int64]
    coupling_residual: NDArray[np.float64]
    newton_iterations: NDArray[np.int64]
    final: BodyFrameState
    final_uvlm: UVLMState | None = field(default=None, repr=False)
    trim: TrimResult | None = field(default=None, repr=False)
    dt: float = 0.0
    speed: float = 0.0
    coupling: str = "strong"
    inertial_frame: str = "trim"
    frame_velocity_G: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))
    wall_time_s: float = 0.0

    @property
    def pitch_deg(self) -> NDArray[np.float64]:
        return self.euler_deg[:, 1]

    @property
    def altitude_m(self) -> NDArray[np.float64]:
        """Height of the centre of mass above its start (z_G up)."""
        return self.cg_pos_G[:, 2] - self.cg_pos_G[0, 2]

    @property
    def airspeed(self) -> NDArray[np.float64]:
        """|velocity of A's origin relative to the air| for still air (earth frame)."""
        v_G = np.einsum("tij,tj->ti", quat_to_rot_many(self.chi), self.beta[:, :3])
        return np.linalg.norm(v_G + self.frame_velocity_G, axis=1)


def quat_to_rot_many(chi: NDArray) -> NDArray:
    """C_GA (T, 3, 3) of quaternions (T, 4)."""
    return np.stack([quat_to_rot(q) for q in chi])


def euler_angles(C_GA: NDArray) -> NDArray:
    """(roll, pitch, yaw) (rad) of C_GA = R_z(yaw) R_y(pitch) R_x(roll)."""
    pitch = -np.arcsin(np.clip(C_GA[2, 0], -1.0, 1.0))
    return np.array([np.arctan2(C_GA[2, 1], C_GA[2, 2]), pitch, np.arctan2(C_GA[1, 0], C_GA[0, 0])])


def pitch_attitude(theta: float) -> NDArray:
    """Quaternion chi of C_GA = R_y(theta): x_A aft and tilted down by theta (nose up)."""
    c, s = np.cos(theta), np.sin(theta)
    return rot_to_quat(np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]))


class FrameFlow:
    """The external flow in A of Eq. (1) for the UVLM: u_A = C_AG V_air_G - v_A - omega_A x p,
    with frame A's motion registered per time level (t_n and the trial t_n+1)."""

    def __init__(self, air_velocity_G: NDArray, wind_G: WindField | None = None):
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
        out = air_G @ C - v_A - np.cross(omega_A, flat)
        return out.reshape(p.shape)


def level_flight_state(
    aircraft: Aircraft,
    speed: float,
    alpha_deg: float,
    frame_velocity_G: NDArray,
    eta: BeamState | None = None,
) -> BodyFrameState:
    """Level flight along -x_G at pitch attitude = incidence alpha: C_GA = R_y(alpha), v_A =
    -V (cos alpha, 0, sin alpha) relative to the earth minus G's velocity, eta at rest in A
    (default undeformed)."""
    s = aircraft.structure
    alpha = np.radians(alpha_deg)
    chi = pitch_attitude(alpha)
    V_inf_A = speed * np.array([np.cos(alpha), 0.0, np.sin(alpha)])
    v_A = -V_inf_A - quat_to_rot(chi).T @ frame_velocity_G
    eta = reference_state(s) if eta is None else eta
    return BodyFrameState(eta, np.zeros(s.n_dof), np.concatenate([v_A, np.zeros(3)]), chi)


def trimmed_initial_state(
    aircraft: Aircraft, tr: TrimResult, frame_velocity_G: NDArray
) -> BodyFrameState:
    """Trimmed level flight: eta the deformed trim equilibrium (A attached at the trim's held
    node), pitch attitude alpha, the trim speed along the path."""
    return level_flight_state(
        aircraft, tr.speed_ms, tr.alpha_deg, frame_velocity_G, tr.equilibrium.state
    )


def _thrust_load(n_dof: int, node: int, thrust_N: float) -> NDArray:
    """Thrust along -x_A at the reference node, fixed in A (as coupling.trim)."""
    f = np.zeros(n_dof)
    f[6 * node] = -float(thrust_N)
    return f


def simulate_free_flight_aeroelastic(
    aircraft: Aircraft,
    t_end: float,
    dt: float | None = None,
    speed: float = 30.0,
    rho: float = 1.225,
    alpha_deg: float | None = None,
    initial: BodyFrameState | None = None,
    gravity: bool = True,
    coupling: str = "strong",
    control_history: Mapping[str, Callable[[float], float]] | None = None,
    thrust_N: float | None = None,
    trim_result: TrimResult | None = None,
    reference_node: int | None = None,
    inertial_frame: str = "trim",
    wind_G: WindField | None = None,
    alpha_newmark: float = 0.01,
    uvlm_options: UVLMOptions | None = None,
    tol_coupling: float = 1e-6,
    max_subiterations: int = 30,
    relaxation: float = 1.0,
    max_halvings: int = 4,
    predictor: str = "velocity",
    on_step: Callable[[int, float, BodyFrameState, UVLMState], None] | None = None,
) -> FreeFlightAeroelasticResult:
    """Free flight of the flexible aircraft in the moving frame A, Eqs. (1)-(5) (module
    docstring), from t = 0 to ``t_end``.

    ``initial`` default: the trim (coupling.trim.trim at ``speed``, ``rho``; or ``trim_result``)
    with A attached at the trim's held node, pitch attitude alpha and the flight velocity;
    ``alpha_deg`` given (and no ``initial``, ``trim_result``): an untrimmed release, the
    undeformed aircraft in level flight at pitch attitude = incidence ``alpha_deg``.
    ``control_history`` name -> (t -> deflection, rad, TE down), default the trim
    elevon deflection held; ``thrust_N`` default the trim thrust (along -x_A at the reference
    node, fixed in A). ``gravity``: g = 9.81 m/s2 along -z_G. ``wind_G(points_G, t)`` adds a
    gust field (in G). ``dt`` default the UVLM's c / (M V). ``inertial_frame`` 'trim' (G moving
    with the trimmed velocity) or 'earth' (module docstring).
    """
    if coupling not in ("strong", "weak"):
        raise CaseError("coupling", coupling, "'strong' or 'weak'")
    if inertial_frame not in ("earth", "trim"):
        raise CaseError("inertial_frame", inertial_frame, "'earth' or 'trim'")
    if not (np.isfinite(t_end) and t_end > 0):
        raise CaseError("t_end", t_end, "a simulated time > 0 (s)")
    if not (np.isfinite(speed) and speed > 0 and np.isfinite(rho) and rho > 0):
        raise CaseError("speed, rho", (speed, rho), "a speed > 0 (m/s) and a density > 0")
    s = aircraft.structure
    if not s.is_free:
        raise CaseError("structure.clamped_nodes", s.clamped_nodes, "none (free flight)")
    tr = trim_result
    if initial is None and tr is None and alpha_deg is None:
        tr = trim(aircraft, speed, rho)
    if tr is not None:
        speed, rho = tr.speed_ms, tr.rho
    ref = 0 if tr is not None and reference_node is None else reference_node
    ref = default_reference_node(s) if ref is None else int(ref)
    # the inertial frame G: the earth (still air) or translating with the trimmed velocity
    path_G = -speed * np.array([1.0, 0.0, 0.0])  # level flight along -x_G (x_A aft)
    frame_velocity_G = path_G if inertial_frame == "trim" else np.zeros(3)
    if initial is None and tr is not None:
        initial = trimmed_initial_state(aircraft, tr, frame_velocity_G)
    elif initial is None:  # untrimmed release: undeformed, pitch attitude alpha_deg
        initial = level_flight_state(aircraft, speed, float(alpha_deg), frame_velocity_G)
    controls = dict(control_history or {})
    if tr is not None:
        delta_trim = float(np.radians(tr.elevon_deg))
        for e in tr.elevons:
            controls.setdefault(e, lambda t: delta_trim)
    names = {cs.name for surf in aircraft.surfaces for cs in surf.control_surfaces}
    for name in controls:
        if name not in names:
            raise CaseError(f"control_history[{name!r}]", name, f"a control surface in {names}")
    thrust = (tr.thrust_N if tr is not None else 0.0) if thrust_N is None else float(thrust_N)

    # aerodynamics in A, Eq. (1)
    opts = uvlm_options or UVLMOptions(rho=rho, wake_length_chords=10.0)
    if opts.rho != rho:
        opts = replace(opts, rho=float(rho))
    flow = FrameFlow(-frame_velocity_G, wind_G)
    flow.set(0.0, initial)
    deflect0 = {k: float(f(0.0)) for k, f in controls.items()}
    grids_ref = aircraft_grids(aircraft, deflections=deflect0 or None)
    uvlm = UVLM(grids_ref, flow, dt=dt, options=opts)
    dt = uvlm.dt

    # structure in A
    free = np.setdiff1d(np.arange(s.n_dof), 6 * ref + np.arange(6))
    prob = _make_problem(s, free, alpha_newmark, None, None, 1e-9, 1e-10, 20)
    grav = _Gravity(np.array([0.0, 0.0, -G]) if gravity else None)
    mask = np.zeros(s.n_dof)
    mask[free] = 1.0
    _check_attached(s, initial, mask)
    V_dir_A = flow(np.zeros((1, 3)), 0.0)[0]
    _, _, lift = wind_axes(V_dir_A)
    q_ref = 0.5 * rho * speed**2
    area = float(sum(g.area for g in grids_ref))
    cp = _Coupled(
        aircraft, grids_ref, uvlm, prob, controls, aircraft_maps(aircraft, deflect0 or None),
        q_ref, area, lift, 1e-8 * q_ref * area,
    )  # fmt: skip
    cp.f_dead = _thrust_load(s.n_dof, ref, thrust)

    state = initial
    uv = UVLM(cp.lattice(state.eta, state.eta_dot, 0.0), flow, dt=dt, options=opts)
    uv_state = uv.initial_state("steady")
    F, force, moment = _initial_loads(cp, uv_state)
    F_prev = F
    prob.extra_loads = cp.loads(F)
    a_rel, beta_dot = initial_accelerations(prob, grav, state, 0.0, None)

    tip = int(np.asarray(aircraft.surfaces[0].nodes)[-1])
    rows: dict[str, list] = {k: [] for k in (
        "t", "beta", "chi", "X", "cg", "tip", "F", "M", "sub", "res", "newton")}  # fmt: skip

    def record(t: float, st: BodyFrameState, force, moment, sub, res, newton) -> None:
        cg_A = mass_properties(s, st.eta).cg_A
        shift = frame_velocity_G * t
        for key, val in (
            ("t", t), ("beta", st.beta.copy()), ("chi", st.chi.copy()),
            ("X", st.pos_G + shift), ("cg", st.pos_G + st.C_GA @ cg_A + shift),
            ("tip", st.eta.displacement(s)[tip].copy()), ("F", np.asarray(force, float)),
            ("M", np.asarray(moment, float)), ("sub", sub), ("res", res), ("newton", newton),
        ):  # fmt: skip
            rows[key].append(val)

    record(0.0, state, force, moment, 0, 0.0, 0)
    if on_step is not None:
        on_step(0, 0.0, state, uv_state)
    n_steps = max(1, int(round(t_end / dt)))
    wall0 = time.perf_counter()
    for k in range(n_steps):
        t, t1 = k * dt, (k + 1) * dt
        prob.extra_loads = cp.loads(F)
        step = _make_step(prob, grav, state, a_rel, beta_dot, dt, mask, t, None)
        F_trial = 2.0 * F - F_prev if coupling == "strong" and k > 0 else F.copy()
        omega_r, r_prev = relaxation, None
        history: list[float] = []
        newton = 0
        for it in range(1, max_subiterations + 1):
            prob.extra_loads = cp.loads(F_trial)
            try:
                state1, a1, bd1, its, _ = _advance(prob, step, grav, t1, max_halvings, predictor)
            except _StepFailed as fail:
                raise ConvergenceError(
                    f"free-flight step {k + 1} (t = {t:.6g} -> {t1:.6g} s): the body-frame "
                    f"Newton iterations failed at sub-iteration {it}",
                    history + fail.history, step=k + 1, time_s=t, state=state,
                ) from None  # fmt: skip
            newton += its
            flow.set(t1, state1)
            grids = cp.lattice(state1.eta, state1.eta_dot, t1)
            uv1, loads = uvlm.step(uv_state, grids, t1)
            F_new = _flat_forces(loads.node_forces_A)
            r = F_new - F_trial
            rn = float(np.linalg.norm(r)) / max(float(np.linalg.norm(F_new)), cp.f_ref)
            history.append(rn)
            if not np.isfinite(rn):
                raise ConvergenceError(
                    f"free-flight step {k + 1}: non-finite aerodynamic loads", history,
                    step=k + 1, time_s=t, state=state,
                )  # fmt: skip
            if coupling == "weak" or rn <= tol_coupling:
                break
            if r_prev is not None:
                dr = r - r_prev
                den = float(dr @ dr)
                if den > 0:
                    omega_r = float(np.clip(-omega_r * float(r_prev @ dr) / den, 0.05, 1.5))
            r_prev = r
            F_trial = F_trial + omega_r * r
        else:
            raise ConvergenceError(
                f"free-flight step {k + 1}: the load sub-iterations did not converge in "
                f"{max_subiterations} (relative load change {history[-1]:.3e})",
                history, step=k + 1, time_s=t, state=state,
            )  # fmt: skip
        F_prev, F = F, F_new
        state, a_rel, beta_dot, uv_state = state1, a1, bd1, uv1
        record(t1, state, loads.force_A, loads.moment_A, it, rn, newton)
        if on_step is not None:
            on_step(k + 1, t1, state, uv_state)
    wall = time.perf_counter() - wall0
    arr = {key: np.asarray(v) for key, v in rows.items()}
    C_all = quat_to_rot_many(arr["chi"])
    return FreeFlightAeroelasticResult(
        time_s=arr["t"].astype(float),
        beta=arr["beta"],
        chi=arr["chi"],
        euler_deg=np.degrees(np.stack([euler_angles(C) for C in C_all])),
        cg_pos_G=arr["cg"],
        frame_pos_G=arr["X"],
        tip_displacement_A=arr["tip"],
        force_A=arr["F"],
        moment_A=arr["M"],
        force_G=np.einsum("tij,tj->ti", C_all, arr["F"]),
        subiterations=arr["sub"].astype(np.int64),
        coupling_residual=arr["res"].astype(float),
        newton_iterations=arr["newton"].astype(np.int64),
        final=state,
        final_uvlm=uv_state,
        trim=tr,
        dt=dt,
        speed=float(speed),
        coupling=coupling,
        inertial_frame=inertial_frame,
        frame_velocity_G=frame_velocity_G,
        wall_time_s=wall,
    )
