"""Static divergence: the linear eigenvalue check and the Divergence Index (Southwell) projection.

Linear: about the undeformed wing the transferred VLM loads are F = q K_a dq + O(dq^2) at zero
incidence (F is proportional to the dynamic pressure q at fixed geometry). Divergence is the
lowest q > 0 at which the aeroelastic stiffness K_s - q K_a is singular on the free DOFs,

    K_a phi = mu K_s phi,      q_D = 1 / max(mu real > 0).                             (1)

Divergence Index (Southwell projection, benchmarks A1): near divergence a deflection follows
d(q) = c q / (1 - q / q_D) (the rigid deflection c q amplified by the divergence mode), i.e.

    d / q = c + d / q_D,                                                                (2)

(d(1 - q/q_D) = c q, divided by q and rearranged): a straight line in (d, d/q) of slope
1 / q_D. Static nonlinear solutions at several sub-critical q give the points of each incidence
alpha_k; (2) is fitted by least squares per incidence. A finite incidence adds the geometric
stiffening of the deflected wing, even in alpha for a symmetric section, so the reported DI
value is the limit alpha -> 0 of q_D(alpha) = q_D0 + b alpha^2 fitted to the per-incidence
values (all of them are reported).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from flexwing.coupling.static import DIVERGES, Flow, aero_tangent, static_aeroelastic
from flexwing.errors import CaseError, ConvergenceError
from flexwing.model.json_values import finite_or_null
from flexwing.model.parts import Aircraft
from flexwing.structure.assembly import (
    BeamState,
    free_dofs,
    reference_state,
    tangent_stiffness,
)

# ---------------------------------------------------------------------------------------------
# linear


def aero_stiffness(aircraft: Aircraft, alpha_deg: float = 0.0, step: float = 1e-6) -> NDArray:
    """K_a = dF_aero/dq at q = 1 Pa about the undeformed wing (6N, n_free), forward differences
    of the transferred steady VLM loads (rho = 2 kg/m3, V = 1 m/s)."""
    flow = Flow(1.0, float(np.radians(alpha_deg)), 2.0)
    return aero_tangent(aircraft, reference_state(aircraft.structure), flow, step=step)


@dataclass
class LinearDivergence:
    """Eigen-solution of Eq. (1): q_D (Pa), all real positive critical q (Pa, ascending) and the
    divergence mode on all DOFs (6N,), scaled to unit largest translation."""

    q_divergence_pa: float
    critical_q_pa: NDArray[np.float64]
    mode: NDArray[np.float64]

    def to_dict(self) -> dict:
        return {
            "q_divergence_linear_pa": self.q_divergence_pa,
            "critical_q_pa": self.critical_q_pa[:5].tolist(),
        }


def linear_divergence(aircraft: Aircraft, K_a: NDArray | None = None) -> LinearDivergence:
    """Lowest positive q at which K_s - q K_a is singular, Eq. (1) (dense LAPACK eig)."""
    structure = aircraft.structure
    free = free_dofs(structure)
    K_a = aero_stiffness(aircraft) if K_a is None else np.asarray(K_a)
    Ka = K_a[free]
    Ks = tangent_stiffness(structure, reference_state(structure))[free][:, free].toarray()
    mu, vec = scipy.linalg.eig(Ka, Ks)
    ok = np.isfinite(mu) & (np.abs(mu.imag) <= 1e-8 * np.abs(mu)) & (mu.real > 0)
    if not ok.any():
        return LinearDivergence(float("inf"), np.zeros(0), np.zeros(structure.n_dof))
    q = 1.0 / mu.real[ok]
    order = np.argsort(q)
    phi = np.zeros(structure.n_dof)
    phi[free] = vec[:, ok][:, order[0]].real
    t = phi.reshape(-1, 6)[:, :3]
    phi /= t.ravel()[np.argmax(np.abs(t.ravel()))]
    return LinearDivergence(float(q[order[0]]), q[order], phi)


# ---------------------------------------------------------------------------------------------
# Divergence Index

# the speed of sound (m/s, ISA sea level): the incompressible VLM's range ends below it, and a
# linear root beyond it is no divergence the model can predict (``supersonic_root``)
SPEED_OF_SOUND_MS = 340.3


@dataclass
class SouthwellFit:
    """Least-squares line d/q = c + d / q_D (Eq. 2) through the points of one incidence."""

    q_divergence_pa: float
    intercept: float
    r2: float

    def to_dict(self) -> dict:
        return {"q_divergence_pa": self.q_divergence_pa, "intercept": self.intercept, "r2": self.r2}


def southwell_fit(q: NDArray, d: NDArray) -> SouthwellFit:
    """Fit Eq. (2), y = d/q against x = d, by least squares; R^2 of y."""
    q, d = np.asarray(q, float), np.asarray(d, float)
    y = d / q
    slope, intercept = np.polyfit(d, y, 1)
    resid = y - (slope * d + intercept)
    ss_tot = float(np.sum((y - y.mean()) ** 2))
    r2 = 1.0 - float(resid @ resid) / ss_tot if ss_tot > 0 else 1.0
    return SouthwellFit(float(1.0 / slope) if slope > 0 else float("inf"), float(intercept), r2)


def zero_incidence_limit(alphas: NDArray, q_d: NDArray) -> tuple[float, float]:
    """q_D(alpha) = q_D0 + b alpha^2 by least squares -> (q_D0, b).

    The DI value at a finite incidence includes the geometric stiffening of the deflected wing;
    a symmetric section (flat plate, no gravity) deflects at -alpha as the mirror image of
    +alpha, so q_D(alpha) is even in alpha. One incidence: its value, b = 0.
    """
    a2 = np.asarray(alphas, float) ** 2
    q_d = np.asarray(q_d, float)
    if len(np.unique(a2)) < 2:
        return float(q_d.mean()), 0.0
    b, q0 = np.polyfit(a2, q_d, 1)
    return float(q0), float(b)


@dataclass
class DivergencePoint:
    """One static aeroelastic solution used by the DI fit: incidence (deg), q (Pa), speed (m/s),
    tip deflection normal to the wing (m), tip twist (deg), CL."""

    alpha_deg: float
    q_pa: float
    speed_ms: float
    tip_deflection_m: float
    tip_twist_deg: float
    CL: float


@dataclass
class DivergenceResult:
    """Divergence dynamic pressure (Pa) by the DI projection (``q_divergence_pa``: the per-
    incidence Southwell values taken to alpha -> 0) and by the linear eigenvalue
    (``q_divergence_linear_pa``), with the fits and their points."""

    q_divergence_pa: float
    q_divergence_linear_pa: float
    fits: list[SouthwellFit]
    alphas_deg: tuple[float, ...]
    alpha2_coefficient: float  # b in q_D(alpha) = q_D0 + b alpha^2, Pa / deg^2
    points: list[DivergencePoint] = field(default_factory=list)
    rho: float = 1.0
    mode: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0), repr=False)
    parameters: dict = field(default_factory=dict)
    states: list[BeamState] = field(default_factory=list, repr=False)  # one per point
    no_divergence: str = ""  # why there is none (q_divergence_pa inf, no fits): in words

    @classmethod
    def none(cls, lin: LinearDivergence, alphas, rho: float, params: dict, why: str):
        """No divergence within the model's range: no DI points or fits, q_D inf, ``why``."""
        return cls(
            q_divergence_pa=np.inf,
            q_divergence_linear_pa=lin.q_divergence_pa,
            fits=[],
            alphas_deg=tuple(float(a) for a in alphas),
            alpha2_coefficient=np.nan,
            rho=float(rho),
            mode=lin.mode,
            parameters=params,
            no_divergence=why,
        )

    @property
    def ratio(self) -> float:
        """q_D (DI) / q_D (linear); nan without a DI value."""
        if not self.fits:
            return float("nan")
        return self.q_divergence_pa / self.q_divergence_linear_pa

    @property
    def fit_r2(self) -> float:
        """The worst R^2 of the Southwell lines (nan without fits)."""
        return min((f.r2 for f in self.fits), default=float("nan"))

    @property
    def speed_divergence_ms(self) -> float:
        """Divergence speed sqrt(2 q_D / rho) (DI)."""
        return float(np.sqrt(2 * self.q_divergence_pa / self.rho))

    def to_dict(self) -> dict:
        """Plain JSON-ready summary (no divergence: null, with ``no_divergence`` in words)."""
        out = {
            "q_divergence_pa": self.q_divergence_pa,
            "q_divergence_linear_pa": self.q_divergence_linear_pa,
            "ratio_di_to_linear": self.ratio,
            "speed_divergence_ms": self.speed_divergence_ms,
            "rho": self.rho,
            "fit": {
                "method": "Southwell d/q = c + d/q_D per incidence; q_D(alpha) = q_D0 + b alpha^2",
                "alphas_deg": list(self.alphas_deg),
                "per_alpha": [f.to_dict() for f in self.fits],
                "r2_min": self.fit_r2,
                "alpha2_coefficient_pa_per_deg2": self.alpha2_coefficient,
            },
            "points": [vars(p) for p in self.points],
            "parameters": self.parameters,
        }
        for key in ("q_divergence_pa", "q_divergence_linear_pa", "ratio_di_to_linear",
                    "speed_divergence_ms"):  # fmt: skip
            out[key] = finite_or_null(out[key])  # inf/nan is no JSON
        for key in ("r2_min", "alpha2_coefficient_pa_per_deg2"):  # no fits: null, not a number
            out["fit"][key] = finite_or_null(out["fit"][key])
        if self.no_divergence:
            out["no_divergence"] = self.no_divergence
        return out


def divergence(
    aircraft: Aircraft,
    alphas_deg: Sequence[float] = (0.25, 0.5, 1.0),
    q_fractions: Sequence[float] = (0.3, 0.45, 0.6, 0.75),
    q_values_pa: Sequence[float] | None = None,
    rho: float = 1.0,
    method: str = "newton",
    progress: Callable[[str], None] | None = None,
) -> DivergenceResult:
    """q_D of a clamped wing by the DI projection of nonlinear static solutions and by Eq. (1);
    ``progress`` receives a line per static solve ('static solve 3 of 12: ...').

    The sub-critical dynamic pressures are ``q_values_pa`` or ``q_fractions`` of the linear
    q_D; every (alpha, q) is a full nonlinear static aeroelastic equilibrium (coupling.static;
    Newton with the linear K_a scaled by q as its aerodynamic tangent). The DI deflection is the
    tip displacement normal to the undeformed wing (z, frame A).
    """
    if len(alphas_deg) < 1 or any(not np.isfinite(a) or a == 0 for a in alphas_deg):
        raise CaseError("alphas_deg", list(alphas_deg), "non-zero finite incidences (deg)")
    K_a = aero_stiffness(aircraft)
    lin = linear_divergence(aircraft, K_a)
    params = dict(aircraft.parameters)
    why = supersonic_root(lin, rho)
    if why:
        return DivergenceResult.none(lin, alphas_deg, rho, params, why)
    if q_values_pa is None:
        if not np.isfinite(lin.q_divergence_pa):
            why = "K_s - q K_a is singular at no real q > 0"
            return DivergenceResult.none(lin, alphas_deg, rho, params, why)
        q_values_pa = [f * lin.q_divergence_pa for f in q_fractions]
    qs = np.asarray(q_values_pa, float)
    if qs.size < 2 or np.any(qs <= 0):
        raise CaseError("q_values_pa", qs.tolist(), "at least two dynamic pressures > 0 (Pa)")
    points, states = [], []
    n_solves = len(alphas_deg) * qs.size
    for a in alphas_deg:
        for q in qs:
            V = float(np.sqrt(2 * q / rho))
            if progress is not None:
                progress(
                    f"static solve {len(points) + 1} of {n_solves}: alpha {a:g} deg, "
                    f"q {q:.4g} Pa (V {V:.4g} m/s)"
                )
            try:
                r = static_aeroelastic(
                    aircraft, V, a, rho, method=method, aero_stiffness=K_a, check_stability=False
                )
            except ConvergenceError as exc:
                where = f"alpha {a:g} deg, q {q:.4g} Pa"
                if q < lin.q_divergence_pa:  # the linear wing is stable there: no verdict
                    where += (
                        f" ({q / lin.q_divergence_pa:.2g} of the lowest real root of K_s - q K_a, "
                        f"{lin.q_divergence_pa:.4g} Pa, below which the linear wing is stable), "
                        "so divergence is not determined (smaller --alphas may reach it)"
                    )
                inner = str(exc).removeprefix(DIVERGES).lstrip(" :")  # no verdict of its own
                raise ConvergenceError(
                    f"divergence index: no static solution at {where}; the static solver: {inner}"
                ) from exc
            states.append(r.state)
            points.append(
                DivergencePoint(
                    float(a),
                    float(q),
                    V,
                    float(r.tip_displacement_A[2]),
                    float(np.degrees(r.tip_twist_rad)),
                    r.CL,
                )
            )
    alphas = np.array([p.alpha_deg for p in points])
    q_all = np.array([p.q_pa for p in points])
    d_all = np.array([p.tip_deflection_m for p in points])
    fits = [southwell_fit(q_all[alphas == a], d_all[alphas == a]) for a in alphas_deg]
    q0, b = zero_incidence_limit(np.asarray(alphas_deg), [f.q_divergence_pa for f in fits])
    return DivergenceResult(
        q_divergence_pa=q0,
        q_divergence_linear_pa=lin.q_divergence_pa,
        fits=fits,
        alphas_deg=tuple(float(a) for a in alphas_deg),
        alpha2_coefficient=b,
        points=points,
        rho=float(rho),
        mode=lin.mode,
        parameters=params,
        states=states,
    )


def supersonic_root(lin: LinearDivergence, rho: float) -> str:
    """Why there is no divergence the model can predict, or "": the lowest real root of
    K_s - q K_a is at a speed sqrt(2 q / rho) beyond SPEED_OF_SOUND_MS, outside the
    incompressible VLM's range (an aft-swept wing: the R&D wing at 5-45 deg has its root at
    836 m/s and more on every mesh tried, the unswept one at 111-123 m/s)."""
    q = lin.q_divergence_pa
    if not np.isfinite(q):
        return ""
    V = float(np.sqrt(2.0 * q / rho))
    if V <= SPEED_OF_SOUND_MS:
        return ""
    return (
        f"none below Mach 1: the lowest real root of K_s - q K_a, q {q:.4g} Pa, is at "
        f"{V:.4g} m/s at rho {rho:g} kg/m3 (Mach {V / SPEED_OF_SOUND_MS:.2g} at "
        f"{SPEED_OF_SOUND_MS:g} m/s), beyond the incompressible aerodynamics' range"
    )
