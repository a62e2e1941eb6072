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
(aero.mapping Eq. 2) and enter body_frame's external loads, so they act on the structural
rows and, through Phi^T f, on the rigid-body rows of Eq. (1).

One step t_n -> t_n+1 is ``coupling.dynamic.coupled_step``, the step of every coupled run
(strong coupling, quasi-Newton IQN-ILS load iterations); this module adds the free-flight
start (trim or release), thrust, gravity, gusts frozen in the air and the flight-state result.
The rigid rows integrate (1 - gamma) F_n + gamma F_n+1 over the step, so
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

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from flexwing.aero.forces import wind_axes
from flexwing.aero.lattice import aircraft_grids
from flexwing.aero.unsteady import UVLMState
from flexwing.coupling.dynamic import (
    LOAD_RECORDS,
    AeroelasticHistory,
    FrameFlow,
    GustSpec,
    MarchFiles,
    MarchSettings,
    air_options,
    check_controls,
    check_run,
    coupled_run,
    history_fields,
    resume_point,
    run_coupled,
    run_monitors,
    run_parameters,
)
from flexwing.coupling.trim import G, TrimResult, trim
from flexwing.errors import CaseError
from flexwing.model.parts import Aircraft
from flexwing.structure.assembly import BeamState, reference_state
from flexwing.structure.body_frame import (
    BodyFrameState,
    FrameGravity,
    attached_dofs_free,
    default_reference_node,
)
from flexwing.structure.rotations import quat_to_rot, rot_to_quat

WindField = Callable[[NDArray, float], NDArray]  # (points_G (n, 3), t) -> air velocity in G


@dataclass(kw_only=True)
class FreeFlightAeroelasticResult(AeroelasticHistory):
    """Time histories of a free-flight aeroelastic run (SI; step 0 is the initial state): those
    of every coupled run (AeroelasticHistory; ``beta`` = its ``rigid_velocity`` (T, 6),
    (v_A, omega_A) in A relative to the inertial frame G, ``chi`` = its ``quaternion`` (T, 4),
    ``tip_displacement_A`` = its ``tip_displacement`` relative to A) and the flight rows:
    ``euler_deg`` (T, 3) roll, pitch, yaw of C_GA (z-y-x; pitch positive nose up, x_A pointing
    aft); ``cg_pos_G`` and ``frame_pos_G`` (T, 3) in the earth frame; ``force_G`` (T, 3) =
    C_GA force_A; the trim (``trim``, its values ``trim_values``) and the inertial frame.
    """

    euler_deg: NDArray[np.float64]
    cg_pos_G: NDArray[np.float64]
    frame_pos_G: NDArray[np.float64]
    force_G: NDArray[np.float64]
    trim: TrimResult | None = field(default=None, repr=False)
    inertial_frame: str = "trim"
    frame_velocity_G: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))
    trim_values: dict | None = None

    def to_dict(self, names: Mapping[str, str] | None = None) -> dict:
        """JSON-ready: a coupled run's (AeroelasticHistory.to_dict) and the flight states."""
        return {
            **super().to_dict(names),
            "beta": self.beta.tolist(),
            "quaternion": self.chi.tolist(),
            "euler_deg": self.euler_deg.tolist(),
            "cg_pos_G_m": self.cg_pos_G.tolist(),
            "altitude_m": self.altitude_m.tolist(),
            "airspeed_ms": self.airspeed.tolist(),
            "force_G_N": self.force_G.tolist(),
            "formulation": "body-frame",
            "inertial_frame": self.inertial_frame,
            "trim": self.trim_values,
        }

    @property
    def beta(self) -> NDArray[np.float64]:
        return self.rigid_velocity

    @property
    def chi(self) -> NDArray[np.float64]:
        return self.quaternion

    @property
    def tip_displacement_A(self) -> NDArray[np.float64]:
        return self.tip_displacement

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


def pitch_attitude(theta: float) -> NDArray:
    """Quaternion chi of C_GA = R_y(theta): x_A aft and tilted down by theta (nose up)."""
    c, s = np.cos(theta), np.sin(theta)
    return rot_to_quat(np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]))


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


def earth_frame_view(state: BodyFrameState, uv: UVLMState, shift_G: NDArray):
    """The beam (BeamState) and the lattices and wakes (an object with the UVLMState fields
    ``grids``, ``gamma``, ``wakes``) in the earth frame: x_earth = pos_G + shift_G + C_GA x_A,
    rotations C_GA R (for a VTK series of the aircraft flying through the air)."""
    from types import SimpleNamespace

    from flexwing.aero.lattice import moved
    from flexwing.aero.system import Wake
    from flexwing.structure.rotations import rot_to_crv

    C = state.C_GA
    origin = np.asarray(state.pos_G, float) + np.asarray(shift_G, float)

    def earth(p: NDArray) -> NDArray:
        return origin + np.asarray(p, float) @ C.T

    eta = state.eta
    psi = np.stack([rot_to_crv(C @ R) for R in eta.R])
    beam = BeamState(earth(eta.pos_A), psi)
    grids = tuple(moved(g, earth(g.zeta_A), g.zeta_dot_A @ C.T) for g in uv.grids)
    wakes = [Wake(earth(w.zeta_A), w.gamma, w.mirror) for w in uv.wakes]
    return beam, SimpleNamespace(grids=grids, gamma=uv.gamma, wakes=wakes)


def _thrust_load(n_dof: int, node: int, thrust_N: float) -> NDArray:
    """Thrust along -x_A at the reference node, fixed in A (as coupling.trim)."""
    f = np.zeros(n_dof)
    f[6 * node] = -float(thrust_N)
    return f


# the per-step records streamed to HDF5 (coupling.history): name -> trailing shape
BODY_RECORDS = {
    "time_s": (),
    "beta": (6,),
    "quaternion": (4,),
    "euler_deg": (3,),
    "cg_pos_G": (3,),
    "frame_pos_G": (3,),
    **LOAD_RECORDS,
}


def gust_wind_G(spec: GustSpec, points0_G: NDArray, frame_velocity_G: NDArray) -> WindField:
    """A named gust frozen in the air mass, for flight along -x_G: the profile of ``spec`` at
    s = x0 - x_earth (x_earth = x_G + frame_velocity_G t the earth-fixed abscissa; x0 default
    the most upstream lattice point at t = 0, so the front meets the leading edge at t = 0+),
    along ``spec.direction_A`` read in G (default (0, 0, 1): an upward gust)."""
    x0 = float(np.min(points0_G[:, 0])) if spec.x0 is None else float(spec.x0)
    unit = replace(spec, x0=0.0)
    gust = unit.flow(np.array([1.0, 0.0, 0.0]), ())  # s = 0 + 1 * 0 - p . x_G
    v_frame = np.asarray(frame_velocity_G, float)

    def wind(points_G: NDArray, t: float) -> NDArray:
        x_earth = np.asarray(points_G, float) + v_frame * t
        return gust(x_earth - [x0, 0.0, 0.0], 0.0) - gust.V_inf_A

    return wind


def simulate_free_flight_aeroelastic(
    aircraft: Aircraft,
    t_end: float,
    dt: float | None = None,
    speed: float = 30.0,
    rho: float = 1.225,
    alpha_deg: float | None = None,
    initial: BodyFrameState | None = None,
    gravity: bool = True,
    *,
    control_history: Mapping[str, Callable[[float], float]] | None = None,
    thrust_N: float | None = None,
    trim_result: TrimResult | None = None,
    reference_node: int | None = None,
    inertial_frame: str = "trim",
    wind_G: WindField | None = None,
    gust: GustSpec | None = None,
    predictor: str = "velocity",
    progress: bool = False,
    on_step: Callable[[int, float, BodyFrameState, UVLMState], None] | None = None,
    run_tag: dict | None = None,
    **march: Any,
) -> FreeFlightAeroelasticResult:
    """Free flight of the flexible aircraft in the moving frame A, Eqs. (1)-(5) (module
    docstring), from t = 0 to ``t_end``.

    ``initial`` default: the trim (coupling.trim.trim at ``speed``, ``rho``; or ``trim_result``)
    with A attached at the trim's held node, pitch attitude alpha and the flight velocity;
    ``alpha_deg`` given (and no ``initial``, ``trim_result``): an untrimmed release, the
    undeformed aircraft in level flight at pitch attitude = incidence ``alpha_deg``.
    ``control_history`` name -> (t -> deflection, rad, TE down), default the trim
    elevon deflection held; ``thrust_N`` default the trim thrust (along -x_A at the reference
    node, fixed in A). ``gravity``: g = 9.81 m/s2 along -z_G. ``gust`` a named gust frozen in
    the air (``gust_wind_G``), or ``wind_G(points_G, t)`` any air-velocity field in G. ``dt``
    default the UVLM's c / (M V). ``inertial_frame`` 'trim' (G moving with the trimmed
    velocity) or 'earth' (module docstring). ``march``: the MarchSettings keywords (coupling,
    damping, UVLM options, monitors (displacements relative to A), files, resume).

    Long runs: ``out_h5`` streams the histories (BODY_RECORDS); on ``resume=True`` the trim is
    not recomputed (its values are in the checkpoint); the speed, step, density, damping,
    coupling, frames, gust, release incidence, monitors, control-surface names and ``run_tag``
    (JSON values describing inputs the checkpoint cannot compare, e.g. the CLI's control
    strings) must be the same. A step that does not converge raises ConvergenceError with the
    step, the residual history and the checkpoint of the last good state. ``progress``: a bar
    on stderr in simulated time with ETA.
    """
    ms = MarchSettings(**march)
    check_run(aircraft, ms.coupling, speed, rho, t_end)
    if inertial_frame not in ("earth", "trim"):
        raise CaseError("inertial_frame", inertial_frame, "'earth' or 'trim'")
    if gust is not None and wind_G is not None:
        raise CaseError("gust, wind_G", (gust, "a field"), "one of them, not both")
    s = aircraft.structure
    if not s.is_free:
        raise CaseError("structure.clamped_nodes", s.clamped_nodes, "none (free flight)")
    mons = run_monitors(aircraft, ms.monitors)
    ckpt, saved, dt = resume_point(ms.out_h5, ms.checkpoint_path, ms.resume, BODY_RECORDS, dt)

    check_controls(aircraft, control_history or {})

    # the start: a trim (computed, given, or saved in the checkpoint) or an untrimmed release
    tr = trim_result
    trim_info = saved["parameters"].get("trim") if saved is not None else None
    if saved is None and initial is None and tr is None and alpha_deg is None:
        tr = trim(aircraft, speed, rho)
    if tr is not None:
        speed, rho = tr.speed_ms, tr.rho
        trim_info = {"alpha_deg": float(tr.alpha_deg), "elevon_deg": float(tr.elevon_deg),
                     "thrust_N": float(tr.thrust_N), "elevons": list(tr.elevons)}  # fmt: skip
    start = "trim" if trim_info else ("initial" if initial is not None else "release")
    ref = 0 if trim_info and reference_node is None else reference_node
    ref = default_reference_node(s) if ref is None else int(ref)
    path_G = -speed * np.array([1.0, 0.0, 0.0])  # level flight along -x_G (x_A aft)
    frame_velocity_G = path_G if inertial_frame == "trim" else np.zeros(3)
    if saved is None and initial is None and tr is not None:
        initial = trimmed_initial_state(aircraft, tr, frame_velocity_G)
    elif saved is None and initial is None:  # untrimmed release: undeformed, at alpha_deg
        initial = level_flight_state(aircraft, speed, float(alpha_deg), frame_velocity_G)
    controls = dict(control_history or {})
    if trim_info:
        delta_trim = float(np.radians(trim_info["elevon_deg"]))
        for e in trim_info["elevons"]:
            controls.setdefault(e, lambda t: delta_trim)
    check_controls(aircraft, controls, "trim elevons")
    thrust = (trim_info["thrust_N"] if trim_info else 0.0) if thrust_N is None else float(thrust_N)

    # aerodynamics in A, Eq. (1)
    opts = air_options(ms.uvlm_options, rho)
    deflect0 = {k: float(f(0.0)) for k, f in controls.items()}
    grids_ref = aircraft_grids(aircraft, deflections=deflect0 or None)
    # frame A at t = 0 (on resume: rebuilt from the trim or release values, attitude only)
    first = initial
    if first is None:
        if alpha_deg is None and not trim_info:
            raise CaseError("alpha_deg", None, "the release incidence of the resumed run")
        alpha0 = trim_info["alpha_deg"] if trim_info else alpha_deg
        first = level_flight_state(aircraft, speed, float(alpha0), frame_velocity_G)
    if gust is not None:
        pts_G = np.concatenate(
            [first.pos_G + g.zeta_A.reshape(-1, 3) @ first.C_GA.T for g in grids_ref]
        )
        saved_gust = saved["parameters"].get("gust") if saved is not None else None
        x0 = saved_gust.get("x0") if isinstance(saved_gust, dict) else None
        if gust.x0 is None:
            gust = replace(gust, x0=float(np.min(pts_G[:, 0])) if x0 is None else x0)
        wind_G = gust_wind_G(gust, pts_G, frame_velocity_G)
    flow = FrameFlow(-frame_velocity_G, wind_G)
    flow.set(0.0, first)
    # structure in A, attached at the reference node; thrust and gravity
    run = coupled_run(
        aircraft, flow, dt, opts, speed, wind_axes(flow(np.zeros((1, 3)), 0.0)[0])[2], controls,
        attached_dofs_free(s, ref), ms, mons, predictor=predictor, flow_frame=flow,
        grav=FrameGravity(np.array([0.0, 0.0, -G]) if gravity else None),
        frame_velocity_G=frame_velocity_G,
    )  # fmt: skip
    run.cp.f_dead = _thrust_load(s.n_dof, ref, thrust)
    params = run_parameters(
        aircraft, controls, speed, run.dt, rho, ms, gust, opts, formulation="body-frame",
        inertial_frame=inertial_frame,
        start=start, gravity=bool(gravity), thrust_N=float(thrust),
        reference_node=int(ref), trim=trim_info,
        alpha_deg=None if trim_info or alpha_deg is None else float(alpha_deg),
        monitors=dict(mons), controls=sorted(control_history or {}),
        wind_G="a user field" if wind_G is not None and gust is None else None,
    ) | dict(run_tag or {})  # fmt: skip
    plan = MarchFiles(ms.out_h5, ckpt, BODY_RECORDS, params, ms.checkpoint_every, ms.flush_every)
    flight = dict(trim=tr, inertial_frame=inertial_frame, frame_velocity_G=frame_velocity_G,
                  trim_values=trim_info)  # fmt: skip
    return run_coupled(
        run, plan, saved, lambda: initial, t_end, "free-flight", f"{ms.coupling}, body frame",
        on_step, progress, lambda rows, m: _flight_result(run, rows, m, speed, flight),
    )  # fmt: skip


def _flight_result(run, rows, m, speed, flight: dict) -> FreeFlightAeroelasticResult:
    """A coupled run's histories (coupling.dynamic.history_fields) and the flight rows."""
    h = history_fields(run, rows, m, BODY_RECORDS, speed)
    col = {k: np.asarray([r[k] for r in rows]) for k in ("euler_deg", "cg_pos_G", "frame_pos_G")}
    force_G = np.einsum("tij,tj->ti", quat_to_rot_many(h["quaternion"]), h["force_A"])
    return FreeFlightAeroelasticResult(**h, **col, force_G=force_G, **flight)
