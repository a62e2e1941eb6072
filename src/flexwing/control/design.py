"""Controller design on the plant of control/plant.py (issue 15, item 2).

Design model. The plant at a design speed is split by an ordered real Schur form into its
stable part (|z| < exp(-SPLIT_RATE dt)) and the rest (unstable, neutral and slow roots, kept
exactly), decoupled by a Sylvester equation; the stable part is reduced by the existing
balanced truncation (linear/reduction.py, H-infinity error bound 2 sum of the discarded Hankel
singular values, stated in the result); the kept part is made minimal (``minimal_part``:
the neutral rigid roots the actuators cannot move or the sensors cannot see, e.g. the
translations and the lateral rigid body under symmetric elevons, drop out).

(a) LQG: u = -K x_hat, K = ``control.dlqr(A, B, Q, R)`` with Q = C_s^T W C_s + eps I (sensors
scaled by their noise, W = ``perf_weight``), R = I (rad^-2); the predictor Kalman filter
x_hat' = A x_hat + B u + L (y - C x_hat), L = A P C^T (C P C^T + RN)^-1 with P from
``scipy.linalg.solve_discrete_are`` (as ``control.dlqe``, which refuses the round-off asymmetry
of G QN G^T), process
noise on the actuator inputs (``ltr`` times, loop transfer recovery at the plant input) and the
uniform gust; controller x_k' = (A - B K - L C) x_k + L y, c = -K x_k (order = design model).
With ``rate_weight`` r > 0 the regulator also penalises the command change per step,

    J = sum x'Qx + c'c + r (c_k - c_{k-1})'(c_k - c_{k-1}),                                (D1)

an LQR on (x, c_{k-1}) with input dc_k; the controller holds its last command (order + n_act)
and its gain at z = -1 falls with r (the plain design's Nyquist chatter, docs/control.md).

(a') LQG with loop transfer recovery at the plant input (``lqg_ltr``, design 'lqg-ltr'): the
LQR gain of (A e^(sigma dt), B_u) (a prescribed decay sigma = ``decay_rate``: closed-loop roots
decay faster than sigma, and the neutral roots of the design model leave the unit circle, where
the discrete Riccati equations have no stabilising solution), control weight R chosen per design
speed from ``CONTROL_WEIGHTS`` for the largest disk margins of the LQR loop K (zI - A)^-1 B_u
(the target), and a Kalman filter with fictitious process noise q^2 B_u B_u^T at the actuator
input (q = ``ltr_q``) in the current-estimator (filter) form,

    x_hat(k|k) = x_bar + M (y - C x_bar),  c = -K x_hat(k|k),  x_bar' = A x_hat(k|k) + B_u c,  (D2)

M = P C^T (C P C^T + RN)^-1: controller A_k = (A - B_u K)(I - M C), B_k = (A - B_u K) M,
C_k = -K (I - M C), D_k = -K M. With the filter form the loop broken at the plant input
recovers the LQR loop as q grows when the design model is minimum phase with C B_u of full
rank (Maciejowski 1985); the predictor form (``lqg``) recovers it only up to a one-step
delay, which is what capped its margins. On the 10 x 4 SFW (q = 100) the recovery at the design
speed is complete to the printed digits (docs/control.md). Several design speeds give a
scheduled controller (controller.py, Eq. S1). With ``rate_weight`` r > 0 the regulator is the
LQR of Eq. (D1) on (x, c_{k-1}) with input dc_k and cost x'Qx + c'Rc + r dc'dc,

    c_k = c_{k-1} - K_x x_hat(k|k) - K_c c_{k-1}:  controller states (x_bar, c_{k-1}),       (D3)

its gain rolled off above the rigid/BFF band (the mass cases' 27-28 Hz wing modes,
docs/control.md); the recovery is then partial (the held command is one more step).

(a'') Low-speed fade of a schedule (``faded_schedule``, ``--fade V=w``): below the lowest design
speed V_1 (under the open-loop BFF, where the LTR point designs fail, docs/control.md) the
schedule holds the point design of V_1 at a gain w < 1,

    K_V(z) = w K_1(z)  (a point at V, re-sampled to ds / V),  blended to K_1 by Eq. S1,      (D4)

so at a speed U between them the command is (w + (1 - w) (U - V) / (V_1 - V)) K_1 y: the loop
gain is lowered where the open loop is stable and K_1's disk margins are short (10 x 8 SFW,
V_1 = 45 m/s: 2.4 dB / 15 deg at 25 m/s with w = 1), and is the full design from V_1.

(b) Output feedback: c = K y, a fixed static gain from the sensors to the commands, found by
Nelder-Mead (seeded, deterministic) on the design models at every design speed: the least
damping ratio of the roots below ``F_MAX_HZ`` brought above ``target_damping``, the disk
margins of the loop above 6 dB / 45 deg and the gust demand below a cap, as penalties
(``output_feedback``; order 0: the same gain at every sample rate).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import NDArray
from scipy.optimize import minimize

from flexwing.control.controller import Controller
from flexwing.control.loops import design_frequencies, disk_margin, frequency_responses
from flexwing.control.plant import Actuator, control_plant, sensor_kind
from flexwing.errors import CaseError
from flexwing.linear.assemble import CoupledModel
from flexwing.linear.reduction import balanced_truncation
from flexwing.linear.statespace import DiscreteStateSpace
from flexwing.model.parts import Aircraft

SPLIT_RATE = 0.05  # 1/s: roots decaying slower than this are kept exactly (not reduced)
F_MAX_HZ = 15.0  # output feedback: roots below this frequency are damped (BFF 3.6 Hz, 1sfb ~6)
CONTROL_WEIGHTS = (1e4, 3e4, 1e5, 3e5, 1e6)  # lqg-ltr: R tried per design speed (rad^-2)
SENSOR_NOISE = {"q": 1e-3, "az": 1e-2, "root_mx": 1.0, "tip_uz": 1e-3}  # 1-sigma, SI units


@dataclass
class DesignModel:
    """The reduced plant (inputs: commands then w_gust; outputs: sensors), the states kept and
    the error bound of the truncated stable part."""

    ss: DiscreteStateSpace
    n_full: int
    n_kept_exact: int
    n_balanced: int
    error_bound: float

    def to_dict(self) -> dict:
        return {
            "n_full": self.n_full,
            "n_kept_exact": self.n_kept_exact,
            "n_balanced": self.n_balanced,
            "order": self.ss.n_states,
            "balanced_truncation_error_bound": self.error_bound,
        }


def sensor_noise(name: str) -> float:
    """1-sigma noise of a sensor (``SENSOR_NOISE`` by kind)."""
    return SENSOR_NOISE[sensor_kind(name)]


def design_model(
    plant: DiscreteStateSpace, order: int | None = None, tol: float = 1e-4
) -> DesignModel:
    """The design model of the plant's sensors (module docstring): stable part balanced to
    ``order`` states or to the bound ``tol`` (relative to the largest Hankel value)."""
    ns = len(plant.info["sensors"])
    A, B, C = plant.A, plant.B, plant.C[:ns]
    r = float(np.exp(-SPLIT_RATE * plant.dt))
    T, Z, sdim = scipy.linalg.schur(A, output="real", sort=lambda x, y: np.hypot(x, y) < r)
    T11, T12, T22 = T[:sdim, :sdim], T[:sdim, sdim:], T[sdim:, sdim:]
    X = scipy.linalg.solve_sylvester(T11, -T22, -T12)  # T11 X - X T22 = -T12
    Bz, Cz = Z.T @ B, C @ Z
    B1, B2 = Bz[:sdim] - X @ Bz[sdim:], Bz[sdim:]
    C1, C2 = Cz[:, :sdim], Cz[:, :sdim] @ X + Cz[:, sdim:]
    D0 = np.zeros((ns, B.shape[1]))
    stable = DiscreteStateSpace(T11, B1, C1, D0, plant.dt)
    red = balanced_truncation(stable, order=order, tol=None if order else tol)
    Ak, Bk, Ck = minimal_part(T22, B2, C2)
    nk, nb = Ak.shape[0], red.model.n_states
    Ad = scipy.linalg.block_diag(Ak, red.model.A)
    Bd = np.vstack([Bk.reshape(nk, -1), red.model.B])
    Cd = np.hstack([Ck.reshape(ns, nk), red.model.C])
    names = [f"kept_{i}" for i in range(nk)] + [f"balanced_{i}" for i in range(nb)]
    ss = DiscreteStateSpace(
        Ad,
        Bd,
        Cd,
        D0,
        plant.dt,
        names,
        list(plant.input_names),
        list(plant.output_names[:ns]),
        dict(plant.info),
    )
    return DesignModel(ss, plant.n_states, nk, nb, red.error_bound)


def _krylov_basis(A: NDArray, B: NDArray, tol: float) -> NDArray:
    """Orthonormal basis of span{B, A B, A^2 B, ...} (block Arnoldi, rank by the pivoted QR)."""
    n = A.shape[0]
    V = np.zeros((n, 0))
    W = B / max(np.linalg.norm(B), 1e-300)
    for _ in range(n):
        W = W - V @ (V.T @ W)
        W = W - V @ (V.T @ W)  # twice is enough (Kahan)
        if W.size == 0:
            break
        Q, R, _ = scipy.linalg.qr(W, mode="economic", pivoting=True)
        r = int(np.sum(np.abs(np.diag(R)) > tol))
        if r == 0:
            break
        V = np.hstack([V, Q[:, :r]])
        if V.shape[1] >= n:
            break
        W = A @ Q[:, :r]
    return V


def minimal_part(A: NDArray, B: NDArray, C: NDArray, tol: float = 1e-9) -> tuple[NDArray, ...]:
    """(A, B, C) restricted to its controllable, then observable subspace (the Kalman
    decomposition's minimal part; python-control's ``minreal`` needs slycot)."""
    Vc = _krylov_basis(A, B, tol)
    A, B, C = Vc.T @ A @ Vc, Vc.T @ B, C @ Vc
    Vo = _krylov_basis(A.T, C.T, tol)
    return Vo.T @ A @ Vo, Vo.T @ B, C @ Vo


def _scales(sensors: list[str]) -> NDArray:
    return np.array([sensor_noise(s) for s in sensors])


def lqg(
    dm: DesignModel,
    n_act: int,
    perf_weight: float = 1e-4,
    ltr: float = 1e2,
    gust_intensity: float = 1.0,
    state_weight: float = 1e-6,
    rate_weight: float = 0.0,
    sensor_weights: dict[str, float] | None = None,
) -> tuple[NDArray, ...]:
    """(A_k, B_k, C_k, D_k) of the observer-based LQG controller on the design model (module
    docstring); python-control's dlqr and dlqe (no hand-written Riccati). ``rate_weight`` > 0:
    the command change is penalised too (Eq. D1), the controller holds its last command.
    ``sensor_weights`` name -> w multiplies that sensor's term of Q (default 1; e.g. root_mx
    for gust-load alleviation, control/gla.py)."""
    import control

    ss = dm.ss
    sensors = list(ss.output_names)
    A, Bu, G, C = ss.A, ss.B[:, :n_act], ss.B, ss.C
    Cn = C / _scales(sensors)[:, None]
    w = np.array([(sensor_weights or {}).get(s, 1.0) for s in sensors])
    Q = perf_weight * Cn.T @ (w[:, None] * Cn) + state_weight * np.eye(ss.n_states)
    QN = np.diag([ltr] * n_act + [gust_intensity])
    RN = np.diag(_scales(sensors) ** 2)
    W = G @ QN @ G.T  # symmetrised: control.dlqe refuses round-off asymmetry of G QN G^T
    P = scipy.linalg.solve_discrete_are(A.T, C.T, 0.5 * (W + W.T), RN)
    L = A @ P @ C.T @ np.linalg.inv(C @ P @ C.T + RN)  # predictor gain (control.dlqe's L)
    if rate_weight > 0:
        Ak, Bk, Ck = _rate_weighted(A, Bu, C, L, 0.5 * (Q + Q.T), rate_weight)
    else:
        K, _, _ = control.dlqr(A, Bu, 0.5 * (Q + Q.T), np.eye(n_act))
        Ak, Bk, Ck = A - Bu @ K - L @ C, L, -K
    if np.min(np.abs(np.linalg.eigvals(Ak) + 1.0)) < 1e-9:
        raise CaseError("LQG controller", "a pole at z = -1", "a design that can be re-sampled")
    return Ak, Bk, Ck, np.zeros((n_act, len(sensors)))


def lqr_loop_margins(A: NDArray, Bu: NDArray, K: NDArray, dt: float) -> tuple[float, float]:
    """Disk margins (dB, deg) of the LQR loop K (zI - A)^-1 B_u broken at the first input."""
    zs = np.exp(1j * design_frequencies(dt) * dt)
    return disk_margin(frequency_responses(A, Bu, K, zs)[0, 0])


def lqg_ltr(
    dm: DesignModel,
    n_act: int,
    ltr_q: float = 1e2,
    control_weight: float | None = None,
    decay_rate: float = 1.0,
    perf_weight: float = 1e-4,
    state_weight: float = 1e-6,
    gust_intensity: float = 1.0,
    rate_weight: float = 0.0,
) -> tuple[tuple[NDArray, ...], dict]:
    """((A_k, B_k, C_k, D_k), record) of the LTR controller of Eq. (D2) (module docstring):
    ``control_weight`` None picks R from CONTROL_WEIGHTS by the LQR loop's disk margins;
    ``rate_weight`` > 0 penalises the command change as well (Eq. D3)."""
    import control

    ss = dm.ss
    sensors = list(ss.output_names)
    A, Bu, G, C = ss.A, ss.B[:, :n_act], ss.B[:, n_act:], ss.C
    n, scales = ss.n_states, _scales(sensors)
    Cn = C / scales[:, None]
    Q = perf_weight * Cn.T @ Cn + state_weight * np.eye(n)
    As = A * np.exp(decay_rate * ss.dt)  # prescribed decay: roots of A - B K inside e^(-sigma dt)

    def regulator(R: float) -> tuple[NDArray, tuple[float, float]]:
        if rate_weight > 0:  # Eq. (D3): the LQR on (x, c_prev) with input dc
            Aa, Ba = _held_command(As, Bu)
            Qa = scipy.linalg.block_diag(0.5 * (Q + Q.T), R * np.eye(n_act))
            K = _dlqr(Aa, Ba, Qa, rate_weight * np.eye(n_act))
            return K, lqr_loop_margins(_held_command(A, Bu)[0], Ba, K, ss.dt)
        K, _, _ = control.dlqr(As, Bu, 0.5 * (Q + Q.T), R * np.eye(n_act))
        return K, lqr_loop_margins(A, Bu, K, ss.dt)

    tried = CONTROL_WEIGHTS if control_weight is None else (control_weight,)
    designs = {R: regulator(R) for R in tried}
    R = max(designs, key=lambda r: min(designs[r][1][0] / 7.66, designs[r][1][1] / 45.0))
    K, target = designs[R]
    W = ltr_q**2 * Bu @ Bu.T + gust_intensity * G @ G.T
    RN = np.diag(scales**2)
    P = scipy.linalg.solve_discrete_are(As.T, C.T, 0.5 * (W + W.T), RN)
    M = P @ C.T @ np.linalg.inv(C @ P @ C.T + RN)  # filter gain (control.dlqe's M)
    if rate_weight > 0:
        mats = _held_command_ltr(A, Bu, M, C, K)
    else:
        IMC, AK = np.eye(n) - M @ C, A - Bu @ K
        mats = (AK @ IMC, AK @ M, -K @ IMC, -K @ M)
    if np.min(np.abs(np.linalg.eigvals(mats[0]) + 1.0)) < 1e-9:
        raise CaseError("LTR controller", "a pole at z = -1", "a design that can be re-sampled")
    rec = {"control_weight": R, "lqr_disk_gain_db": target[0], "lqr_disk_phase_deg": target[1]}
    return mats, rec


def _held_command(A: NDArray, Bu: NDArray) -> tuple[NDArray, NDArray]:
    """(A_a, B_a) of the state (x, c_prev) with input dc = c_k - c_{k-1} (Eq. D1, D3)."""
    n, na = Bu.shape
    I = np.eye(na)
    return np.block([[A, Bu], [np.zeros((na, n)), I]]), np.vstack([Bu, I])


def _held_command_ltr(A, Bu, M, C, K) -> tuple[NDArray, ...]:
    """The filter-form controller of Eq. (D3): x_hat = x_bar + M (y - C x_bar), c = c_prev -
    K (x_hat, c_prev); states (x_bar, c_prev), the command held exactly (no estimate)."""
    n, na = Bu.shape
    I = np.eye(na)
    IMC = np.eye(n) - M @ C
    Kx, Kc = K[:, :n], K[:, n:]
    Cc, Dc = np.hstack([-Kx @ IMC, I - Kc]), -Kx @ M
    Ak = scipy.linalg.block_diag(A @ IMC, np.zeros((na, na))) + np.vstack([Bu, I]) @ Cc
    Bk = np.vstack([A @ M, np.zeros((na, C.shape[0]))]) + np.vstack([Bu, I]) @ Dc
    return Ak, Bk, Cc, Dc


def _dlqr(A: NDArray, B: NDArray, Q: NDArray, R: NDArray) -> NDArray:
    """The LQR gain K = (R + B'XB)^-1 B'XA, X from ``scipy.linalg.solve_discrete_are``
    unbalanced: the balancing of control.dlqr's call fails the QZ reordering on the integrator
    at z = 1 of Eq. (D1) for some weights (gust-load alleviation, control/gla.py)."""
    X = scipy.linalg.solve_discrete_are(A, B, Q, R, balanced=False)
    return np.linalg.solve(R + B.T @ X @ B, B.T @ X @ A)


def _rate_weighted(A, Bu, C, L, Q, rate_weight: float) -> tuple[NDArray, ...]:
    """The LQR on (x, c_prev) with input dc = c_k - c_{k-1} and cost x'Qx + c'c + r dc'dc
    (Eq. D1), closed on the predictor estimate: controller states (x_hat, c_prev)."""

    n, na = Bu.shape
    I = np.eye(na)
    Aa = np.block([[A, Bu], [np.zeros((na, n)), I]])
    Ba = np.vstack([Bu, I])
    Ka = _dlqr(Aa, Ba, scipy.linalg.block_diag(Q, I), rate_weight * I)
    Kx, Kc = Ka[:, :n], Ka[:, n:]
    Cc = np.hstack([-Kx, I - Kc])  # c_k = c_{k-1} + dc_k
    Ak = (
        np.block([[A - L @ C, np.zeros((n, na))], [np.zeros((na, n + na))]])
        + np.vstack([Bu, I]) @ Cc
    )
    return Ak, np.vstack([L, np.zeros((na, C.shape[0]))]), Cc


def _lightest_damping(A: NDArray, dt: float) -> float:
    """Least damping ratio of the roots of A below F_MAX_HZ (z = 1 neutral roots skipped)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = np.log(np.linalg.eigvals(A).astype(complex)) / dt
    keep = np.isfinite(lam) & (np.abs(lam) > 1e-3) & (np.abs(lam) < 2 * np.pi * F_MAX_HZ)
    lam = lam[keep]
    return float(np.min(-lam.real / np.abs(lam))) if len(lam) else 1.0


def output_feedback(
    dms: list[DesignModel],
    n_act: int,
    target_damping: float = 0.03,
    demand_cap_deg: float = 5.0,
    max_iter: int = 600,
) -> NDArray:
    """K (n_act, n_sensors) of c = K y, fixed over the design speeds (module docstring): the
    cost at each speed is 100 max(0, target - least damping) + max(0, 6 - disk gain margin dB)
    + max(0, 45 - disk phase margin deg) / 7.5 + max(0, peak |c| per m/s of uniform gust -
    ``demand_cap_deg``), the margins of loop 1 (the single-actuator case; more loops share
    the damping term only)."""
    sensors = list(dms[0].ss.output_names)
    scale = 1e-4 / _scales(sensors)  # a unit gain: 0.01 rad (0.6 deg) per 100 noise sigmas
    ns = len(sensors)
    pre = []
    for dm in dms:
        zs = np.exp(1j * design_frequencies(dm.ss.dt) * dm.ss.dt)
        G = frequency_responses(dm.ss.A, dm.ss.B, dm.ss.C, zs)  # (ns, n_in, n_z)
        pre.append((dm, G[:, 0], G[:, -1]))

    def gains(k: NDArray) -> NDArray:
        return k.reshape(n_act, ns) * scale

    def cost(k: NDArray) -> float:
        K, total = gains(k), 1e-4 * float(k @ k)
        for dm, Gu, Gw in pre:
            Acl = dm.ss.A + dm.ss.B[:, :n_act] @ K @ dm.ss.C
            total += 100.0 * max(target_damping - _lightest_damping(Acl, dm.ss.dt), 0.0)
            KG = K[0] @ Gu
            gm, pm = disk_margin(-KG)
            peak = float(np.degrees(np.max(np.abs((K[0] @ Gw) / (1.0 - KG)))))
            total += max(0.0, 6.0 - gm) + max(0.0, 45.0 - pm) / 7.5
            total += max(0.0, peak - demand_cap_deg)
        return total

    best = None
    for seed in _seeds(sensors, n_act):
        res = minimize(
            cost,
            seed,
            method="Nelder-Mead",
            options={"maxiter": max_iter, "xatol": 1e-3, "fatol": 1e-6},
        )
        if best is None or res.fun < best.fun:
            best = res
    return gains(best.x)


def _seeds(sensors: list[str], n_act: int) -> list[NDArray]:
    """Starting gains: pitch-rate feedback of either sign, alone and with the accelerations."""
    out = []
    for sign in (1.0, -1.0):
        for acc in (0.0, 0.2):
            k = np.full((n_act, len(sensors)), sign * acc)
            if "q" in sensors:
                k[:, sensors.index("q")] = sign * 1.0
            out.append(k.ravel())
    return out


def default_model_speeds(knots_ms: list[float], low_ms: float = 25.0) -> list[float]:
    """The speeds of the multi-model set: every 5 m/s from ``low_ms`` to the first knot, the
    knots and the midpoints between them (where the schedule interpolates)."""
    k = sorted(knots_ms)
    below = list(np.arange(low_ms, k[0], 5.0))
    mids = [0.5 * (a + b) for a, b in zip(k[:-1], k[1:], strict=True)]
    return sorted({round(float(v), 6) for v in below + k + mids})


def _fixed_order(
    model, aircraft, knots, knot_plants, knot_dms, actuators, sensors, rho, order,
    compensator_order, mass_cases, model_speeds_ms, max_iter: int = 200,
    phase_deg: float = 47.0, rate_cap_deg_s: float = 100.0, deflection_cap_deg: float = 10.0,
    robust_to_ms: float = 60.0, reference_rate_weight: float = 1e6, fit_starts: int = 6,
    per_model: bool = True,
) -> tuple[list[tuple], list[dict]]:  # fmt: skip
    """Point controllers (A, B, C, D, dt) at the knots of the fixed-order design
    (control/fixed_order.py) and its record: the reference, the rate-weighted LQG-LTR (Eq. D3,
    ``reference_rate_weight``) at every knot on the baseline; the multi-model set: the baseline
    (margins) and ``mass_cases`` (stability, up to ``robust_to_ms``: the goal is 55 m/s); the
    merit of Eq. (F4) (each model's soft max, averaged) unless ``per_model`` is False (Eq. F3,
    the soft max of all: there the mass-case models that cannot be held took the gradient and
    the baseline's margins fell to 1.97-3.99 dB, docs/control.md)."""
    from flexwing.control.fixed_order import DesignPoint, Targets, design_fixed_order
    from flexwing.control.loops import frequency_responses

    if len(actuators) != 1:
        raise CaseError("--actuators", len(actuators), "one actuator with --order > 0 (0: static)")
    if compensator_order % 2:
        raise CaseError("--order", compensator_order, "an even order (pole pairs of Eq. F1)")
    bw = actuators[0].bandwidth_hz
    refs = []
    for V, dm in zip(knots, knot_dms, strict=True):
        Ak, Bk, Ck, Dk = lqg_ltr(dm, 1, rate_weight=reference_rate_weight)[0]
        pt = DesignPoint.of(dm.ss, V, bw, f"reference@{V:g}")
        refs.append((pt, frequency_responses(Ak, Bk, Ck, pt.z)[0] + Dk[0][:, None]))
    speeds = model_speeds_ms or default_model_speeds(knots)
    points, at_knot = [], dict(zip(knots, knot_dms, strict=True))
    for m, ac, label in [(model, aircraft, "baseline"), *mass_cases]:
        for V in speeds if m is model else [v for v in speeds if v <= robust_to_ms]:
            dm = at_knot.get(V) if m is model else None  # the knots' design models: built once
            if dm is None:
                dm = design_model(control_plant(m, ac, V, rho, actuators, sensors), order)
            points.append(DesignPoint.of(dm.ss, V, bw, f"{label}@{V:g}", m is model))
    targets = Targets(phase_deg, rate_cap_deg_s, deflection_cap_deg)
    comp, rec = design_fixed_order(
        points, sensors, knots, refs, compensator_order // 2, targets, max_iter,
        n_fit_starts=fit_starts, sensor_noise=_scales(sensors), per_model=per_model,
    )  # fmt: skip
    rec["compensator"] = comp.to_dict()
    pts = [comp.discrete(V, p.dt) + (p.dt,) for V, p in zip(knots, knot_plants, strict=True)]
    return pts, [rec]


def faded_schedule(ctrl: Controller, fades: dict[float, float]) -> Controller:
    """The schedule with the lowest point design K_1 at gain w added at each speed V below its
    lowest design speed (``fades`` V -> w, Eq. D4), each re-sampled to the lattice step
    ds / V of the points (so ``Controller.own_rate_at`` still runs it at its own rate)."""
    if not ctrl.scheduled:
        raise CaseError("--fade", "an unscheduled controller", "a scheduled lqg-ltr design")
    V1, p1 = ctrl.schedule_ms[0], ctrl.points[0]
    for V, w in fades.items():
        if not (0 < V < V1 and 0 <= w <= 1):
            raise CaseError("--fade", f"{V:g}={w:g}", f"V below {V1:g} m/s and 0 <= w <= 1")
    ds = p1.dt * V1
    speeds = sorted(float(v) for v in fades)
    info = {
        **ctrl.info,
        "design_speeds_ms": speeds + list(ctrl.schedule_ms),
        "low_speed_fade": {f"{V:g}": float(fades[V]) for V in speeds},
    }
    names = (list(ctrl.input_names), list(ctrl.output_names), ctrl.design, info)
    low = []
    for V in speeds:
        A, B, C, D = p1.resampled(ds / V)
        low.append(Controller(A, fades[V] * B, C, fades[V] * D, ds / V, *names))
    pts = low + [Controller(p.A, p.B, p.C, p.D, p.dt, *names) for p in ctrl.points]
    return Controller(*(getattr(pts[0], k) for k in "ABCD"), pts[0].dt, *names, pts,
                      speeds + list(ctrl.schedule_ms))  # fmt: skip


DESIGNS = ("lqg", "lqg-ltr", "output-feedback")


def design_controller(
    model: CoupledModel,
    aircraft: Aircraft,
    design: str,
    speeds_ms: list[float],
    actuators: list[Actuator],
    sensors: list[str],
    rho: float = 1.225,
    order: int | None = None,
    compensator_order: int = 0,
    mass_cases: tuple = (),
    model_speeds_ms: list[float] | None = None,
    **weights,
) -> tuple[Controller, list[DesignModel]]:
    """A ``design`` ('lqg' at the highest of ``speeds_ms``: designed at the top of the range it
    kept the SFW stable over the widest range below it, docs/control.md; 'lqg-ltr' one point
    design per speed, scheduled on the speed when there are several; 'output-feedback' over
    all of them: a static gain, or with ``compensator_order`` > 0 the scheduled fixed-order
    compensator of control/fixed_order.py, its knots ``speeds_ms``, optimised on the models
    at ``model_speeds_ms`` of ``model`` and of every ``mass_cases`` (CoupledModel, Aircraft,
    label)) on the plants of ``model`` (module docstring)."""
    if design not in DESIGNS:
        raise CaseError("--design", design, " or ".join(repr(d) for d in DESIGNS))
    speeds = [float(v) for v in speeds_ms]
    if design == "lqg":
        speeds = [max(speeds)]
    speeds = sorted(set(speeds))
    plants = [control_plant(model, aircraft, V, rho, actuators, sensors) for V in speeds]
    dms = [design_model(p, order) for p in plants]
    na = len(actuators)
    points, records = [], []
    if design == "lqg-ltr":
        for p, dm in zip(plants, dms, strict=True):
            mats, rec = lqg_ltr(dm, na, **weights)
            points.append(mats + (p.dt,))
            records.append(rec)
        mats = points[0][:4]
    elif design == "lqg":
        mats = lqg(dms[0], na, **weights)
    elif compensator_order == 0:
        K = output_feedback(dms, na, **weights)
        mats = (np.zeros((0, 0)), np.zeros((0, len(sensors))), np.zeros((na, 0)), K)
    else:
        points, records = _fixed_order(
            model, aircraft, speeds, plants, dms, actuators, sensors, rho, order,
            compensator_order, mass_cases, model_speeds_ms, **weights,
        )  # fmt: skip
        mats = points[0][:4]
    info = {
        "design_speeds_ms": speeds,
        "rho": rho,
        "actuators": [a.to_dict() for a in actuators],
        "sensors": list(sensors),
        "sensor_units": plants[0].info["sensor_units"],
        "design_models": [d.to_dict() for d in dms],
        "weights": {k: (None if v is None else float(v)) for k, v in weights.items()},
        **({"point_designs": records, "schedule_variable": "speed_ms"} if records else {}),
        **({"compensator_order": compensator_order} if design == "output-feedback" else {}),
        "n_modes": model.n,
    }
    outs = [f"c_{a.name}" for a in actuators]
    ctrl = Controller(*mats, plants[0].dt, list(sensors), outs, design, info)
    if len(points) > 1:  # a scheduled controller (Eq. S1 of controller.py)
        pts = [Controller(*m, list(sensors), outs, design, info) for m in points]
        ctrl = Controller(*mats, plants[0].dt, list(sensors), outs, design, info, pts, speeds)
    return ctrl, dms
