"""Closed-loop analysis over speed (issue 15, item 3): stability through the shared crossing
stage, margins per loop, actuator demand.

Closed loop at speed V (plant of control/plant.py at dt = ds / V, controller re-sampled to dt,
a scheduled one taken at V first, ``Controller.at``, control/controller.py): the command
c_k = C_k x_k + D_k y_k drives the servo from step k (Eq. P1),

    [x; x_k]' = [[A + B D_k C, B C_k], [B_k C, A_k]] [x; x_k] + [B_w; 0] w_gust.           (L1)

Roots. The shared tracker of the open loop (analysis/free_flight.py ``free_flight_stability``
on ``ClosedLoopModel``): the roots of (L1) with a structural part q are those of the n x n

    T_cl(z) q = [T(z) - rho V^2 h(z) S(z) K(z) Y(z)] q = 0,                                  (L2)

T(z) the open loop's dynamic matrix (linear/assemble.py), h(z) the generalised forces per radian
of each actuator's surfaces (``CoupledModel.input_transfer_many``: the flap's lattice motion, its
rate delta_dot = omega_a a (z - 1) / ((1 - a) z) delta by Eqs. P1-P2), S(z) = diag((1 - a) / (z -
a)) the servos, K(z) = C_k (zI - A_k)^-1 B_k + D_k the controller at V (a scheduled one taken at
V), Y(z) the sensor rows on q (qd = V rt(z) q by Newmark, an accelerometer times (1 - 1/z) /
dt). So the elastic branches are continued in speed by Newton on (L2) from their in-vacuo roots,
the rigid-body ones found in the dense eigenvalues of (L1) and refined on (L2), matched by MAC,
every crossing and restabilisation bracketed to the tolerance and named by the kinetic-energy
shares of q: the same rules, code and names as the open loop.

Margins. Loop i broken at the command of actuator i, the other loops closed: L_i(z) = -(transfer
from an injected command e_i to the controller's c_i), on a frequency grid up to half the
Nyquist frequency: the classical gain and phase margins of ``control.stability_margins`` and
the balanced disk margin (``loops.disk_margin``, the formulas of ``control.disk_margins``; the
disk gain margin covers a gain increase and a decrease at once: what an open-loop unstable
plant needs). ``gain_db`` and
``phase_deg`` of the result are the disk margins (the smaller guarantee).

Demand. Per unit vertical gust velocity (1 m/s), the peak over the frequency grid of the servo
deflection |delta(omega)| and rate |omega_a (c - delta)| per actuator (deg, deg/s).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from flexwing.analysis.crossings import Crossing, first_flutter
from flexwing.analysis.free_flight import NEUTRAL_TOL, free_flight_stability  # noqa: F401
from flexwing.control.controller import Controller
from flexwing.control.design import minimal_part
from flexwing.control.loops import design_frequencies, disk_margin, frequency_responses
from flexwing.control.plant import Actuator, SensorRows, control_plant, sensor_rows
from flexwing.errors import CaseError
from flexwing.linear.assemble import CoupledModel
from flexwing.linear.beam import newmark_pz
from flexwing.linear.statespace import DiscreteStateSpace
from flexwing.model.parts import Aircraft


@dataclass
class LoopMargins:
    """Margins of one loop at one speed (classical and disk, dB and deg) and the demand."""

    actuator: str
    gain_margin_db: float
    phase_margin_deg: float
    disk_gain_margin_db: float
    disk_phase_margin_deg: float
    peak_deflection_deg_per_ms: float
    peak_rate_deg_s_per_ms: float

    def to_dict(self) -> dict:
        return {
            k: (None if isinstance(v, float) and not np.isfinite(v) else v)
            for k, v in self.__dict__.items()
        }


@dataclass
class ClosedLoopResult:
    """Closed-loop roots over ``speeds_ms`` (branches), every instability, the margins per
    speed and loop, and the controller's order."""

    speeds_ms: NDArray
    eigenvalues: NDArray  # (n_speeds, n_branches), NaN where a branch has no root
    branch_names: list[str]
    instabilities: list[Crossing]
    margins: list[list[LoopMargins]]
    controller_order: int
    onset_ms: float | None
    parameters: dict = field(default_factory=dict)

    def margins_dict(self) -> list[dict]:
        """Per speed: the worst loop's disk gain_db and phase_deg, and every loop."""
        out = []
        if not self.margins:  # not computed (flexwing flutter --controller)
            return out
        for V, loops in zip(self.speeds_ms, self.margins, strict=True):
            gm = min(m.disk_gain_margin_db for m in loops)
            pm = min(m.disk_phase_margin_deg for m in loops)
            out.append(
                {
                    "speed_ms": float(V),
                    "gain_db": _num(gm),
                    "phase_deg": _num(pm),
                    "loops": [m.to_dict() for m in loops],
                }
            )
        return out

    def to_dict(self) -> dict:
        return {
            "closed_loop_onset_ms": self.onset_ms,
            "instabilities": [i.to_dict() for i in self.instabilities],
            "margins": self.margins_dict(),
            "controller_order": self.controller_order,
            "parameters": self.parameters,
        }


def _num(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


def closed_loop_matrices(plant: DiscreteStateSpace, ctrl: Controller) -> tuple[NDArray, ...]:
    """(A_cl, B_w, C_cmd) of Eq. (L1): the gust input and the command rows c = C_cmd x_cl."""
    sensors = list(plant.info["sensors"])
    if list(ctrl.input_names) != sensors:
        raise CaseError("controller inputs", ctrl.input_names, f"the plant's sensors {sensors}")
    na = len(ctrl.output_names)
    Ak, Bk, Ck, Dk = ctrl.resampled(plant.dt)
    A, B, C = plant.A, plant.B[:, :na], plant.C[: len(sensors)]
    Acl = np.block([[A + B @ Dk @ C, B @ Ck], [Bk @ C, Ak]])
    Bw = np.concatenate([plant.B[:, na], np.zeros(ctrl.order)])
    Ccmd = np.hstack([Dk @ C, Ck])
    return Acl, Bw, Ccmd


@dataclass
class ClosedLoopModel:
    """The coupled model closed with the controller, as the shared tracker reads a model
    (analysis/free_flight.py): T_cl(z) of Eq. (L2), the dense A_cl of Eq. (L1), dt, the beam."""

    model: CoupledModel
    aircraft: Aircraft
    ctrl: Controller
    actuators: list[Actuator]
    sensors: list[str]
    X1: NDArray = field(init=False)  # (R, na): normal wash per radian of each actuator
    X2: NDArray = field(init=False)  # (R, na): per radian per second
    rows: SensorRows = field(init=False)
    margin_speeds: frozenset = frozenset()  # speeds whose margins the plant built here gives
    n_freq: int = 200
    margins: dict = field(init=False, default_factory=dict)  # V -> list[LoopMargins]
    _at: dict = field(init=False, default_factory=dict)

    def __post_init__(self):
        m, col = self.model, {c: i for i, c in enumerate(self.model.control_names)}
        if m.uvlm.loaded:  # h(z) of Eq. (L2) has no flap reference-loading terms
            raise CaseError("closed-loop model", "about a lifting reference", "the undeformed one")
        pick = np.zeros((len(col), len(self.actuators)))
        for j, act in enumerate(self.actuators):
            for surface in act.surfaces:
                if surface not in col:
                    raise CaseError("actuator surface", surface, f"one of {list(col)}")
                pick[col[surface], j] = 1.0
        self.X1, self.X2 = m.control["X1"] @ pick, m.control["X2"] @ pick
        self.rows = sensor_rows(m, self.aircraft, self.sensors)

    beam = property(lambda self: self.model.beam)
    uvlm = property(lambda self: self.model.uvlm)
    alpha = property(lambda self: self.model.alpha)
    n = property(lambda self: self.model.n)

    def dt(self, V: float) -> float:
        return self.model.dt(V)

    def _controller(self, V: float) -> tuple[NDArray, ...]:
        """(A_k, B_k, C_k, D_k) of the controller at V, at the plant's dt (cached per speed)."""
        if V not in self._at:
            self._at[V] = self.ctrl.at(V).resampled(self.dt(V))
        return self._at[V]

    def state_space(self, V: float, rho: float) -> DiscreteStateSpace:
        """The closed loop of Eq. (L1) at (V, rho): A_cl, its gust column and command rows;
        at a speed of ``margin_speeds`` also the loop margins from the same plant (built once)."""
        plant = control_plant(self.model, self.aircraft, V, rho, self.actuators, self.sensors)
        if V in self.margin_speeds and V not in self.margins:
            self.margins[V] = loop_margins_at(plant, self.ctrl.at(V), self.actuators, self.n_freq)
        Acl, Bw, Ccmd = closed_loop_matrices(plant, self.ctrl.at(V))
        return DiscreteStateSpace(Acl, Bw[:, None], Ccmd, np.zeros((len(Ccmd), 1)), plant.dt)

    def dynamic_matrices(self, zs: NDArray, V: float, rho: float) -> NDArray:
        """T_cl(z) (nz, n, n) of Eq. (L2) at every z of ``zs``."""
        zs = np.atleast_1d(np.asarray(zs, dtype=complex))
        dt, m = self.dt(V), self.model
        w = 2 * np.pi * np.array([a.bandwidth_hz for a in self.actuators])
        a = np.exp(-w * dt)
        z = zs[:, None]
        with np.errstate(all="ignore"):  # a pole of the servo or the controller: not a root
            rt_servo = w * a * (z - 1) / ((1 - a) * z * V)  # delta_dot / (V delta), Eqs. P1-P2
            h = m.input_transfer_many(zs, self.X1, self.X2, rt_servo) * ((1 - a) / (z - a))[:, None]
            p, s = newmark_pz(zs, self.alpha)
            qd = (V * p / (m.ds * s))[:, None, None]  # qd = V rt q
            acc = np.where(self.rows.accel[None, :], (1 - 1 / z) / dt, 1.0)[:, :, None]
            Y = (self.rows.Cq[None] + qd * self.rows.Cv[None]) * acc
            Ak, Bk, Ck, Dk = self._controller(V)
            K = Dk[None] + np.stack([_transfer(Ak, Bk, Ck, z) for z in zs])
            return m.dynamic_matrices(zs, V, rho) - rho * V * V * h @ (K @ Y)

    def dynamic_matrix(self, z: complex, V: float, rho: float) -> NDArray:
        """T_cl(z) of Eq. (L2)."""
        return self.dynamic_matrices(np.array([z]), V, rho)[0]


def _transfer(A: NDArray, B: NDArray, C: NDArray, z: complex) -> NDArray:
    """C (zI - A)^-1 B, NaN at a pole z (an unobservable controller state is a root of (L1)
    that T_cl cannot have: no structural part)."""
    try:
        return (
            C @ np.linalg.solve(z * np.eye(len(A)) - A, B)
            if len(A)
            else np.zeros((len(C), B.shape[1]))
        )
    except np.linalg.LinAlgError:
        return np.full((len(C), B.shape[1]), np.nan)


def closed_loop_stability(
    model: CoupledModel,
    aircraft: Aircraft,
    ctrl: Controller,
    speeds_ms: NDArray,
    rho: float = 1.225,
    tol_ms: float = 0.1,
    margins: bool = True,
    n_freq: int = 200,
) -> ClosedLoopResult:
    """Closed-loop roots over ``speeds_ms`` (ascending) by the open loop's tracker on Eq. (L2),
    every crossing bisected to ``tol_ms``, and the margins and demand per loop at each speed
    (module docstring)."""
    speeds = np.asarray(speeds_ms, float)
    acts = [Actuator.from_dict(a) for a in ctrl.info["actuators"]]
    sensors = list(ctrl.input_names)
    at = frozenset(speeds.tolist()) if margins else frozenset()
    loop = ClosedLoopModel(model, aircraft, ctrl, acts, sensors, at, n_freq)
    res = free_flight_stability(
        aircraft, speeds, rho, None, tol_ms=tol_ms, model=loop, about="undeformed",
        rigid_share=0.0,  # a controller moves roots of any make-up: every lightly damped one
    )  # fmt: skip
    loop_margins = [
        loop.margins.get(V) or loop_margins_at(
            control_plant(model, aircraft, V, rho, acts, sensors), ctrl.at(V), acts, n_freq
        )
        for V in speeds.tolist()
    ] if margins else []  # the tracker's plants gave most (one plant a speed)  # fmt: skip
    inst = res.instabilities
    first = first_flutter(inst)
    onset = None
    if inst:
        onset = min(inst, key=lambda c: c.sort_speed)
        onset = onset.speed_ms if onset.speed_ms is not None else onset.sort_speed
    return ClosedLoopResult(
        speeds,
        res.eigenvalues,
        res.branch_names,
        inst,
        loop_margins,
        max(ctrl.at(V).order for V in speeds),
        onset,
        {
            "rho": rho,
            "design": ctrl.design,
            "first_flutter_ms": None if first is None else first.speed_ms,
            "sensors": sensors,
            "actuators": [a.to_dict() for a in acts],
            "n_states": res.parameters["n_states"],
            "n_dense_solves": res.parameters["n_dense_solves"],
            "unresolved_branches": res.unresolved,
        },
    )


def loop_margins_at(
    plant: DiscreteStateSpace, ctrl: Controller, acts: list[Actuator], n_freq: int = 200
) -> list[LoopMargins]:
    """Margins and demand of every loop at the plant's speed (module docstring), from the
    frequency responses of the plant's minimal part (``design.minimal_part``: the neutral
    rigid Jordan blocks drop out) and of the controller, closed per frequency."""
    import control

    dt, na, ns = plant.dt, len(acts), len(ctrl.input_names)
    omega = design_frequencies(dt, n_freq)
    zs = np.exp(1j * omega * dt)
    P = frequency_responses(*minimal_part(plant.A, plant.B, plant.C), zs)  # (ns+na, na+1, nz)
    Ak, Bk, Ck, Dk = ctrl.resampled(dt)
    if ctrl.order:
        K = frequency_responses(Ak, Bk, Ck, zs) + Dk[:, :, None]
    else:
        K = np.repeat(Dk[:, :, None].astype(complex), len(zs), axis=2)
    Pyu, Pyw, Pdu, Pdw = P[:ns, :na], P[:ns, na], P[ns:, :na], P[ns:, na]
    KP = np.einsum("ayz,yuz->auz", K, Pyu)  # (na, na, nz): c = K Pyu u
    I = np.eye(na)
    out = []
    for i, act in enumerate(acts):
        open_i = I.copy()
        open_i[i, i] = 0.0  # loop i broken: u_i = e, the others closed
        Lw = np.array(
            [
                -(KP[i, :, f] @ np.linalg.solve(I - open_i @ KP[:, :, f], I[:, i]))
                for f in range(len(zs))
            ]
        )
        gm, pm, *_ = control.stability_margins(control.frd(Lw, omega, dt=dt))
        dgm, dpm = disk_margin(Lw)
        c = np.array(
            [np.linalg.solve(I - KP[:, :, f], K[:, :, f] @ Pyw[:, f])[i] for f in range(len(zs))]
        )
        d = (
            np.einsum(
                "uz,uz->z",
                Pdu[i],
                np.array(
                    [
                        np.linalg.solve(I - KP[:, :, f], K[:, :, f] @ Pyw[:, f])
                        for f in range(len(zs))
                    ]
                ).T,
            )
            + Pdw[i]
        )
        rate = 2 * np.pi * act.bandwidth_hz * np.abs(c - d)  # Eq. P2: omega_a (c - delta)
        out.append(
            LoopMargins(
                act.name,
                float(20 * np.log10(gm)) if gm > 0 else np.nan,
                float(pm),
                dgm,
                dpm,
                float(np.degrees(np.abs(d).max())),
                float(np.degrees(rate.max())),
            )
        )
    return out
