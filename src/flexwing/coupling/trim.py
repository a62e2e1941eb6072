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

Over a range of speeds, ``trim_sweep`` solves the same equations by continuation: one Newton
iteration on all unknowns at once, z = (q, alpha, delta, T) with q the free structural DOFs,

    R(z) = Q_stif(q) - F_aero(q; alpha, delta) - F_g(alpha) - F_T(T) = 0                (2)

on the free DOFs and on the held node's (x, z, M_y) rows (those are Eq. (1) times W, W, W c),
with the tangent [K_s(q) - q_inf K_a1, dR/dalpha, dR/ddelta, dR/dT]: K_a1 the aerodynamic
stiffness at 1 Pa computed once (finite differences, coupling.static.aero_tangent) and reused at
every speed, the alpha and delta columns by one-sided differences, dR/dT exact. Each speed
starts from the previous one's converged alpha, delta, T and deformed state, so a few
iterations of a few VLM solves each replace the dozen complete equilibria of ``trim``; a speed
where this fails falls back to ``trim`` started at the previous angle of attack.
"""

from __future__ import annotations

import dataclasses
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from flexwing.aero.mapping import aircraft_maps
from flexwing.coupling.static import (
    Flow,
    StaticAeroelasticResult,
    aero_loads,
    aero_tangent,
    equilibrium_result,
    gravity_loads,
    residual_floor,
    static_aeroelastic,
)
from flexwing.errors import CaseError, ConvergenceError
from flexwing.model.parts import Aircraft
from flexwing.structure.assembly import (
    BeamState,
    free_dofs,
    internal_forces,
    nodal_loads,
    reference_state,
    tangent_stiffness,
)
from flexwing.structure.mass import mass_properties
from flexwing.threads import blas_threads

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
    # trim_sweep's aerodynamic stiffness at 1 Pa (6N, n_free), reused when it continues from here
    aero_stiffness_1pa: NDArray | None = field(default=None, repr=False)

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
            "warnings": self.warnings,
        }

    @property
    def warnings(self) -> list[str]:
        """The trimmed equilibrium's beam strains and incidences outside the model."""
        return list(self.equilibrium.warnings)


ALPHA0_DEG = 3.0  # the first guess of the incidence (the undeformed aircraft's start)


def default_elevons(aircraft: Aircraft) -> tuple[str, ...]:
    """The outboard control surfaces of every lifting surface (all of them if none is named
    'outboard')."""
    names = [cs.name for s in aircraft.surfaces for cs in s.control_surfaces]
    outboard = tuple(n for n in names if "outboard" in n)
    return outboard or tuple(names)


def _held_at(aircraft: Aircraft, node: int) -> Aircraft:
    structure = dataclasses.replace(aircraft.structure, clamped_nodes=(int(node),))
    return dataclasses.replace(aircraft, structure=structure)


def _elevons(aircraft: Aircraft, elevons: Sequence[str] | None) -> tuple[str, ...]:
    """Check that the aircraft is free and the elevons exist; default: the outboard surfaces."""
    if not aircraft.structure.is_free:
        raise CaseError(
            "structure.clamped_nodes",
            aircraft.structure.clamped_nodes,
            "a free-flying aircraft (no clamped node) to trim",
        )
    elevons = tuple(default_elevons(aircraft) if elevons is None else elevons)
    known = {cs.name for s in aircraft.surfaces for cs in s.control_surfaces}
    unknown = [e for e in elevons if e not in known]
    if not elevons or unknown:
        raise CaseError("elevons", unknown or [], f"control surfaces among {sorted(known)}")
    return elevons


def _check_speed(speed: float, rho: float) -> None:
    if speed <= 0 or rho <= 0:
        raise CaseError("speed, rho", (speed, rho), "a positive speed (m/s) and density")


def trim(
    aircraft: Aircraft,
    speed: float,
    rho: float = 1.225,
    elevons: Sequence[str] | None = None,
    reference_node: int = 0,
    alpha0_deg: float = ALPHA0_DEG,
    elevon_limits_deg: tuple[float, float] = (-25.0, 25.0),
    alpha_limits_deg: tuple[float, float] = (-10.0, 20.0),
    tol: float = 1e-6,
    max_iterations: int = 20,
    progress: bool | Callable[[str], None] = False,
) -> TrimResult:
    """Trim in level flight at ``speed`` (m/s) and density ``rho`` (kg/m3), Eq. (1).

    Converged when every component of the residual (1) is below ``tol``. Raises
    ConvergenceError naming the limit when the trim lies outside the control or incidence
    limits, or when Newton's method does not converge (with the residual history): a
    non-finite residual, a residual that grows in ``GROWING`` successive iterations (Newton's
    method, which converges quadratically near a trim, is then moving away from it) or
    ``max_iterations`` iterations. Once the relaxed fixed point has found no equilibrium at
    this speed, the following equilibria go to Newton's method on the structure directly.
    ``progress``: one line per iteration on stderr (True) or to this callable.
    """
    p = trim_problem(aircraft, elevons, reference_node)
    _check_speed(speed, rho)
    held, elevons, W, chord = p.held, p.elevons, p.W, p.chord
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
        alpha_deg = float(np.degrees(alpha))
        try:  # the relaxed fixed point is fast; Newton (FD aero tangent) is the robust fallback
            if not fixed_point_failed:
                return _reaction(static_aeroelastic(held, speed, alpha_deg, rho, **kwargs))
        except ConvergenceError:
            fixed_point_failed.append(alpha_deg)  # no fixed point here: do not try it again
        return _reaction(static_aeroelastic(held, speed, alpha_deg, rho, method="newton", **kwargs))

    def _reaction(eq: StaticAeroelasticResult) -> tuple[NDArray, StaticAeroelasticResult]:
        # the reaction at the held node balances what the free aircraft would not
        r = np.array(
            [eq.root_force_A[0] / W, eq.root_force_A[2] / W, eq.root_moment_A[1] / (W * chord)]
        )
        return r, eq

    report = _reporter(progress)
    fixed_point_failed: list[float] = []
    x = np.array([np.radians(alpha0_deg), 0.0, 0.0])
    history: list[list[float]] = []
    with blas_threads(1):  # the static solves' VLM LU and beam steps: small, one thread
        r, eq = residual(x)
        it = 0
        for it in range(1, max_iterations + 1):  # noqa: B007 (it is read after the loop)
            history.append(
                [float(np.degrees(x[0])), float(np.degrees(x[1])), float(x[2]), *map(float, r)]
            )
            if report is not None:
                report(f"trim at {speed:g} m/s: iteration {it}, alpha {history[-1][0]:.4f} deg, "
                       f"elevon {history[-1][1]:.4f} deg, thrust {x[2]:.4g} N, "
                       f"max |r| {np.abs(r).max():.3e}")  # fmt: skip
            if np.all(np.abs(r) < tol):
                break
            _check_diverging(history, speed)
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
        return _trim_result(p, speed, rho, x, r, it, eq, history)


def _trim_result(p: _Problem, V: float, rho: float, x: NDArray, r: NDArray, iterations: int,
                 eq: StaticAeroelasticResult, history: list) -> TrimResult:  # fmt: skip
    """The TrimResult of a converged trim at x = (alpha, delta (rad), T (N)), residual r."""
    return TrimResult(float(V), float(rho), float(np.degrees(x[0])), float(np.degrees(x[1])),
                      float(x[2]), float(p.W), r, p.elevons, iterations, True, eq,
                      history)  # fmt: skip


GROWING = 2  # successive iterations whose residual grows: Newton is moving away from a trim


def _reporter(progress: bool | Callable[[str], None]) -> Callable[[str], None] | None:
    """Where the progress lines go: stderr (True), a callable, or nowhere (False)."""
    if callable(progress):
        return progress
    if progress:
        return lambda line: print(line, file=sys.stderr, flush=True)
    return None


def _check_diverging(history: list[list[float]], speed: float) -> None:
    """Raise when Newton's iterations on Eq. (1) diverge: a non-finite residual, or a largest
    component that grew in the last ``GROWING`` iterations."""
    worst = [float(np.abs(h[3:]).max()) if np.all(np.isfinite(h)) else np.inf for h in history]
    why = None
    if not np.isfinite(worst[-1]):
        why = "a non-finite residual"
    elif len(worst) > GROWING and all(worst[-j] > worst[-j - 1] for j in range(1, GROWING + 1)):
        why = f"a residual growing in {GROWING} successive iterations"
    if why is not None:
        raise ConvergenceError(
            f"trim at {speed:g} m/s diverges: {why} after {len(history)} Newton iterations "
            f"(alpha {history[-1][0]:.4g} deg, elevon {history[-1][1]:.4g} deg)", worst
        )  # fmt: skip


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


# ---------------------------------------------------------------------------------------------
# trim over a range of speeds: continuation and one Newton iteration on all unknowns, Eq. (2)

TRIM_ROWS = np.array([0, 2, 4])  # x force, z force, pitching moment of the held node
FD_STEP = np.array([1e-6, 1e-6])  # alpha, delta (rad): one-sided differences of R
SWEEP_ITERATIONS = 25


@dataclass
class _Problem:
    """The aircraft held at the reference node and the loads of Eq. (2) apart from the VLM."""

    aircraft: Aircraft  # the case it was built from (``_problem_for`` checks a shared one)
    held: Aircraft
    elevons: tuple[str, ...]
    node: int
    W: float
    chord: float
    free: NDArray
    f_case: NDArray  # the case's own nodal loads, dead
    f_g: NDArray  # (2, 6N): gravity loads per unit acceleration along x_A and z_A

    @property
    def rows(self) -> NDArray:
        """Equations of Eq. (2): the free DOFs, then the held node's x, z and M_y rows."""
        return np.concatenate([self.free, 6 * self.node + TRIM_ROWS])

    def flow(self, speed: float, rho: float, x: NDArray) -> Flow:
        defl = tuple(sorted((e, float(x[1])) for e in self.elevons))
        return Flow(float(speed), float(x[0]), float(rho), defl)

    def dead(self, x: NDArray) -> NDArray:
        """Case loads, weight at pitch attitude alpha and thrust T along -x_A (6N,)."""
        f = self.f_case + G * (np.sin(x[0]) * self.f_g[0] - np.cos(x[0]) * self.f_g[1])
        f[6 * self.node] -= x[2]
        return f

    def residual(self, state: BeamState, flow: Flow, x: NDArray, maps=None):
        """R of Eq. (2) (6N,), the aerodynamic loads and the VLM result at (state, x)."""
        maps = aircraft_maps(self.held, flow.deflection_map) if maps is None else maps
        g, aero = aero_loads(self.held, maps, state, flow)
        return internal_forces(self.held.structure, state) - g - self.dead(x), g, aero

    def trim_residual(self, R: NDArray) -> NDArray:
        """Eq. (1) from R: the reaction at the held node over W, W and W c."""
        return -R[6 * self.node + TRIM_ROWS] / np.array([self.W, self.W, self.W * self.chord])


@dataclass
class _Step:
    """A converged Newton solve of Eq. (2) at one speed."""

    state: BeamState
    x: NDArray  # alpha (rad), delta (rad), T (N)
    R: NDArray
    g: NDArray  # aerodynamic loads (6N,)
    aero: object  # the VLM result on the deformed lattice
    iterations: int
    history: list[list[float]]
    aero_1pa: NDArray | None = None  # _aero_columns: the next speed's control columns
    dz: NDArray | None = None  # the sum of the Newton steps (dq free DOFs, dx): the change
    # from the start to the solution, the next speed's secant predictor (``_predicted``)


def trim_problem(aircraft: Aircraft, elevons: Sequence[str] | None, node: int) -> _Problem:
    held = _held_at(aircraft, node)
    s = held.structure
    ref = reference_state(s)
    return _Problem(
        aircraft=aircraft,
        held=held,
        elevons=_elevons(aircraft, elevons),
        node=int(node),
        W=mass_properties(aircraft).mass_kg * G,
        chord=float(np.asarray(aircraft.surfaces[0].chord)[0]),
        free=free_dofs(s),
        f_case=nodal_loads(s, ref)[0],
        f_g=np.array([gravity_loads(s, e) for e in ((1.0, 0.0, 0.0), (0.0, 0.0, 1.0))]),
    )


def _problem_for(aircraft: Aircraft, elevons: Sequence[str] | None, node: int,
                 problem: _Problem | None) -> _Problem:  # fmt: skip
    """``problem`` when it is the trim problem of (aircraft, elevons, node), else a new one (a
    study shares one between its trims: ~6 ms each, three mass matrices; raises ValueError for
    another aircraft's or node's problem rather than trimming the wrong case)."""
    if problem is None:
        return trim_problem(aircraft, elevons, node)
    same = problem.aircraft is aircraft and problem.node == int(node)
    if not same or problem.elevons != _elevons(aircraft, elevons):
        raise ValueError("problem: the trim problem of another aircraft, node or elevons")
    return problem


def _control_columns(p: _Problem, state, flow, x, R) -> NDArray:
    """dR/dalpha, dR/ddelta and dR/dT on the rows of Eq. (2) (n_rows, 3): one-sided
    differences for alpha (same lattice maps) and delta, exact for the thrust."""
    rows = p.rows
    cols = np.zeros((len(rows), 3))
    maps = aircraft_maps(p.held, flow.deflection_map)
    for j in range(2):
        xj = x.copy()
        xj[j] += FD_STEP[j]
        fj = p.flow(flow.speed, flow.rho, xj)
        Rj = p.residual(state, fj, xj, maps if j == 0 else None)[0]
        cols[:, j] = (Rj - R)[rows] / FD_STEP[j]
    cols[len(p.free), 2] = 1.0  # R_x of the held node = ... + T
    return cols


def _weight_turning(p: _Problem, x: NDArray) -> NDArray:
    """d F_g / d alpha on the rows of Eq. (2): the weight turning with the pitch attitude."""
    return (G * (np.cos(x[0]) * p.f_g[0] + np.sin(x[0]) * p.f_g[1]))[p.rows]


def _aero_columns(p: _Problem, cols: NDArray, flow: Flow, x: NDArray) -> NDArray:
    """-dF_aero/d(alpha, delta) per unit q_inf (n_rows, 2) from the control columns: the
    steady VLM loads at a fixed shape and attitude are q_inf times those at 1 Pa, so the next
    speed's columns are q_inf times these, less the weight's turning (``_columns_at``)."""
    aero = cols[:, :2].copy()
    aero[:, 0] += _weight_turning(p, x)
    return aero / flow.q


def _columns_at(p: _Problem, aero_1pa: NDArray, flow: Flow, x: NDArray) -> NDArray:
    """The control columns of the tangent at (flow, x) from ``_aero_columns`` of a nearby
    speed (no VLM solve: a Jacobian for Newton, the residual stays exact)."""
    cols = np.zeros((len(p.rows), 3))
    cols[:, :2] = flow.q * aero_1pa
    cols[:, 0] -= _weight_turning(p, x)
    cols[len(p.free), 2] = 1.0
    return cols


def _newton_trim(p: _Problem, speed, rho, state, x, K_a1, tol, tol_residual,
                 aero_1pa: NDArray | None = None) -> _Step:  # fmt: skip
    """Newton's method on Eq. (2) from (state, x), the control columns of the tangent from the
    first iteration, or from ``aero_1pa`` (``_aero_columns`` of the previous speed) when given
    (raises ConvergenceError)."""
    history: list[list[float]] = []
    max_disp = 0.5 * float(p.held.structure.element_length.sum())
    n, rows, cols = len(p.free), p.rows, None
    dz_sum = np.zeros(n + 3)
    for it in range(1, SWEEP_ITERATIONS + 1):
        flow = p.flow(speed, rho, x)
        R, g, aero = p.residual(state, flow, x)
        r = p.trim_residual(R)
        res = float(np.linalg.norm(R[p.free]))
        history.append([float(np.degrees(x[0])), float(np.degrees(x[1])), float(x[2]), *r])
        if not np.all(np.isfinite(R)):
            break
        scale = max(float(np.linalg.norm(g[p.free])), 1.0)
        if np.all(np.abs(r) < tol) and res <= max(
            tol_residual * scale, residual_floor(p.held.structure, state)
        ):
            return _Step(state, x, R, g, aero, it, history, aero_1pa, dz_sum)
        if cols is None and aero_1pa is not None:
            cols = _columns_at(p, aero_1pa, flow, x)
        elif cols is None:
            cols = _control_columns(p, state, flow, x, R)
            aero_1pa = _aero_columns(p, cols, flow, x)
        Ks = tangent_stiffness(p.held.structure, state)[rows][:, p.free].toarray()
        J = np.concatenate([Ks - flow.q * K_a1[rows], cols], axis=1)
        dz = scipy.linalg.lu_solve(scipy.linalg.lu_factor(J), -R[rows])
        dz_sum += dz
        dq = np.zeros(p.held.structure.n_dof)
        dq[p.free] = dz[:n]
        state, x = state.updated(dq), x + dz[n:]
        if float(np.abs(state.displacement(p.held.structure)).max()) > max_disp:
            break
    raise ConvergenceError(
        f"trim continuation at {speed:g} m/s did not converge",
        [max(map(abs, h[3:])) for h in history],
    )


def trim_sweep(
    aircraft: Aircraft,
    speeds: Sequence[float] | NDArray,
    rho: float = 1.225,
    elevons: Sequence[str] | None = None,
    reference_node: int = 0,
    alpha0_deg: float = ALPHA0_DEG,
    elevon_limits_deg: tuple[float, float] = (-25.0, 25.0),
    alpha_limits_deg: tuple[float, float] = (-10.0, 20.0),
    tol: float = 1e-6,
    tol_residual: float = 1e-7,
    start: TrimResult | None = None,
    aero_stiffness_1pa: NDArray | None = None,
    rigid_lift: bool = True,
    problem: _Problem | None = None,
) -> list[TrimResult]:
    """Trim at every speed of ``speeds`` (m/s, in the order given) by continuation, Eq. (2),
    from the undeformed aircraft at ``alpha0_deg`` or from a converged trim ``start`` (e.g.
    at a nearby speed; a ``start`` from trim_sweep lends its aerodynamic stiffness as well).
    ``aero_stiffness_1pa``: K_a1 of a start from the undeformed aircraft computed already
    (``start_aero_stiffness``, e.g. once for several continuations). ``rigid_lift=False``:
    the equilibria's CL_rigid (the undeformed lattice's CL at the trimmed alpha and elevons) is
    NaN, one VLM solve a speed fewer, for callers that read only the trim and its deformed state
    (the trimmed models of analysis/trimmed.py). ``problem``: ``trim_problem(aircraft, elevons,
    reference_node)`` when the caller has it (one for all the trims of a study).

    The same trim as ``trim`` at each speed (Eq. (1) below ``tol``, the structural residual
    below ``tol_residual`` of the aerodynamic load), reached from the previous speed's
    alpha, delta, thrust and deformed state. A speed where Newton's method on Eq. (2) fails is
    trimmed by ``trim``; ConvergenceError when no trim exists there or it lies outside the
    limits. Unlike the relaxed fixed point, Newton's method does not reject a statically
    unstable equilibrium (past divergence; none for the swept-back SFW).
    """
    p = _problem_for(aircraft, elevons, reference_node, problem)
    speeds = [float(v) for v in np.atleast_1d(speeds)]
    for v in speeds:
        _check_speed(v, rho)
    limits = (elevon_limits_deg, alpha_limits_deg)
    if start is None:
        state, K_a1 = reference_state(p.held.structure), aero_stiffness_1pa
        x = np.array([np.radians(alpha0_deg), 0.0, 0.0])
    else:
        state, K_a1 = start.equilibrium.state, start.aero_stiffness_1pa
        x = np.array([np.radians(start.alpha_deg), np.radians(start.elevon_deg), start.thrust_N])
    with blas_threads(1):
        V0 = None if start is None else start.speed_ms
        return _sweep(p, aircraft, speeds, rho, state, x, K_a1, limits, tol, tol_residual, V0,
                      rigid_lift)  # fmt: skip


def start_aero_stiffness(
    aircraft: Aircraft,
    speed: float,
    rho: float = 1.225,
    columns: slice | None = None,
    problem: _Problem | None = None,
) -> NDArray:
    """K_a1 of Eq. (2) where ``trim_sweep`` (default elevons and reference node) starts from
    the undeformed aircraft at ALPHA0_DEG, elevons neutral, the flow at ``speed``:
    dF_aero/dq / q_inf (6N, n_free), or its ``columns`` of the free DOFs
    (coupling.static.aero_tangent); ``problem`` as for trim_sweep."""
    p = _problem_for(aircraft, None, 0, problem)
    flow0 = p.flow(speed, rho, np.array([np.radians(ALPHA0_DEG), 0.0, 0.0]))
    state = reference_state(p.held.structure)
    return aero_tangent(p.held, state, flow0, columns=columns) / flow0.q


def _sweep(p: _Problem, aircraft, speeds, rho, state, x, K_a1, limits, tol, tol_residual,
           start_speed: float | None = None, rigid_lift: bool = True):  # fmt: skip
    """The continuation of ``trim_sweep`` from (state, x) (the trim at ``start_speed``, None
    for the undeformed guess): one TrimResult per speed, each started from the secant
    prediction through the last two (``_predicted``)."""
    flow0 = p.flow(speeds[0], rho, x)
    K_a1 = K_a1 if K_a1 is not None else aero_tangent(p.held, state, flow0) / flow0.q
    out, aero_1pa, change = [], None, None  # change: (V0, dV, dz) for ``_predicted``
    V0 = None if start_speed is None else float(start_speed)  # the speed (state, x) solve
    for V in speeds:
        step, guess = None, None
        tries = [_predicted(p, state, x, change, V)]
        if change is not None:  # failed from the prediction: again from the last solution
            tries.append((state, x, np.zeros(len(p.free) + 3)))
        for state_0, x_0, dz_0 in tries:
            try:
                step = _newton_trim(p, V, rho, state_0, x_0, K_a1, tol, tol_residual, aero_1pa)
            except ConvergenceError:
                continue
            guess = dz_0
            break
        if step is None:
            a0 = float(np.degrees(x[0]))
            r = trim(aircraft, V, rho, p.elevons, p.node, a0, *limits, tol=tol)
            state = r.equilibrium.state
            x = np.array([np.radians(r.alpha_deg), np.radians(r.elevon_deg), r.thrust_N])
            out.append(dataclasses.replace(r, aero_stiffness_1pa=K_a1))
            aero_1pa = change = V0 = None
            continue
        _check_limits(step.x, *limits, V, step.history)
        state, x, aero_1pa = step.state, step.x, step.aero_1pa
        change = None if V0 is None or V == V0 else (V, V - V0, guess + step.dz)
        V0 = V
        result = _sweep_result(p, V, rho, step, rigid_lift)
        out.append(dataclasses.replace(result, aero_stiffness_1pa=K_a1))
    return out


def _predicted(p: _Problem, state: BeamState, x: NDArray, change: tuple | None,
               V: float) -> tuple[BeamState, NDArray, NDArray]:  # fmt: skip
    """(state, x, their increment) at V by the secant through the last two speeds: ``change``
    (V0, dV, dz) of the previous step, the last solution at V0 and dz (free DOFs, x) its change
    over the speed step dV, scaled by (V - V0) / dV; no increment without one."""
    n = len(p.free)
    if change is None:
        return state, x, np.zeros(n + 3)
    V0, dV, dz = change
    w = (V - V0) / dV
    dq = np.zeros(p.held.structure.n_dof)
    dq[p.free] = w * dz[:n]
    return state.updated(dq), x + w * dz[n:], w * dz


def _sweep_result(p: _Problem, V: float, rho: float, step: _Step, rigid_lift: bool = True
                  ) -> TrimResult:  # fmt: skip
    """The TrimResult of a converged continuation step (the equilibrium as coupling.static
    reports it, with the rigid-lattice CL at the trimmed flow, NaN without ``rigid_lift``)."""
    flow = p.flow(V, rho, step.x)
    CL_rigid = np.nan
    if rigid_lift:
        maps = aircraft_maps(p.held, flow.deflection_map)
        CL_rigid = aero_loads(p.held, maps, reference_state(p.held.structure), flow)[1].CL
    it = step.iterations
    eq = equilibrium_result(
        p.held, step.state, flow, step.g, p.dead(step.x), step.aero, CL_rigid,
        method="trim-continuation", iterations=it,
        message=f"trimmed with the structure in {it} Newton iterations",
    )  # fmt: skip
    return _trim_result(p, V, rho, step.x, p.trim_residual(step.R), it, eq, step.history)
