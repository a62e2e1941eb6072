"""Closed-loop analysis over speed (issue 15, item 3): stability through the shared crossing
stage, margins per loop, actuator demand.

Closed loop at speed V (plant of control/plant.py at dt = ds / V, controller re-sampled to dt,
a scheduled one taken at V first, ``Controller.at``, control/controller.py): the command
c_k = C_k x_k + D_k y_k drives the servo from step k (Eq. P1),

    [x; x_k]' = [[A + B D_k C, B C_k], [B_k C, A_k]] [x; x_k] + [B_w; 0] w_gust.           (L1)

Roots. lambda = ln(z) / dt of every eigenvalue of (L1); the branches are the roots a search
would track (upper half plane, resolved |Im lambda| dt <= pi / 2, not neutral |lambda| >
NEUTRAL_TOL, and lightly damped |Re lambda| c / 2V <= 0.3; an unstable root at any frequency,
up to the Nyquist frequency: a controller chattering at z = -1 is an instability), followed over the
speeds by a one-to-one assignment (nearest to the linear prediction, plus 1 - MAC of the
structural part q of the eigenvector); a root no branch takes starts a new branch. Every
crossing and restabilisation is found and bisected by ``analysis.crossings.find_crossings``, as
for the open loop, the mechanism from the modal shares |q_j|^2 at the crossing.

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
from scipy.optimize import linear_sum_assignment

from flexwing.analysis.crossings import Crossing, find_crossings, first_flutter, mac
from flexwing.analysis.modes import name_modes
from flexwing.control.controller import Controller
from flexwing.control.design import minimal_part
from flexwing.control.loops import design_frequencies, disk_margin, frequency_responses
from flexwing.control.plant import Actuator, control_plant
from flexwing.errors import CaseError
from flexwing.linear.assemble import CoupledModel
from flexwing.linear.statespace import DiscreteStateSpace
from flexwing.model.parts import Aircraft
from flexwing.structure.assembly import reference_state
from flexwing.structure.modal import modal_analysis

NEUTRAL_TOL = 1e-3  # 1/s, as analysis/free_flight.py: zero-frequency rigid roots are neutral
REDUCED_DAMPING = 0.3  # |Re lambda| c / 2V above this: an aerodynamic lag root, not a branch
MAX_JUMP = 5.0  # relative distance (+ 1 - MAC) beyond which a branch is lost at a speed
RESOLVED_OMEGA_DT = 0.5 * np.pi


@dataclass
class Root:
    """A closed-loop root and the structural part q of its eigenvector."""

    lam: complex
    v: NDArray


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
class _Labels:
    names: list[str]
    n_rigid: int
    c_ref: float

    def mechanism(self, q: NDArray) -> tuple[str, dict]:
        w = np.abs(q) ** 2
        w = w / max(w.sum(), 1e-300)
        rig = float(w[: self.n_rigid].sum())
        parts = {self.names[j]: float(w[j]) for j in range(self.n_rigid, len(w)) if w[j] >= 0.02}
        if rig >= 0.02:
            parts["rigid body"] = rig
        order = sorted(parts, key=parts.get, reverse=True)
        return " / ".join(k for k in order if parts[k] >= 0.05) or "controller", parts


def _labels(aircraft: Aircraft, model: CoupledModel) -> _Labels:
    st = aircraft.structure
    state = reference_state(st)
    nr = 6 if st.is_free else 0
    res = modal_analysis(st, state, model.n - nr)
    try:
        names = name_modes(st, res, state)
    except Exception:  # an asymmetric mesh: the modal descriptions
        names = [d.split(" (")[0] for d in res.descriptions]
    names = ["rigid"] * nr + list(names[res.n_rigid :])
    names += [f"mode {j}" for j in range(len(names), model.n)]
    c_ref = max(float(np.max(s.chord)) for s in aircraft.surfaces)
    return _Labels(names[: model.n], nr, c_ref)


def _roots(plant: DiscreteStateSpace, ctrl: Controller, V: float, c_ref: float) -> list[Root]:
    """The candidate branch roots of Eq. (L1) at V (module docstring)."""
    Acl = closed_loop_matrices(plant, ctrl)[0]
    z, vec = np.linalg.eig(Acl)
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = np.log(z.astype(complex)) / plant.dt
    q0, q1 = plant.info["q_slice"]
    ok = np.isfinite(lam) & (lam.imag >= -1e-9) & (np.abs(lam) > NEUTRAL_TOL)
    ok &= (np.abs(lam.imag) * plant.dt <= RESOLVED_OMEGA_DT) | (lam.real > NEUTRAL_TOL)
    ok &= (np.abs(lam.real) * c_ref / (2 * V) <= REDUCED_DAMPING) | (lam.real > 0)
    return [
        Root(complex(lam[i]), vec[q0:q1, i] / max(np.linalg.norm(vec[q0:q1, i]), 1e-300))
        for i in np.nonzero(ok)[0]
    ]


def _distance(a: Root, b: complex, qa: NDArray) -> float:
    return abs(a.lam - b) / (0.1 * abs(b) + 1.0) + (1.0 - mac(a.v, qa))


def _nearest(cands: list[Root], pred: complex, q: NDArray) -> Root:
    if not cands:
        return Root(complex(np.nan, np.nan), q)
    return min(cands, key=lambda r: _distance(r, pred, q))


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
    """Closed-loop roots over ``speeds_ms`` (ascending), every crossing bisected to ``tol_ms``,
    and the margins and demand per loop at each speed (module docstring)."""
    speeds = np.asarray(speeds_ms, float)
    acts = [
        Actuator(**{k: (tuple(v) if k == "surfaces" else v) for k, v in a.items()})
        for a in ctrl.info["actuators"]
    ]
    sensors = list(ctrl.input_names)
    lab = _labels(aircraft, model)

    def plant(V: float) -> DiscreteStateSpace:
        return control_plant(model, aircraft, V, rho, acts, sensors)

    branches: list[dict[int, Root]] = []
    loop_margins = []
    for k, V in enumerate(speeds):
        p = plant(float(V))
        cands = _roots(p, ctrl.at(V), float(V), lab.c_ref)
        live = [b for b in branches if k - 1 in b]
        taken: set[int] = set()
        if live and cands:
            cost = np.full((len(live), len(cands)), 1e6)
            for i, b in enumerate(live):
                pred = b[k - 1].lam
                if k - 2 in b:
                    pred = 2 * b[k - 1].lam - b[k - 2].lam
                for j, c in enumerate(cands):
                    d = _distance(c, pred, b[k - 1].v)
                    cost[i, j] = d if d < MAX_JUMP else 1e6
            for i, j in zip(*linear_sum_assignment(cost), strict=True):
                if cost[i, j] < 1e6:
                    live[i][k] = cands[j]
                    taken.add(int(j))
        branches += [{k: c} for j, c in enumerate(cands) if j not in taken]
        if margins:
            loop_margins.append(loop_margins_at(p, ctrl.at(V), acts, n_freq))
    nb = len(branches)
    lam = np.full((len(speeds), nb), np.nan, complex)
    points = [[None] * nb for _ in speeds]
    for j, b in enumerate(branches):
        for k, r in b.items():
            lam[k, j], points[k][j] = r.lam, r

    def root_at(j: int, Va: float, pa: Root, Vb: float) -> Root:
        return _nearest(_roots(plant(Vb), ctrl.at(Vb), Vb, lab.c_ref), pa.lam, pa.v)

    def describe(j: int, r: Root, kind: str) -> dict:
        mech, parts = lab.mechanism(r.v)
        return {"mechanism": mech, "participation": parts, "kind": kind}

    known = np.isfinite(lam)
    inst = find_crossings(speeds, points, known, _unstable, root_at, describe, tol_ms)
    names = [lab.mechanism(next(iter(b.values())).v)[0] for b in branches]
    first = first_flutter(inst)
    onset = None
    if inst:
        onset = min(inst, key=lambda c: c.sort_speed)
        onset = onset.speed_ms if onset.speed_ms is not None else onset.sort_speed
    return ClosedLoopResult(
        speeds,
        lam,
        names,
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
        },
    )


def _unstable(lam: complex) -> bool:
    return bool(np.isfinite(lam) and lam.real > 0 and abs(lam) > NEUTRAL_TOL)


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
