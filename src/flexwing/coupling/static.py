"""Static aeroelastic equilibrium: the nonlinear beam under steady VLM loads on its own lattice.

Solves r(q) = Q_stif(q) - F_aero(q; V, alpha, rho) - F_g = 0 with the aerodynamic loads computed
on the deformed lattice and transferred to the beam nodes (aero.mapping, Eq. 2), so they are
follower loads. Three methods:

- ``"fixed-point"`` (default): block Gauss-Seidel on the loads. The beam is solved under frozen
  loads f_k, the VLM on the new shape gives g(f_k), and the loads are relaxed,
  f_k+1 = f_k + omega_k (g(f_k) - f_k), with Aitken's dynamic factor
  omega_k+1 = -omega_k r_k . (r_k+1 - r_k) / |r_k+1 - r_k|^2 (Kuettler & Wall 2008).
  For the linearised problem the load map has the eigenvalues q / q_i of K_s^-1 K_a, so Aitken's
  factor tends to 1 / (1 - q / q_D): a negative factor means q > q_D (no stable equilibrium).
- ``"quasi-newton"``: the same load iteration accelerated by interface quasi-Newton with an
  inverse Jacobian from least squares (IQN-ILS, Degroote, Bruggeman, Haelterman & Vierendeels
  2009): with the load map H(f) = g(S(f)) and r = H(f) - f, the differences of the past
  iterations V = [dr_i], W = [dH_i] give f_k+1 = H(f_k) + W c, c = argmin ||V c + r_k||
  (f_1 = H(f_0): relaxing the first pass by 0.5 cost the Pazy wing one more iteration). For a
  linear map it converges in at most rank(K_a) + 1 iterations; the aerodynamic load derivative
  is never formed. At the equilibrium the map restricted to the explored loads (the leading
  singular vectors U of X = W - V; eigenvalues of U^T (dH/df) U, approximations of q / q_i) is
  checked: a real eigenvalue above 1 is an unstable equilibrium past divergence.
- ``"newton"``: Newton-Raphson on r(q) (flexwing.structure.static.solve_static with load
  stepping on the dynamic pressure) with the tangent K_s - dF_aero/dq. dF_aero/dq is obtained by
  forward finite differences of the transferred loads over the free structural DOFs (one VLM
  solve per DOF), computed once at the start (modified Newton) or at every iteration
  (``update_tangent=True``); an analytic aerodynamic tangent belongs to the linearisation. At the
  equilibrium the eigenvalues of K_s^-1 (K_s - dF/dq) are checked: a negative one is a statically
  unstable equilibrium past divergence.

Both stop with ConvergenceError("no static aeroelastic equilibrium: the wing diverges ...") when
the iterations grow without bound, the deflection exceeds ``max_displacement``, or the
equilibrium is unstable; never with NaNs or an endless loop.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray

from flexwing.aero.lattice import aircraft_grids, nose_up_axes
from flexwing.aero.mapping import SurfaceMap, aircraft_maps, transfer_loads
from flexwing.aero.steady import SteadyResult, steady_rigid
from flexwing.errors import CaseError, ConvergenceError
from flexwing.model.json_values import finite_or_null
from flexwing.model.parts import Aircraft, Structure
from flexwing.structure.assembly import (
    BeamState,
    free_dofs,
    internal_forces,
    mass_matrix,
    nodal_loads,
    reference_state,
    tangent_stiffness,
)
from flexwing.structure.static import clamp_loads, root_section_loads, solve_static

DIVERGES = "no static aeroelastic equilibrium: the wing diverges"
NEWTON_ITERATIONS = 30  # per load step
NEWTON_HALVINGS = 6  # of the dynamic-pressure step before giving up
METHODS = ("fixed-point", "quasi-newton", "newton")
INNER_ITERATIONS = 10  # Newton iterations of a beam solve before its load step is halved
# beam tolerance / last relative load change: Pazy 49 -> 43 beam iterations, R&D -15 deg at
# 0.9 q_D 118 -> 63, the same load iterations and answers (1e-2: 45 and 68)
INNER_FORCING = 0.1
# pairs kept by the least squares: older ones, from shapes far away, slow it near q_D
# (R&D -15 deg wing at 0.9 q_D: 13 iterations keeping 3, 25 keeping 12)
QN_HISTORY = 3
QN_RITZ_CUT = 1e-6  # singular values of the explored loads kept for the stability check
QN_FILTER = 1e-10  # drop the oldest pair while its QR pivot is below this times the largest


@dataclass(frozen=True)
class Flow:
    """Steady free stream: speed (m/s), incidence alpha (rad), density (kg/m3)."""

    speed: float
    alpha: float
    rho: float = 1.0
    deflections: tuple[tuple[str, float], ...] = ()  # control surface -> rad, TE down positive

    @property
    def deflection_map(self) -> dict[str, float] | None:
        return dict(self.deflections) or None

    @property
    def q(self) -> float:
        """Dynamic pressure rho V^2 / 2 (Pa)."""
        return 0.5 * self.rho * self.speed**2


@dataclass
class StaticAeroelasticResult:
    """Static aeroelastic equilibrium and diagnostics (SI units, frame A; rotations in rad)."""

    state: BeamState
    flow: Flow
    tip_node: int
    tip_displacement_A: NDArray[np.float64]
    tip_twist_rad: float  # rotation of the tip section about the beam axis, nose up positive
    CL: float
    CL_rigid: float  # NaN where not computed (trim_sweep's rigid_lift=False)
    root_force_A: NDArray[np.float64]  # load of the beam on the clamp (= the applied total)
    root_moment_A: NDArray[np.float64]
    root_loads_B: NDArray[np.float64]  # [N; M] at the first clamp, its frame B (section law)
    aero: SteadyResult = field(repr=False)
    method: str = "fixed-point"
    converged: bool = True
    iterations: int = 0
    residual_history: list[float] = field(default_factory=list)
    load_change_history: list[float] = field(default_factory=list)
    relaxation_history: list[float] = field(default_factory=list)
    message: str = ""
    warnings: list[str] = field(default_factory=list)  # outside the model (aero.validity)

    def to_dict(self) -> dict:
        """Plain JSON-ready summary."""
        return {
            "speed_ms": self.flow.speed,
            "alpha_deg": float(np.degrees(self.flow.alpha)),
            "rho": self.flow.rho,
            "q_pa": self.flow.q,
            "tip_node": self.tip_node,
            "tip_displacement_m": self.tip_displacement_A.tolist(),
            "tip_twist_deg": float(np.degrees(self.tip_twist_rad)),
            "CL": self.CL,
            "CL_rigid": finite_or_null(self.CL_rigid),  # NaN (not computed): null
            "root_force_N": self.root_force_A.tolist(),
            "root_moment_Nm": self.root_moment_A.tolist(),
            "root_loads_B": self.root_loads_B.tolist(),
            "method": self.method,
            "converged": self.converged,
            "iterations": self.iterations,
            "residual_history": list(self.residual_history),
            "load_change_history": list(self.load_change_history),
            "message": self.message,
            "warnings": list(self.warnings),
        }


# ---------------------------------------------------------------------------------------------
# aerodynamic loads on the beam


def aic_scratch(aircraft: Aircraft) -> NDArray:
    """An (R, R) scratch buffer for the steady AIC of the aircraft's lattice (R rings, the same
    on every deformed shape): steady_rigid's ``aic_out``, reused solve after solve."""
    n_rings = sum(g.n_rings for g in aircraft_grids(aircraft))
    return np.empty((n_rings, n_rings))


def aero_loads(
    aircraft: Aircraft,
    maps: tuple[SurfaceMap, ...],
    state: BeamState,
    flow: Flow,
    wake_length: float | None = None,
    aic_out: NDArray | None = None,
) -> tuple[NDArray, SteadyResult]:
    """Steady VLM loads on the lattice of ``state`` transferred to the beam nodes (6N,), Eq. (2);
    ``aic_out``: scratch for the AIC (``aic_scratch``), overwritten, read by nothing after."""
    grids = aircraft_grids(aircraft, state.pos_A, state.R, deflections=flow.deflection_map)
    res = steady_rigid(
        grids, flow.speed, flow.alpha, flow.rho, wake_length=wake_length, aic_out=aic_out
    )
    f = sum(
        transfer_loads(m, state, nf) for m, nf in zip(maps, res.loads.node_forces_A, strict=True)
    )
    return np.asarray(f), res


def aero_tangent(
    aircraft: Aircraft,
    state: BeamState,
    flow: Flow,
    step: float = 1e-6,
    maps: tuple[SurfaceMap, ...] | None = None,
    f0: NDArray | None = None,
    columns: slice | None = None,
    aic_out: NDArray | None = None,
    central: bool = False,
) -> NDArray:
    """dF_aero/dq (6N, n_free) by forward differences over the free DOFs (dx in m, dtheta in
    rad, step ``step``): column i = (F(state + step e_i) - F(state)) / step, or with
    ``central`` (F(state + step e_i) - F(state - step e_i)) / (2 step), O(step^2) for a
    sensitivity; ``columns``: only those of the free DOFs (a block of the tangent, e.g. one
    process's share); every column's VLM solve builds its AIC in one scratch buffer
    (``aic_out``, default a fresh one)."""
    maps = aircraft_maps(aircraft, flow.deflection_map) if maps is None else maps
    free = free_dofs(aircraft.structure)[slice(None) if columns is None else columns]
    aic = aic_scratch(aircraft) if aic_out is None else aic_out
    if f0 is None and not central:
        f0, _ = aero_loads(aircraft, maps, state, flow, aic_out=aic)
    n = aircraft.structure.n_dof
    K = np.empty((n, len(free)))
    dq = np.zeros(n)
    for c, i in enumerate(free):
        dq[i] = step
        fi, _ = aero_loads(aircraft, maps, state.updated(dq), flow, aic_out=aic)
        if central:
            fm, _ = aero_loads(aircraft, maps, state.updated(-dq), flow, aic_out=aic)
            K[:, c] = (fi - fm) / (2 * step)
        else:
            K[:, c] = (fi - f0) / step
        dq[i] = 0.0
    return K


def gravity_loads(structure: Structure, gravity_A: ArrayLike) -> NDArray:
    """Dead weight of the beam and lumped masses (6N,): f_g = M a_g, a_g = (g, 0) at every node."""
    g = np.asarray(gravity_A, float)
    a = np.zeros((structure.n_nodes, 6))
    a[:, :3] = g
    return mass_matrix(structure) @ a.ravel()


# ---------------------------------------------------------------------------------------------
# the coupled solve


def _tip(aircraft: Aircraft) -> int:
    return int(np.asarray(aircraft.surfaces[0].nodes)[-1])


def _beam_axis(aircraft: Aircraft) -> NDArray:
    """The nose-up axis of the first surface's tip element (chord along x)."""
    p = aircraft.structure.node_pos_A[np.asarray(aircraft.surfaces[0].nodes)]
    t = (p[-1] - p[-2]) / np.linalg.norm(p[-1] - p[-2])
    return nose_up_axes(t[None], np.array([[1.0, 0.0, 0.0]]))[0]


def equilibrium_result(
    aircraft: Aircraft,
    state: BeamState,
    flow: Flow,
    f_aero: NDArray,
    f_other: NDArray,
    aero: SteadyResult,
    rigid_CL: float,
    **diag,
) -> StaticAeroelasticResult:
    from flexwing.aero.validity import aeroelastic_warnings

    structure = aircraft.structure
    tip = _tip(aircraft)
    clamp_A = clamp_loads(structure, state, f_aero + f_other)
    return StaticAeroelasticResult(
        state=state,
        flow=flow,
        tip_node=tip,
        tip_displacement_A=state.displacement(structure)[tip],
        tip_twist_rad=float(state.psi[tip] @ _beam_axis(aircraft)),
        CL=aero.CL,
        CL_rigid=rigid_CL,
        root_force_A=clamp_A[:, :3].sum(0),
        root_moment_A=clamp_A[:, 3:].sum(0),
        root_loads_B=root_section_loads(structure, clamp_A[0]),
        aero=aero,
        warnings=aeroelastic_warnings(aircraft, state, flow.alpha, flow.deflection_map),
        **diag,
    )


def _check_inputs(aircraft: Aircraft, speed: float, alpha_deg: float, rho: float) -> None:
    if not aircraft.surfaces:
        raise CaseError("aircraft.surfaces", [], "at least one lifting surface")
    if aircraft.structure.is_free:
        raise CaseError("structure.clamped_nodes", [], "a clamped structure (static solution)")
    for name, v, ok, expected in (
        ("speed", speed, speed > 0, "a finite positive speed (m/s)"),
        ("alpha_deg", alpha_deg, abs(alpha_deg) < 90, "a finite incidence (deg), |alpha| < 90"),
        ("rho", rho, rho > 0, "a finite positive air density (kg/m^3)"),
    ):
        if not (np.isfinite(v) and ok):
            raise CaseError(name, v, expected)


def static_aeroelastic(
    aircraft: Aircraft,
    speed: float,
    alpha_deg: float,
    rho: float = 1.0,
    method: str = "fixed-point",
    gravity_A: ArrayLike | None = None,
    tol_load: float = 1e-8,
    tol_residual: float = 1e-8,
    max_iterations: int = 200,
    relaxation: float = 0.5,
    aitken: bool = True,
    max_displacement: float | None = None,
    aero_stiffness: NDArray | None = None,
    update_tangent: bool = False,
    check_stability: bool = True,
    deflections: dict[str, float] | None = None,
    extra_loads_A: NDArray | None = None,
) -> StaticAeroelasticResult:
    """Static aeroelastic equilibrium Q_stif(q) = F_aero(q) + F_g of a clamped aircraft.

    ``speed`` (m/s), ``alpha_deg`` (deg, incidence of the free stream in frame A), ``rho``
    (kg/m3); ``gravity_A`` e.g. (0, 0, -9.81) adds the dead weight (the case's own nodal loads
    are taken as dead loads). Fixed point: converged when the change of the aerodynamic loads
    ||g(f) - f|| <= tol_load max(||g||, 1) and the structural residual ||Q_stif - F||_free <=
    tol_residual max(||F||, 1) (or the beam's round-off floor); ``"quasi-newton"`` (IQN-ILS)
    the same test, in fewer load iterations. Newton: solve_static's test on
    the coupled residual (tol_residual) and the increment (tol_load). ``max_displacement`` (m,
    default half the beam's length): a larger nodal displacement is taken as divergence.
    ``max_iterations``: load iterations (fixed point), or Newton iterations per load step (at
    most 30, with up to 6 halvings of the dynamic-pressure step). ``aero_stiffness``: a
    precomputed dF_aero/dq at q = 1 Pa (6N, n_free), scaled by the dynamic pressure, used as
    the Newton tangent (and in the stability check) instead of finite differences at the start.
    ``deflections``: control-surface deflections (rad, trailing edge down positive);
    ``extra_loads_A``: further dead nodal loads (6N,), e.g. thrust. See the module docstring.
    """
    _check_inputs(aircraft, speed, alpha_deg, rho)
    if method not in METHODS:
        raise CaseError("method", method, " or ".join(repr(m) for m in METHODS))
    structure = aircraft.structure
    defl = tuple(sorted((k, float(v)) for k, v in (deflections or {}).items()))
    flow = Flow(float(speed), float(np.radians(alpha_deg)), float(rho), defl)
    maps = aircraft_maps(aircraft, flow.deflection_map)
    f_other = nodal_loads(structure, reference_state(structure))[0]  # case loads, as dead
    if gravity_A is not None:
        f_other = f_other + gravity_loads(structure, gravity_A)
    if extra_loads_A is not None:
        f_other = f_other + np.asarray(extra_loads_A, dtype=float)
    if max_displacement is None:
        max_displacement = 0.5 * float(structure.element_length.sum())
    state0 = reference_state(structure)
    aic = aic_scratch(aircraft)  # one AIC buffer for every VLM solve of the coupled iteration
    f0, aero0 = aero_loads(aircraft, maps, state0, flow, aic_out=aic)
    problem = (aircraft, maps, flow, f0, f_other, aero0, max_displacement, aic)
    tols = (tol_load, tol_residual)
    if method == "newton":
        tangent = (aero_stiffness, update_tangent, check_stability)
        return _newton(problem, tols, max_iterations, *tangent)
    return _load_iterations(problem, tols, max_iterations, method, relaxation, aitken)


def residual_floor(structure: Structure, state: BeamState) -> float:
    """Round-off floor of the beam residual, as in solve_static: 1e3 eps max|K| (1 + ||q||)."""
    K = tangent_stiffness(structure, state)
    size = 1.0 + float(np.linalg.norm(state.as_vector(structure)))
    return 1e3 * np.finfo(float).eps * float(abs(K).max()) * size


def _diverged(why: str, history: list[float], **diag) -> ConvergenceError:
    return ConvergenceError(f"{DIVERGES} ({why})", history, **diag)


def _load_pass(aircraft, maps, flow, f, f_other, state, max_disp, tols, hists, aic):
    """One load iteration: the beam under the frozen loads f (from ``state``), the VLM loads g on
    its shape; appends the structural residual and the load change ||g - f|| to ``hists``.
    Returns (state, g, aero, r = (g - f)_free, converged) (tests: static_aeroelastic)."""
    structure = aircraft.structure
    free = free_dofs(structure)
    res_hist, load_hist = hists
    # inexact beam solves: to a fraction of the last load change (relative), never tighter than
    # solve_static's defaults; the coupled residual below is still tested at tol_res
    last = load_hist[-1] / max(float(np.linalg.norm(f[free])), 1.0) if load_hist else 0.0
    try:
        beam = solve_static(
            structure,
            extra_loads=lambda s: (f + f_other, None),
            tol_residual=max(1e-9, INNER_FORCING * last),
            tol_increment=max(1e-10, INNER_FORCING * last),
            initial=state,
            max_iterations=INNER_ITERATIONS,
        )
    except ConvergenceError as exc:
        raise _diverged("the beam has no equilibrium under the loads", load_hist) from exc
    state = beam.state
    disp = float(np.abs(state.displacement(structure)).max())
    g, aero = aero_loads(aircraft, maps, state, flow, aic_out=aic)
    r = (g - f)[free]
    rn = float(np.linalg.norm(r))
    resid = float(np.linalg.norm((internal_forces(structure, state) - g - f_other)[free]))
    load_hist.append(rn)
    res_hist.append(resid)
    if not np.all(np.isfinite(g)):
        raise _diverged("non-finite loads", load_hist)
    if disp > max_disp:
        raise _diverged(f"displacement {disp:.3g} m > {max_disp:.3g} m", load_hist)
    tol_load, tol_res = tols
    scale = max(float(np.linalg.norm(g[free])), 1.0)
    done = rn <= tol_load * scale and resid <= max(
        tol_res * scale, residual_floor(structure, state)
    )
    return state, g, aero, r, done


def _least_squares_step(V: list[NDArray], W: list[NDArray], r: NDArray) -> NDArray:
    """W c with c = argmin ||V c + r|| (IQN-ILS); drops the oldest near-dependent pairs."""
    while V:
        Q, R = np.linalg.qr(np.column_stack(V))
        d = np.abs(np.diag(R))
        if d.min() >= QN_FILTER * d.max():
            return np.column_stack(W) @ scipy.linalg.solve_triangular(R, -(Q.T @ r))
        del V[0], W[0]
    return np.zeros_like(r)


def _load_map_growth(V: list[NDArray], W: list[NDArray]) -> float:
    """Largest real eigenvalue of the load map dH/df on the explored loads X = W - V (X^+ W):
    above 1 the equilibrium is unstable (the linearised map has eigenvalues q / q_i)."""
    if not V:
        return 0.0
    X, Wm = np.column_stack(W) - np.column_stack(V), np.column_stack(W)
    U, sv, Vt = np.linalg.svd(X, full_matrices=False)
    k = int(np.sum(sv > QN_RITZ_CUT * sv[0]))  # past this the pairs are noise of the tolerances
    B = U[:, :k].T @ Wm @ (Vt[:k].T / sv[:k])  # U^T (dH/df) U on the explored loads
    mu = np.linalg.eigvals(B)
    real = mu[np.abs(mu.imag) <= 1e-9 * np.abs(mu)].real
    return float(real.max()) if real.size else 0.0


def _load_iterations(
    problem: tuple, tols: tuple[float, float], max_it: int, method: str, omega=0.5, aitken=True
) -> StaticAeroelasticResult:
    """Load iterations from the loads on the undeformed wing: relaxed with Aitken's factor
    (``"fixed-point"``) or IQN-ILS, the first one unrelaxed (``"quasi-newton"``); see the
    module docstring."""
    aircraft, maps, flow, f0, f_other, aero0, max_disp, aic = problem
    free = free_dofs(aircraft.structure)
    state, f = reference_state(aircraft.structure), f0
    hists = res_hist, load_hist = [], []
    om_hist: list[float] = []
    V: list[NDArray] = []  # quasi-Newton pairs (none for the fixed point)
    W: list[NDArray] = []
    prev: tuple[NDArray, NDArray] | None = None  # (r, g_free) of the last pass
    negative, growing = 0, 0
    for it in range(1, max_it + 1):
        state, g, aero, r, done = _load_pass(
            aircraft, maps, flow, f, f_other, state, max_disp, tols, hists, aic
        )
        if method == "quasi-newton" and prev is not None:
            V.append(r - prev[0])
            W.append(g[free] - prev[1])
            del V[:-QN_HISTORY], W[:-QN_HISTORY]
        if done:
            mu = _load_map_growth(V, W)
            if mu > 1.0:
                raise _diverged(
                    f"the load map grows by {mu:.3g} > 1 about the equilibrium found: it is "
                    "statically unstable, q > q_D",
                    load_hist,
                    state=state,
                )
            found = (aircraft, state, flow, g, f_other, aero, aero0.CL)
            return equilibrium_result(
                *found,
                method=method,
                iterations=it,
                residual_history=res_hist,
                load_change_history=load_hist,
                relaxation_history=om_hist,
                message=f"converged in {it} load iterations",
            )
        f = f.copy()
        if method == "quasi-newton":
            f[free] = g[free] + _least_squares_step(V, W, r)  # plain load pass H(f) when no pairs
        else:
            if aitken and prev is not None:
                dr = r - prev[0]
                omega = -omega * float(prev[0] @ dr) / float(dr @ dr)
                negative = negative + 1 if omega < 0 else 0
                if negative >= 3:
                    raise _diverged(
                        f"Aitken factor {omega:.3g} < 0: the load iteration amplifies, q > q_D",
                        load_hist,
                        state=state,
                    )
                omega = float(np.clip(omega, 0.05, 50.0))
            om_hist.append(omega)
            f[free] += omega * r
        growing = growing + 1 if len(load_hist) > 1 and load_hist[-1] > load_hist[-2] else 0
        if growing >= 8:
            raise _diverged("load changes grow in 8 successive iterations", load_hist)
        prev = (r, g[free])
    raise ConvergenceError(
        f"static aeroelastic iterations did not converge in {max_it} iterations",
        load_hist,
        state=state,
    )


def _newton(
    problem: tuple, tols: tuple[float, float], max_it: int, K_a, update_tangent, check_stability
) -> StaticAeroelasticResult:
    """Newton on Q_stif - F_aero - F_g with a finite-difference aerodynamic tangent."""
    aircraft, maps, flow, f0, f_other, aero0, max_disp, aic = problem
    tol_load, tol_res = tols
    structure = aircraft.structure
    free = free_dofs(structure)
    n = structure.n_dof
    state0 = reference_state(structure)
    if K_a is None:
        K_aero = aero_tangent(aircraft, state0, flow, maps=maps, f0=f0, aic_out=aic)
    else:
        K_aero = flow.q * np.asarray(K_a)
    cache: dict[str, object] = {"K": K_aero, "f": None, "calls": 0}
    load_hist: list[float] = []

    def full(Kf: NDArray) -> sp.csr_matrix:
        K = np.zeros((n, n))
        K[:, free] = Kf
        return sp.csr_matrix(K)

    K_sparse = [full(K_aero)]

    def loads(state: BeamState):
        disp = float(np.abs(state.displacement(structure)).max())
        if not np.isfinite(disp) or disp > max_disp:  # reject the trial: solve_static halves
            cache["too_far"] = disp
            return np.full(n, np.nan), K_sparse[0]
        g, aero = aero_loads(aircraft, maps, state, flow, aic_out=aic)
        if cache["f"] is not None:
            load_hist.append(float(np.linalg.norm((g - cache["f"])[free])))
        if update_tangent and cache["calls"] > 0:
            cache["K"] = aero_tangent(aircraft, state, flow, maps=maps, f0=g, aic_out=aic)
            K_sparse[0] = full(cache["K"])
        cache.update(f=g, calls=cache["calls"] + 1)
        return g + f_other, K_sparse[0]

    try:
        beam = solve_static(
            structure,
            extra_loads=loads,
            n_load_steps=1,
            tol_residual=tol_res,
            tol_increment=tol_load,
            max_iterations=min(max_it, NEWTON_ITERATIONS),
            max_halvings=NEWTON_HALVINGS,
        )
    except ConvergenceError as exc:
        why = "Newton iterations found no equilibrium"
        if "too_far" in cache:
            why += f" (trial displacements up to {cache['too_far']:.3g} m > {max_disp:.3g} m)"
        raise _diverged(why, exc.residual_history) from exc
    state = beam.state
    g, aero = aero_loads(aircraft, maps, state, flow, aic_out=aic)
    if check_stability:
        Ks = tangent_stiffness(structure, state)[free][:, free].toarray()
        KT = Ks - np.asarray(cache["K"])[free]
        lam = scipy.linalg.eigvals(KT, Ks)
        real = lam[np.abs(lam.imag) <= 1e-9 * np.abs(lam)].real
        if real.size and real.min() < 0:
            raise _diverged(
                "the equilibrium found is statically unstable, K_s - dF/dq has a negative "
                "eigenvalue: q > q_D",
                beam.residual_history,
                state=state,
            )
    found = (aircraft, state, flow, g, f_other, aero, aero0.CL)
    return equilibrium_result(
        *found,
        method="newton",
        iterations=beam.iterations,
        residual_history=beam.residual_history,
        load_change_history=load_hist,
        message=beam.message,
    )
