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

Neglected: the change of the elastic basis with p at the fixed trim (the modes the model is
projected on are frozen at the design point; the re-trimmed differences rebuild them).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from flexwing.analysis.trimmed import model_about_trim
from flexwing.coupling.static import aero_tangent
from flexwing.coupling.trim import FD_STEP, TrimResult, trim_problem
from flexwing.errors import ConvergenceError
from flexwing.linear.assemble import CoupledModel
from flexwing.linear.beam import linearised_stiffness, newmark_matrices, newmark_parameters
from flexwing.model.parts import Aircraft
from flexwing.structure.assembly import internal_forces, mass_matrix, tangent_stiffness


def structural_rates(
    model: CoupledModel, plus: Aircraft, minus: Aircraft, h: float
) -> tuple[NDArray, NDArray]:
    """(dM, dK) generalised, Phi^T (M(p+) - M(p-)) Phi / (2h) at the model's trim state and
    basis: exact for a dependence linear (section mass, stiffness) or quadratic (cg offset)
    in p; ``minus`` = the design point and 2h -> h for a one-sided (piecewise linear) rate."""
    Phi, state = model.beam.Phi, model.state
    dM = mass_matrix(plus.structure, state) - mass_matrix(minus.structure, state)
    dK = linearised_stiffness(plus.structure, state) - linearised_stiffness(minus.structure, state)
    return (np.asarray(Phi.T @ (dM @ Phi)) / (2 * h), np.asarray(Phi.T @ (dK @ Phi)) / (2 * h))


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


def trim_point(
    aircraft: Aircraft, trim: TrimResult, basis, V: float, rho: float, wake_chords: float,
    alpha: float,
) -> TrimPoint:  # fmt: skip
    """The shared part of ``onset_rate`` at the design point (one model, one R_x)."""
    model = model_about_trim(aircraft, trim, basis, wake_chords, alpha)
    return TrimPoint(aircraft, trim, basis, model, trim_jacobian(aircraft, trim), V, rho,
                     wake_chords, alpha)  # fmt: skip


def onset_rate(
    pt: TrimPoint, z: complex, v: NDArray, w: NDArray, plus: Aircraft, minus: Aircraft, h: float
) -> tuple[complex, float, complex]:  # fmt: skip
    """(dz, d(dt), dz of the trim part) per unit p: the fixed-trim part exact
    (``eigenvalue_rate`` of ``structural_rates``), the trim's part one directional central
    difference (step h) of the model about the trim moved along dx_trim/dp (``trim_rate``)."""
    dM, dK = structural_rates(pt.model, plus, minus, h)
    dz_fixed = eigenvalue_rate(pt.model, pt.V, pt.rho, z, v, w, dM, dK)
    dq, dx = trim_rate(pt.jacobian, pt.trim, plus, minus, h)
    pm = [(pt.aircraft, h, 0.5), (pt.aircraft, -h, -0.5)]  # a central difference
    dz_trim, d_dt = rebuilt_rate(pt, z, v, w, pm, dq, dx, h)
    return dz_fixed + dz_trim, d_dt, dz_trim


def rebuilt_rate(
    pt: TrimPoint, z: complex, v: NDArray, w: NDArray, points: list[tuple[Aircraft, float, float]],
    dq: NDArray, dx: NDArray, h: float,
) -> tuple[complex, float]:  # fmt: skip
    """(dz, d(dt)) per unit p from the models about the trim moved by the implicit function
    theorem's rate, Sum c A(case, trim + e (dq, dx)) / h over ``points`` (case, e, c), each
    with its modes rebuilt (as the re-trimmed differences; no re-trim): the whole dA/dp but
    its truncation h^2, without a trim solve."""
    dA, d_dt = 0.0, 0.0
    for ac, e, c in points:
        m = pt.model if e == 0.0 else model_about_trim(
            ac, moved_trim(pt.trim, dq, dx, e), pt.basis, pt.wake_chords, pt.alpha)  # fmt: skip
        A = m.state_space(pt.V, pt.rho).A
        if A.shape != (len(v), len(v)):
            raise ConvergenceError(f"free-flight sensitivity: the model about the moved trim has "
                                   f"{len(A)} states, the design point {len(v)}; a symmetric "
                                   "change (e.g. beams.*.elastic_axis) keeps them")  # fmt: skip
        dA = dA + c * (A @ v)
        d_dt += c * m.dt(pt.V)
    return complex(np.vdot(w, dA) / h / np.vdot(w, v)), d_dt / h
