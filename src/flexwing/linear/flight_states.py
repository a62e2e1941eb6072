"""Flight-dynamics rigid-body states of the free-flight linear model (paper Eqs. 10-13).

The coupled model (linear/assemble.py) carries the rigid body as 6 generalised coordinates
q_r and their rates qd_r, in an inertial, non-rotating frame aligned with frame A at the trim
and translating with the trim velocity. This module replaces them, by an exact linear change
of state variables x' = T x (A' = T A T^-1, B' = T B, C' = C T^-1; eigenvalues unchanged), by
the paper's x_R = (beta; Theta) and the CoG position.

Derivation (first order about level flight at incidence alpha, pitch attitude theta0 = alpha):
  eta_r = Phi_r q_r,  Phi_r = R_O C                      (R_O: unit motions about the origin O of A)
  (d_O, phi) = C q_r                                     (translation of O, small rotation of A)
  d = d_O + phi x c = d_O - [c x] phi                    (CoG translation, c = cg_A)
  V0 = -V (cos alpha, 0, sin alpha)                      (trim inertial velocity of the body in A)
  v_A = C_AG (V0 + d_dot) = V0 + d_dot - phi x V0        (C_AG = I - [phi x])
  dv_A = d_dot + [V0 x] phi                              (the paper's v_A: CoG velocity, body axes)
  omega_A = phi_dot                                      (the paper's omega_A)
  (u, v, w) = C_FD_A dv_A,  (p, q, r) = C_FD_A omega_A   (flight-dynamics axes: x fore, z down)
  Theta = (phi_e, theta_e, psi_e) = E(theta0) C_FD_A phi (3-2-1 Euler angle perturbations)
  E(theta0) = [[1, 0, tan theta0], [0, 1, 0], [0, 0, sec theta0]],  Theta_dot = E (p, q, r)
  (x_E, y_E, z_E) = R_y(theta0) C_FD_A d                 (CoG position, earth axes: x along the
                                                          flight path, z down)
  pure pitch phi = (0, th, 0): theta_e = th, w = V cos(alpha) th, u = -V sin(alpha) th
  x_E_dot = u cos theta0 + w sin theta0                 (navigation, with alpha = theta0)
  y_E_dot = v + V psi_e - V sin(alpha) phi_e
  z_E_dot = -u sin theta0 + w cos theta0 - V theta_e

History states (q at k - d, the wake geometry of a lifting reference): their rigid part becomes
the pose (Theta, position) at k - d minus the pose at k, named ``d<state>_lag<d>``. With it the
CoG position is an exact integrator (its columns of A' are unit vectors: nothing depends on it;
``info["position_integrator_residual"]``), so ``keep_position=False`` can drop it exactly. The
heading psi_e is not: at fixed (v, history) a yawed body moves sideways in the frame of the
model, which the history states do not follow, so it stays coupled to the wake.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from flexwing.errors import CaseError
from flexwing.linear.assemble import CoupledModel
from flexwing.linear.statespace import DiscreteStateSpace
from flexwing.model.parts import Aircraft, Structure, skew
from flexwing.structure.assembly import BeamState
from flexwing.structure.mass import C_FD_A, mass_properties
from flexwing.structure.modal import rigid_body_modes

FD_NAMES = ["u", "v", "w", "p", "q", "r", "phi", "theta", "psi", "x_E", "y_E", "z_E"]
A_NAMES = ["vx_A", "vy_A", "vz_A", "wx_A", "wy_A", "wz_A", "phi", "theta", "psi"]
A_NAMES += ["xcg_A", "ycg_A", "zcg_A"]
UNITS = ["m/s"] * 3 + ["rad/s"] * 3 + ["rad"] * 3 + ["m"] * 3  # of either list of names


def euler_rate_matrix(theta0: float) -> NDArray:
    """E(theta0): 3-2-1 Euler angle rates from body rates (p, q, r) at zero bank and heading."""
    return np.array([[1.0, 0.0, np.tan(theta0)], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0 / np.cos(theta0)]])


def pitch_body_to_earth(theta0: float) -> NDArray:
    """R_y(theta0): flight-dynamics body axes to earth axes (x horizontal, z down)."""
    c, s = np.cos(theta0), np.sin(theta0)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rigid_to_cg(Phi_r: NDArray, structure: Structure, state: BeamState, cg_A: NDArray) -> NDArray:
    """P (6, 6): (d, phi) = P q_r, the CoG translation and rotation of the rigid coordinates
    (Phi_r = R_O C, d = d_O - [c x] phi)."""
    R_O = rigid_body_modes(structure, state)
    C = np.linalg.lstsq(R_O, Phi_r, rcond=None)[0]
    err = np.linalg.norm(R_O @ C - Phi_r) / max(np.linalg.norm(Phi_r), 1e-300)
    if err > 1e-8:
        raise CaseError("model", f"rigid columns off the rigid motions by {err:.1e}", "rigid")
    shift = np.eye(6)
    shift[:3, 3:] = -skew(np.asarray(cg_A, float))
    return shift @ C


def flight_state_map(P: NDArray, alpha_rad: float, V: float, axes: str = "FD") -> NDArray:
    """T_r (12, 12): flight states = T_r (q_r, qd_r) (module docstring, one block per line)."""
    if axes not in ("FD", "A"):
        raise CaseError("axes", axes, "'FD' or 'A'")
    Pd, Pphi = P[:3], P[3:]
    V0 = -V * np.array([np.cos(alpha_rad), 0.0, np.sin(alpha_rad)])
    Cv = C_FD_A if axes == "FD" else np.eye(3)
    Ep = euler_rate_matrix(alpha_rad) @ C_FD_A
    Rd = pitch_body_to_earth(alpha_rad) @ C_FD_A if axes == "FD" else np.eye(3)
    T = np.zeros((12, 12))
    T[0:3, 0:6] = Cv @ skew(V0) @ Pphi  # [V0 x] phi
    T[0:3, 6:12] = Cv @ Pd  # d_dot
    T[3:6, 6:12] = Cv @ Pphi  # omega = phi_dot
    T[6:9, 0:6] = Ep @ Pphi  # Theta = E C_FD_A phi
    T[9:12, 0:6] = Rd @ Pd  # CoG position
    return T


def flight_dynamics_states(
    ss: DiscreteStateSpace,
    model: CoupledModel,
    alpha_rad: float,
    V: float | None,
    aircraft: Aircraft,
    state: BeamState,
    axes: str = "FD",
    keep_position: bool = True,
) -> DiscreteStateSpace:
    """The model with its 12 rigid states (q_r, qd_r) replaced by (beta, Theta, CoG position)
    of Eq. (13), appended after the other states, and the rigid part of every q history state
    by (Theta, position) at k - d minus at k (x' = T x, a similarity: module docstring).
    ``keep_position=False`` drops the CoG position, exact integrators (checked)."""
    V = float(ss.info["V"] if V is None else V)
    if abs(V - float(ss.info.get("V", V))) > 1e-9 * V:
        raise CaseError("V", V, f"the speed of ``ss`` ({ss.info['V']} m/s)")
    n = model.n
    if not aircraft.structure.is_free or n < 6:
        raise CaseError("aircraft", aircraft.name, "a free-flying aircraft (6 rigid modes)")
    names = list(ss.state_names)
    q0 = int(ss.info["n_aero_states"])
    if names[q0 : q0 + n] != list(model.beam.names):
        raise CaseError("ss", "state names", "the structural states of ``model``")
    N = ss.n_states
    n_hist = 0  # q history blocks after (q, qd), found by name (control states may follow)
    while names[q0 + (2 + n_hist) * n : q0 + (3 + n_hist) * n] == [
        f"{s}_lag{n_hist + 1}" for s in model.beam.names
    ]:
        n_hist += 1
    cg = mass_properties(aircraft, state).cg_A
    P = rigid_to_cg(model.beam.Phi[:, :6], aircraft.structure, state, cg)
    Tr = flight_state_map(P, alpha_rad, V, axes)
    flight = FD_NAMES if axes == "FD" else A_NAMES
    rigid = np.r_[q0 : q0 + 6, q0 + n : q0 + n + 6]
    rest = np.setdiff1d(np.arange(N), rigid)
    new = np.r_[rest, rigid]  # row of x' -> the old state it replaces
    T = np.zeros((N, N))
    T[np.arange(N - 12), rest] = 1.0
    T[N - 12 :, rigid] = Tr
    pose = Tr[6:, :6]  # q_r -> (Theta, position)
    inv_new = np.argsort(new)
    for d in range(n_hist):  # rigid history: pose(q_r at k - d) - pose(q_r at k)
        h = inv_new[q0 + 2 * n + d * n + np.arange(6)]
        T[h] = 0.0
        T[np.ix_(h, q0 + 2 * n + d * n + np.arange(6))] = pose
        T[np.ix_(h, np.arange(q0, q0 + 6))] = -pose
    for d in range(n_hist):
        for j, s in enumerate(flight[6:]):
            names[q0 + 2 * n + d * n + j] = f"d{s}_lag{d + 1}"
    Ti = np.linalg.inv(T)
    A = T @ ss.A @ Ti
    B, C = T @ ss.B, ss.C @ Ti
    state_names = [names[i] for i in rest] + flight
    pos = np.arange(N - 3, N)
    resid = float(np.max(np.abs(A[:, pos] - np.eye(N)[:, pos])) / np.max(np.abs(A)))
    info = dict(ss.info)
    info.update(
        {
            "flight_states": flight,
            "flight_units": UNITS,
            "axes": axes,
            "alpha_rad": float(alpha_rad),
            "theta0_rad": float(alpha_rad),
            "cg_A": cg.tolist(),
            "position_integrator_residual": resid,
            "n_history": n_hist,
        }
    )
    if not keep_position:
        if resid > 1e-9:
            raise CaseError("keep_position", False, f"exact integrators (residual {resid:.1e})")
        keep = np.arange(N - 3)
        A, B, C = A[np.ix_(keep, keep)], B[keep], C[:, keep]
        state_names = state_names[: N - 3]
    return DiscreteStateSpace(
        A, B, C, ss.D.copy(), ss.dt, state_names, list(ss.input_names), list(ss.output_names),
        info,
    )  # fmt: skip


def flight_amplitudes(ss: DiscreteStateSpace, x: NDArray) -> dict[str, float]:
    """|u|/V, |v|/V, |w|/V (rad), |p|, |q|, |r| (rad/s), |phi|, |theta|, |psi| (rad) of a state
    (e.g. an eigenvector) of a model from ``flight_dynamics_states``, over the largest of them."""
    V = float(ss.info["V"])
    flight = ss.info["flight_states"][:9]
    idx = [ss.state_names.index(s) for s in flight]
    a = np.abs(np.asarray(x)[idx]) / np.r_[[V] * 3, [1.0] * 6]
    return dict(zip(flight, (a / max(a.max(), 1e-300)).tolist(), strict=True))
