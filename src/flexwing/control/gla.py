"""Gust-load alleviation on the free-flight linear model (issue 15, "Gust-load alleviation").

Design. An LQG of control/design.py on the plant at one speed below the BFF with the right
wing-root bending moment ``root_mx`` among the sensors and weighted ``mx_weight`` times in the
regulator's Q (``lqg(..., sensor_weights=...)``): the elevons trade the outboard lift for the
root moment; the Kalman filter's process noise is the uniform gust, as in every LQG here. The
design model's roots are shifted by exp(-NUDGE_RATE dt) first (``nudged``).

Gust response. A 1-cos vertical gust frozen in the air (``coupling.dynamic.GustSpec``, its
front at the most upstream lattice point at t = 0) enters the coupled model through its gust
inputs at the collocation points (``CoupledModel.state_space``: ``gust_z_i``, at step k + 1 the
gust at (k + 1) dt), the convected gust rather than the plant's uniform ``w_gust``:

    x_{k+1} = A_cl x_k + B_g w(colloc, (k + 1) dt),   y_k = C_cl x_k                      (G1)

with A_cl the closed loop of Eq. (L1) of control/closed_loop.py (or the open-loop plant with
its servo), B_g the model's gust columns padded with zeros on the servo, accelerometer and
controller states. The gust is sampled at the model's own collocation points in its own free
stream (along ``V_dir_A``: the incidence of a model about the trim, ``trim_gust_plant``).

Prediction of a nonlinear run. A run starts from the trim, so the linear response it is
compared with is that of the model about the same trim (``trim_gust_plant``: shape,
incidence, elevons, thrust; analysis/trimmed.py), whatever model the controller was designed
on: on the 10 x 4 SFW at 30 m/s the undeformed model overstates the peaks by 2-3 %.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from flexwing.control.closed_loop import closed_loop_matrices
from flexwing.control.controller import Controller
from flexwing.control.design import DesignModel, design_model, lqg
from flexwing.control.plant import Actuator, control_plant
from flexwing.coupling.dynamic import GustSpec
from flexwing.errors import CaseError
from flexwing.linear.assemble import CoupledModel
from flexwing.linear.statespace import DiscreteStateSpace
from flexwing.model.parts import Aircraft

GLA_SENSORS = ("q", "az_cg", "az_0.9", "az_left_0.9", "root_mx")
# 1/s: the design model's neutral rigid roots (attitude and height, z = 1 twice below the BFF)
# are moved to decay at this rate before the Riccati equations, whose QZ reordering fails on
# the double root on the unit circle (tiny SFW: at 0 and 0.01 1/s for rate weights 1e3-1e5,
# never at 0.1 or 1); a 10 s time constant, ten times the gust's 0.1-1 s
NUDGE_RATE = 0.1


def nudged(dm: DesignModel, rate: float) -> DesignModel:
    """The design model with A scaled by exp(-rate dt): every root decays ``rate`` faster."""
    ss = dm.ss
    A = np.exp(-rate * ss.dt) * ss.A
    ss = DiscreteStateSpace(A, ss.B, ss.C, ss.D, ss.dt, list(ss.state_names),
                            list(ss.input_names), list(ss.output_names), dict(ss.info))  # fmt: skip
    return DesignModel(ss, dm.n_full, dm.n_kept_exact, dm.n_balanced, dm.error_bound)


def gla_controller(
    model: CoupledModel,
    aircraft: Aircraft,
    speed_ms: float,
    actuators: list[Actuator],
    sensors: list[str] | tuple[str, ...] = GLA_SENSORS,
    rho: float = 1.225,
    mx_weight: float = 1e2,
    sensor_weights: dict[str, float] | None = None,
    **weights,
) -> Controller:
    """The GLA LQG at ``speed_ms`` (module docstring): root_mx weighted ``mx_weight`` times
    (other sensors by ``sensor_weights``, default 1)."""
    sensors = list(sensors)
    if "root_mx" not in sensors:
        raise CaseError("GLA sensors", sensors, "root_mx among them (the load alleviated)")
    if not mx_weight > 0:
        raise CaseError("mx_weight", mx_weight, "a weight > 0 on root_mx")
    plant = control_plant(model, aircraft, speed_ms, rho, actuators, sensors)
    dm = nudged(design_model(plant), NUDGE_RATE)
    sw = {**(sensor_weights or {}), "root_mx": float(mx_weight)}
    mats = lqg(dm, len(actuators), sensor_weights=sw, **weights)
    info = {
        "design_speeds_ms": [float(speed_ms)],
        "rho": rho,
        "actuators": [a.to_dict() for a in actuators],
        "sensors": sensors,
        "sensor_units": plant.info["sensor_units"],
        "design_models": [dm.to_dict()],
        "weights": {k: float(v) for k, v in weights.items()},
        "sensor_weights": sw,
        "n_modes": model.n,
        "purpose": "gust-load alleviation (root_mx)",
        "nudge_rate_1_s": NUDGE_RATE,
    }
    outputs = [f"c_{a.name}" for a in actuators]
    return Controller(*mats, plant.dt, sensors, outputs, "lqg-gla", info)


@dataclass
class GustPlant:
    """The control plant at one speed with the model's gust columns at the collocation points
    (Eq. G1): ``B_g`` (plant states, R) and the collocation points (R, 3), frame A."""

    plant: DiscreteStateSpace
    B_g: NDArray
    colloc_A: NDArray
    grids: tuple
    speed_ms: float
    V_dir_A: NDArray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0]))


def gust_plant(
    model: CoupledModel,
    aircraft: Aircraft,
    speed_ms: float,
    actuators: list[Actuator],
    sensors: list[str],
    rho: float = 1.225,
) -> GustPlant:
    """The plant of control/plant.py and its convected-gust input (Eq. G1) at the collocation
    points of the lattice the model was built on (``model.uvlm.system``: its reference shape
    and control deflections, not rebuilt)."""
    plant = control_plant(model, aircraft, speed_ms, rho, actuators, sensors)
    surfaces = sorted({s for a in actuators for s in a.surfaces}, key=str)
    ss = model.state_space(float(speed_ms), rho, controls=surfaces)
    cols = [i for i, name in enumerate(ss.input_names) if name.startswith("gust_z_")]
    B_g = np.zeros((plant.n_states, len(cols)))
    B_g[: ss.n_states] = ss.B[:, cols]
    system = model.uvlm.system
    grids, colloc = tuple(system.grids), np.asarray(system.colloc_A).reshape(-1, 3)
    if len(colloc) != len(cols):
        raise CaseError("gust inputs", len(cols), f"one per collocation point ({len(colloc)})")
    V_dir = np.asarray(model.uvlm.V_dir_A, float)
    return GustPlant(plant, B_g, colloc, grids, float(speed_ms), V_dir / np.linalg.norm(V_dir))


def trim_gust_plant(
    aircraft: Aircraft,
    trim_result,
    n_modes: int,
    wake_chords: float,
    actuators: list[Actuator],
    sensors: list[str],
    rho: float = 1.225,
) -> GustPlant:
    """The convected-gust plant (Eq. G1) of the model about ``trim_result`` (module docstring:
    the linear prediction of a nonlinear run from that trim), on ``n_modes`` vibration modes of
    the undeformed aircraft carried to the trim (analysis/trimmed.py)."""
    from flexwing.analysis.trimmed import model_about_trim
    from flexwing.linear.beam import linear_beam
    from flexwing.structure.assembly import reference_state

    st = aircraft.structure
    basis = linear_beam(st, reference_state(st), n_modes)
    surfaces = sorted({s for a in actuators for s in a.surfaces}, key=str)
    model = model_about_trim(aircraft, trim_result, basis, wake_chords, controls=surfaces)
    return gust_plant(model, aircraft, trim_result.speed_ms, actuators, sensors, rho)


def gust_response(
    gp: GustPlant, ctrl: Controller | None, gust: GustSpec, t_end: float
) -> dict[str, NDArray]:
    """Sensors, servo deflections (rad) and rates (rad/s) of Eq. (G1) from rest to ``t_end``
    (``ctrl`` None: the open-loop plant with its servo)."""
    p = gp.plant
    ns, na = len(p.info["sensors"]), len(p.info["actuators"])
    if ctrl is None:
        A, C = p.A, p.C
        Bg = gp.B_g
    else:
        A, _, _ = closed_loop_matrices(p, ctrl)
        Bg = np.vstack([gp.B_g, np.zeros((ctrl.order, gp.B_g.shape[1]))])
        C = np.hstack([p.C, np.zeros((p.C.shape[0], ctrl.order))])
    flow = gust.flow(gp.speed_ms * gp.V_dir_A, gp.grids)  # the model's free stream
    n = int(round(t_end / p.dt))
    x = np.zeros(A.shape[0])
    ys = [C @ x]
    V_inf = flow.V_inf_A
    for k in range(n):
        w = (flow(gp.colloc_A, (k + 1) * p.dt) - V_inf)[:, 2]
        x = A @ x + Bg @ w
        ys.append(C @ x)
    Y = np.array(ys)
    delta = Y[:, ns : ns + na]
    rate = np.diff(np.vstack([np.zeros((1, na)), delta]), axis=0) / p.dt
    return {
        "time_s": np.arange(n + 1) * p.dt,
        "sensors": Y[:, :ns],
        "deflections": delta,
        "rates": rate,
    }
