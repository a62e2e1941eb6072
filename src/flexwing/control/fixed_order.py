"""Fixed-order scheduled output feedback (design 'output-feedback', issue 15 item 2(b)): a
low-order dynamic compensator from the sensors to one command, its poles fixed and its input
gains scheduled on the flight speed, optimised on a multi-model set (speeds x mass cases).

Structure (continuous time; the sensors grouped in channels, a symmetric accelerometer pair
``az_f`` / ``az_left_f`` one channel on their mean, every other sensor its own channel j):

    K(s) = C (sI - A)^-1 B(V) S,   A = diag([[sigma_i, omega_i], [-omega_i, sigma_i]]),
    C = [1, 0, 1, 0, ...],                                                              (F1)

n_pairs shared pole pairs sigma_i +/- j omega_i (order 2 n_pairs): each pair a general
strictly proper second-order filter per channel, (b1 (s - sigma) + b2 omega) / ((s - sigma)^2 +
omega^2) (a band-pass, a lead/lag with roll-off, or a washout as b2 omega -> b1 sigma), no
feedthrough (the accelerometers would drive the servo rate). Schedule: B(V) linear in V
between the knots (the design speeds), constant outside (Eq. F2); A and C are the same at every
speed, so the blend of two point controllers (Eq. S1 of controller.py) is exactly the
controller with the interpolated B, one realisation of the same order. At the plant step dt the
controller is the Tustin map of (F1) (``Controller.resampled``): its response is (F1) at
s = (2/dt)(z - 1)/(z + 1) exactly, which is how the design evaluates it.

Start (``fit_reference``): (F1) fitted to a reference controller (the scheduled LQG-LTR of
design.lqg_ltr at the knots, baseline mass case) by weighted least squares on its response,
the error weighted by the loop it changes; the poles by Nelder-Mead from seeds of a fixed
``numpy.random.default_rng``.

Optimisation (``optimise``): on the design models (design.design_model) at every speed of the
set and every mass case, every parameter at once (the poles and every knot's gains), SciPy's
L-BFGS-B on the soft max of every constraint value g (<= 0 met) of every model m,

    F_beta = (1 / beta) log sum_m sum_g exp(beta g),   beta = BETAS in turn,              (F3)

g over: each closed-loop root, (Re lambda + min(sigma_0, zeta_0 |lambda|)) / ROOT_SCALE;
each frequency of the baseline (the mass cases are held to stability only), the disk margin
alpha |S(e^{j omega dt}) - 1/2| - 1, S = 1 / (1 + L), L = -K P_yu, alpha = 2 (g - 1) / (g + 1)
the disk with phase margin ``phase_deg`` (g + 1/g = 2 / cos phi; 47 deg: 8.18 dB, which covers
6 dB); and each frequency of every model, the peak deflection and rate per m/s of uniform gust
over their caps less 1 (the rate times ``Targets.rate_weight``). F_beta -> max g as beta grows
(max g <= F_beta <= max g + log(n_g) / beta). The gradient is analytic: K(s) is linear in B
and rational in the poles; a root moves by d mu = w^H dA_cl v / (w^H v) (w, v its left and
right eigenvectors; A_cl of the Tustin compensator on the design model). Roots within
NEUTRAL_TOL of zero (the rigid roots the loop cannot move) are skipped, as in the closed-loop
analysis.

With ``Problem(per_model=True)`` the merit is instead the mean over the models m of each
model's soft max against zero,

    F4 = (1 / M) sum_m (1 / beta) log(1 + sum_{g in m} exp(beta g))  -> mean_m max(0, max g),

so a model no design of the structure can hold (the 30 % mass case above its open-loop
instability) weighs as one model among M, not as the whole max. ``washout`` holds the DC gain
of the named channels at zero (Eq. F5: each knot's b_j projected off the basis at s = 0, u of
``dc_row``, b - u (u . b) / (u . u), which moves with the poles); ``washed_point`` and
``WashedOut`` (Eq. F6) put a fixed washout s / (s + a) in series instead (one real pole per
channel; on the SFW both left the start unstable over most of the range, and from there
L-BFGS-B did not recover: the loop needs its low-frequency pitch-rate gain, docs/control.md).
(Before: Nelder-Mead knot by knot on a weighted sum of the same excesses, and SLSQP with
difference Jacobians, which made no progress in 30 iterations.)
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import NDArray
from scipy.optimize import minimize

from flexwing.analysis.free_flight import NEUTRAL_TOL  # rigid roots the loop cannot move
from flexwing.control.loops import design_frequencies, frequency_responses
from flexwing.errors import CaseError
from flexwing.model.json_values import finite_or_null

LOG = logging.getLogger(__name__)
DECAY_MARGIN = 0.3  # sigma_0, 1/s: every closed-loop root decays at least this fast ...
DAMPING_MARGIN = 0.02  # zeta_0: ... or with this damping ratio, whichever is less
ROOT_SCALE = 0.03  # 1/s: a root excess of 0.03 1/s weighs as a 100 % excess of a goal
DECAY_FLOOR = 0.0  # 1/s: and at least this fast whatever its damping ratio (a slow real root:
# 0.02 |lambda| asks nothing of it; the 30 % case's heave root crossed at 54.95 m/s, docs)


def channels(sensors: list[str]) -> list[list[int]]:
    """Sensor indices per channel: az_f with az_left_f (their mean), every other alone."""
    out, used = [], set()
    for i, s in enumerate(sensors):
        if i in used:
            continue
        group = [i]
        if s.startswith("az_") and not s.startswith("az_left_") and s != "az_cg":
            pair = "az_left_" + s[3:]
            if pair in sensors:
                group.append(sensors.index(pair))
        used.update(group)
        out.append(group)
    return out


def selector(sensors: list[str]) -> NDArray:
    """(n_channels, n_sensors): a channel's signal is the mean of its sensors."""
    ch = channels(sensors)
    S = np.zeros((len(ch), len(sensors)))
    for j, g in enumerate(ch):
        S[j, g] = 1.0 / len(g)
    return S


@dataclass
class Compensator:
    """Eq. (F1): shared pole pairs sigma_i +/- j omega_i (1/s, rad/s) and the scheduled input
    matrices ``B_knots`` (n_knots, order, n_channels) at ``knots_ms``; ``S`` the channel
    selector (channel signal = mean of its sensors)."""

    sigma: NDArray
    omega: NDArray
    B_knots: NDArray
    knots_ms: NDArray
    S: NDArray

    @property
    def order(self) -> int:
        return 2 * len(self.sigma)

    def B_at(self, V: float) -> NDArray:
        """B(V) (order, n_channels): linear between the knots, constant outside (Eq. F2)."""
        flat = self.B_knots.reshape(len(self.knots_ms), -1)
        out = np.array([np.interp(V, self.knots_ms, col) for col in flat.T])
        return out.reshape(self.B_knots.shape[1:])

    def A(self) -> NDArray:
        blocks = [np.array([[s, w], [-w, s]]) for s, w in zip(self.sigma, self.omega, strict=True)]
        return scipy.linalg.block_diag(*blocks)

    def C(self) -> NDArray:
        return np.tile([1.0, 0.0], len(self.sigma))[None, :]

    def continuous(self, V: float) -> tuple[NDArray, ...]:
        """(A, B, C, D) of Eq. (F1) at speed V (D = 0: strictly proper)."""
        return self.A(), self.B_at(V) @ self.S, self.C(), np.zeros((1, self.S.shape[1]))

    def discrete(self, V: float, dt: float) -> tuple[NDArray, ...]:
        """Eq. (F1) by Tustin at step dt (the map ``Controller.resampled`` composes with)."""
        return tustin(*self.continuous(V), dt)

    def basis(self, s: NDArray) -> NDArray:
        """(order, n_s): the row C (sI - A)^-1 of Eq. (F1), pair i: [s - sigma_i, omega_i] /
        ((s - sigma_i)^2 + omega_i^2)."""
        out = np.empty((self.order, len(s)), complex)
        for i, (sg, w) in enumerate(zip(self.sigma, self.omega, strict=True)):
            den = (s - sg) ** 2 + w**2
            out[2 * i], out[2 * i + 1] = (s - sg) / den, w / den
        return out

    def response(self, V: float, s: NDArray) -> NDArray:
        """K(s) (n_sensors, n_s) of Eq. (F1)."""
        return np.einsum("ns,nc,cy->ys", self.basis(s), self.B_at(V), self.S)

    def to_dict(self) -> dict:
        return {
            "structure": "K(s) = C (sI - A)^-1 B(V) S, shared pole pairs (Eq. F1 of "
            "control/fixed_order.py)",
            "channels": self.S.tolist(),
            "poles_1_s": [
                [float(a), float(b)] for a, b in zip(self.sigma, self.omega, strict=True)
            ],
            "knots_ms": self.knots_ms.tolist(),
            "B_knots": self.B_knots.tolist(),
            "order": self.order,
        }

    @classmethod
    def from_dict(cls, d: dict) -> Compensator:
        """The compensator of ``to_dict`` (as stored in a controller's ``info``)."""
        poles = np.asarray(d["poles_1_s"], float)
        return cls(
            poles[:, 0], poles[:, 1], np.asarray(d["B_knots"], float),
            np.asarray(d["knots_ms"], float), np.asarray(d["channels"], float),
        )  # fmt: skip


def tustin(A: NDArray, B: NDArray, C: NDArray, D: NDArray, dt: float) -> tuple[NDArray, ...]:
    """The bilinear map of a continuous (A, B, C, D) at step dt (the formulas of
    scipy.signal.cont2discrete 'bilinear', without its overhead in the optimiser's loop)."""
    n = A.shape[0]
    ima = np.eye(n) - 0.5 * dt * A
    Ad = np.linalg.solve(ima, np.eye(n) + 0.5 * dt * A)
    Bd = np.linalg.solve(ima, dt * B)
    Cd = np.linalg.solve(ima.T, C.T).T
    return Ad, Bd, Cd, D + 0.5 * C @ Bd


@dataclass
class DesignPoint:
    """One model of the set: the design model's matrices at speed V, its frequency responses
    P_yu, P_yw on the grid z, the servo (Eq. P1) and where it came from."""

    V: float
    dt: float
    A: NDArray
    Bu: NDArray
    C: NDArray
    z: NDArray
    Pyu: NDArray  # (n_sensors, n_z)
    Pyw: NDArray
    servo_a: float
    omega_a: float
    label: str
    margins_required: bool = True  # False: a mass case, held to stability only

    @classmethod
    def of(cls, ss, V, bandwidth_hz, label, margins_required=True, n_freq=200) -> DesignPoint:
        """The point of a design model ``ss`` (one command, then w_gust)."""
        z = np.exp(1j * design_frequencies(ss.dt, n_freq) * ss.dt)
        G = frequency_responses(ss.A, ss.B, ss.C, z)
        w = 2 * np.pi * bandwidth_hz
        return cls(
            V, ss.dt, ss.A, ss.B[:, :1], ss.C, z, G[:, 0], G[:, 1], np.exp(-w * ss.dt), w, label,
            margins_required,
        )  # fmt: skip


def washout_filter(a: float, dt: float) -> tuple[float, float, float, float]:
    """The washout s / (s + a) (a in 1/s; continuous (-a, 1, -a, 1)) by Tustin at step dt:
    (a_w, b_w, c_w, d_w) of Eq. (F6)."""
    A, B, C, D = tustin(np.array([[-a]]), np.array([[1.0]]), np.array([[-a]]), np.ones((1, 1)), dt)
    return float(A[0, 0]), float(B[0, 0]), float(C[0, 0]), float(D[0, 0])


def washed_point(p: DesignPoint, sensors: list[int], a: float) -> DesignPoint:
    """The design point with the washout s / (s + a) on the sensors of index ``sensors``
    taken into the plant (Eq. F6): one state each, x_w' = a_w x_w + b_w y_i, y_i <- c_w x_w +
    d_w y_i; P_yu, P_yw of those rows times the washout at z (the Tustin map of a product is
    the product of the maps, so the compensator of Eq. F1 on this point is ``washed_out``'s
    on the plant)."""
    aw, bw, cw, dw = washout_filter(a, p.dt)
    n, m = p.A.shape[0], len(sensors)
    A = np.block([[p.A, np.zeros((n, m))], [bw * p.C[sensors], aw * np.eye(m)]])
    C = np.hstack([p.C, np.zeros((p.C.shape[0], m))])
    for k, i in enumerate(sensors):
        C[i, :n] *= dw
        C[i, n + k] = cw
    s = (2 / p.dt) * (p.z - 1) / (p.z + 1)
    w = np.ones(p.C.shape[0], complex)[:, None] * np.ones_like(p.z)[None, :]
    w[sensors] = s / (s + a)
    return DesignPoint(
        p.V, p.dt, A, np.vstack([p.Bu, np.zeros((m, p.Bu.shape[1]))]), C, p.z, w * p.Pyu,
        w * p.Pyw, p.servo_a, p.omega_a, p.label, p.margins_required,
    )  # fmt: skip


@dataclass
class WashedOut:
    """Eq. (F6): the compensator of Eq. (F1) after the washout s / (s + a) on its channels
    ``washed`` (indices of S's rows), K_j(s) s / (s + a), realised with the poles of (F1) and
    one real pole -a per washed channel, A and C the same at every speed and B linear in B(V):
    column j [B_j - v_j; (C v_j) e_k], v_j = a (A + aI)^-1 B_j, C' = [C, 1, ...] (so the
    schedule blends to one realisation, as for F1)."""

    comp: Compensator
    a: float
    washed: tuple[int, ...]

    @property
    def order(self) -> int:
        return self.comp.order + len(self.washed)

    def continuous(self, V: float) -> tuple[NDArray, ...]:
        c, m = self.comp, len(self.washed)
        A0, B0 = c.A(), c.B_at(V)
        n = A0.shape[0]
        A = scipy.linalg.block_diag(A0, -self.a * np.eye(m))
        C = np.hstack([c.C(), np.ones((1, m))])
        B = np.vstack([B0, np.zeros((m, B0.shape[1]))])
        for k, j in enumerate(self.washed):
            v = self.a * np.linalg.solve(A0 + self.a * np.eye(n), B0[:, j])
            B[:n, j] = B0[:, j] - v
            B[n + k, j] = float((c.C() @ v)[0])
        return A, B @ c.S, C, np.zeros((1, c.S.shape[1]))

    def discrete(self, V: float, dt: float) -> tuple[NDArray, ...]:
        return tustin(*self.continuous(V), dt)

    def response(self, V: float, s: NDArray) -> NDArray:
        """K(s) (n_sensors, n_s): Eq. (F1) times the washout on the washed channels."""
        w = np.ones((self.comp.S.shape[0], len(s)), complex)
        w[list(self.washed)] = s / (s + self.a)
        B = self.comp.B_at(V)
        return np.einsum("ns,nc,cs,cy->ys", self.comp.basis(s), B, w, self.comp.S)

    def to_dict(self) -> dict:
        return {
            **self.comp.to_dict(),
            "structure": "K(s) = C (sI - A)^-1 B(V) W(s) S, W = s / (s + a) on the washed "
            "channels (Eqs. F1, F6 of control/fixed_order.py)",
            "washout_1_s": self.a,
            "washed_channels": list(self.washed),
            "order": self.order,
        }


@dataclass
class PointFigures:
    """What the constraints read at one model: the damping-margin excess (1/s, <= 0 met), the
    worst |S - 1/2|, the peak deflection (deg) and rate (deg/s) per m/s of gust."""

    root_excess: float
    s_half_peak: float
    deflection_deg: float
    rate_deg_s: float


@dataclass
class PointConstants:
    """What a model's constraints need that the controller does not change (built once):
    s of the Tustin grid, the channel plants S P_yu, S P_yw, the servo's deflection and rate
    per command (deg per rad), the knot weights of the schedule at V (Eq. F2)."""

    p: DesignPoint
    s: NDArray
    SPu: NDArray  # (n_channels, n_z)
    SPw: NDArray
    deflection: NDArray  # (n_z,) deg per rad of command
    rate: NDArray  # (n_z,) deg/s per rad of command
    w_knot: NDArray  # (n_knots,)

    @classmethod
    def of(cls, p: DesignPoint, S: NDArray, knots_ms: NDArray) -> PointConstants:
        s = (2 / p.dt) * (p.z - 1) / (p.z + 1)
        servo = (1 - p.servo_a) / (p.z - p.servo_a)  # Eq. (P1)
        w = np.array([np.interp(p.V, knots_ms, e) for e in np.eye(len(knots_ms))])
        deg = np.degrees(1.0)
        return cls(p, s, S @ p.Pyu, S @ p.Pyw, deg * servo, deg * p.omega_a * (1 - servo), w)


@dataclass
class Constraint:
    """One family of constraint values g (<= 0 met) at one model, with dg/dB(V) (order,
    n_channels, n_g) and dg/d(sigma, omega) (2 n_pairs, n_g), 1/s and rad/s."""

    g: NDArray
    dB: NDArray | None = None
    dpoles: NDArray | None = None


def constraints(
    comp: Compensator,
    c: PointConstants,
    alpha: float,
    t: Targets,
    grad: bool = True,
    disk: bool | None = None,
) -> dict[str, Constraint]:
    """The constraint values of Eq. (F1) closed on one design model (module docstring, Eq. F3)
    and their derivatives: frequency-wise from K(s) linear in B and rational in the poles;
    the roots' by first-order eigenvalue perturbation, d mu = w^H dA_cl v / (w^H v)."""
    p = c.p
    Bv = np.einsum("k,kic->ic", c.w_knot, comp.B_knots)
    Phi = comp.basis(c.s)  # (order, n_z)
    M, N = Phi[:, None, :] * c.SPu[None], Phi[:, None, :] * c.SPw[None]  # d(KP), d(KW) / dB
    KP, KW = np.einsum("icz,ic->z", M, Bv), np.einsum("icz,ic->z", N, Bv)
    Sens = 1.0 / (1.0 - KP)  # L = -K P_yu
    out = {}
    if grad:
        dPhi = _basis_pole_derivatives(comp, c.s)
        dKPp = np.einsum("piz,ic,cz->pz", dPhi, Bv, c.SPu)
        dKWp = np.einsum("piz,ic,cz->pz", dPhi, Bv, c.SPw)
    if p.margins_required if disk is None else disk:  # a mass case: held to stability only
        d = Sens - 0.5
        ad = np.abs(d)
        out["disk"] = Constraint(alpha * ad - 1.0)
        if grad:
            f = alpha * np.conj(d) / ad * Sens**2  # d|S - 1/2| = Re(conj(d)/|d| S^2 dKP)
            out["disk"].dB, out["disk"].dpoles = np.real(f * M), np.real(f * dKPp)
    cmd = KW * Sens  # command per m/s of gust
    for name, gain, cap in (
        ("deflection", c.deflection, t.deflection_cap_deg),
        ("rate", c.rate, t.rate_cap_deg_s),
    ):
        y = gain * cmd
        ay = np.abs(y)
        out[name] = Constraint(ay / cap - 1.0)
        if grad:
            f = np.conj(y) / np.maximum(ay, 1e-300) * gain / cap
            dcmd = N * Sens + (KW * Sens**2) * M
            dcmdp = dKWp * Sens + (KW * Sens**2) * dKPp
            out[name].dB, out[name].dpoles = np.real(f * dcmd), np.real(f * dcmdp)
    out["roots"] = _root_constraints(comp, Bv, p, grad)
    return out


def _basis_pole_derivatives(comp: Compensator, s: NDArray) -> NDArray:
    """(2 n_pairs, order, n_s): d/d sigma_i and d/d omega_i of the basis of Eq. (F1)."""
    n = len(comp.sigma)
    out = np.zeros((2 * n, comp.order, len(s)), complex)
    for i, (sg, w) in enumerate(zip(comp.sigma, comp.omega, strict=True)):
        sm = s - sg
        den = sm**2 + w**2
        d2 = den**2
        out[i, 2 * i], out[i, 2 * i + 1] = (2 * sm**2 - den) / d2, 2 * w * sm / d2
        out[n + i, 2 * i], out[n + i, 2 * i + 1] = -2 * w * sm / d2, (den - 2 * w**2) / d2
    return out


def _root_constraints(comp: Compensator, Bv: NDArray, p: DesignPoint, grad: bool) -> Constraint:
    """(Re lambda + min(sigma_0, zeta_0 |lambda|)) / ROOT_SCALE of every closed-loop root of
    the Tustin compensator on the design model (the rigid roots within NEUTRAL_TOL skipped),
    and its derivatives through A_cl = [[A + B_u D_k C, B_u C_k], [B_k C, A_k]]."""
    A, dt, S = comp.A(), p.dt, comp.S
    order, nx = comp.order, p.A.shape[0]
    I = np.eye(order)
    iM = np.linalg.inv(I - 0.5 * dt * A)
    BS = Bv @ S
    C = comp.C()
    Bd, CiM = dt * iM @ BS, C @ iM  # Tustin (``tustin``): B_k, C_k; D_k = C B_k / 2
    Acl = np.block(
        [[p.A + p.Bu @ (0.5 * C @ Bd) @ p.C, p.Bu @ CiM], [Bd @ p.C, iM @ (I + 0.5 * dt * A)]]
    )
    mu, V = np.linalg.eig(Acl)
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = np.log(mu.astype(complex)) / dt
    keep = np.isfinite(lam) & (np.abs(lam) > NEUTRAL_TOL)
    lam = lam[keep]
    a_lam = np.abs(lam)
    by_damping = (DAMPING_MARGIN * a_lam < DECAY_MARGIN) & (DAMPING_MARGIN * a_lam > DECAY_FLOOR)
    margin = np.minimum(DECAY_MARGIN, np.maximum(DAMPING_MARGIN * a_lam, DECAY_FLOOR))
    g = (lam.real + margin) / ROOT_SCALE
    if not grad:
        return Constraint(g)
    W, Vk = np.linalg.inv(V)[keep], V[:, keep]  # left eigenvectors: W V = I
    mu_k = mu[keep]

    def d_excess(dmu: NDArray) -> NDArray:
        """d g of the roots (axis 0) from d mu: lambda = log(mu) / dt."""
        col = (-1,) + (1,) * (dmu.ndim - 1)
        dl = dmu / (mu_k * dt).reshape(col)
        tilt = (np.where(by_damping, DAMPING_MARGIN, 0.0) * np.conj(lam) / a_lam).reshape(col)
        return (dl.real + np.real(tilt * dl)) / ROOT_SCALE

    u = S @ p.C @ Vk[:nx]  # (n_channels, n_roots)
    a = W[:, :nx] @ p.Bu[:, 0]
    b = (W[:, nx:] + 0.5 * a[:, None] * C) @ iM  # (n_roots, order): d(B_k, D_k) / dB
    dB = np.moveaxis(d_excess(dt * np.einsum("mi,cm->mic", b, u)), 0, -1)  # (order, nc, nm)
    dpoles = np.empty((2 * len(comp.sigma), len(lam)))
    n = len(comp.sigma)
    for j in range(2 * n):
        i = j % n
        dA = np.zeros((order, order))
        dA[2 * i : 2 * i + 2, 2 * i : 2 * i + 2] = np.eye(2) if j < n else [[0, 1], [-1, 0]]
        diM = iM @ (0.5 * dt * dA) @ iM
        dBd, dCd = dt * diM @ BS, C @ diM
        dAd = diM @ (I + 0.5 * dt * A) + iM @ (0.5 * dt * dA)
        dAcl = np.block([[p.Bu @ (0.5 * C @ dBd) @ p.C, p.Bu @ dCd], [dBd @ p.C, dAd]])
        dpoles[j] = d_excess(np.einsum("mi,ij,jm->m", W, dAcl, Vk))
    return Constraint(g, dB, dpoles)


def evaluate(comp: Compensator, p: DesignPoint, t: Targets | None = None) -> PointFigures:
    """The figures of Eq. (F1) closed on the design model at one point (module docstring)."""
    t = t or Targets()
    c = PointConstants.of(p, comp.S, comp.knots_ms)
    f = constraints(comp, c, 2.0, t, grad=False, disk=True)  # alpha 2: g + 1 = 2 |S - 1/2|
    rex = f["roots"].g
    s_half = float(np.max(f["disk"].g + 1.0) / 2.0)
    return PointFigures(
        float(rex.max() * ROOT_SCALE) if len(rex) else -np.inf,
        s_half,
        float((f["deflection"].g.max() + 1.0) * t.deflection_cap_deg),
        float((f["rate"].g.max() + 1.0) * t.rate_cap_deg_s),
    )


def disk_alpha(phase_deg: float) -> float:
    """Size alpha of the balanced disk with phase margin ``phase_deg`` (module docstring)."""
    s = 2.0 / np.cos(np.radians(phase_deg))  # g + 1/g
    g = 0.5 * (s + np.sqrt(s * s - 4.0))
    return 2.0 * (g - 1.0) / (g + 1.0)


@dataclass
class Targets:
    """The constraints of the optimisation (module docstring); ``rate_weight`` scales the rate
    family in the max (1: a hard constraint as the others; < 1: traded first, 0: left out)."""

    phase_deg: float = 47.0
    rate_cap_deg_s: float = 100.0
    deflection_cap_deg: float = 10.0
    rate_weight: float = 0.25


def dc_row(sigma: NDArray, omega: NDArray) -> tuple[NDArray, NDArray, NDArray]:
    """The basis of Eq. (F1) at s = 0, u (order,): a channel's DC gain is u . b_j, pair i
    [-sigma_i, omega_i] / (sigma_i^2 + omega_i^2); with du / d sigma_i, du / d omega_i (each
    (n_pairs, 2): the pair's two entries)."""
    den = sigma**2 + omega**2
    u = np.column_stack([-sigma / den, omega / den]).ravel()
    d2 = den**2
    du_ds = np.column_stack([(sigma**2 - omega**2) / d2, -2 * omega * sigma / d2])
    du_dw = np.column_stack([2 * sigma * omega / d2, (sigma**2 - omega**2) / d2])
    return u, du_ds, du_dw


class Problem:
    """Parameter vector <-> Compensator, scaled: sigma, omega in 10 1/s, B in ``bscale`` per
    channel; the merit over every model and its gradient: the soft max of Eq. (F3), or with
    ``per_model`` the mean over the models of each model's soft max against zero (Eq. F4), so
    a model that cannot be held does not take the whole gradient. ``washout``: the channels
    (indices of ``S``'s rows) whose DC gain is held at zero at every knot (Eq. F5: b_j
    projected off the basis at s = 0, u of ``dc_row``; Tustin keeps it: s = 0 is z = 1)."""

    def __init__(
        self,
        points: list[DesignPoint],
        S: NDArray,
        knots: list[float],
        n_pairs: int,
        bscale: NDArray,
        targets: Targets,
        per_model: bool = False,
        washout: tuple[int, ...] = (),
    ):
        self.points, self.S, self.knots = points, S, np.asarray(knots, float)
        self.nc, self.nk, self.np = S.shape[0], len(knots), n_pairs
        self.bscale, self.t = bscale, targets
        self.per_model, self.washout = per_model, tuple(washout)
        if any(not 0 <= j < self.nc for j in self.washout):
            raise CaseError("washout", self.washout, f"channel indices in 0..{self.nc - 1}")
        self.alpha = disk_alpha(targets.phase_deg)
        self.consts = [PointConstants.of(p, S, self.knots) for p in points]
        nb = self.nk * 2 * n_pairs * self.nc
        self.bounds = [(-20.0, -0.05)] * n_pairs + [(0.1, 20.0)] * n_pairs
        self.bounds += [(-1e3, 1e3)] * nb

    def _raw(self, x: NDArray) -> tuple[NDArray, NDArray, NDArray]:
        """sigma, omega (1/s, rad/s) and B before the washout of Eq. (F5)."""
        n = self.np
        B = x[2 * n :].reshape(self.nk, 2 * n, self.nc) * self.bscale[None, None, :]
        return 10 * x[:n], 10 * x[n : 2 * n], B

    def comp(self, x: NDArray) -> Compensator:
        sigma, omega, B = self._raw(x)
        if self.washout:  # Eq. (F5): b_j - u (u . b_j) / (u . u)
            u = dc_row(sigma, omega)[0]
            w = list(self.washout)
            B = B.copy()
            B[:, :, w] -= (
                np.einsum("i,kiw->kw", u, B[:, :, w])[:, None, :] * (u / (u @ u))[None, :, None]
            )
        return Compensator(sigma, omega, B, self.knots, self.S)

    def figures(self, x: NDArray) -> list[PointFigures]:
        c = self.comp(x)
        return [evaluate(c, p, self.t) for p in self.points]

    def model_families(self, x: NDArray, grad: bool = True) -> list[list[tuple]]:
        """Per model: (knot weights, constraint family) of each family, the rate weighted."""
        comp, out = self.comp(x), []
        for c in self.consts:
            fams = []
            for name, f in constraints(comp, c, self.alpha, self.t, grad).items():
                w = self.t.rate_weight if name == "rate" else 1.0
                if w == 0.0:  # the rate left out
                    continue
                if w != 1.0:
                    f = Constraint(*(None if d is None else w * d for d in (f.g, f.dB, f.dpoles)))
                fams.append((c.w_knot, f))
            out.append(fams)
        return out

    def families(self, x: NDArray, grad: bool = True) -> list[tuple[NDArray, Constraint]]:
        """(knot weights, constraint family) of every model, the rate family weighted."""
        return [f for m in self.model_families(x, grad) for f in m]

    def merit(self, x: NDArray, beta: float, grad: bool = True):
        """Eq. (F3): the soft max (1/beta) log sum exp(beta g) over every constraint value g of
        every model (-> max g as beta grows; <= 0: every goal met); with ``per_model`` Eq. (F4):
        the mean over the models m of (1/beta) log(1 + sum_m exp(beta g)) (-> max(0, max_m g));
        and the gradient in x."""
        groups = self.model_families(x, grad) if self.per_model else [self.families(x, grad)]
        F, gB = 0.0, np.zeros((self.nk, 2 * self.np, self.nc))
        gp = np.zeros(2 * self.np)
        for fam in groups:
            tops = [float(f.g.max()) for _, f in fam if len(f.g)]
            top = max(tops + ([0.0] if self.per_model else []))
            e = [np.exp(beta * (f.g - top)) for _, f in fam]
            Z = sum(float(ei.sum()) for ei in e) + (np.exp(-beta * top) if self.per_model else 0.0)
            F += top + np.log(Z) / beta
            if grad:
                for ei, (wk, f) in zip(e, fam, strict=True):
                    gB += wk[:, None, None] * (f.dB @ ei)[None] / Z
                    gp += (f.dpoles @ ei) / Z
        F, gB, gp = F / len(groups), gB / len(groups), gp / len(groups)
        if not grad:
            return F
        if self.washout:
            gB, gp = self._washout_chain(x, gB, gp)
        return F, np.concatenate([10.0 * gp, (gB * self.bscale[None, None, :]).ravel()])

    def _washout_chain(self, x: NDArray, gB: NDArray, gp: NDArray) -> tuple[NDArray, NDArray]:
        """The gradient in the raw B and the poles through Eq. (F5): B_eff = b - u (u . b) /
        (u . u), so dF/db = P dF/dB_eff, and dF/du = -G (u.b)/uu - b (G.u)/uu + 2 u (u.b)(G.u)/
        uu^2 (G = dF/dB_eff), taken to sigma, omega by ``dc_row``'s derivatives."""
        sigma, omega, B = self._raw(x)
        u, du_ds, du_dw = dc_row(sigma, omega)
        uu = u @ u
        gB, gp = gB.copy(), gp.copy()
        n = self.np
        for j in self.washout:
            for k in range(self.nk):
                G, b = gB[k, :, j].copy(), B[k, :, j]
                ub, Gu = u @ b, G @ u
                gB[k, :, j] = G - u * Gu / uu
                dFdu = -G * ub / uu - b * Gu / uu + 2 * u * ub * Gu / uu**2
                dFdu = dFdu.reshape(n, 2)
                gp[:n] += np.sum(dFdu * du_ds, axis=1)
                gp[n:] += np.sum(dFdu * du_dw, axis=1)
        return gB, gp

    def worst(self, x: NDArray) -> float:
        """max g over the set (<= 0: every goal met, the rate as weighted)."""
        return float(max(f.g.max() for _, f in self.families(x, False) if len(f.g)))

    def worst_per_model(self, x: NDArray) -> list[float]:
        """max g of each model (the order of ``points``)."""
        return [
            float(max(f.g.max() for _, f in m if len(f.g))) for m in self.model_families(x, False)
        ]

    def score(self, x: NDArray) -> float:
        """What ``optimise`` keeps the least of: the max g over the set (Eq. F3's limit), or with
        ``per_model`` the mean over the models of max(0, max_m g) (Eq. F4's)."""
        if not self.per_model:
            return self.worst(x)
        return float(np.mean(np.maximum(0.0, self.worst_per_model(x))))

    def objective(self, x: NDArray) -> float:
        """Mean over the models of the peak rate demand relative to its cap."""
        return float(np.mean([q.rate_deg_s / self.t.rate_cap_deg_s for q in self.figures(x)]))


def washout_channels(sensors: list[str], names: tuple[str, ...]) -> tuple[int, ...]:
    """The channels (``channels``) of the sensors ``names`` (Eq. F5's washout)."""
    ch = channels(sensors)
    out = []
    for n in names:
        if n not in sensors:
            raise CaseError("--washout", n, "one of the sensors " + ",".join(sensors))
        out.append(next(j for j, g in enumerate(ch) if sensors.index(n) in g))
    return tuple(sorted(set(out)))


def select_points(points: list[DesignPoint], top_ms: dict[str, float]) -> list[DesignPoint]:
    """The models of ``points`` whose label's case (before '@') is held to at most
    ``top_ms[case]`` (a case not named: every speed), e.g. {'m30': 55.0}: each mass case only
    to the speeds where it can be held."""
    return [p for p in points if p.V <= top_ms.get(p.label.split("@")[0], np.inf)]


def fit_reference(
    prob: Problem, refs: list[tuple[DesignPoint, NDArray]], n_starts: int, rng
) -> NDArray:
    """Starting parameters: Eq. (F1) fitted to a reference controller's response at each knot
    (``refs``: the knot's design point and the reference K (n_sensors, n_z) on its grid), the
    error weighted by the loop it changes, |P_yu,j S_ref| (channel j), B by linear least
    squares for given poles, the poles by Nelder-Mead from ``n_starts`` seeds."""
    rows = []
    for p, Kref in refs:
        s = (2 / p.dt) * (p.z - 1) / (p.z + 1)
        Sref = 1.0 / (1.0 - np.einsum("yz,yz->z", Kref, p.Pyu))
        P = prob.S @ p.Pyu  # channel plants (mean of the sensors)
        Kch = np.array([Kref[prob.S[j] > 0].sum(axis=0) for j in range(prob.nc)])
        rows.append((s, np.abs(P * Sref[None, :]), Kch))

    def solve(x_poles: NDArray) -> tuple[float, NDArray]:
        n = prob.np
        comp = Compensator(10 * x_poles[:n], 10 * x_poles[n:], np.zeros((1, 1, 1)), [0], prob.S)
        cost, Bs = 0.0, []
        for s, W, Kch in rows:
            Phi = comp.basis(s)  # (order, n_z)
            B = np.zeros((2 * n, prob.nc))
            for j in range(prob.nc):
                M = (Phi * W[j][None, :]).T
                rhs = W[j] * Kch[j]
                Mr, rr = np.vstack([M.real, M.imag]), np.concatenate([rhs.real, rhs.imag])
                B[:, j] = np.linalg.lstsq(Mr, rr, rcond=None)[0]
                cost += float(np.sum((Mr @ B[:, j] - rr) ** 2) / max(np.sum(rr**2), 1e-300))
            Bs.append(B)
        return cost, np.array(Bs)

    best = None
    for _ in range(n_starts):
        x0 = np.concatenate(
            [-rng.uniform(0.5, 5.0, prob.np), rng.uniform(0.5, 6.0, prob.np)]
        )  # poles 5-50 1/s, 0.8-10 Hz
        r = minimize(lambda x: solve(x)[0], x0, method="Nelder-Mead", options={"maxiter": 400})
        if best is None or r.fun < best[0]:
            best = (r.fun, r.x)
    xp = best[1]
    xp[: prob.np] = -np.abs(xp[: prob.np])
    xp[prob.np :] = np.maximum(np.abs(xp[prob.np :]), 0.1)  # omega >= 1 rad/s: a real pair
    # (omega = 0) would leave one state of its block unobservable through C = [1, 0]
    B = solve(xp)[1] / prob.bscale[None, None, :]
    return np.concatenate([xp, B.ravel()])


BETAS = (5.0, 20.0, 60.0, 200.0)  # soft-max sharpness, one L-BFGS-B run each (Eq. F3)


MAX_LINE_SEARCH = 60  # L-BFGS-B's evaluations per line search (SciPy's default 20 fails where a
# root near the neutral ones moves fast: the 30 % case at 55 m/s, 0.13 1/s per 1e-4 of a gain)


def optimise(prob: Problem, x0: NDArray, max_iter: int = 200) -> tuple[NDArray, dict]:
    """Every parameter at once (the poles and every knot's gains): SciPy's L-BFGS-B on the
    soft max of Eq. (F3) (or F4) with its analytic gradient, sharpened through BETAS
    (``max_iter`` iterations each), each stage from the best point so far (a stage whose line
    search fails returns its last trial, which can be worse), the best kept by ``score``:
    (x, record)."""
    lo = np.array([b[0] for b in prob.bounds])
    hi = np.array([b[1] for b in prob.bounds])
    x = np.clip(x0, lo, hi)
    best = (prob.score(x), x)
    rec = {"start_worst": prob.worst(x), "start_score": best[0], "stages": []}
    for beta in BETAS:
        r = minimize(
            prob.merit, best[1], args=(beta,), jac=True, method="L-BFGS-B", bounds=prob.bounds,
            options={"maxiter": max_iter, "maxls": MAX_LINE_SEARCH},
        )  # fmt: skip
        w, sc = prob.worst(r.x), prob.score(r.x)
        if sc < best[0]:
            best = (sc, r.x.copy())
        LOG.info("beta %g: soft max %.4g, max %.4g, score %.4g (%d iterations)", beta, r.fun, w,
                 sc, r.nit)  # fmt: skip
        rec["stages"].append(
            {"beta": beta, "soft_max": float(r.fun), "max": w, "score": sc, "nit": r.nit}
        )
    rec.update(
        {"worst": prob.worst(best[1]), "score": best[0], "objective": prob.objective(best[1])}
    )
    return best[1], rec


def design_fixed_order(
    points: list[DesignPoint],
    sensors: list[str],
    knots_ms: list[float],
    refs: list[tuple[DesignPoint, NDArray]],
    n_pairs: int = 3,
    targets: Targets | None = None,
    max_iter: int = 200,
    seed: int = 0,
    n_fit_starts: int = 6,
    sensor_noise: NDArray | None = None,
    per_model: bool = False,
    washout: tuple[str, ...] = (),
) -> tuple[Compensator, dict]:
    """The compensator of Eq. (F1) (module docstring): start fitted to ``refs``, then the
    joint search on ``points`` (Eq. F3, or F4 with ``per_model``; the sensors of ``washout``
    with no DC gain, Eq. F5); (compensator, record with the optimum's figures). The gains are
    scaled by 1e-2 / ``sensor_noise`` of each channel's first sensor (default 1)."""
    if n_pairs < 1:
        raise CaseError("--order", 2 * n_pairs, "an even order >= 2 (pole pairs of Eq. F1)")
    t = targets or Targets()
    S = selector(sensors)
    noise = np.ones(len(sensors)) if sensor_noise is None else np.asarray(sensor_noise, float)
    bscale = np.array([1e-2 / noise[g[0]] for g in channels(sensors)])
    prob = Problem(
        points, S, knots_ms, n_pairs, bscale, t, per_model, washout_channels(sensors, washout)
    )
    x0 = fit_reference(prob, refs, n_fit_starts, np.random.default_rng(seed))
    x, rec = optimise(prob, x0, max_iter)
    comp = prob.comp(x)
    rec.update(
        {
            "targets": dict(t.__dict__),
            "merit": "F4 per model" if per_model else "F3 max",
            "washout": list(washout),
            "seed": seed,
            "models": [p.label for p in points],
            "figures": [point_record(comp, p) for p in points],
        }
    )
    return comp, rec


def point_record(comp: Compensator, p: DesignPoint) -> dict:
    """One model's figures in the units of the goal (disk dB / deg, deg and deg/s per m/s)."""
    q = evaluate(comp, p)
    a = 1.0 / q.s_half_peak
    g = (1 + a / 2) / (1 - a / 2) if a < 2 else np.inf
    gain_db = finite_or_null(float(20 * np.log10(g)))  # an infinite margin: null
    # an infinite gain margin's phase margin is its limit, 90 deg (a number, not null)
    phase = float(np.degrees(np.arccos(min(1.0, 2 / (g + 1 / g))))) if np.isfinite(g) else 90.0
    return {
        "model": p.label,
        "root_excess_1_s": q.root_excess,
        "disk_gain_db": gain_db,
        "disk_phase_deg": phase,
        "peak_deflection_deg_per_ms": q.deflection_deg,
        "peak_rate_deg_s_per_ms": q.rate_deg_s,
    }
