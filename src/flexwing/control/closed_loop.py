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

Controller at its own rate. When the controller's dt_c is N plant steps (integer N > 1: a finer
plant than the design's), the controller runs at dt_c and its command is held over N steps (zero-
order hold), as in the nonlinear run (control/nonlinear.py). The loop is then periodic; over one
controller period it is the LIFTED loop (``lifted_plant``): the plant's model and servo states

    x_s(k+1) = A_s^N x_s(k) + (sum_{j<N} A_s^j) B_s u(k),   y(k) = C x(k),                  (L4)

an accelerometer the difference over dt_c (its v_prev the velocity at the previous controller
instant: the plant row's definition at the controller's step), closed by Eq. (L1) with the
controller's own (A_k, B_k, C_k, D_k). Its eigenvalues z_lift = z^N map back to the plant's rate
as the principal root z = z_lift^(1/N) (same |z|^N: the same growth rate; s = ln(z_lift) / dt_c).
The tracker's T_cl(z) is then the lifted loop's (the aliases z_m = z exp(2 pi i m / N) of the
sampling, the hold H(z) = sum_{j<N} z^-j, K at z^N, Y with (1 - z^-N) / dt_c):

    T_cl(z) = T(z) - rho V^2 F_0 (I - K M)^-1 K Y_0 / N,   F_m = h(z_m) S(z_m) H(z_m),
    M = (1/N) sum_{m>0} Y_m T(z_m)^-1 rho V^2 F_m,                                          (L3)

singular at every N-th root of z_lift (N = 1: Eq. L2). The margins are those of the lifted
plant: the loop broken at the held command, at the controller's rate. A dt_c that is no integer
multiple of the plant's step keeps the Tustin emulation below.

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
from flexwing.model.json_values import finite_or_null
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
        return finite_or_null(self.__dict__)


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
                    "gain_db": finite_or_null(float(gm)),
                    "phase_deg": finite_or_null(float(pm)),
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


def lifted_plant(plant: DiscreteStateSpace, N: int) -> DiscreteStateSpace:
    """The plant over one controller period N dt under the held command (Eq. L4): the model
    and servo states x_s(k+1) = A_s^N x_s + (sum_j<N A_s^j) B_s u, the outputs at the
    controller's instants, an accelerometer the difference over the period (its v_prev state
    the velocity at the previous controller instant), the plant's definition at dt = N dt."""
    Ms = int(plant.info["n_model_states"]) + len(plant.info["actuators"])
    ns = len(plant.info["sensors"])
    As, Bs = plant.A[:Ms, :Ms], plant.B[:Ms]
    G, P = np.zeros_like(Bs), np.eye(Ms)
    for _ in range(N):  # A^N and sum_j<N A^j B
        G = G + P @ Bs
        P = As @ P
    dt_c = N * plant.dt
    A, B, C = plant.A.copy(), plant.B.copy(), plant.C.copy()
    A[:Ms, :Ms], B[:Ms] = P, G
    B[Ms:] = 0.0  # v_prev' = C_v x_s (the plant's rows A[Ms:, :Ms]): no input
    acc = np.nonzero(np.any(plant.C[:ns, Ms:] != 0.0, axis=1))[0]
    C[acc] *= plant.dt / dt_c  # (C_v x - v_prev) / (N dt)
    info = {**plant.info, "lifted_steps": N, "plant_dt": plant.dt}
    return DiscreteStateSpace(
        A, B, C, plant.D.copy(), dt_c, plant.state_names, plant.input_names,
        plant.output_names, info,
    )  # fmt: skip


def own_rate_plant(plant: DiscreteStateSpace, ctrl: Controller) -> DiscreteStateSpace:
    """The plant the controller sees at its own rate: lifted (Eq. L4) when dt_c = N dt with an
    integer N > 1, else the plant itself (N = 1, or the Tustin emulation)."""
    N = ctrl.rate_ratio(plant.dt)
    return lifted_plant(plant, N) if N and N > 1 else plant


def controller_at_rate(
    ctrl: Controller, V: float, dt: float, own_rate: bool = True
) -> tuple[Controller, int]:
    """(the controller at V, N): N > 1 when it runs at its own rate dt_c = N ``dt`` (a
    schedule's own rate at V: ``Controller.own_rate_at``), else N = 1 and ``ctrl.at(V)``, to
    be re-sampled to ``dt`` by Tustin (the emulation; always when not ``own_rate``)."""
    c = ctrl.at(V)
    N = c.rate_ratio(dt)
    if not own_rate:
        return c, 1
    if N is None:
        own = ctrl.own_rate_at(V)
        N_own = own.rate_ratio(dt)
        if N_own is not None and N_own > 1:
            return own, N_own
    return c, N or 1


def plant_rate_roots(z_lift: NDArray, N: int) -> NDArray:
    """z = z_lift^(1/N), the principal root: the controller's band |arg z_lift| < pi onto
    |arg z| < pi / N at the plant's rate (|z|^N = |z_lift|: the same growth rate)."""
    return np.asarray(z_lift, complex) ** (1.0 / N)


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
    own_rate: bool = True  # False: the Tustin emulation at the plant's step at every speed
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
        at a speed of ``margin_speeds`` also the loop margins from the same plant (built once).
        With the controller at its own rate (N > 1) the lifted loop of Eq. (L4): A is then
        diag(z_lift^(1/N)), its roots at the plant's rate (what the tracker reads of A)."""
        plant = control_plant(self.model, self.aircraft, V, rho, self.actuators, self.sensors)
        if V in self.margin_speeds and V not in self.margins:
            self.margins[V] = own_rate_margins(
                plant, self.ctrl, V, self.actuators, self.n_freq, self.own_rate
            )
        c, N = controller_at_rate(self.ctrl, V, plant.dt, self.own_rate)
        plant = lifted_plant(plant, N) if N > 1 else plant
        Acl, Bw, Ccmd = closed_loop_matrices(plant, c)
        if N > 1:
            Acl = np.diag(plant_rate_roots(np.linalg.eigvals(Acl), N))
            Bw, Ccmd = np.zeros(len(Acl)), np.zeros((Ccmd.shape[0], len(Acl)))
        return DiscreteStateSpace(Acl, Bw[:, None], Ccmd, np.zeros((len(Ccmd), 1)), self.dt(V))

    def ratio(self, V: float) -> int:
        """N = dt_c / dt of the controller at V on the plant's step (1: the Tustin emulation)."""
        return controller_at_rate(self.ctrl, V, self.dt(V), self.own_rate)[1]

    def _open_terms(self, zs: NDArray, V: float, rho: float, acc_dt: float, acc_lag: int):
        """T(z), h(z) S(z) and Y(z) of Eq. (L2) at every z of ``zs``; the accelerometers the
        difference over ``acc_lag`` plant steps, (1 - z^-acc_lag) / acc_dt."""
        dt, m = self.dt(V), self.model
        w = 2 * np.pi * np.array([a.bandwidth_hz for a in self.actuators])
        a = np.exp(-w * dt)
        z = zs[:, None]
        rt_servo = w * a * (z - 1) / ((1 - a) * z * V)  # delta_dot / (V delta), Eqs. P1-P2
        h = m.input_transfer_many(zs, self.X1, self.X2, rt_servo) * ((1 - a) / (z - a))[:, None]
        p, s = newmark_pz(zs, self.alpha)
        qd = (V * p / (m.ds * s))[:, None, None]  # qd = V rt q
        zl = z if acc_lag == 1 else z**acc_lag
        acc = np.where(self.rows.accel[None, :], (1 - 1 / zl) / acc_dt, 1.0)[:, :, None]
        Y = (self.rows.Cq[None] + qd * self.rows.Cv[None]) * acc
        return m.dynamic_matrices(zs, V, rho), h, Y

    def dynamic_matrices(self, zs: NDArray, V: float, rho: float) -> NDArray:
        """T_cl(z) (nz, n, n) of Eq. (L2) at every z of ``zs`` (Eq. L3 when the controller runs
        at its own rate, N > 1)."""
        zs = np.atleast_1d(np.asarray(zs, dtype=complex))
        N = self.ratio(V)
        with np.errstate(all="ignore"):  # a pole of the servo or the controller: not a root
            if N > 1:
                return self._lifted_dynamic_matrices(zs, V, rho, N)
            T, h, Y = self._open_terms(zs, V, rho, self.dt(V), 1)
            Ak, Bk, Ck, Dk = self._controller(V)
            K = Dk[None] + np.stack([_transfer(Ak, Bk, Ck, z) for z in zs])
            return T - rho * V * V * h @ (K @ Y)

    def _lifted_dynamic_matrices(self, zs: NDArray, V: float, rho: float, N: int) -> NDArray:
        """T_cl(z) of Eq. (L3): the held command's hold H(z) = sum_j<N z^-j, the sensors sampled
        at the controller's instants (the aliases z w^m, w = exp(2 pi i / N)), K at z^N."""
        c = controller_at_rate(self.ctrl, V, self.dt(V), self.own_rate)[0]
        zeta = zs**N
        K = c.D[None] + np.stack([_transfer(c.A, c.B, c.C, x) for x in zeta])
        q2 = rho * V * V
        terms = []
        for m in range(N):
            zm = zs * np.exp(2j * np.pi * m / N)
            T, h, Y = self._open_terms(zm, V, rho, c.dt, N)
            F = h * sum(zm ** (-j) for j in range(N))[:, None, None]  # the hold of Eq. (L3)
            terms.append((T, F, Y))
        T0, F0, Y0 = terms[0]
        M = sum(Y @ np.linalg.solve(T, q2 * F) for T, F, Y in terms[1:]) / N
        na = K.shape[1]
        U = np.linalg.solve(np.eye(na)[None] - K @ M, K @ Y0 / N)  # u_c per q of Eq. (L3)
        return T0 - q2 * F0 @ U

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
    own_rate: bool = True,
) -> ClosedLoopResult:
    """Closed-loop roots over ``speeds_ms`` (ascending) by the open loop's tracker on Eq. (L2),
    every crossing bisected to ``tol_ms``, and the margins and demand per loop at each speed
    (module docstring); ``own_rate=False``: the Tustin emulation even where the controller could
    run at its own rate (the figure before the lifted loop)."""
    speeds = np.asarray(speeds_ms, float)
    acts = [Actuator.from_dict(a) for a in ctrl.info["actuators"]]
    sensors = list(ctrl.input_names)
    at = frozenset(speeds.tolist()) if margins else frozenset()
    loop = ClosedLoopModel(model, aircraft, ctrl, acts, sensors, at, n_freq, own_rate)
    res = free_flight_stability(
        aircraft, speeds, rho, None, tol_ms=tol_ms, model=loop, about="undeformed",
        rigid_share=0.0,  # a controller moves roots of any make-up: every lightly damped one
    )  # fmt: skip
    loop_margins = [
        loop.margins.get(V) or own_rate_margins(
            control_plant(model, aircraft, V, rho, acts, sensors), ctrl, V, acts, n_freq, own_rate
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


def own_rate_margins(
    plant: DiscreteStateSpace,
    ctrl: Controller,
    V: float,
    acts: list[Actuator],
    n_freq: int,
    own_rate: bool = True,
) -> list[LoopMargins]:
    """``loop_margins_at`` of the controller at V at its own rate (the lifted plant, N > 1)."""
    c, N = controller_at_rate(ctrl, V, plant.dt, own_rate)
    return loop_margins_at(lifted_plant(plant, N) if N > 1 else plant, c, acts, n_freq)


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
