"""Exact-structure derivatives of the free-flight model about its trim (issue 16, items 2-3).

The discrete free-flight model x+ = A(p, x_trim(p)) x (analysis/trimmed.py) depends on a
design variable p directly, through the generalised mass and stiffness of the structure at the
fixed trim, and through the trim itself (incidence, elevon, thrust, deformed shape). So

    dA/dp = dA/dp|_trim + dA/dx_trim . dx_trim/dp

* the fixed-trim part (``structural_rates``, ``eigenvalue_rate``): at a fixed trim state and
  basis Phi, p enters A only through M = Phi^T M(state) Phi and K = Phi^T K_T(state) Phi,
  each linear in the section stiffness / mass (the tangent at a fixed state is linear in S);
  dA follows from the Newmark step of ``CoupledModel.state_space`` by differentiating its
  accelerations a_k = M^-1 (Q_k - K q_k) and a_k+1 (the algebraic loop closed), exactly;
* the trim's sensitivity (``trim_rate``): the implicit function theorem on the trim residual
  R(x, p) = 0 of coupling/trim.py (Eq. 2 on the free DOFs and the held node's x, z, M_y rows),
  dx/dp = -R_x^-1 R_p, R_x = [K_T - dF_a/dq, dR/d(alpha, delta, T)], R_p = dF_int/dp -
  dF_dead/dp (the aerodynamic loads do not depend on the structural variables at a fixed state);
* dA/dx_trim . dx/dp: one directional central difference of the model assembled about the trim
  moved along dx/dp (no re-trim).

* the modes' change at the fixed trim (``mode_rates``, ``basis_rate``): the elastic modes the
  model is projected on are those of (K_T(state), M(state)) M-orthogonal to the exact rigid
  motions (structure/modal.py); their derivative by the bordered (Nelson) system of that
  constrained problem, and its effect on A by the model re-projected on Phi +- e dPhi
  (``projected_model``: the lattice, its factorised influence matrix and the load transfer
  kept; every generalised piece is linear or bilinear in Phi): for the rotary inertias and the
  one-sided position; for a central variable whose trim moves the two models about the moved
  trim are projected on the modes of p +- h instead (``onset_rate``), so their difference
  carries the modes' change with the trim's part.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from flexwing.analysis.trimmed import model_about_trim, thrust_stiffness
from flexwing.coupling.static import aero_tangent
from flexwing.coupling.trim import FD_STEP, TrimResult, trim_problem
from flexwing.errors import ConvergenceError
from flexwing.linear.assemble import (
    CoupledModel,
    coupling_matrices,
    trailing_edge_rows,
    transfer_stiffness,
    wake_geometry_terms,
)
from flexwing.linear.beam import linearised_stiffness, newmark_matrices
from flexwing.model.parts import Aircraft
from flexwing.structure.assembly import (
    free_dofs,
    internal_forces,
    mass_matrix,
    tangent_stiffness,
)
from flexwing.structure.body_frame import newmark_parameters
from flexwing.structure.modal import rigid_body_modes


def physical_rates(
    model: CoupledModel, plus: Aircraft, minus: Aircraft, h: float
) -> tuple[NDArray, NDArray]:
    """(dM, dK) (6N, 6N), (M(p+) - M(p-)) / (2h) at the model's trim state, K the modal
    analysis's (``linearised_stiffness``): exact for a dependence linear (section mass,
    stiffness) or quadratic (cg offset) in p; ``minus`` = the design point and 2h -> h for a
    one-sided (piecewise linear) rate."""
    state = model.state
    dM = mass_matrix(plus.structure, state) - mass_matrix(minus.structure, state)
    dK = linearised_stiffness(plus.structure, state) - linearised_stiffness(minus.structure, state)
    return (dM / (2 * h)).toarray(), np.asarray((dK / (2 * h)).todense())


def structural_rates(
    model: CoupledModel, plus: Aircraft, minus: Aircraft, h: float
) -> tuple[NDArray, NDArray]:
    """(dM, dK) generalised, Phi^T dM Phi at the model's trim state and basis
    (``physical_rates``)."""
    Phi = model.beam.Phi
    dM, dK = physical_rates(model, plus, minus, h)
    return Phi.T @ dM @ Phi, Phi.T @ dK @ Phi


@dataclasses.dataclass
class ModeSystem:
    """The elastic modes x_i of the model's basis as the constrained eigenproblem they solve,
    (K - lam M) x + M R mu = 0, R^T M x = 0, x^T M x = 1 (R the exact rigid motions; modal.py's
    projected problem), with each mode's bordered matrix factorised: on the free DOFs."""

    dofs: NDArray
    R: NDArray
    lam: NDArray
    mu: list[NDArray]
    lus: list[tuple]
    n_rigid: int


def free_matrices(model: CoupledModel) -> tuple[NDArray, NDArray, NDArray, NDArray, int]:
    """(dofs, M, K, R, n_rigid) of the model's structure at its state on the free DOFs (dense;
    K the modal analysis's, R the exact rigid motions)."""
    st, state = model.aircraft.structure, model.state
    dofs = free_dofs(st)
    M = mass_matrix(st, state)[dofs][:, dofs].toarray()
    K = np.asarray(linearised_stiffness(st, state)[dofs][:, dofs].todense())
    nr = 6 if st.is_free else 0
    R = rigid_body_modes(st, state)[dofs] if nr else np.zeros((len(dofs), 0))
    return dofs, M, K, R, nr


def mode_system(model: CoupledModel, matrices: tuple | None = None) -> ModeSystem:
    """``ModeSystem`` at the model's trim state: B_i = [[K - lam M, M R, -M x], [R^T M, 0, 0],
    [x^T M, 0, 0]] for each elastic column x of model.beam.Phi (lam = x^T K x, mu = -(R^T M
    R)^-1 R^T K x); ``matrices``: its ``free_matrices`` where already formed."""
    dofs, M, K, R, nr = free_matrices(model) if matrices is None else matrices
    MR, nf = M @ R, len(dofs)
    lams, mus, lus = [], [], []
    for x in model.beam.Phi[dofs, nr:].T:
        lam = float(x @ K @ x)
        mu = -np.linalg.solve(R.T @ MR, R.T @ (K @ x)) if nr else np.zeros(0)
        B = np.zeros((nf + nr + 1, nf + nr + 1))
        B[:nf, :nf], B[:nf, nf : nf + nr], B[:nf, -1] = K - lam * M, MR, -(M @ x)
        B[nf : nf + nr, :nf], B[-1, :nf] = MR.T, M @ x
        lams.append(lam)
        mus.append(mu)
        lus.append(scipy.linalg.lu_factor(B))
    return ModeSystem(dofs, R, np.array(lams), mus, lus, nr)


def mode_rates(ms: ModeSystem, Phi: NDArray, dM: NDArray, dK: NDArray) -> NDArray:
    """dPhi (6N, n) of the elastic columns of ``Phi`` for (dM, dK) (6N, 6N) at the fixed state
    (the rigid columns are motions of the state: no rate): Nelson's bordered system,
    B [dx; dmu; dlam] = [-(dK - lam dM) x - dM R mu; -R^T dM x; -x^T dM x / 2]."""
    d = ms.dofs
    dMf, dKf = dM[np.ix_(d, d)], dK[np.ix_(d, d)]
    dPhi = np.zeros_like(Phi)
    for i, (lam, mu, lu) in enumerate(zip(ms.lam, ms.mu, ms.lus, strict=True)):
        x = Phi[d, ms.n_rigid + i]
        dMx = dMf @ x
        rhs = np.concatenate([-(dKf @ x - lam * dMx) - dMf @ (ms.R @ mu), -ms.R.T @ dMx,
                              [-0.5 * x @ dMx]])  # fmt: skip
        dPhi[d, ms.n_rigid + i] = scipy.linalg.lu_solve(lu, rhs)[: len(d)]
    return dPhi


def polished_basis(
    model: CoupledModel, steps: int = 2, modes_of: Aircraft | None = None
) -> NDArray:
    """The model's basis with each elastic mode refined by Newton on its constrained problem
    (``ModeSystem``: the bordered matrix is the Jacobian, quadratic convergence): the dense
    eigensolver's shapes carry round-off ~1e-8 (modal.py's projected problem puts the rigid
    directions 1e3 x the stiffest DOF), which a difference over p +- h divides by h.
    ``modes_of``: converged to the modes of that case's structure at the model's state instead
    (a design O(h) away: Newton from the model's own modes)."""
    Phi = model.beam.Phi.copy()
    of = model if modes_of is None else dataclasses.replace(model, aircraft=modes_of)
    matrices = free_matrices(of)  # the state is fixed: once for every step
    d, M, K, _, nr = matrices
    for _ in range(steps):
        beam = dataclasses.replace(model.beam, Phi=Phi)
        ms = mode_system(dataclasses.replace(of, beam=beam), matrices)
        for i, (lam, mu, lu) in enumerate(zip(ms.lam, ms.mu, ms.lus, strict=True)):
            x = Phi[d, nr + i]
            Mx = M @ x
            F = np.concatenate([K @ x - lam * Mx + M @ (ms.R @ mu), ms.R.T @ Mx,
                                [0.5 * (x @ Mx - 1.0)]])  # fmt: skip
            Phi[d, nr + i] = x - scipy.linalg.lu_solve(lu, F)[: len(d)]
    return Phi


def polished_model(
    model: CoupledModel, tr: TrimResult, modes_of: Aircraft | None = None
) -> CoupledModel:
    """``model`` (about the trim ``tr``) re-projected on its ``polished_basis`` (``modes_of``:
    on that case's modes at the model's state, three Newton steps from the model's own)."""
    Phi = polished_basis(model, 2 if modes_of is None else 3, modes_of)
    return projected_model(model, projection(model, tr), Phi)


@dataclasses.dataclass
class Projection:
    """The physical matrices the model's generalised pieces are projected from at its trim:
    M, K (with the thrust's follower stiffness) and the load-transfer arms' turning Kt."""

    M: NDArray
    K: NDArray
    Kt: NDArray
    deflections: dict


def projection(model: CoupledModel, tr: TrimResult, node: int = 0) -> Projection:
    """``Projection`` of a model about the trim ``tr`` (as model_about_trim builds it)."""
    ac, state = model.aircraft, model.state
    deflections = {e: float(np.radians(tr.elevon_deg)) for e in tr.elevons}
    Kf = thrust_stiffness(ac.structure.n_dof, node, tr.thrust_N)
    K = np.asarray(linearised_stiffness(ac.structure, state, Kf).todense())
    Kt = transfer_stiffness(ac, state, model.uvlm.f0, deflections).toarray()
    return Projection(mass_matrix(ac.structure, state).toarray(), K, Kt, deflections)


def projected_model(model: CoupledModel, proj: Projection, Phi: NDArray) -> CoupledModel:
    """The model's generalised pieces on the basis ``Phi`` (coupled_model's, lattice kept):
    Z = T_s Phi, X1,2 = A^-1 B Z, L = Z^T F, K_load = Z^T F_disp Z + Phi^T Kt Phi, C_load,
    the wake-geometry terms and Phi^T M Phi, Phi^T K Phi (the frequency-domain ``pre`` is not
    kept: for ``state_space`` only)."""
    uv = model.uvlm
    Z, TfPhi = coupling_matrices(model.aircraft, model.state, Phi, uv, proj.deflections)
    M = Phi.T @ proj.M @ Phi
    beam = dataclasses.replace(model.beam, Phi=Phi, M=0.5 * (M + M.T), K=Phi.T @ proj.K @ Phi)
    X1w, Kw = (wake_geometry_terms(uv, TfPhi, trailing_edge_rows(uv, Z)) if uv.loaded
               else (None, None))  # fmt: skip
    return dataclasses.replace(
        model, beam=beam, Z=Z, TfPhi=TfPhi,
        X1=scipy.linalg.lu_solve(uv.lu, uv.B_disp @ Z),
        X2=scipy.linalg.lu_solve(uv.lu, uv.B_vel @ Z),
        La=np.asarray((uv.F_gamma.T @ Z).T), Lw=np.asarray((uv.F_wake.T @ Z).T),
        Lc=np.asarray((uv.F_gamma_dot.T @ Z).T),
        K_load=TfPhi @ (uv.F_disp @ Z) + Phi.T @ proj.Kt @ Phi if uv.loaded else None,
        C_load=TfPhi @ (uv.F_vel @ Z) if uv.loaded else None,
        X1_wake=X1w, K_wake=Kw, pre={},
    )  # fmt: skip


BASIS_STEP = 4e-3  # e |dPhi| / |Phi| of basis_rate's differences: A v carries round-off ~1e-12
# of its size (1e-4 relative in dz at e = 1e-5, 1e-6 at 1e-3), so a large step, extrapolated


def basis_rate(
    model: CoupledModel, proj: Projection, V: float, rho: float, v: NDArray, w: NDArray,
    dPhi: NDArray,
) -> complex:  # fmt: skip
    """dz = w^H dA v / w^H v of the basis moved by dPhi at the fixed trim and structure:
    central differences D(e) of A on Phi +- e dPhi (``projected_model``; A smooth in Phi,
    rational through the loop's solve and M^-1) at e and e / 2, e = BASIS_STEP |Phi| / |dPhi|,
    Richardson-extrapolated (4 D(e/2) - D(e)) / 3: truncation e^4."""
    Phi = model.beam.Phi
    size = np.linalg.norm(dPhi)
    if size == 0.0:
        return 0j
    e = BASIS_STEP * np.linalg.norm(Phi) / size

    def D(step: float) -> complex:
        Av = [projected_model(model, proj, Phi + k * dPhi).state_space(V, rho).A @ v
              for k in (step, -step)]  # fmt: skip
        return complex(np.vdot(w, Av[0] - Av[1]) / (2 * step) / np.vdot(w, v))

    return (4 * D(e / 2) - D(e)) / 3


def _loop_force_rate(model: CoupledModel, V: float, rho: float, dt: float) -> NDArray:
    """Q_s (n, 2n): the generalised force at k+1 per structural state at k+1 (state_space's
    LA Es + direct, the algebraic loop)."""
    c1 = (1.5 if model.uvlm.gamma_dot_order == 2 else 1.0) / dt
    LA = rho * V * model.La + rho * c1 * model.Lc
    Es = np.hstack([-V * model.X1, model.X2])
    direct = np.hstack([rho * V * V * model.K_load, rho * V * model.C_load])
    return LA @ Es + direct


def eigenvalue_rate(
    model: CoupledModel, V: float, rho: float, z: complex, v: NDArray, w: NDArray,
    dM: NDArray, dK: NDArray,
) -> complex:  # fmt: skip
    """dz = w^H dA v / w^H v for A = model.state_space(V, rho).A with its generalised M, K
    moved by (dM, dK), exact: only the structural rows s' = Sx x (and the circulation rows
    through Es s') depend on M, K; with a_k = P x, a_k+1 = Q x the Newmark accelerations
    (s' = N0 s + Na a_k + Nb a_k+1), d a_k = -M^-1 (dM a_k + dK q), d a_k+1 = -M^-1 (dM a_k+1 +
    dK q' - (Q_s - K) ds') and (I - Nb M^-1 (Q_s - KC)) ds' = Na da_k + Nb (da_k+1 without ds')."""
    b, u = model.beam, model.uvlm
    n, R, W = b.n, u.n_rings, u.n_wake
    dt = model.dt(V)
    N0, Na, Nb, Minv = newmark_matrices(b, dt, model.alpha)
    gamma, beta = newmark_parameters(model.alpha)
    nS = 3 * R + W if u.gamma_dot_order == 2 else 2 * R + W  # n_aero_states
    s, s1 = v[nS : nS + 2 * n], z * v[nS : nS + 2 * n]  # s_k and s_k+1 = Sx v
    T = s1 - N0 @ s  # = Na a_k + Nb a_k+1
    a1, a2, b1, b2 = dt**2 * (0.5 - beta), dt * (1 - gamma), dt**2 * beta, dt * gamma
    det = a1 * b2 - b1 * a2
    a_k = (b2 * T[:n] - b1 * T[n:]) / det
    a_k1 = (a1 * T[n:] - a2 * T[:n]) / det
    KC = np.hstack([b.K, b.C])
    E = np.eye(2 * n) - Nb @ Minv @ (_loop_force_rate(model, V, rho, dt) - KC)
    rhs = Na @ (-Minv @ (dM @ a_k + dK @ s[:n])) + Nb @ (-Minv @ (dM @ a_k1 + dK @ s1[:n]))
    ds1 = np.linalg.solve(E, rhs)
    c1 = (1.5 if u.gamma_dot_order == 2 else 1.0) / dt
    Es_ds1 = np.hstack([-V * model.X1, model.X2]) @ ds1
    iD = slice(R + W, 2 * R + W)
    num = np.vdot(w[nS : nS + 2 * n], ds1) + np.vdot(w[:R], Es_ds1) + c1 * np.vdot(w[iD], Es_ds1)
    return complex(num / np.vdot(w, v))


@dataclasses.dataclass
class TrimJacobian:
    """The trim residual's Jacobian R_x (rows: free DOFs, held node x, z, M_y; columns: free
    DOFs, alpha, delta, T) at a converged trim, factorised once for every variable."""

    lu: tuple
    rows: NDArray
    free: NDArray
    n_dof: int


def trim_jacobian(aircraft: Aircraft, tr: TrimResult, node: int = 0) -> TrimJacobian:
    """R_x of coupling/trim.py's Eq. (2) at ``tr``: K_T - dF_a/dq on the free DOFs (central
    differences: the mean of aero_tangent's forward and backward ones, whose first-order error
    moved the thrust's rate by 5e-3), and central differences in alpha and delta (thrust:
    exact)."""
    p = trim_problem(aircraft, tr.elevons, node)
    st, state = p.held.structure, tr.equilibrium.state
    x = np.array([np.radians(tr.alpha_deg), np.radians(tr.elevon_deg), tr.thrust_N])
    rows = p.rows
    flow = p.flow(tr.speed_ms, tr.rho, x)
    Ka = 0.5 * (aero_tangent(p.held, state, flow) + aero_tangent(p.held, state, flow, -1e-6))
    cols = np.zeros((len(rows), 3))
    for j in range(2):
        Rj = []
        for sgn in (1.0, -1.0):
            xj = x.copy()
            xj[j] += sgn * FD_STEP[j]
            Rj.append(p.residual(state, p.flow(tr.speed_ms, tr.rho, xj), xj)[0])
        cols[:, j] = (Rj[0] - Rj[1])[rows] / (2 * FD_STEP[j])
    cols[len(p.free), 2] = 1.0
    Ks = tangent_stiffness(st, state)[rows][:, p.free].toarray()
    J = np.concatenate([Ks - Ka[rows], cols], axis=1)
    return TrimJacobian(scipy.linalg.lu_factor(J), rows, p.free, st.n_dof)


def trim_rate(
    jac: TrimJacobian, tr: TrimResult, plus: Aircraft, minus: Aircraft, h: float, node: int = 0
) -> tuple[NDArray, NDArray]:
    """(dq (6N,), d(alpha rad, delta rad, T N)) of the trim per unit p: -R_x^-1 R_p, R_p =
    (R(p+) - R(p-)) / 2h at the fixed trim without the aerodynamic loads (independent of the
    structural variables there): exact for a residual linear in p."""
    state = tr.equilibrium.state
    x = np.array([np.radians(tr.alpha_deg), np.radians(tr.elevon_deg), tr.thrust_N])

    def structural_residual(ac: Aircraft) -> NDArray:
        p = trim_problem(ac, tr.elevons, node)
        return internal_forces(p.held.structure, state) - p.dead(x)

    R_p = (structural_residual(plus) - structural_residual(minus))[jac.rows] / (2 * h)
    dz = scipy.linalg.lu_solve(jac.lu, -R_p)
    dq = np.zeros(jac.n_dof)
    dq[jac.free] = dz[: len(jac.free)]
    return dq, dz[len(jac.free) :]


def moved_trim(tr: TrimResult, dq: NDArray, dx: NDArray, eps: float) -> TrimResult:
    """The trim moved by eps (dq, dx) (not an equilibrium: the direction of dx_trim/dp)."""
    state = tr.equilibrium.state.updated(eps * dq)
    return dataclasses.replace(
        tr,
        alpha_deg=tr.alpha_deg + np.degrees(eps * dx[0]),
        elevon_deg=tr.elevon_deg + np.degrees(eps * dx[1]),
        thrust_N=tr.thrust_N + eps * dx[2],
        equilibrium=dataclasses.replace(tr.equilibrium, state=state),
    )


STRUCTURAL_KINDS = ("stiffness", "mass_per_length", "inertia", "cg", "lumped_mass", "span_fraction")


@dataclasses.dataclass
class TrimPoint:
    """The design point's model about the onset's trim, A there and the factorised trim
    Jacobian: what every variable's exact rate shares."""

    aircraft: Aircraft
    trim: TrimResult
    basis: object  # LinearBeam: the reference basis of the generalised coordinates
    model: CoupledModel
    jacobian: TrimJacobian
    V: float
    rho: float
    wake_chords: float
    alpha: float
    modes: ModeSystem
    projection: Projection


def trim_point(
    aircraft: Aircraft, trim: TrimResult, basis, V: float, rho: float, wake_chords: float,
    alpha: float,
) -> TrimPoint:  # fmt: skip
    """The shared part of ``onset_rate`` at the design point (one model, one R_x, the modes'
    bordered systems, the projection's physical matrices)."""
    model = model_about_trim(aircraft, trim, basis, wake_chords, alpha, controls=())
    return TrimPoint(aircraft, trim, basis, model, trim_jacobian(aircraft, trim), V, rho,
                     wake_chords, alpha, mode_system(model), projection(model, trim))  # fmt: skip


def fixed_trim_rate(
    pt: TrimPoint, z: complex, v: NDArray, w: NDArray, plus: Aircraft, minus: Aircraft, h: float
) -> tuple[complex, complex]:  # fmt: skip
    """(dz with the basis frozen, dz of the modes' change) per unit p at the fixed trim:
    ``eigenvalue_rate`` of Phi^T (dM, dK) Phi and ``basis_rate`` of ``mode_rates``."""
    dM, dK = physical_rates(pt.model, plus, minus, h)
    Phi = pt.model.beam.Phi
    frozen = eigenvalue_rate(pt.model, pt.V, pt.rho, z, v, w, Phi.T @ dM @ Phi, Phi.T @ dK @ Phi)
    dPhi = mode_rates(pt.modes, Phi, dM, dK)
    return frozen, basis_rate(pt.model, pt.projection, pt.V, pt.rho, v, w, dPhi)


def onset_rate(
    pt: TrimPoint, z: complex, v: NDArray, w: NDArray, plus: Aircraft, minus: Aircraft, h: float
) -> tuple[complex, float, complex]:  # fmt: skip
    """(dz, d(dt), dz by the moved models) per unit p: the structure's change at the fixed trim
    and basis exact (``eigenvalue_rate``); the trim's part one directional central difference
    (step h) of the design point's structure about the trim moved along dx_trim/dp
    (``trim_rate``), each model projected on the modes of p +- h at its state
    (``polished_model(modes_of=...)``), so that difference carries the modes' change too.
    Where the trim does not move (a rotary inertia) or the rate is one-sided (``minus`` the
    design point: the lumped masses' position, piecewise linear, whose modes' forward
    difference is first order) the modes' change is Nelson's (``basis_rate``, exact)."""
    dM, dK = physical_rates(pt.model, plus, minus, h)
    Phi = pt.model.beam.Phi
    dz = eigenvalue_rate(pt.model, pt.V, pt.rho, z, v, w, Phi.T @ dM @ Phi, Phi.T @ dK @ Phi)
    dq, dx = trim_rate(pt.jacobian, pt.trim, plus, minus, h)
    moving, one_sided = bool(dq.any() or dx.any()), minus is pt.aircraft
    modes_of = (plus, minus) if moving and not one_sided else None
    if modes_of is None:
        dPhi = mode_rates(pt.modes, Phi, dM, dK)
        dz += basis_rate(pt.model, pt.projection, pt.V, pt.rho, v, w, dPhi)
    if not moving:
        return dz, 0.0, 0j
    pm = [(pt.aircraft, h, 0.5), (pt.aircraft, -h, -0.5)]  # a central difference
    dz_moved, d_dt = rebuilt_rate(pt, z, v, w, pm, dq, dx, h, polish=True, modes_of=modes_of)
    return dz + dz_moved, d_dt, dz_moved


def rebuilt_rate(
    pt: TrimPoint, z: complex, v: NDArray, w: NDArray, points: list[tuple[Aircraft, float, float]],
    dq: NDArray, dx: NDArray, h: float, polish: bool = False,
    modes_of: tuple[Aircraft, ...] | None = None,
) -> tuple[complex, float]:  # fmt: skip
    """(dz, d(dt)) per unit p from the models about the trim moved by the implicit function
    theorem's rate, Sum c A(case, trim + e (dq, dx)) / h over ``points`` (case, e, c), each
    with its modes rebuilt (as the re-trimmed differences; no re-trim): the whole dA/dp but
    its truncation h^2, without a trim solve. ``polish``: each moved model's modes refined to
    round-off (``polished_model``; the design point's must be too), on the modes of
    ``modes_of`` (one case a point) where given."""
    dA, d_dt = 0.0, 0.0
    for k, (ac, e, c) in enumerate(points):
        if e == 0.0:
            m = polished_model(pt.model, pt.trim) if polish else pt.model
        else:
            moved = moved_trim(pt.trim, dq, dx, e)
            m = model_about_trim(ac, moved, pt.basis, pt.wake_chords, pt.alpha, controls=())
            of = None if modes_of is None else modes_of[k]
            m = polished_model(m, moved, of) if polish else m
        A = m.state_space(pt.V, pt.rho).A
        if A.shape != (len(v), len(v)):
            raise ConvergenceError(f"free-flight sensitivity: the model about the moved trim has "
                                   f"{len(A)} states, the design point {len(v)}; a symmetric "
                                   "change (e.g. beams.*.elastic_axis) keeps them")  # fmt: skip
        dA = dA + c * (A @ v)
        d_dt += c * m.dt(pt.V)
    return complex(np.vdot(w, dA) / h / np.vdot(w, v)), d_dt / h
