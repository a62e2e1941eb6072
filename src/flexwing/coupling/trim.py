"""Trim of a free-flying aircraft in steady, level flight, on the deformed aircraft.

Unknowns: angle of attack alpha, a symmetric elevon deflection delta and thrust T. For each
guess the static aeroelastic equilibrium of the aircraft is solved with the body frame A held at
a reference node (the root), under the steady VLM loads on the deformed lattice (with the
elevons deflected), its weight and the thrust; the reaction at that node is then the unbalanced
load of the free aircraft, and trim is the zero of

    r(alpha, delta, T) = (R_x / W, R_z / W, M_y / (W c)) = 0                          (1)

(R the reaction force and M its moment at the reference node, W the weight, c the root chord),
solved by Newton's method with a finite-difference Jacobian (each equilibrium by the relaxed
fixed point, or by Newton's method on the structure when that fails). Level flight: the free
stream in A is V (cos alpha, 0, sin alpha) and gravity g (sin alpha, 0, -cos alpha) (pitch
attitude equal to the angle of attack). Thrust acts along -x_A (forward) at the reference node.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from flexwing.analysis.mass import mass_properties
from flexwing.coupling.static import StaticAeroelasticResult, static_aeroelastic
from flexwing.errors import CaseError, ConvergenceError
from flexwing.model.parts import Aircraft

G = 9.81  # m/s2


@dataclass
class TrimResult:
    """Trimmed state: angle of attack (deg), elevon deflection (deg, TE down positive), thrust
    (N), the residual forces and moment relative to the weight, and the deformed equilibrium."""

    speed_ms: float
    rho: float
    alpha_deg: float
    elevon_deg: float
    thrust_N: float
    weight_N: float
    residual: NDArray[np.float64]  # (R_x/W, R_z/W, M_y/(W c))
    elevons: tuple[str, ...]
    iterations: int
    converged: bool
    equilibrium: StaticAeroelasticResult = field(repr=False)
    history: list[list[float]] = field(default_factory=list)

    def to_dict(self) -> dict:
        eq = self.equilibrium
        return {
            "speed_ms": self.speed_ms,
            "rho": self.rho,
            "alpha_deg": self.alpha_deg,
            "elevon_deg": self.elevon_deg,
            "thrust_N": self.thrust_N,
            "weight_N": self.weight_N,
            "CL": eq.CL,
            "residual_force_x_over_W": float(self.residual[0]),
            "residual_force_z_over_W": float(self.residual[1]),
            "residual_moment_y_over_Wc": float(self.residual[2]),
            "tip_displacement_m": eq.tip_displacement_A.tolist(),
            "tip_twist_deg": float(np.degrees(eq.tip_twist_rad)),
            "elevons": list(self.elevons),
            "iterations": self.iterations,
            "converged": self.converged,
            "history": self.history,
        }


def default_elevons(aircraft: Aircraft) -> tuple[str, ...]:
    """The outboard control surfaces of every lifting surface (all of them if none is named
    'outboard')."""
    names = [cs.name for s in aircraft.surfaces for cs in s.control_surfaces]
    outboard = tuple(n for n in names if "outboard" in n)
    return outboard or tuple(names)


def _held_at(aircraft: Aircraft, node: int) -> Aircraft:
    structure = dataclasses.replace(aircraft.structure, clamped_nodes=(int(node),))
    return dataclasses.replace(aircraft, structure=structure)


def trim(
    aircraft: Aircraft,
    speed: float,
    rho: float = 1.225,
    elevons: Sequence[str] | None = None,
    reference_node: int = 0,
    alpha0_deg: float = 3.0,
    elevon_limits_deg: tuple[float, float] = (-25.0, 25.0),
    alpha_limits_deg: tuple[float, float] = (-10.0, 20.0),
    tol: float = 1e-6,
    max_iterations: int = 20,
) -> TrimResult:
    """Trim in level flight at ``speed`` (m/s) and density ``rho`` (kg/m3), Eq. (1).

    Converged when every component of the residual (1) is below ``tol``. Raises
    ConvergenceError naming the limit when the trim lies outside the control or incidence
    limits, or when Newton's method does not converge (with the residual history).
    """
    if not aircraft.structure.is_free:
        raise CaseError(
            "structure.clamped_nodes",
            aircraft.structure.clamped_nodes,
            "a free-flying aircraft (no clamped node) to trim",
        )
    if speed <= 0 or rho <= 0:
        raise CaseError("speed, rho", (speed, rho), "a positive speed (m/s) and density")
    elevons = tuple(default_elevons(aircraft) if elevons is None else elevons)
    known = {cs.name for s in aircraft.surfaces for cs in s.control_surfaces}
    unknown = [e for e in elevons if e not in known]
    if not elevons or unknown:
        raise CaseError("elevons", unknown or [], f"control surfaces among {sorted(known)}")
    held = _held_at(aircraft, reference_node)
    W = mass_properties(aircraft).mass_kg * G
    chord = float(np.asarray(aircraft.surfaces[0].chord)[0])
    n_dof = aircraft.structure.n_dof
    scale = np.array([np.radians(1.0), np.radians(1.0), 0.01 * W])  # FD steps and unit sizes

    def residual(x: NDArray) -> tuple[NDArray, StaticAeroelasticResult]:
        alpha, delta, thrust = x
        thrust_load = np.zeros(n_dof)
        thrust_load[6 * reference_node] = -thrust
        kwargs = dict(
            gravity_A=G * np.array([np.sin(alpha), 0.0, -np.cos(alpha)]),
            deflections={e: float(delta) for e in elevons},
            extra_loads_A=thrust_load,
            tol_load=1e-6,
            tol_residual=1e-6,
        )
        try:  # the relaxed fixed point is fast; Newton (FD aero tangent) is the robust fallback
            eq = static_aeroelastic(held, speed, float(np.degrees(alpha)), rho, **kwargs)
        except ConvergenceError:
            eq = static_aeroelastic(
                held, speed, float(np.degrees(alpha)), rho, method="newton", **kwargs
            )
        # the reaction at the held node balances what the free aircraft would not
        r = np.array(
            [eq.root_force_A[0] / W, eq.root_force_A[2] / W, eq.root_moment_A[1] / (W * chord)]
        )
        return r, eq

    x = np.array([np.radians(alpha0_deg), 0.0, 0.0])
    history: list[list[float]] = []
    r, eq = residual(x)
    it = 0
    for it in range(1, max_iterations + 1):  # noqa: B007 (it is read after the loop)
        history.append(
            [float(np.degrees(x[0])), float(np.degrees(x[1])), float(x[2]), *map(float, r)]
        )
        if np.all(np.abs(r) < tol):
            break
        J = np.empty((3, 3))
        for j in range(3):
            dx = np.zeros(3)
            dx[j] = 1e-3 * scale[j]
            J[:, j] = (residual(x + dx)[0] - r) / dx[j]
        step = np.linalg.solve(J, -r)
        x = x + step
        _check_limits(x, elevon_limits_deg, alpha_limits_deg, speed, history)
        r, eq = residual(x)
    else:
        raise ConvergenceError(
            f"trim at {speed:g} m/s did not converge in {max_iterations} Newton iterations",
            [float(np.abs(h[3:]).max()) for h in history],
        )
    return TrimResult(
        speed_ms=float(speed),
        rho=float(rho),
        alpha_deg=float(np.degrees(x[0])),
        elevon_deg=float(np.degrees(x[1])),
        thrust_N=float(x[2]),
        weight_N=float(W),
        residual=r,
        elevons=elevons,
        iterations=it,
        converged=True,
        equilibrium=eq,
        history=history,
    )


def _check_limits(x, elevon_limits_deg, alpha_limits_deg, speed, history) -> None:
    """Raise when Newton's iterate leaves the elevon or incidence limits: no trim there."""
    a, d = np.degrees(x[0]), np.degrees(x[1])
    for what, value, (lo, hi) in (
        ("elevon", d, elevon_limits_deg),
        ("incidence", a, alpha_limits_deg),
    ):
        if not lo <= value <= hi:
            raise ConvergenceError(
                f"no trim at {speed:g} m/s within the {what} limits [{lo:g}, {hi:g}] deg "
                f"(Newton asked for {what} {value:.2f} deg at alpha {a:.2f} deg)",
                [float(np.abs(h[3:]).max()) for h in history],
            )
