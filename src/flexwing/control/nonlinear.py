"""The controller in the nonlinear free-flight simulation (issue 15, item 4; first slice).

``simulate_closed_loop`` runs ``coupling.body_frame_dynamic.simulate_free_flight_aeroelastic``
from the trim with the controller in the loop through the simulation's own hooks: the
controller runs at its own sample rate: when its dt_c is N run steps dt (an integer N, to 1e-9
relative) the sensors are read from the nonlinear state and the controller advances at the
controller instants t = k dt_c only (``on_step`` of every N-th step), its command held between
(zero-order hold); a dt_c that is no integer multiple of the run's step keeps the emulation:
the controller re-sampled to dt by Tustin (control/controller.py) advances every step (the
history's ``controller_rate`` says which: "own" or "re-sampled"). Every run step the held
command goes through the servo (Eq. P1 of control/plant.py, its exact step at dt) with the
actuator's rate and position limits applied, and the servo's trajectory over the next step is
the run's deflection history (``control_history``:
trim deflection + servo output at t, under the command held over the step; its time derivative
is the run's hinge rate, the delta_dot of Eq. P2, as in the linear plant).

Sensors from the nonlinear state (frame A attached at the trim's reference node, the centre
node; G inertial, z up):
  ``q``: omega_A,y plus the rotation rate of the centre node relative to A (nose up);
  ``az_<f>`` / ``az_left_<f>``: the backward difference over the controller's sample interval
  dt_c (a step when N = 1; the plant row's definition at dt_c) of the vertical inertial
  velocity of the wing node, z of C_GA (v_A + omega_A x x_A + xdot_A);
  ``root_mx``: the right wing-root bending moment about x_A, the element's internal force at the
  root section (``linear.signals.section_resultant``, of which the plant's row is the
  derivative, ``root_load_output``), less its value at the trim;
  ``az_cg``: the backward difference over dt_c of the vertical inertial velocity of the CoG,
  z of C_GA (v_A + omega_A x c_A + R_t^T M eta_dot / m), c_A and the momentum map at the trim.
  ``tip_uz``: the right tip's vertical elastic deflection, z of the displacement from the trim
  (translations, and the spins of the rotations) less its mass-weighted rigid-body part,
  u - R_r (R_r^T M R_r)^-1 R_r^T M u (R_r the rigid modes, M the mass matrix, at the trim):
  the plant's row is z of the elastic modes, which are mass-orthogonal to the rigid ones, so
  the two agree to first order whatever node frame A is attached to.
At the trim every sensor reads 0, so the controller works on the perturbation, as designed.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from flexwing.control.controller import Controller
from flexwing.control.plant import SENSOR_UNITS, Actuator, root_element, sensor_kind, wing_node
from flexwing.errors import CaseError
from flexwing.linear.signals import section_resultant
from flexwing.model.parts import Aircraft
from flexwing.structure.assembly import mass_matrix
from flexwing.structure.mass import mass_properties
from flexwing.structure.modal import rigid_body_modes
from flexwing.structure.rotations import rot_to_crv

NONLINEAR_SENSORS = "q, az_cg, az_<f>, az_left_<f>, root_mx, tip_uz"


@dataclass
class LoopHistory:
    """Per step: time, sensors, commands and deflections (rad, about the trim), per actuator."""

    time_s: list[float] = field(default_factory=list)
    sensors: list[NDArray] = field(default_factory=list)
    commands: list[NDArray] = field(default_factory=list)
    deflections: list[NDArray] = field(default_factory=list)
    controller_rate: str = "re-sampled"  # "own": at its dt_c, held between; or by Tustin at dt
    controller_dt_s: float = float("nan")

    def arrays(self) -> dict[str, NDArray]:
        return {
            "controller_rate": np.array(self.controller_rate),
            "controller_dt_s": np.array(self.controller_dt_s),
            "time_s": np.array(self.time_s),
            "sensors": np.array(self.sensors),
            "commands": np.array(self.commands),
            "deflections": np.array(self.deflections),
        }


def zero_like(ctrl: Controller, sensors: list[str] | None = None) -> Controller:
    """c = 0 from the same (or the given) sensors to the same actuators: the open loop of a
    run with the same servo (or a reader of ``sensors``)."""
    sensors = list(ctrl.input_names if sensors is None else sensors)
    ns, na = len(sensors), len(ctrl.output_names)
    Z = np.zeros
    outs = list(ctrl.output_names)
    return Controller(Z((0, 0)), Z((0, ns)), Z((na, 0)), Z((na, ns)), ctrl.dt, sensors, outs,
                      "zero", dict(ctrl.info))  # fmt: skip


def linear_closed_loop_roots(
    model, aircraft: Aircraft, ctrl: Controller, speed: float, rho: float = 1.225
) -> NDArray:
    """Continuous roots (1/s) of the full-order linear closed loop at ``speed`` (Eq. L1 of
    control/closed_loop.py; the lifted loop, Eq. L4, when the controller's dt is N > 1 plant
    steps, as the nonlinear run holds it), the prediction a nonlinear run is compared with; the
    plant's neutral roots at z = 0 (pure delays) dropped."""
    from flexwing.control.closed_loop import closed_loop_matrices, own_rate_plant
    from flexwing.control.plant import control_plant

    acts = [Actuator.from_dict(a) for a in ctrl.info["actuators"]]
    plant = control_plant(model, aircraft, speed, rho, acts, list(ctrl.input_names))
    plant = own_rate_plant(plant, ctrl)
    z = np.linalg.eigvals(closed_loop_matrices(plant, ctrl)[0]).astype(complex)
    z = z[np.abs(z) > 1e-300]
    return np.log(z) / plant.dt


def check_loop_sensors(ctrl: Controller) -> None:
    """Every sensor of ``ctrl`` is one read from the nonlinear state, else a one-line error."""
    for s in ctrl.input_names:
        if not (s in ("q", "root_mx", "tip_uz") or s.startswith("az_")):
            raise CaseError(
                "controller sensor", s, f"one read from the nonlinear state: {NONLINEAR_SENSORS}"
            )
    if "actuators" not in ctrl.info:
        raise CaseError("controller info", sorted(ctrl.info), "the actuators it commands")


class ControllerInTheLoop:
    """The controller, the servo states and the sensor memory of one nonlinear run."""

    def __init__(self, aircraft: Aircraft, ctrl: Controller, dt: float, pulse=None) -> None:
        check_loop_sensors(ctrl)
        self.aircraft = aircraft
        self.acts = [Actuator.from_dict(a) for a in ctrl.info["actuators"]]
        self.names = list(ctrl.input_names)
        N = ctrl.rate_ratio(dt)
        if N is not None and N > 1:  # its own rate: every N-th step, the command held between
            self.Ak, self.Bk, self.Ck, self.Dk = ctrl.A, ctrl.B, ctrl.C, ctrl.D
        else:  # N = 1 (as designed) or no integer ratio: the Tustin emulation at dt
            self.Ak, self.Bk, self.Ck, self.Dk = ctrl.resampled(dt)
        self.every = N or 1
        self.controller_rate = "own" if N is not None else "re-sampled"
        self.dt = dt
        self.dt_c = self.every * dt  # the controller's sample interval in the run
        self.y = np.zeros(len(ctrl.input_names))  # the last sampled sensors
        self.xk = np.zeros(ctrl.order)
        self.delta = np.zeros(len(self.acts))
        self.command = np.zeros(len(self.acts))
        self.pulse = pulse or (lambda t: np.zeros(len(self.acts)))
        self.centre = int(np.asarray(aircraft.surfaces[0].nodes)[0])
        self.nodes = {
            s: wing_node(aircraft, 1 if s.startswith("az_left_") else 0, float(s.rsplit("_", 1)[1]))
            for s in self.names
            if s.startswith("az_") and s != "az_cg"
        }
        self.v_prev: dict[str, float] = {}
        self.root = root_element(aircraft) if "root_mx" in self.names else None
        self.root_mx_trim: float | None = None
        self.cg: tuple[NDArray, NDArray] | None = None
        self.tip = wing_node(aircraft, 0, 1.0) if "tip_uz" in self.names else None
        self.elastic: tuple | None = None  # trim state, rigid modes, mass-weighted left inverse
        self.segments: list[ServoStep] = []
        self.t0s: list[float] = []  # segment start times, for bisection
        self.history = LoopHistory(controller_rate=self.controller_rate, controller_dt_s=self.dt_c)

    def sensors(self, state) -> NDArray:
        """The sensor readings of the nonlinear state (module docstring)."""
        v_A, w_A = state.beta[:3], state.beta[3:]
        C = state.C_GA
        out = []
        for s in self.names:
            if s == "q":
                out.append(w_A[1] + state.eta_dot[6 * self.centre + 4])
                continue
            if s == "root_mx":
                out.append(self.root_mx(state))
                continue
            if s == "tip_uz":
                out.append(self.tip_uz(state))
                continue
            if s == "az_cg":
                v_G = C @ self.cg_velocity_A(state)
            else:
                n, x_A = self.nodes[s], state.eta.pos_A[self.nodes[s]]
                v_G = C @ (v_A + np.cross(w_A, x_A) + state.eta_dot[6 * n : 6 * n + 3])
            v_prev = self.v_prev.get(s, v_G[2])
            self.v_prev[s] = v_G[2]
            out.append((v_G[2] - v_prev) / self.dt_c)  # over the controller's interval
        return np.array(out)

    def cg_velocity_A(self, state) -> NDArray:
        """Inertial velocity of the centre of mass in A: v_A + omega_A x c_A + c_dot_A, c_dot_A
        the relative momentum over the mass, R_t^T M eta_dot / m (R_t the rigid translations,
        M the mass matrix), both at the trim (the first state read): first order in the
        perturbation, as the plant's az_cg row."""
        if self.cg is None:
            st = self.aircraft.structure
            mp = mass_properties(self.aircraft, state.eta)
            R_t = rigid_body_modes(st, state.eta)[:, :3]
            self.cg = (mp.cg_A, (mass_matrix(st, state.eta) @ R_t).T / mp.mass_kg)
        cg_A, momentum = self.cg
        v_A, w_A = state.beta[:3], state.beta[3:]
        return v_A + np.cross(w_A, cg_A) + momentum @ state.eta_dot

    def root_mx(self, state) -> float:
        """Right wing-root M_x (frame A) of the beam's internal forces less the trim's (the
        first state read: the run starts at the trim)."""
        st = self.aircraft.structure
        mx = float(section_resultant(st, state.eta, *self.root, "A")[3])
        if self.root_mx_trim is None:
            self.root_mx_trim = mx
        return mx - self.root_mx_trim

    def tip_uz(self, state) -> float:
        """Right-tip vertical elastic deflection from the trim (the first state read): z of the
        displacement less its mass-weighted rigid-body part (module docstring)."""
        if self.elastic is None:
            st = self.aircraft.structure
            R_r = rigid_body_modes(st, state.eta)
            MR = mass_matrix(st, state.eta) @ R_r
            self.elastic = (state.eta, R_r, np.linalg.solve(R_r.T @ MR, MR.T))
        trim, R_r, left = self.elastic
        u = beam_increment(trim, state.eta)
        u_el = u - R_r @ (left @ u)
        return float(u_el[6 * self.tip + 2])

    def samples(self, t: float) -> bool:
        """t is a controller instant k dt_c (every ``every``-th step; the first call too)."""
        return not self.history.time_s or round(t / self.dt) % self.every == 0

    def on_step(self, k: int, t: float, state, uv) -> None:
        """At a controller instant read the sensors and advance the controller, else hold its
        command (zero-order hold); the limited servo (Eq. P1) every step."""
        if self.samples(t):
            y = self.y = self.sensors(state)
            c = self.Ck @ self.xk + self.Dk @ y + self.pulse(t)
            self.xk = self.Ak @ self.xk + self.Bk @ y
        else:
            y, c = self.y, self.command
        start = self.delta.copy()
        exact = np.ones(len(self.acts), bool)
        for j, act in enumerate(self.acts):
            a = np.exp(-2 * np.pi * act.bandwidth_hz * self.dt)
            step = (1 - a) * (c[j] - self.delta[j])
            max_step = np.radians(act.max_rate_deg_s) * self.dt
            lim = np.radians(act.max_deflection_deg)
            self.delta[j] = np.clip(self.delta[j] + np.clip(step, -max_step, max_step), -lim, lim)
            exact[j] = abs(self.delta[j] - start[j] - step) <= 1e-15 * (1 + abs(step))
        self.segments.append(ServoStep(t, self.dt, start, self.delta.copy(), c.copy(), exact))
        self.t0s.append(t)
        self.command = c
        h = self.history
        h.time_s.append(t)
        h.sensors.append(y)
        h.commands.append(c.copy())
        h.deflections.append(self.delta.copy())

    def deflection(self, j: int, t: float) -> float:
        """Servo output of actuator j at time t: within the step from t_k the servo's own
        trajectory (Eq. P1 in continuous time), beyond the last step its continuation."""
        if not self.segments or t < self.segments[0].t0 - 1e-9 * self.dt:
            return 0.0
        i = bisect.bisect_right(self.t0s, t + 1e-9 * self.dt) - 1
        return self.segments[max(i, 0)].at(j, t, self.acts[j])

    def control_history(self, trim_elevons: tuple[str, ...], trim_delta: float) -> dict:
        """name -> (t -> deflection): the trim deflection plus the servo output at t (a real
        history: the run's hinge rates are its time derivative, the delta_dot of Eq. P2)."""
        out = {}
        for j, act in enumerate(self.acts):
            for s in act.surfaces:
                base = trim_delta if s in trim_elevons else 0.0
                out[s] = lambda t, j=j, base=base: base + self.deflection(j, t)
        return out


def beam_increment(ref, state) -> NDArray:
    """(6N,) increment from BeamState ``ref`` to ``state``: translations and the spins of
    R R_ref^T (the inverse of BeamState.updated)."""
    spin = rot_to_crv(state.R @ np.transpose(ref.R, (0, 2, 1)))
    return np.concatenate([state.pos_A - ref.pos_A, spin], axis=1).ravel()


@dataclass(frozen=True)
class ServoStep:
    """The servo over one step from ``t0``: from ``start`` towards the held command ``c``,
    reaching ``end`` at t0 + dt; the exponential of Eq. P1 where no limit acts (``exact``), else
    the straight ramp the limited step takes."""

    t0: float
    dt: float
    start: NDArray
    end: NDArray
    c: NDArray
    exact: NDArray

    def at(self, j: int, t: float, act: Actuator) -> float:
        tau = t - self.t0
        if self.exact[j]:
            w = 2 * np.pi * act.bandwidth_hz
            return float(self.c[j] + (self.start[j] - self.c[j]) * np.exp(-w * tau))
        return float(self.start[j] + (self.end[j] - self.start[j]) * tau / self.dt)


def simulate_closed_loop(
    aircraft: Aircraft,
    ctrl: Controller | None,
    speed: float,
    t_end: float,
    rho: float = 1.225,
    pulse_deg: float = 0.0,
    pulse_s: float = 0.05,
    **kw,
):
    """The nonlinear free flight from the trim at ``speed`` with ``ctrl`` in the loop (None:
    open loop with the same servo), a command pulse of ``pulse_deg`` for ``pulse_s`` on every
    actuator; returns (FreeFlightAeroelasticResult, LoopHistory arrays)."""
    from flexwing.coupling.body_frame_dynamic import simulate_free_flight_aeroelastic
    from flexwing.coupling.trim import trim

    if ctrl is None:
        raise CaseError("controller", None, "a Controller (a zero gain for the open loop)")
    check_loop_sensors(ctrl)
    dt = kw.pop("dt", None) or _default_dt(aircraft, speed)
    amp = np.radians(pulse_deg)
    tr = kw.pop("trim_result", None) or trim(aircraft, speed, rho)  # after the checks
    loop, hist = closed_loop_hooks(
        aircraft,
        ctrl,
        dt,
        tr,
        lambda t: np.full(len(ctrl.output_names), amp if t <= pulse_s else 0.0),
    )
    res = simulate_free_flight_aeroelastic(
        aircraft,
        t_end,
        dt=dt,
        speed=speed,
        rho=rho,
        trim_result=tr,
        control_history=hist,
        on_step=loop.on_step,
        **kw,
    )
    return res, loop.history.arrays()


def closed_loop_hooks(
    aircraft: Aircraft, ctrl: Controller, dt: float, trim_result, pulse=None
) -> tuple[ControllerInTheLoop, dict]:
    """The loop of one run from ``trim_result`` at step ``dt`` and its ``control_history``
    (the trim deflection plus the servo output): pass ``loop.on_step`` as the run's on_step."""
    loop = ControllerInTheLoop(aircraft, ctrl, dt, pulse)
    tr = trim_result
    return loop, loop.control_history(tuple(tr.elevons), float(np.radians(tr.elevon_deg)))


def loop_datasets(ctrl: Controller, arrays: dict[str, NDArray]) -> dict[str, tuple[NDArray, dict]]:
    """The loop histories as named datasets with their attributes (units, column names; the
    commands' ``controller_rate``, "own" or "re-sampled", and ``controller_dt_s``)."""
    rate = {k: arrays[k].item() for k in ("controller_rate", "controller_dt_s") if k in arrays}
    units = ctrl.info.get("sensor_units") or [
        SENSOR_UNITS[sensor_kind(s)] for s in ctrl.input_names
    ]
    acts = [a["name"] for a in ctrl.info["actuators"]]
    n = len(arrays["time_s"])
    return {
        "time_s": (arrays["time_s"], {"units": "s"}),
        "sensors": (
            arrays["sensors"].reshape(n, -1),
            {"units": list(units), "names": list(ctrl.input_names)},
        ),
        "commands": (
            arrays["commands"].reshape(n, -1),
            {"units": "rad", "names": acts, **rate},
        ),
        "deflections": (
            arrays["deflections"].reshape(n, -1),
            {
                "units": "rad",
                "names": acts,
                "about": "trim; row k: the servo at t_k+1 from row k's command",
            },
        ),
    }


def _default_dt(aircraft: Aircraft, speed: float) -> float:
    """The UVLM's default step c / (M V) (the root chord over the chordwise panels)."""
    s = aircraft.surfaces[0]
    return float(np.max(s.chord)) / (int(s.m_chordwise) * speed)
