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
set and every mass case, knot by knot in order of speed, SciPy's Nelder-Mead (adaptive) on the
knot's gains B over the models they reach, minimising the merit, summed over the models m,

    10 max(0, max over roots of (Re lambda + min(sigma_0, zeta_0 |lambda|)))   (damping margin)
    + max(0, (max over omega |S(e^{j omega dt}) - 1/2| - 1/alpha) alpha)   (disk margins; the
      baseline only: the mass cases are held to stability)
    + 10 max(0, peak deflection per m/s of uniform gust / ``deflection_cap_deg`` - 1)
    + 0.01 mean (peak rate per m/s / ``rate_cap_deg_s``)^2 (1 + 10 [above the cap]),

S = 1 / (1 + L), L = -K P_yu, the disk size alpha = 2 (g - 1) / (g + 1) of the balanced disk
with phase margin ``phase_deg`` (g + 1/g = 2 / cos phi; 47 deg: 8.18 dB, which covers 6 dB).
Roots within NEUTRAL_TOL of zero (the rigid roots the loop cannot move) are skipped, as in the
closed-loop analysis. (SLSQP on the same figures as 81 max-type constraints with forward-
difference Jacobians made no progress in 30 iterations on the SFW set: not used.)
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

LOG = logging.getLogger(__name__)
DECAY_MARGIN = 0.3  # sigma_0, 1/s: every closed-loop root decays at least this fast ...
DAMPING_MARGIN = 0.02  # zeta_0: ... or with this damping ratio, whichever is less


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


@dataclass
class PointFigures:
    """What the constraints read at one model: the damping-margin excess (1/s, <= 0 met), the
    worst |S - 1/2|, the peak deflection (deg) and rate (deg/s) per m/s of gust."""

    root_excess: float
    s_half_peak: float
    deflection_deg: float
    rate_deg_s: float


def evaluate(comp: Compensator, p: DesignPoint) -> PointFigures:
    """The figures of Eq. (F1) closed on the design model at one point (module docstring)."""
    Ak, Bk, Ck, Dk = comp.discrete(p.V, p.dt)
    Acl = np.block([[p.A + p.Bu @ Dk @ p.C, p.Bu @ Ck], [Bk @ p.C, Ak]])
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = np.log(np.linalg.eigvals(Acl).astype(complex)) / p.dt
    lam = lam[np.isfinite(lam) & (np.abs(lam) > NEUTRAL_TOL)]
    excess = lam.real + np.minimum(DECAY_MARGIN, DAMPING_MARGIN * np.abs(lam))
    s = (2 / p.dt) * (p.z - 1) / (p.z + 1)
    K = comp.response(p.V, s)  # (n_sensors, n_z)
    KP = np.einsum("yz,yz->z", K, p.Pyu)
    Sens = 1.0 / (1.0 - KP)  # L = -K P_yu
    c = np.einsum("yz,yz->z", K, p.Pyw) * Sens
    servo = (1 - p.servo_a) / (p.z - p.servo_a)
    rate = p.omega_a * np.abs((1 - servo) * c)
    return PointFigures(
        float(excess.max()),
        float(np.max(np.abs(Sens - 0.5))),
        float(np.degrees(np.max(np.abs(servo * c)))),
        float(np.degrees(rate.max())),
    )


def disk_alpha(phase_deg: float) -> float:
    """Size alpha of the balanced disk with phase margin ``phase_deg`` (module docstring)."""
    s = 2.0 / np.cos(np.radians(phase_deg))  # g + 1/g
    g = 0.5 * (s + np.sqrt(s * s - 4.0))
    return 2.0 * (g - 1.0) / (g + 1.0)


@dataclass
class Targets:
    """The constraints of the optimisation (module docstring)."""

    phase_deg: float = 47.0
    rate_cap_deg_s: float = 100.0
    deflection_cap_deg: float = 10.0


class _Problem:
    """Parameter vector <-> Compensator, scaled: sigma, omega in 10 1/s, B in ``bscale`` per
    channel; the constraint Jacobian by forward differences on the models each parameter
    reaches (a knot's B: the models between its neighbouring knots)."""

    def __init__(self, points, S, knots, n_pairs, bscale, targets: Targets):
        self.points, self.S, self.knots = points, S, np.asarray(knots, float)
        self.nc, self.nk, self.np = S.shape[0], len(knots), n_pairs
        self.bscale, self.t = bscale, targets
        self.inv_alpha = 1.0 / disk_alpha(targets.phase_deg)
        nb = self.nk * 2 * n_pairs * self.nc
        self.bounds = [(-20.0, -0.05)] * n_pairs + [(0.1, 20.0)] * n_pairs
        self.bounds += [(-1e3, 1e3)] * nb
        V = np.array([p.V for p in points])
        k = self.knots
        reach = [np.ones(len(points), bool)] * (2 * n_pairs)
        for i in range(self.nk):
            lo = k[i - 1] if i > 0 else -np.inf
            hi = k[i + 1] if i + 1 < self.nk else np.inf
            reach += [(V > lo) & (V < hi)] * (2 * n_pairs * self.nc)
        self.reach = reach

    def comp(self, x: NDArray) -> Compensator:
        n = self.np
        B = x[2 * n :].reshape(self.nk, 2 * n, self.nc) * self.bscale[None, None, :]
        return Compensator(10 * x[:n], 10 * x[n : 2 * n], B, self.knots, self.S)

    def figures(self, x: NDArray, which=None) -> list[PointFigures]:
        c = self.comp(x)
        pts = self.points if which is None else [self.points[i] for i in which]
        return [evaluate(c, p) for p in pts]

    def _rows(self, f: list[PointFigures]) -> NDArray:
        """(3, n): damping margin, disk margin, deflection; >= 0 where met."""
        return np.array(
            [
                [-10.0 * q.root_excess for q in f],
                [(self.inv_alpha - q.s_half_peak) / self.inv_alpha for q in f],
                [1.0 - q.deflection_deg / self.t.deflection_cap_deg for q in f],
            ]
        )

    def _rate(self, f: list[PointFigures]) -> NDArray:
        r = np.array([q.rate_deg_s for q in f]) / self.t.rate_cap_deg_s
        return r**2 + 10.0 * np.maximum(r - 1.0, 0.0) ** 2

    def objective(self, x: NDArray) -> float:
        return float(np.mean(self._rate(self.figures(x))))

    def merit(self, x: NDArray, idx: NDArray) -> float:
        """The scalar of the knot-wise search on the models ``idx``: 10 x the root excess
        (1/s), the relative disk-margin shortfall where required, 10 x the deflection
        excess, plus 0.01 x the mean squared rate demand relative to its cap."""
        f = self.figures(x, idx)
        m = 0.0
        for q, i in zip(f, idx, strict=True):
            m += 10.0 * max(q.root_excess, 0.0)
            if self.points[i].margins_required:
                m += max(q.s_half_peak - self.inv_alpha, 0.0) / self.inv_alpha
            m += 10.0 * max(q.deflection_deg / self.t.deflection_cap_deg - 1.0, 0.0)
        return m + 0.01 * float(np.mean(self._rate(f)))

    def violation(self, x: NDArray) -> float:
        """Sum of the squared constraint violations over the set (0: all met)."""
        g = self._rows(self.figures(x))
        g[1, [not p.margins_required for p in self.points]] = 0.0
        return float(np.sum(np.minimum(g, 0.0) ** 2))


def fit_reference(
    prob: _Problem, refs: list[tuple[DesignPoint, NDArray]], n_starts: int, rng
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


def optimise(prob: _Problem, x0: NDArray, max_iter: int = 1500) -> tuple[NDArray, dict]:
    """Knot by knot in order of speed (block coordinates), SciPy's Nelder-Mead on ``merit``
    over the knot's gains B and the models they reach (the neighbours' gains as they stand),
    ``max_iter`` iterations each, the poles as fitted: (x, record)."""
    lo = np.array([b[0] for b in prob.bounds])
    hi = np.array([b[1] for b in prob.bounds])
    x = np.clip(x0, lo, hi)
    rec = {"start_violation": prob.violation(x), "knots": []}
    nb = 2 * prob.np * prob.nc
    for i in range(prob.nk):
        cols = 2 * prob.np + i * nb + np.arange(nb)
        idx = np.nonzero(prob.reach[cols[0]])[0]

        def merit(v, cols=cols, idx=idx):
            xx = x.copy()
            xx[cols] = np.clip(v, lo[cols], hi[cols])
            return prob.merit(xx, idx)

        m0 = merit(x[cols])
        res = minimize(
            merit, x[cols], method="Nelder-Mead",
            options={"maxiter": max_iter, "xatol": 1e-6, "fatol": 1e-9, "adaptive": True},
        )  # fmt: skip
        if res.fun < m0:
            x[cols] = np.clip(res.x, lo[cols], hi[cols])
        LOG.info("knot %g: merit %.4g -> %.4g", prob.knots[i], m0, min(res.fun, m0))
        rec["knots"].append({"knot_ms": float(prob.knots[i]), "merit": [m0, float(res.fun)]})
    rec.update({"violation": prob.violation(x), "objective": prob.objective(x)})
    return x, rec


def design_fixed_order(
    points: list[DesignPoint],
    sensors: list[str],
    knots_ms: list[float],
    refs: list[tuple[DesignPoint, NDArray]],
    n_pairs: int = 3,
    targets: Targets | None = None,
    max_iter: int = 1500,
    seed: int = 0,
    n_fit_starts: int = 6,
    sensor_noise: NDArray | None = None,
) -> tuple[Compensator, dict]:
    """The compensator of Eq. (F1) (module docstring): start fitted to ``refs``, then the
    knot-wise search on ``points``; (compensator, record with the optimum's figures). The
    gains are scaled by 1e-2 / ``sensor_noise`` of each channel's first sensor (default 1)."""
    if n_pairs < 1:
        raise CaseError("--order", 2 * n_pairs, "an even order >= 2 (pole pairs of Eq. F1)")
    t = targets or Targets()
    S = selector(sensors)
    noise = np.ones(len(sensors)) if sensor_noise is None else np.asarray(sensor_noise, float)
    bscale = np.array([1e-2 / noise[g[0]] for g in channels(sensors)])
    prob = _Problem(points, S, knots_ms, n_pairs, bscale, t)
    x0 = fit_reference(prob, refs, n_fit_starts, np.random.default_rng(seed))
    x, rec = optimise(prob, x0, max_iter)
    comp = prob.comp(x)
    rec.update(
        {
            "targets": dict(t.__dict__),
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
    gain_db = float(20 * np.log10(g)) if np.isfinite(g) else None
    phase = float(np.degrees(np.arccos(min(1.0, 2 / (g + 1 / g))))) if np.isfinite(g) else 90.0
    return {
        "model": p.label,
        "root_excess_1_s": q.root_excess,
        "disk_gain_db": gain_db,
        "disk_phase_deg": phase,
        "peak_deflection_deg_per_ms": q.deflection_deg,
        "peak_rate_deg_s_per_ms": q.rate_deg_s,
    }
