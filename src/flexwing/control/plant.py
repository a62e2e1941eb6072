"""The free-flight linear model as a control plant: named sensors and actuators (issue 15, item 1).

Plant. The coupled model of Eq. (9) at speed V (``CoupledModel.state_space(V, rho, controls)``,
x = (Gamma, Gamma*, Gamma_dot[, Gamma_prev], q, qd, ...), inputs at step k + 1) with

* actuators: each drives a group of control surfaces with one deflection (e.g. the symmetric
  outboard elevons ``right_outboard2+left_outboard2+...``), through a first-order servo
  delta_dot = omega_a (c - delta), omega_a = 2 pi ``bandwidth_hz``, exact under a zero-order
  hold of the command c over a step:

      delta_{k+1} = a delta_k + (1 - a) c_k,   a = exp(-omega_a dt),                     (P1)
      delta_dot_{k+1} = omega_a (c_k - delta_{k+1}) = omega_a a (c_k - delta_k),           (P2)

  and (P1, P2) enter the model's (delta, delta_dot) inputs: one state delta per actuator. The
  position and rate limits are stated on the actuator (default +/-10 deg, +/-100 deg/s, the
  issue's figures) and checked on the closed-loop demand; the linear plant does not clip.
* a disturbance input ``w_gust``: a vertical gust (m/s, up) uniform over the lattice (the sum
  of the model's z gust columns), used as the Kalman filter's process noise direction;
* sensors (outputs, strictly proper: no feedthrough):
  ``q``: pitch rate (rad/s, nose up) of the centre node (a gyro on the centre line);
  ``az_cg``: vertical acceleration (m/s^2, up) of the centre of mass (rigid coordinates);
  ``az_<f>`` / ``az_left_<f>``: vertical acceleration of the right / left wing node at span
  fraction f (0 root, 1 tip); ``root_mx``: right wing-root bending moment about x (N m,
  frame A, ``signals.root_load_output``); ``tip_uz``: right tip deflection (m, up) of the
  elastic modes (relative to the rigid body, as a strain-gauge or camera measures it).
  An acceleration is the backward difference (v_k - v_{k-1}) / dt of the node velocity
  (one state v_{k-1} per acceleration sensor): what a sampled accelerometer integrates over a
  step, first order in dt.

Frame A: x aft, z up (flight-dynamics axes diag(-1, 1, -1)): pitch rate nose up is +omega_y.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from flexwing.errors import CaseError
from flexwing.linear.assemble import CoupledModel
from flexwing.linear.signals import (
    control_surface_names,
    node_displacement_output,
    root_load_output,
)
from flexwing.linear.statespace import DiscreteStateSpace
from flexwing.model.parts import Aircraft
from flexwing.structure.assembly import reference_state
from flexwing.structure.mass import mass_properties
from flexwing.structure.modal import rigid_body_modes

DEFAULT_BANDWIDTH_HZ = 20.0  # servo bandwidth: 5x the SFW's BFF (3.6 Hz), a small UAV servo
DEFAULT_MAX_DEFLECTION_DEG = 10.0
DEFAULT_MAX_RATE_DEG_S = 100.0
SENSOR_FORMS = "q, az_cg, az_<span fraction>, az_left_<span fraction>, root_mx, tip_uz"
DEFAULT_SENSORS = ("q", "az_cg", "az_0.9", "az_left_0.9")
SENSOR_UNITS = {"q": "rad/s", "az": "m/s^2", "root_mx": "N m", "tip_uz": "m"}
OUTBOARD = ("outboard1", "outboard2", "outboard3")


@dataclass(frozen=True)
class Actuator:
    """One command driving the control ``surfaces`` with the same deflection (rad), through a
    first-order servo of ``bandwidth_hz`` (Eq. P1), within the stated limits."""

    name: str
    surfaces: tuple[str, ...]
    bandwidth_hz: float = DEFAULT_BANDWIDTH_HZ
    max_deflection_deg: float = DEFAULT_MAX_DEFLECTION_DEG
    max_rate_deg_s: float = DEFAULT_MAX_RATE_DEG_S

    @classmethod
    def from_dict(cls, d: dict) -> Actuator:
        """The actuator of ``to_dict`` (a controller's info)."""
        return cls(**{k: (tuple(v) if k == "surfaces" else v) for k, v in d.items()})

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "surfaces": list(self.surfaces),
            "bandwidth_hz": self.bandwidth_hz,
            "max_deflection_deg": self.max_deflection_deg,
            "max_rate_deg_s": self.max_rate_deg_s,
        }


def actuator_defaults(aircraft: Aircraft) -> dict:
    """Servo bandwidth and limits of the case (``parameters`` keys ``actuator_bandwidth_hz``,
    ``actuator_max_deflection_deg``, ``actuator_max_rate_deg_s``), else the defaults."""
    p = aircraft.parameters
    return {
        "bandwidth_hz": float(p.get("actuator_bandwidth_hz", DEFAULT_BANDWIDTH_HZ)),
        "max_deflection_deg": float(
            p.get("actuator_max_deflection_deg", DEFAULT_MAX_DEFLECTION_DEG)
        ),
        "max_rate_deg_s": float(p.get("actuator_max_rate_deg_s", DEFAULT_MAX_RATE_DEG_S)),
    }


def parse_actuators(aircraft: Aircraft, text: str | None) -> list[Actuator]:
    """'a+b,c' -> actuators [a and b together, c] (control-surface names; 'outboard' = every
    outboard elevon of both wings, the symmetric default); refused before any work."""
    known = control_surface_names(aircraft)
    groups = [g.strip() for g in (text or "outboard").split(",") if g.strip()]
    if not groups:
        raise CaseError("--actuators", text, "control surfaces, '+' within a group, ',' between")
    out = []
    for g in groups:
        if g == "outboard":
            names = tuple(n for n in known if n.split("_", 1)[-1] in OUTBOARD)
        else:
            names = tuple(s.strip() for s in g.split("+"))
        for n in names:
            if n not in known:
                raise CaseError("--actuators", n, f"control surfaces of {aircraft.name}: {known}")
        if not names:
            raise CaseError("--actuators", g, f"control surfaces of {aircraft.name}: {known}")
        out.append(Actuator(g, names, **actuator_defaults(aircraft)))
    return out


def parse_sensors(text: str | None) -> list[str]:
    """'q,az_cg,az_0.9' -> sensor names (forms: ``SENSOR_FORMS``), refused before any work."""
    names = [s.strip() for s in (text or ",".join(DEFAULT_SENSORS)).split(",") if s.strip()]
    for s in names:
        m = re.fullmatch(r"az_(?:left_)?([0-9.]+)", s)
        if s in ("q", "az_cg", "root_mx", "tip_uz"):
            continue
        if m is None or not _is_fraction(m.group(1)):
            raise CaseError("--sensors", s, SENSOR_FORMS + " (span fraction in [0, 1])")
    if len(set(names)) != len(names) or not names:
        raise CaseError("--sensors", text, "distinct sensor names")
    return names


def _is_fraction(text: str) -> bool:
    try:
        return 0.0 <= float(text) <= 1.0
    except ValueError:
        return False


@dataclass
class SensorRows:
    """Sensor rows on (q, qd): displacement-type C_q (on q) or rate-type C_v (on qd), and
    whether the sensor is the backward difference of its rate row (an acceleration)."""

    names: list[str]
    Cq: NDArray
    Cv: NDArray
    accel: NDArray  # bool per sensor
    units: list[str] = field(default_factory=list)


def wing_node(aircraft: Aircraft, side: int, frac: float) -> int:
    nodes = np.asarray(aircraft.surfaces[side].nodes)
    return int(nodes[int(round(frac * (len(nodes) - 1)))])


def root_element(aircraft: Aircraft) -> tuple[int, int]:
    """(element, end) of the right wing's root section (its first two stations)."""
    st, nodes = aircraft.structure, np.asarray(aircraft.surfaces[0].nodes)
    pair = (st.elements == nodes[0]) | (st.elements == nodes[1])
    e = int(np.nonzero(pair.all(axis=1))[0][0])
    return e, 1 if st.elements[e, 0] == nodes[0] else 2


def sensor_rows(model: CoupledModel, aircraft: Aircraft, names: list[str]) -> SensorRows:
    """The rows of every sensor of ``names`` on (q, qd) (module docstring)."""
    st, Phi, n = aircraft.structure, model.beam.Phi, model.n
    state = model.state if model.state is not None else reference_state(st)
    Cq, Cv = np.zeros((len(names), n)), np.zeros((len(names), n))
    for i, s in enumerate(names):
        if s == "q":
            centre = int(np.asarray(aircraft.surfaces[0].nodes)[0])
            Cv[i] = Phi[6 * centre + 4]  # omega_y of the centre node: nose up in frame A
        elif s == "az_cg":
            Cv[i] = _cg_heave_row(model, aircraft, state)
        elif s.startswith("az_"):
            side = 1 if s.startswith("az_left_") else 0
            node = wing_node(aircraft, side, float(s.rsplit("_", 1)[1]))
            Cv[i] = node_displacement_output(st, Phi, node)[2]
        elif s == "root_mx":
            e, end = root_element(aircraft)
            Cq[i] = root_load_output(st, state, Phi, e, end, "A")[3]
        elif s == "tip_uz":
            Cq[i] = node_displacement_output(st, Phi, wing_node(aircraft, 0, 1.0))[2]
            Cq[i, : 6 if st.is_free else 0] = 0.0  # elastic deflection: relative to the body
        else:
            parse_sensors(s)  # raises the one-line error
    kinds = [sensor_kind(s) for s in names]
    accel = np.array([k == "az" for k in kinds], bool)
    return SensorRows(list(names), Cq, Cv, accel, [SENSOR_UNITS[k] for k in kinds])


def sensor_kind(name: str) -> str:
    """'q', 'az' (any accelerometer), 'root_mx' or 'tip_uz'."""
    return "az" if name.startswith("az_") else name


def _cg_heave_row(model: CoupledModel, aircraft: Aircraft, state) -> NDArray:
    """Row on q of the vertical CoG translation: d = d_O - [c x] phi of the rigid coordinates
    (linear/flight_states.py), elastic modes being mass-orthogonal to it."""
    st = aircraft.structure
    row = np.zeros(model.n)
    if not st.is_free:
        return row
    R_O = rigid_body_modes(st, state)
    C = np.linalg.lstsq(R_O, model.beam.Phi[:, :6], rcond=None)[0]  # (d_O, phi) = C q_r
    c = mass_properties(aircraft, state).cg_A
    # z of d_O + phi x c = d_O,z + phi_x c_y - phi_y c_x
    row[:6] = C[2] + c[1] * C[3] - c[0] * C[4]
    return row


def control_plant(
    model: CoupledModel,
    aircraft: Aircraft,
    V: float,
    rho: float,
    actuators: list[Actuator],
    sensors: list[str],
) -> DiscreteStateSpace:
    """The plant at speed V: states (model states, delta per actuator, v_{k-1} per acceleration
    sensor), inputs (commands c_<actuator> (rad), w_gust (m/s)), outputs (sensors, then
    delta_<actuator>) (module docstring, Eqs. P1-P2)."""
    surfaces = sorted({s for a in actuators for s in a.surfaces}, key=str)
    ss = model.state_space(float(V), rho, controls=surfaces)
    dt, N, na = ss.dt, ss.n_states, len(actuators)
    col = {name: i for i, name in enumerate(ss.input_names)}
    Bz = ss.B[:, [i for name, i in col.items() if name.startswith("gust_z_")]].sum(axis=1)
    rows = sensor_rows(model, aircraft, sensors)
    q0, n = int(ss.info["n_aero_states"]), model.n
    Cs = np.zeros((len(sensors), N))
    Cs[:, q0 : q0 + n] = rows.Cq
    Cs[:, q0 + n : q0 + 2 * n] = rows.Cv
    ia = np.nonzero(rows.accel)[0]
    nv = len(ia)
    M = N + na + nv
    A, B, C = np.zeros((M, M)), np.zeros((M, na + 1)), np.zeros((len(sensors) + na, M))
    A[:N, :N] = ss.A
    B[:N, na] = Bz
    for j, act in enumerate(actuators):
        w = 2 * np.pi * act.bandwidth_hz
        a = np.exp(-w * dt)
        Bd = sum(ss.B[:, col[f"delta_{s}"]] for s in act.surfaces)
        Bdd = sum(ss.B[:, col[f"delta_dot_{s}"]] for s in act.surfaces)
        A[:N, N + j] = a * Bd - w * a * Bdd  # Eqs. P1-P2 into the model's inputs
        B[:N, j] = (1 - a) * Bd + w * a * Bdd
        A[N + j, N + j] = a
        B[N + j, j] = 1 - a
        C[len(sensors) + j, N + j] = 1.0
    A[N + na :, :] = np.hstack([Cs[ia], np.zeros((nv, na + nv))])  # v_{k-1}' = C_v x
    C[: len(sensors), :N] = Cs
    C[ia, :N] /= dt
    C[ia, N + na + np.arange(nv)] = -1.0 / dt
    states = list(ss.state_names) + [f"delta_{a.name}" for a in actuators]
    states += [f"{sensors[i]}_vprev" for i in ia]
    info = {
        **ss.info,
        "n_model_states": N,
        "q_slice": [q0, q0 + n],
        "sensor_units": rows.units,
        "actuators": [a.to_dict() for a in actuators],
        "sensors": list(sensors),
    }
    return DiscreteStateSpace(
        A,
        B,
        C,
        np.zeros((C.shape[0], na + 1)),
        dt,
        states,
        [f"c_{a.name}" for a in actuators] + ["w_gust"],
        list(sensors) + [f"delta_{a.name}" for a in actuators],
        info,
    )
