"""Flexible-body dynamics in a moving body-fixed frame A (Simpson & Palacios 2015, Eqs. (1)-(2)).

States: eta = (pos_A, psi), the nodal positions and CRVs relative to frame A; eta_dot = (v, w),
the relative nodal velocities and spatial (in A) angular velocities; beta = (v_A, omega_A),
the velocity of A's origin and the angular velocity of A, both in A; chi, the quaternion of
C_GA (dC/dt = C omega_A^); pos_G, the origin of A in the inertial frame G.

The inertial velocities and accelerations of the nodes, in A components, are

    y = eta_dot + Phi(x) beta,    Phi_i = [[I, -x_i^], [0, I]]  (rigid motions about A's origin)
    a_v = vd_rel + vd_A + omegad x x + 2 omega x v_rel + omega x (v_A + omega x x)
    a_w = wd_rel + omegad + omega x w_rel

and, because the kinetic energy of ``inertia`` is invariant under rotations, the inertial forces
in A are ``inertia_forces(R_A, y, a)`` (the inertial forces of ``inertia``, one source of truth).
Virtual work with delta q = delta eta + Phi delta b gives Eq. (1)-(2):

    M(eta) = [[M, M Phi], [Phi^T M, Phi^T M Phi]],   Q_gyr = [Q_in(y, a|eta_dd=0, beta_d=0);
    Phi^T Q_in(...)],   Q_stif = [Q_stif; 0] (self-equilibrated),   Q_ext = [f; Phi^T f],

gravity entering as Q_in(R, y, a - g_A) (g_A = C^T g_G, equivalence principle). A free structure
is attached to A at a reference node (its eta held at the reference), which removes the six
rigid motions of eta; a clamped one keeps its clamps in A and follows a prescribed beta(t):
held at rest (``frame_at_rest``) it is the clamped wing, and only the structural rows are
solved. This is flexwing's one structural integrator (``simulate_structure``, the coupled runs
of ``coupling.dynamic``); its runs march through ``run.march`` (histories, checkpoints, resume).

Time integration (Newmark-beta, gamma = 1/2 + alpha, beta_N = (1 + alpha)^2/4): the structural
rows are collocated at t_n+1 with the Lie-group Newmark relations in the spatial form of Simo &
Vu-Quoc (1988), eta_n+1 = (x_n + D_x, exp(D_theta^) R_n), D = dt eta_dot_n + dt^2 ((1/2 -
beta_N) eta_ddot_n + beta_N eta_ddot_n+1), eta_dot_n+1 = eta_dot_n + dt ((1 - gamma)
eta_ddot_n + gamma eta_ddot_n+1) (Newton corrections by spatial spins, dD_theta = T^-1
dtheta), and beta_dot_n+1 = (beta_n+1 - beta_n - dt (1 - gamma) beta_dot_n) / (gamma dt).
The rigid rows are the time integral of the rigid part of Eq. (1) over the step, in G
(momentum form):

    P_G,n+1 - P_G,n = dt ((1 - gamma) F_G,n + gamma F_G,n+1),   the same for H_G and M_G,

P_G = C Sum p, H_G = pos_G x P_G + C H_A, so free flight conserves linear and angular momentum
to the Newton tolerance. Attitude and position: C_n+1 = C_n exp(phi^), phi = dt ((1 - gamma)
omega_n + gamma omega_n+1), the quaternion chi_n+1 = chi_n (x) q(phi), renormalised;
pos_G,n+1 = pos_G,n + dt ((1 - gamma) C_n v_A,n + gamma C_n+1 v_A,n+1). Newton iterations use
the consistent tangent, analytic in closed form here from the ``inertia`` and ``assembly``
tangents (checked against central differences of the residual in the tests).
"""

from __future__ import annotations

import inspect
import math
import os
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
import scipy.linalg
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import NDArray

from flexwing.errors import CaseError, ConvergenceError
from flexwing.model.digest import physics_digest, sampled
from flexwing.model.parts import Structure, skew
from flexwing.run.march import MarchFiles, StepFailed, landing_times, march, resume_point
from flexwing.structure.assembly import (
    BeamState,
    free_dofs,
    internal_forces,
    nodal_rotations,
    reference_state,
    tangent_stiffness,
)
from flexwing.structure.element import element_strains
from flexwing.structure.frame_kernels import (
    attitude_kernel,
    frame_acceleration_kernel,
    free_norm_max_kernel,
    momentum_spin_kernel,
    newmark_kinematics_kernel,
    newton_measures_kernel,
    rigid_modes_kernel,
    step_inertia_kernel,
    trial_update_kernel,
)
from flexwing.structure.inertia import (
    InertiaBodies,
    inertia_bodies,
    inertia_forces,
    inertia_mass,
    inertia_tangents,
    kinetic_energy,
    momenta,
)
from flexwing.structure.rotations import (
    quat_to_rot,
    tangent,
    tangent_inv,
)
from flexwing.structure.static import external_loads, newton_step_solve

# A time-dependent load model: (t, state) -> (nodal forces (6N,), tangent d f / d q or None).
TimeLoadModel = Callable[[float, BeamState], tuple[NDArray, sp.spmatrix | None]]
# A prescribed frame motion: t -> (beta (6,), beta_dot (6,)), both in A.
FrameMotion = Callable[[float], tuple[NDArray, NDArray]]


def newmark_parameters(alpha: float) -> tuple[float, float]:
    """(gamma, beta) = (1/2 + alpha, (1 + alpha)^2 / 4) (DESIGN.md, section 3)."""
    return 0.5 + alpha, 0.25 * (1.0 + alpha) ** 2


def strain_energy(structure: Structure, state: BeamState) -> float:
    """U = sum_e L_e/2 eps^T S eps with the mid-point strains (the potential of Q_stif)."""
    n1, n2 = structure.elements[:, 0], structure.elements[:, 1]
    R = state.R
    g, k, _, _ = element_strains(
        state.pos_A[n1], state.pos_A[n2], R[n1], R[n2], structure.frame_B, structure.element_length
    )
    eps = np.concatenate([g, k], axis=1)
    return 0.5 * float(
        np.einsum("e,ei,eij,ej->", structure.element_length, eps, structure.stiffness, eps)
    )


@dataclass
class _Problem:
    """The step problem: structure, inertia, unknown DOFs, loads, Newmark constants, tolerances."""

    structure: Structure
    bodies: InertiaBodies
    free: NDArray[np.int64]
    load_history: Callable[[float], float] | None
    extra_loads: TimeLoadModel | None
    gamma: float
    beta: float
    tol_residual: float
    tol_increment: float
    max_iterations: int
    reuse_tangent: bool = False  # modified Newton: one factorised tangent a step
    # ... and carried into the next step of the same dt (refreshed when Newton slows down)
    reuse_across_steps: bool = False
    carried: list = field(default_factory=list)  # [the last factor, its dt]
    kept: dict = field(default_factory=dict)  # what the mesh fixes (the tangent's node pattern)

    def external(
        self, t: float, state: BeamState, tangent: bool = True
    ) -> tuple[NDArray, sp.spmatrix]:
        """Nodal loads in A at t (the case's, times load_history, plus extra_loads), tangent
        (``tangent`` False: a load model with a ``forces(t, state)`` skips its own tangent):
        static.external_loads."""
        load = self.extra_loads

        def extra_at_t(eta: BeamState) -> tuple[NDArray, sp.spmatrix | None]:
            if not tangent and hasattr(load, "forces"):
                return load.forces(t, eta), None
            return load(t, eta)

        s = 1.0 if self.load_history is None else float(self.load_history(t))
        extra = None if load is None else extra_at_t
        return external_loads(self.structure, state, extra, s, tangent)


def frame_at_rest(t: float) -> tuple[NDArray, NDArray]:
    """The prescribed motion of a frame A held at rest (a clamped wing): beta = beta_dot = 0."""
    return np.zeros(6), np.zeros(6)


@dataclass(frozen=True)
class BodyFrameState:
    """State of the flexible body: eta relative to A, eta_dot (6N,), beta (6,), chi (4,), pos_G."""

    eta: BeamState
    eta_dot: NDArray[np.float64]
    beta: NDArray[np.float64]
    chi: NDArray[np.float64]
    pos_G: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))

    @property
    def C_GA(self) -> NDArray[np.float64]:
        return quat_to_rot(self.chi)


@dataclass
class DynamicResult:
    """Time histories of a structural run (SI; step 0 the initial state) and the Newton
    diagnostics. Frame A: at rest for a clamped structure (the displacements are then the
    clamped wing's), attached to the reference node of a free one (module docstring)."""

    time_s: NDArray[np.float64]  # (T,)
    displacements: dict[str, NDArray[np.float64]]  # monitor -> (T, 3) relative to A
    positions_G: dict[str, NDArray[np.float64]]  # monitor -> (T, 3) in G
    kinetic_energy: NDArray[np.float64]  # (T,)
    strain_energy: NDArray[np.float64]  # (T,)
    linear_momentum: NDArray[np.float64]  # (T, 3) in G
    angular_momentum: NDArray[np.float64]  # (T, 3) in G, about the origin of G
    beta: NDArray[np.float64]  # (T, 6) (v_A, omega_A) in A
    beta_dot: NDArray[np.float64]  # (T, 6) their rates (Newmark, or prescribed)
    chi: NDArray[np.float64]  # (T, 4) attitude quaternion of C_GA
    frame_pos_G: NDArray[np.float64]  # (T, 3) origin of A in G
    iterations: list[int]  # Newton iterations per step (summed over halved sub-steps)
    residuals: list[list[float]]  # residual history per step
    final: BodyFrameState
    final_velocity: NDArray[np.float64]  # (6N,) inertial nodal velocities in A (eta_dot + Phi beta)
    monitor_nodes: dict[str, int]
    alpha: float
    dt: float
    free: bool = False
    wall_time_s: float = 0.0
    message: str = ""
    converged: bool = True
    extra: dict = field(default_factory=dict)

    @property
    def total_energy(self) -> NDArray[np.float64]:
        return self.kinetic_energy + self.strain_energy

    @property
    def displacements_A(self) -> dict[str, NDArray[np.float64]]:
        return self.displacements

    @property
    def final_state(self) -> BeamState:
        return self.final.eta

    @property
    def rigid_velocity(self) -> NDArray[np.float64] | None:
        """beta (T, 6) of a free structure (None when clamped)."""
        return self.beta if self.free else None

    @property
    def quaternion(self) -> NDArray[np.float64] | None:
        """chi (T, 4) of a free structure (None when clamped)."""
        return self.chi if self.free else None

    def to_dict(self, names: Mapping[str, str] | Sequence[str] | None = None) -> dict:
        """JSON-ready: "time_s" and one list of [x, y, z] per monitored node, keyed by
        ``names`` (a map from monitor name, or keys in monitor order; default
        "<monitor>_displacement")."""
        mons = list(self.displacements)
        if names is None:
            keys = {m: f"{m}_displacement" for m in mons}
        elif isinstance(names, Mapping):
            keys = {m: names.get(m, f"{m}_displacement") for m in mons}
        else:
            keys = dict(zip(mons, names, strict=True))
        out: dict = {"time_s": self.time_s.tolist()}
        for m in mons:
            out[keys[m]] = self.displacements[m].tolist()
        out["kinetic_energy"] = self.kinetic_energy.tolist()
        out["strain_energy"] = self.strain_energy.tolist()
        out["newton_iterations"] = list(self.iterations)
        return out


# ---------------------------------------------------------------------------------------------
# kinematics of the moving frame


def absolute_velocity(Phi: NDArray, eta_dot: NDArray, beta: NDArray) -> NDArray:
    """Inertial nodal velocities in A, y = eta_dot + Phi beta (6N,) (Eq. (1), M(eta) coupling)."""
    return eta_dot + Phi @ beta


def absolute_acceleration(
    pos_A: NDArray, eta_dot: NDArray, eta_ddot: NDArray, beta: NDArray, beta_dot: NDArray
) -> NDArray:
    """A-components of the inertial nodal accelerations (6N,) (module docstring, a_v and a_w)."""
    args = (pos_A, eta_dot, eta_ddot, beta, beta_dot)  # the compiled node loop
    return frame_acceleration_kernel(*(np.ascontiguousarray(x, float) for x in args))


def gravity_field(g_A: NDArray, n_nodes: int) -> NDArray:
    """Uniform nodal acceleration field (g_A, 0) per node (6N,)."""
    out = np.zeros((n_nodes, 6))
    out[:, :3] = g_A
    return out.ravel()


def tangent_mass_matrix(
    structure: Structure, bodies: InertiaBodies, eta: BeamState
) -> sp.csr_matrix:
    """M(eta) of Eq. (1) (6N + 6, 6N + 6), sparse: [[M, M Phi], [Phi^T M, Phi^T M Phi]]."""
    M = inertia_mass(bodies, eta.R)
    Phi = rigid_body_modes(structure, eta)
    MPhi = M @ Phi
    return sp.bmat([[M, sp.csr_matrix(MPhi)], [sp.csr_matrix(MPhi.T), Phi.T @ MPhi]]).tocsr()


def gyroscopic_forces(
    structure: Structure, bodies: InertiaBodies, eta: BeamState, eta_dot: NDArray, beta: NDArray
) -> NDArray:
    """Q_gyr = (Q^S_gyr, Q^R_gyr) of Eqs. (1)-(2) (6N + 6,): inertial forces at zero eta_ddot,
    beta_dot."""
    Phi = rigid_body_modes(structure, eta)
    y = absolute_velocity(Phi, eta_dot, beta)
    zero = np.zeros_like(eta_dot)
    a = absolute_acceleration(eta.pos_A, eta_dot, zero, beta, np.zeros(6))
    q = inertia_forces(bodies, eta.R, y, a)
    return np.concatenate([q, Phi.T @ q])


def inertial_momenta(
    bodies: InertiaBodies, state: BodyFrameState, Phi: NDArray
) -> tuple[NDArray, NDArray]:
    """Linear momentum P_G and angular momentum H_G (about G's origin) from eta, eta_dot, beta,
    chi."""
    y = absolute_velocity(Phi, state.eta_dot, state.beta)
    P_A, H_A = momenta(bodies, state.eta.pos_A, state.eta.R, y)
    C = state.C_GA
    P_G = C @ P_A
    return P_G, np.cross(state.pos_G, P_G) + C @ H_A


def centre_of_mass_A(bodies: InertiaBodies, eta: BeamState) -> NDArray:
    """The centre of mass in A from the momenta of two unit rigid translations v: P = m v and
    H = m c x v (equal to mass.mass_properties' c to round-off, without assembling M)."""
    N = len(eta.pos_A)
    out = []
    for axis in (0, 1):
        y = np.zeros((N, 6))
        y[:, axis] = 1.0
        P, H = momenta(bodies, eta.pos_A, eta.R, y.ravel())
        out.append((P[axis], H))
    (m, Hx), (_, Hy) = out  # m c x e_x = m (0, c_z, -c_y), m c x e_y = m (-c_z, 0, c_x)
    return np.array([Hy[2], -Hx[2], Hx[1]]) / m


def momentum_spin_tangent(bodies: InertiaBodies, pos_A: NDArray, R: NDArray, y: NDArray) -> NDArray:
    """d(P_A, H_A)/d theta (6, 6N) at fixed velocities y and positions: the momenta of Eq. (1)'s
    rigid rows, Phi^T M(R) y, varied through the body triads (delta M_A = O^ M_A - M_A O^,
    O = A1 dtheta1 + A2 dtheta2, the spin maps of ``inertia.body_triad``)."""
    b = bodies  # the compiled body loop
    args = (np.ascontiguousarray(pos_A, float), np.ascontiguousarray(y, float))
    return momentum_spin_kernel(R, args[0], args[1], b.n1, b.n2, b.W, b.Lam0, b.M0)


def initial_from_inertial(
    structure: Structure,
    velocity: NDArray,
    reference_node: int | None = None,
    eta: BeamState | None = None,
) -> BodyFrameState:
    """Moving-frame state equal to inertial nodal velocities (v, w) (6N,) with A = G at t = 0 and
    A attached to ``reference_node`` (beta = the rigid velocity of that node)."""
    eta = reference_state(structure) if eta is None else eta
    ref = default_reference_node(structure) if reference_node is None else int(reference_node)
    y = np.asarray(velocity, float).reshape(-1, 6)
    omega = y[ref, 3:]
    v_A = y[ref, :3] - np.cross(omega, eta.pos_A[ref])
    beta = np.concatenate([v_A, omega])
    Phi = rigid_body_modes(structure, eta)
    eta_dot = y.ravel() - Phi @ beta
    return BodyFrameState(eta, eta_dot, beta, np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3))


def default_reference_node(structure: Structure) -> int:
    """The node nearest the origin of A."""
    return int(np.argmin(np.linalg.norm(structure.node_pos_A, axis=1)))


# ---------------------------------------------------------------------------------------------
# one Newmark step


def rigid_body_modes(structure: Structure, state: BeamState) -> NDArray:
    """``modal.rigid_body_modes`` (6N, 6), by a compiled loop (the same values; the numpy build
    costs ~20 us, a dozen times a free-flight step)."""
    return rigid_modes_kernel(np.asarray(state.pos_A))


def _node_blocks(blocks: NDArray) -> sp.csr_matrix:
    """Block-diagonal sparse matrix of per-node (N, 6, 6) blocks."""
    N = len(blocks)
    return sp.bsr_matrix((blocks, np.arange(N), np.arange(N + 1)), shape=(6 * N, 6 * N)).tocsr()


@dataclass
class _FrameStep:
    """Step-start data t_n -> t_n + dt and the Newmark relations of the step."""

    start: BodyFrameState
    a_rel: NDArray  # eta_ddot_n (6N,)
    beta_dot: NDArray  # (6,)
    dt: float
    mask: NDArray  # 1 on free structural DOFs
    impulse_n: NDArray  # (F_G, M_G) at t_n (6,), the external force and moment in G
    momenta_n: NDArray  # (P_G, H_G) at t_n (6,)
    prescribed: FrameMotion | None
    factor: list = field(default_factory=list)  # the step's factorised tangent (_Factor), reused
    carried: bool = False  # factor is the last step's (not yet refreshed in this step)

    def frame(self, prob: _Problem, beta1: NDArray) -> tuple[NDArray, NDArray, NDArray, NDArray]:
        """phi, C_n+1, chi_n+1 and pos_G,n+1 from beta_n+1 (module docstring)."""
        g, dt, s = prob.gamma, self.dt, self.start
        phi = dt * ((1 - g) * s.beta[3:] + g * beta1[3:])
        C_n = self.C_n
        # the compiled quaternion product and Rodrigues formula
        chi, E = attitude_kernel(np.asarray(s.chi, float), phi)
        C1 = C_n @ E
        pos = s.pos_G + dt * ((1 - g) * C_n @ s.beta[:3] + g * C1 @ beta1[:3])
        return phi, C1, chi, pos

    @cached_property
    def C_n(self) -> NDArray:
        """C_GA at t_n."""
        return self.start.C_GA

    def kinematics(self, prob: _Problem, eta1: BeamState, beta1: NDArray, t1: float):
        """D, eta_dot_n+1, eta_ddot_n+1, beta_dot_n+1 (Newmark, or prescribed)."""
        g, b, dt, s = prob.gamma, prob.beta, self.dt, self.start
        if self.prescribed is not None:
            bd1 = np.asarray(self.prescribed(t1)[1], float)
        else:
            bd1 = (beta1 - s.beta - dt * (1 - g) * self.beta_dot) / (g * dt)
        # D = (x - x_n, log(R R_n^T)) per node and the Newmark relations, in one node loop
        D, y1, a1 = newmark_kinematics_kernel(
            eta1.R, s.eta.R, eta1.pos_A, s.eta.pos_A, self.mask, s.eta_dot, self.a_rel,
            float(dt), float(b), float(g),
        )  # fmt: skip
        return D, y1, a1, bd1


@dataclass
class FrameGravity:
    g_G: NDArray | None

    def field_A(self, C: NDArray, n_nodes: int) -> NDArray:
        if self.g_G is None:
            return np.zeros(6 * n_nodes)
        return gravity_field(C.T @ self.g_G, n_nodes)


def _external_G(
    Phi: NDArray, f_A: NDArray, C: NDArray, pos_G: NDArray
) -> tuple[NDArray, NDArray, NDArray]:
    """Resultant (F_A, M_A about A's origin) of nodal loads f_A, and (F_G, M_G about G's origin)."""
    FM = Phi.T @ f_A
    F_G = C @ FM[:3]
    return FM, F_G, _cross3(pos_G, F_G) + C @ FM[3:]


def _cross3(a: NDArray, b: NDArray) -> NDArray:
    """a x b of two 3-vectors (np.cross costs ~20 us of argument handling a call)."""
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def _norm3(v: NDArray) -> float:
    """|v| of a 3-vector (np.linalg.norm's argument handling is ~5 us)."""
    return math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])


def _weight(bodies: InertiaBodies, R: NDArray, g6: NDArray) -> NDArray:
    """M g6: the nodal weight of the acceleration field g6, as the inertial forces of the
    bodies at rest accelerating with g6 (equal to M @ g6 without assembling M)."""
    return inertia_forces(bodies, R, np.zeros_like(g6), g6)


def _cols_node_translation(blocks: NDArray) -> NDArray:
    """(3, 6N) matrix with the (N, 3, 3) blocks on the translation columns of each node."""
    N = len(blocks)
    out = np.zeros((3, N, 6))
    out[:, :, :3] = np.transpose(blocks, (1, 0, 2))
    return out.reshape(3, 6 * N)


@dataclass
class _StepValues:
    """The quantities at a trial (eta_n+1, beta_n+1) that the residual and its tangent share."""

    D: NDArray  # Newmark increments (6N,)
    y_rel: NDArray  # eta_dot_n+1
    beta_dot: NDArray  # beta_dot_n+1
    phi: NDArray  # attitude increment
    C1: NDArray  # C_GA at t_n+1
    X1: NDArray  # pos_G at t_n+1
    R: NDArray  # nodal rotations in A
    Phi: NDArray  # rigid-body modes at eta_n+1
    y: NDArray  # inertial velocities in A
    a: NDArray  # inertial accelerations in A
    g6: NDArray  # gravity field in A
    M: sp.csr_matrix  # mass matrix
    mu: NDArray  # nodal momenta M y
    K_ext: sp.spmatrix  # load tangent
    f_tot: NDArray  # external loads and gravity (6N,)
    P_A: NDArray
    H_A: NDArray
    FM_A: NDArray  # resultant force and moment of f_tot about A's origin, in A
    P_G: NDArray
    F_G: NDArray


def step_residual(
    prob: _Problem,
    step: _FrameStep,
    grav: FrameGravity,
    eta1: BeamState,
    beta1: NDArray,
    t1: float,
    with_tangent: bool = True,
):
    """Residual (6N + 6,): structural rows of Eq. (1) at t_n+1 and momentum-form rigid rows;
    the consistent tangent (6N + 6)^2 with respect to (spins and displacements of eta, beta);
    force and momentum scales for the convergence test."""
    s, g, dt = prob.structure, prob.gamma, step.dt
    N = s.n_nodes
    D, y_rel, a_rel, bd1 = step.kinematics(prob, eta1, beta1, t1)
    if step.prescribed is None or grav.g_G is not None:  # the frame at t_n+1
        phi, C1, _, X1 = step.frame(prob, beta1)
    else:  # no gravity in a prescribed frame: the structural rows need no attitude
        phi, C1, X1 = None, None, None
    R = eta1.R
    x = eta1.pos_A
    Phi = rigid_body_modes(s, eta1) if step.prescribed is None or np.any(beta1) else None
    y = y_rel if Phi is None else absolute_velocity(Phi, y_rel, beta1)
    a = absolute_acceleration(x, y_rel, a_rel, beta1, bd1)
    g6 = grav.field_A(C1, N)
    bo = prob.bodies
    # a free frame's inertial terms in one compiled body loop (the same sums; three calls of
    # ~30 us, each forming the bodies' masses, were a fifth of a residual)
    if step.prescribed is None:
        q_in, weight, P_A, H_A = step_inertia_kernel(
            R, x, y, a - g6, g6, bo.n1, bo.n2, bo.W, bo.Lam0, bo.M0
        )
    else:
        q_in = inertia_forces(bo, R, y, a - g6)
    q_st = internal_forces(s, eta1)
    f_ext, K_ext = prob.external(t1, eta1, with_tangent)
    r_S = q_in + q_st - f_ext
    free = prob.free
    scale_S = float(free_norm_max_kernel(free, q_in, q_st, f_ext))  # the three norms, one pass
    if step.prescribed is not None:  # frame prescribed: the structural rows alone
        r = np.concatenate([r_S, np.zeros(6)])
        if not with_tangent:
            return r, None, (scale_S, 0.0)
        S = _structural_tangent(prob, step, eta1, R, beta1, D, bd1, y, a - g6, K_ext)[0]
        return r, S, (scale_S, 0.0)
    # rigid rows (momentum form in G)
    P_G = C1 @ P_A
    H_G = _cross3(X1, P_G) + C1 @ H_A
    f_tot = f_ext + weight
    FM_A, F_G, M_G = _external_G(Phi, f_tot, C1, X1)
    r_P = P_G - step.momenta_n[:3] - dt * ((1 - g) * step.impulse_n[:3] + g * F_G)
    r_H = H_G - step.momenta_n[3:] - dt * ((1 - g) * step.impulse_n[3:] + g * M_G)
    r = np.concatenate([r_S, r_P, r_H])
    scale_R = max(_norm3(P_G), _norm3(H_G), dt * scale_S)
    if not with_tangent:
        return r, None, (scale_S, scale_R)
    M = inertia_mass(prob.bodies, R)
    vals = _StepValues(
        D, y_rel, bd1, phi, C1, X1, R, Phi, y, a, g6, M, M @ y, K_ext, f_tot, P_A, H_A, FM_A, P_G,
        F_G,
    )  # fmt: skip
    return r, _tangent(prob, step, grav, eta1, beta1, vals), (scale_S, scale_R)


@dataclass(frozen=True)
class _NodePattern:
    """The CSR pattern of the structural tangent's matrices (mass, gyroscopic, stiffness: the
    elements' node blocks; every row's columns in whole 6-column node chunks), on which sums
    and products with block-diagonal node matrices are operations on the data arrays (scipy's
    per-call overhead, ~50 us an operation, was most of a free-flight tangent's 8 ms)."""

    indptr: NDArray[np.int64]
    indices: NDArray[np.int64]
    chunk_node: NDArray[np.int64]  # node of each 6-column chunk of the data
    keys: NDArray[np.int64]  # row n + column of each entry (sorted)
    n: int

    @classmethod
    def of(cls, A: sp.csr_matrix) -> _NodePattern | None:
        """The pattern of A, or None where its rows are not in whole node chunks."""
        n = A.shape[0]
        if not A.has_canonical_format or A.nnz % 6:
            return None
        ind = A.indices.reshape(-1, 6)
        if not (np.all(ind[:, 0] % 6 == 0) and np.all(ind == ind[:, :1] + np.arange(6))):
            return None
        rows = np.repeat(np.arange(n), np.diff(A.indptr))
        indptr, indices = A.indptr.astype(np.int64), A.indices.astype(np.int64)
        return cls(indptr, indices, ind[:, 0] // 6, rows * n + indices, n)

    def holds(self, A: sp.csr_matrix) -> bool:
        """A is on this pattern (same CSR arrays)."""
        return (
            A.shape == (self.n, self.n)
            and np.array_equal(A.indptr, self.indptr)
            and np.array_equal(A.indices, self.indices)
        )

    def times_blocks(self, data: NDArray, blocks: NDArray) -> NDArray:
        """The data of A @ blockdiag(blocks) (N, 6, 6) for A's ``data`` on this pattern."""
        c = data.reshape(-1, 1, 6)
        return (c @ blocks[self.chunk_node]).ravel()

    def minus(self, data: NDArray, K: sp.spmatrix) -> NDArray | None:
        """data - K on this pattern (None where K has an entry outside it)."""
        K = K.tocoo()
        if K.nnz == 0:
            return data
        at = np.searchsorted(self.keys, K.row.astype(np.int64) * self.n + K.col)
        at = np.minimum(at, len(self.keys) - 1)
        if not np.array_equal(self.keys[at], K.row.astype(np.int64) * self.n + K.col):
            return None
        out = data.copy()
        np.subtract.at(out, at, K.data)
        return out

    def csr(self, data: NDArray) -> sp.csr_matrix:
        return sp.csr_matrix((data, self.indices, self.indptr), shape=(self.n, self.n))


def _node_pattern(prob: _Problem, *mats: sp.csr_matrix) -> _NodePattern | None:
    """The problem's node pattern (made from the first matrices asked, kept), if every one of
    ``mats`` is real and on it; else None (the general sparse algebra)."""
    if not all(A.dtype == np.float64 for A in mats):
        return None
    if "pattern" not in prob.kept:
        prob.kept["pattern"] = _NodePattern.of(sp.csr_matrix(mats[0]))
    pat = prob.kept["pattern"]
    return pat if pat is not None and all(pat.holds(A) for A in mats) else None


def _times_node_blocks(prob: _Problem, A: sp.csr_matrix, blocks: NDArray) -> sp.csr_matrix:
    """A @ blockdiag(blocks) (N, 6, 6), on the node pattern where A is on it."""
    pat = _node_pattern(prob, A)
    if pat is None:
        return A @ _node_blocks(blocks)
    return pat.csr(pat.times_blocks(A.data, blocks))


def _bordered(S: sp.csr_matrix, B: NDArray, C: NDArray) -> sp.csr_matrix:
    """[[S, B], [C]] in CSR, S sparse (n, n), B (n, k) and C (k, n + k) dense: the tangent of
    the free-flight step, its rigid rows and columns dense (one array build, where sp.hstack
    and sp.vstack cost ~1 ms)."""
    S = sp.csr_matrix(S)
    n, k = S.shape[0], B.shape[1]
    rows = np.repeat(np.arange(n), np.diff(S.indptr))
    top_ptr = S.indptr.astype(np.int64) + k * np.arange(n + 1)
    nnz_top = int(top_ptr[-1])
    dtype = np.result_type(S.dtype, B.dtype, C.dtype)
    data = np.empty(nnz_top + C.size, dtype=dtype)
    indices = np.empty(nnz_top + C.size, dtype=np.int64)
    at_S = np.arange(S.nnz) + k * rows
    data[at_S], indices[at_S] = S.data, S.indices
    at_B = (S.indptr[1:] + k * np.arange(n))[:, None] + np.arange(k)
    data[at_B], indices[at_B] = B, n + np.arange(k)
    data[nnz_top:], indices[nnz_top:] = C.ravel(), np.tile(np.arange(n + k), k)
    indptr = np.concatenate([top_ptr, nnz_top + (n + k) * np.arange(1, k + 1)])
    return sp.csr_matrix((data, indices, indptr), shape=(n + k, n + k))


def _structural_tangent(prob, step, eta1, R, beta1, D, beta_dot, y, a_g, K_ext, M=None):
    """Structural rows of the consistent tangent with respect to eta (6N, 6N), S_qq =
    K_in + K - K_ext + C_gyr dy/dq + M da/dq (a frame that does not rotate: (M / (beta dt^2) +
    gamma / (beta dt) C_gyr) T^-1 + K_in + K - K_ext), and the Newmark map dy/dq (its node
    blocks (N, 6, 6)) and the gyroscopic tangent the rigid rows reuse."""
    s, g, b, dt = prob.structure, prob.gamma, prob.beta, step.dt
    N = s.n_nodes
    w, wd = beta1[3:], beta_dot[3:]
    # Newmark maps (block diagonal per node): dD = Tinv dq, d eta_dot = gamma/(beta dt) Tinv dq,
    # d eta_ddot = Tinv dq / (beta dt^2); y and a add omega x dx, Coriolis and centripetal terms
    tinv = np.zeros((N, 6, 6))
    tinv[:, :3, :3] = np.eye(3)
    tinv[:, 3:, 3:] = tangent_inv(D.reshape(N, 6)[:, 3:])
    tinv *= step.mask.reshape(N, 6)[:, None, :]
    M = inertia_mass(prob.bodies, R) if M is None else M
    C_gyr, K_in = inertia_tangents(prob.bodies, R, y, a_g)
    K_st = tangent_stiffness(s, eta1)
    dyr = (g / (b * dt)) * tinv
    if not (np.any(w) or np.any(wd)):  # no rotation of A: the maps are T^-1 scaled
        dy_dq, da_dq = dyr, tinv / (b * dt**2)
    else:
        W = skew(w)
        wx = np.zeros((6, 6))
        wx[:3, :3] = W
        aw = np.zeros((6, 6))
        aw[:3, :3], aw[3:, 3:] = 2 * W, W
        ax = np.zeros((6, 6))
        ax[:3, :3] = skew(wd) + W @ W
        dy_dq, da_dq = dyr + wx, tinv / (b * dt**2) + aw @ dyr + ax
    pat = _node_pattern(prob, M, C_gyr, K_in, K_st)
    if pat is not None:  # the sums and block products on the pattern's data
        data = K_in.data + K_st.data + pat.times_blocks(C_gyr.data, dy_dq)
        data = pat.minus(data + pat.times_blocks(M.data, da_dq), K_ext)
        if data is not None:
            return pat.csr(data), dy_dq, C_gyr
    K = K_in + K_st - K_ext
    return K + C_gyr @ _node_blocks(dy_dq) + M @ _node_blocks(da_dq), dy_dq, C_gyr


def _tangent(
    prob: _Problem,
    step: _FrameStep,
    grav: FrameGravity,
    eta1: BeamState,
    beta1: NDArray,
    v: _StepValues,
) -> sp.csr_matrix:
    """Consistent tangent of ``step_residual`` (closed form; see the module docstring)."""
    s, g, dt = prob.structure, prob.gamma, step.dt
    N, n = s.n_nodes, s.n_dof
    x, R, Phi, M, C1 = eta1.pos_A, v.R, v.Phi, v.M, v.C1
    y_rel, a, y, g6 = v.y_rel, v.a, v.y, v.g6
    vA, w = beta1[:3], beta1[3:]
    yr = y_rel.reshape(N, 6)
    S_qq, dy_dq, C_gyr = _structural_tangent(
        prob, step, eta1, R, beta1, v.D, v.beta_dot, y, a - g6, v.K_ext, M
    )
    W = skew(w)
    Bb = np.zeros((N, 6, 6))  # d a / d beta at fixed beta_dot
    Bb[:, :3, :3] = W
    Bb[:, :3, 3:] = -2 * skew(yr[:, :3]) - skew(vA) - skew(np.cross(w, x)) - W @ skew(x)
    Bb[:, 3:, 3:] = -skew(yr[:, 3:])
    Bb = Bb.reshape(n, 6) + Phi / (g * dt)  # beta_dot_n+1 from the Newmark relation
    J_th = g * dt * tangent(v.phi).T  # d Theta / d omega (body spin of C_n+1)
    # gravity: d g_A = g_A^ dTheta, the field rotates with the frame
    Gx = np.zeros((N, 6, 3))
    dTh_dbeta = np.zeros((3, 6))
    dTh_dbeta[:, 3:] = J_th
    weight_spin = np.zeros((6, n))
    if grav.g_G is not None:
        Gx[:, :3, :] = skew(C1.T @ grav.g_G)
        # Phi^T d(M(R) g6)/d theta: the weight is the inertial force of the bodies at rest
        # accelerating with g6, its resultant's spin tangent that of the momenta at y = g6
        weight_spin = momentum_spin_tangent(prob.bodies, x, R, g6)
    Gx = Gx.reshape(n, 3) @ dTh_dbeta  # d g6 / d beta (6N, 6)
    S_qb = C_gyr @ Phi + M @ (Bb - Gx)
    rigid = _rigid_tangent(prob, step, v, x, vA, dy_dq, Gx, dTh_dbeta, v.K_ext, weight_spin)
    return _bordered(S_qq, S_qb, rigid)


def _rigid_tangent(
    prob: _Problem,
    step: _FrameStep,
    v: _StepValues,
    x: NDArray,
    vA: NDArray,
    dy_dq: NDArray,
    dg6_dbeta: NDArray,
    dTh_dbeta: NDArray,
    K_ext: sp.spmatrix,
    weight_spin: NDArray,
) -> NDArray:
    """Rows (6, 6N + 6) of the momentum-form rigid equations: d(P_G, H_G) - gamma dt d(F_G, M_G)
    through the momenta in A, C_n+1 (body spin dTheta) and pos_G,n+1; ``dy_dq`` the Newmark
    map's node blocks, ``K_ext`` the external loads' tangent and ``weight_spin`` (6, 6N) the
    spin tangent of the weight's resultant, Phi^T d(M g6)/d theta."""
    g, dt = prob.gamma, step.dt
    N, n = prob.structure.n_nodes, prob.structure.n_dof
    Phi, M, C1, X1 = v.Phi, v.M, v.C1, v.X1
    # d(P_A, H_A) = Phi^T M dy + d(P_A, H_A)/d theta + (0; -sum p_i^ dx_i), and so for (F_A, M_A)
    dm_dq = (_times_node_blocks(prob, M, dy_dq).T @ Phi).T
    dm_dq += momentum_spin_tangent(prob.bodies, x, v.R, v.y)
    dm_dq[3:] += _cols_node_translation(-skew(v.mu.reshape(N, 6)[:, :3]))
    dFM_dq = (K_ext.T @ Phi).T + weight_spin
    dFM_dq[3:] += _cols_node_translation(-skew(v.f_tot.reshape(N, 6)[:, :3]))
    dm = np.hstack([dm_dq, Phi.T @ (M @ Phi)])  # (6, n + 6)
    dFM = np.hstack([dFM_dq, Phi.T @ (M @ dg6_dbeta)])
    dTh = np.hstack([np.zeros((3, n)), dTh_dbeta])
    dv = np.zeros((3, n + 6))
    dv[:, n : n + 3] = np.eye(3)
    FM = v.FM_A
    dX = g * dt * C1 @ (dv - skew(vA) @ dTh)
    dP_G = C1 @ (dm[:3] - skew(v.P_A) @ dTh)
    dH_G = -skew(v.P_G) @ dX + skew(X1) @ dP_G + C1 @ (dm[3:] - skew(v.H_A) @ dTh)
    dF_G = C1 @ (dFM[:3] - skew(FM[:3]) @ dTh)
    dM_G = -skew(v.F_G) @ dX + skew(X1) @ dF_G + C1 @ (dFM[3:] - skew(FM[3:]) @ dTh)
    return np.vstack([dP_G - dt * g * dF_G, dH_G - dt * g * dM_G])


def bordered_solve(S: sp.spmatrix, r: NDArray, n_border: int) -> NDArray:
    """Solve S dz = -r for a sparse S whose last ``n_border`` rows and columns (the rigid-body
    rows of Eq. (1)) are dense: sparse LU of the structural block and a Schur complement."""
    if n_border == 0:
        return newton_step_solve(S, r)
    return _Factor.of(S, n_border).solve(r)


# a bordered tangent (free flight) of at most this many rows is factorised dense: SFW default,
# 246 rows (40 elements), threads = 1 at load 8: dense LU 0.65 ms and a solve 0.03 ms against
# 1.0 and 0.08 ms for the sparse LU and Schur complement (a step solves 11 times); the dense LU
# grows as n^3, the sparse one about as n
DENSE_FACTOR_ROWS = 400


@dataclass
class _Factor:
    """A step tangent S factorised once for ``solve(r) = -S^-1 r`` (sparse LU of the structural
    block, the Schur complement of ``n_border`` dense rigid rows; or, for a bordered S of at
    most DENSE_FACTOR_ROWS rows, ``dense``: the LU of S itself); ``scale`` = max |S|."""

    lu: object
    AiB: NDArray
    C: NDArray
    schur: tuple | None
    scale: float
    matrix: sp.csr_matrix | None = None  # S itself (a carried factor is checkpointed by it)
    n_border: int = 0
    dense: tuple | None = None  # scipy.linalg.lu_factor of S (small bordered tangents)

    @classmethod
    def of(cls, S: sp.spmatrix, n_border: int, scale: float | None = None) -> _Factor:
        S = sp.csr_matrix(S)
        scale = float(abs(S).max()) if scale is None else scale
        m = S.shape[0] - n_border
        if n_border and S.shape[0] <= DENSE_FACTOR_ROWS and S.dtype == np.float64:
            with warnings.catch_warnings():  # a zero pivot: raised below, not warned
                warnings.simplefilter("ignore", scipy.linalg.LinAlgWarning)
                lu_piv = scipy.linalg.lu_factor(S.toarray(), check_finite=False)
            if not np.all(np.diagonal(lu_piv[0])):  # an exactly zero pivot
                raise ConvergenceError("singular structural tangent (a zero pivot)")
            empty = np.zeros((0, 0))
            return cls(None, empty, empty, None, scale, S, n_border, lu_piv)
        A = S[:m, :m]
        try:
            lu = spla.splu(sp.csc_matrix(A))
        except RuntimeError as exc:  # exactly singular
            raise ConvergenceError(f"singular structural tangent ({exc})") from exc
        if n_border == 0:
            return cls(lu, np.zeros((m, 0)), np.zeros((0, m)), None, scale, S, 0)
        B, C, D = S[:m, m:].toarray(), S[m:, :m].toarray(), S[m:, m:].toarray()
        AiB = lu.solve(B)
        schur = scipy.linalg.lu_factor(D - C @ AiB)
        return cls(lu, AiB, C, schur, scale, S, n_border)

    def solve(self, r: NDArray) -> NDArray:
        if self.dense is not None:
            z = -scipy.linalg.lu_solve(self.dense, r, check_finite=False)
            if not np.all(np.isfinite(z)):
                raise ConvergenceError("tangent is singular or ill-conditioned (non-finite step)")
            return z
        m = self.C.shape[1]
        Air = self.lu.solve(r[:m])
        if self.schur is None:
            z = -Air
        else:
            z_b = scipy.linalg.lu_solve(self.schur, self.C @ Air - r[m:])
            z = np.concatenate([-Air - self.AiB @ z_b, z_b])
        if not np.all(np.isfinite(z)):
            raise ConvergenceError("tangent is singular or ill-conditioned (non-finite step)")
        return z


class NewtonStepFailed(Exception):
    def __init__(self, history: list[float]):
        self.history = history


def _unknowns(prob: _Problem, step: _FrameStep) -> NDArray[np.int64]:
    n = prob.structure.n_dof
    if step.prescribed is not None:
        return prob.free
    return np.concatenate([prob.free, n + np.arange(6)])


@dataclass(frozen=True)
class _Trial(BeamState):
    """A Newton iterate: its nodal rotations R computed once (a residual asks them of every
    load, inertia and stiffness term)."""

    @classmethod
    def of(cls, eta: BeamState) -> _Trial:
        return cls(eta.pos_A, eta.psi)

    @cached_property
    def R(self) -> NDArray[np.float64]:
        return nodal_rotations(self.psi)


def _apply(prob: _Problem, step: _FrameStep, eta: BeamState, beta: NDArray, dz: NDArray, t1):
    """Update (eta, beta) by dz over the unknowns (spins composed multiplicatively)."""
    n = prob.structure.n_dof
    dq = dz[:n] * step.mask
    pos, psi, R = trial_update_kernel(eta.pos_A, eta.R, dq)  # BeamState.updated, one node loop
    new = _Trial(pos, psi)
    new.__dict__["R"] = R  # the cached property, as nodal_rotations(psi) gives it
    if step.prescribed is not None:
        return new, np.asarray(step.prescribed(t1)[0], float)
    return new, beta + dz[n:]


def load_response(
    prob: _Problem, step: _FrameStep, eta: BeamState, beta: NDArray, t1: float, df: NDArray
) -> tuple[BeamState, NDArray]:
    """(eta, beta) corrected for a change df (6N,) of the external nodal loads by one modified
    Newton update on the step's factorised tangent, the residual change -df in the structural
    rows and -gamma dt (dF_G, dM_G) in the rigid rows (the linear response within the step)."""
    n = prob.structure.n_dof
    dr = np.zeros(n + 6)
    dr[:n] = -df
    if step.prescribed is None:
        _, C1, _, X1 = step.frame(prob, beta)
        _, dF_G, dM_G = _external_G(rigid_body_modes(prob.structure, eta), df, C1, X1)
        dr[n:] = -prob.gamma * step.dt * np.concatenate([dF_G, dM_G])
    unk = _unknowns(prob, step)
    dz = np.zeros(n + 6)
    dz[unk] = step.factor[0].solve(dr[unk])
    return _apply(prob, step, eta, beta, dz, t1)


def newmark_frame_step(
    prob: _Problem,
    step: _FrameStep,
    grav: FrameGravity,
    t1: float,
    predictor: str = "newmark",
    guess: tuple[BeamState, NDArray] | None = None,
):
    """Newton iterations of one step on the consistent tangent; returns the new state parts.
    ``predictor``: 'newmark' starts from eta_n + dt eta_dot + dt^2/2 eta_ddot, 'velocity' from
    eta_n + dt eta_dot (for light DOFs whose large accelerations throw the first guess off);
    ``guess`` = (eta, beta) starts from a given end state instead (a coupled sub-iteration
    restarting from the previous one's solution)."""
    n = prob.structure.n_dof
    st, dt = step.start, step.dt
    unk = _unknowns(prob, step)
    if guess is not None:
        eta, beta = guess[0], np.asarray(guess[1], float).copy()
    else:
        acc = 0.5 * dt**2 * step.a_rel if predictor == "newmark" else 0.0
        eta = _Trial.of(st.eta.updated((dt * st.eta_dot + acc) * step.mask))
        beta = st.beta + dt * step.beta_dot
    if step.prescribed is not None:
        beta = np.asarray(step.prescribed(t1)[0], float)
    history: list[float] = []
    for it in range(1, prob.max_iterations + 1):
        fresh = not (prob.reuse_tangent and step.factor) or _slow(history)
        r, S, (sc_S, sc_R) = step_residual(prob, step, grav, eta, beta, t1, fresh)
        r_u = r[unk]
        rn = math.sqrt(float(r_u @ r_u))  # np.linalg.norm's own sqrt(x . x)
        history.append(rn)
        if not np.isfinite(rn):
            raise NewtonStepFailed(history)
        try:
            if fresh:
                nb = 0 if step.prescribed else 6
                step.factor[:] = [_Factor.of(S[unk][:, unk], nb, float(abs(S).max()))]
                step.carried = False
                if prob.reuse_across_steps:
                    prob.carried[:] = [step.factor[0], step.dt]
            dz_u = step.factor[0].solve(r_u)
        except ConvergenceError as exc:
            raise NewtonStepFailed(history) from exc
        dz = np.zeros(n + 6)
        dz[unk] = dz_u
        eta, beta = _apply(prob, step, eta, beta, dz, t1)
        dz_n, size, r_S, r_R = _newton_measures(prob, step, r, dz_u, eta, beta)
        floor = 1e3 * np.finfo(float).eps
        ok_S = r_S <= max(prob.tol_residual * max(sc_S, 1.0), floor * step.factor[0].scale * size)
        ok_R = r_R <= max(prob.tol_residual * sc_R, floor * sc_R)
        if dz_n <= prob.tol_increment * size and ok_S and ok_R:
            _, y1, a1, bd1 = step.kinematics(prob, eta, beta, t1)
            _, _, chi1, X1 = step.frame(prob, beta)
            return BodyFrameState(eta, y1, beta, chi1, X1), a1, bd1, it, history
    raise NewtonStepFailed(history)


def _newton_measures(prob, step, r, dz_u, eta, beta) -> tuple[float, float, float, float]:
    """|dz|, the state size 1 + |eta| + |beta|, and the structural and rigid residual norms."""
    s, n = prob.structure, prob.structure.n_dof
    _, r_S, r_R, dz_n, size = newton_measures_kernel(
        r, prob.free, n, dz_u, eta.pos_A, s.node_pos_A, eta.psi, beta
    )  # one compiled pass
    return dz_n, size, r_S, r_R if step.prescribed is None else 0.0


def _slow(history: list[float]) -> bool:
    """Modified Newton contracts too slowly (the last residual above a tenth of the one
    before): refresh the tangent."""
    return len(history) >= 2 and history[-1] > 0.1 * history[-2]


def _impulse(prob: _Problem, grav: FrameGravity, state: BodyFrameState, t: float) -> NDArray:
    """(F_G, M_G about G's origin) of external loads and gravity at a state (6,)."""
    s = prob.structure
    f_ext, _ = prob.external(t, state.eta, tangent=False)  # the loads alone (no tangent)
    C = state.C_GA
    f_tot = f_ext + _weight(prob.bodies, state.eta.R, grav.field_A(C, s.n_nodes))
    _, F_G, M_G = _external_G(rigid_body_modes(s, state.eta), f_tot, C, state.pos_G)
    return np.concatenate([F_G, M_G])


def make_frame_step(prob, grav, state, a_rel, beta_dot, dt, mask, t, prescribed) -> _FrameStep:
    """Step-start data at t: the external impulse rates and momenta at t_n (free frame)."""
    if prescribed is not None:  # the rigid rows are not solved
        step = _FrameStep(state, a_rel, beta_dot, dt, mask, np.zeros(6), np.zeros(6), prescribed)
        _carry_factor(prob, step)
        return step
    P, H = inertial_momenta(prob.bodies, state, rigid_body_modes(prob.structure, state.eta))
    imp = _impulse(prob, grav, state, t)
    step = _FrameStep(state, a_rel, beta_dot, dt, mask, imp, np.concatenate([P, H]), prescribed)
    _carry_factor(prob, step)
    return step


def carried_arrays(prob: _Problem) -> dict[str, NDArray]:
    """The factor carried into the next step as named arrays (its matrix in CSR, scale, dt,
    border; empty when none): a checkpoint holds it, so a resumed run starts the next step on
    the same factor and reproduces the uninterrupted run exactly."""
    if not prob.carried:
        return {"carried_data": np.zeros(0)}
    f, dt = prob.carried
    S = f.matrix
    return {"carried_data": S.data, "carried_indices": S.indices.astype(np.int64),
            "carried_indptr": S.indptr.astype(np.int64), "carried_shape": np.array(S.shape),
            "carried_scalars": np.array([f.scale, dt, f.n_border])}  # fmt: skip


def carried_from(prob: _Problem, a: Mapping[str, NDArray]) -> None:
    """Inverse of carried_arrays: refactorise the checkpoint's carried matrix (a checkpoint
    written without one leaves none)."""
    prob.carried.clear()
    if len(a.get("carried_data", ())) == 0:
        return
    scale, dt, nb = np.asarray(a["carried_scalars"], float)
    csr = (a["carried_data"], a["carried_indices"], a["carried_indptr"])
    S = sp.csr_matrix(tuple(np.asarray(x) for x in csr), shape=tuple(a["carried_shape"]))
    prob.carried[:] = [_Factor.of(S, int(nb), float(scale)), float(dt)]


def _carry_factor(prob: _Problem, step: _FrameStep) -> None:
    """Start the step on the last step's factorised tangent (same dt): over one step the
    tangent, dominated by M / (beta dt^2), changes by O(dt) and modified Newton still contracts
    (a slow contraction, or a failure, refreshes it)."""
    if prob.reuse_tangent and prob.reuse_across_steps and prob.carried:
        factor, dt = prob.carried
        if dt == step.dt:
            step.factor[:] = [factor]
            step.carried = True


def initial_accelerations(
    prob: _Problem,
    grav: FrameGravity,
    state: BodyFrameState,
    t: float,
    prescribed: FrameMotion | None,
) -> tuple[NDArray, NDArray]:
    """(eta_ddot, beta_dot) at t from Eq. (1): M(eta) [eta_ddot; beta_dot] = Q_ext - Q_gyr -
    Q_stif."""
    s, free, n = prob.structure, prob.free, prob.structure.n_dof
    eta = state.eta
    f_ext, _ = prob.external(t, eta)
    g6 = grav.field_A(state.C_GA, s.n_nodes)
    Q_gyr = gyroscopic_forces(s, prob.bodies, eta, state.eta_dot, state.beta)
    Mf = inertia_mass(prob.bodies, eta.R)
    Phi = rigid_body_modes(s, eta)
    f_tot = f_ext + Mf @ g6
    Q_ext = np.concatenate([f_tot, Phi.T @ f_tot])
    rhs = Q_ext - Q_gyr - np.concatenate([internal_forces(s, eta), np.zeros(6)])
    Mt = tangent_mass_matrix(s, prob.bodies, eta)
    a = np.zeros(n)
    if prescribed is not None:
        bd = np.asarray(prescribed(t)[1], float)
        rhs_f = rhs[free] - Mt[free][:, n:] @ bd
        a[free] = newton_step_solve(Mt[free][:, free], -rhs_f)
        return a, bd
    unk = np.concatenate([free, n + np.arange(6)])
    z = bordered_solve(Mt[unk][:, unk], -rhs[unk], 6)
    a[free] = z[: len(free)]
    return a, z[len(free) :]


# ---------------------------------------------------------------------------------------------
# runs: one march (run.march) for the clamped (A at rest or prescribed) and the free structure


def _monitors(structure: Structure, monitor_nodes) -> dict[str, int]:
    N = structure.n_nodes
    if monitor_nodes is None:
        mons = {"tip": N - 1}
    elif isinstance(monitor_nodes, Mapping):
        mons = {str(k): int(v) for k, v in monitor_nodes.items()}
    else:
        mons = {f"node{int(v)}": int(v) for v in monitor_nodes}
    for name, node in mons.items():
        if not -N <= node < N:
            raise CaseError(f"monitor_nodes[{name!r}]", node, f"a node index in [0, {N})")
    return mons


def _check_attached(structure: Structure, initial: BodyFrameState, mask: NDArray) -> None:
    """The nodes attached to A (reference node or clamps) start at rest at their reference."""
    fixed = mask.reshape(-1, 6)[:, 0] == 0.0
    eta = initial.eta
    moved = np.abs(eta.pos_A[fixed] - structure.node_pos_A[fixed]).max(initial=0.0)
    moved = max(moved, np.abs(eta.psi[fixed]).max(initial=0.0))
    rate = np.abs(np.asarray(initial.eta_dot).reshape(-1, 6)[fixed]).max(initial=0.0)
    if moved > 1e-12 or rate > 0.0:
        raise CaseError(
            "initial.eta, initial.eta_dot",
            (moved, rate),
            "the nodes attached to frame A (reference node or clamps) at their reference "
            "position and rotation with zero relative velocity",
        )


def advance_halving(prob, step, grav, t1, halvings_left, predictor: str = "newmark", guess=None):
    """One step, halved recursively if Newton fails; failures carry every residual history.
    ``guess`` (eta, beta) starts the full step's Newton iterations (not the halves)."""
    try:
        try:
            return newmark_frame_step(prob, step, grav, t1, predictor, guess)
        except NewtonStepFailed:
            if not step.carried:
                raise
            step.factor.clear()  # the last step's tangent failed: once more on a fresh one
            step.carried = False
            return newmark_frame_step(prob, step, grav, t1, predictor, guess)
    except NewtonStepFailed as fail:
        if halvings_left <= 0:
            raise
        h = step.dt / 2
        t0 = t1 - step.dt
        try:
            first = _FrameStep(step.start, step.a_rel, step.beta_dot, h, step.mask,
                               step.impulse_n, step.momenta_n, step.prescribed)  # fmt: skip
            s1, a1, bd1, i1, h1 = advance_halving(
                prob, first, grav, t0 + h, halvings_left - 1, predictor
            )
            second = make_frame_step(prob, grav, s1, a1, bd1, h, step.mask, t0 + h, step.prescribed)
            s2, a2, bd2, i2, h2 = advance_halving(
                prob, second, grav, t1, halvings_left - 1, predictor
            )
        except NewtonStepFailed as sub:
            raise NewtonStepFailed(fail.history + sub.history) from None
        return s2, a2, bd2, i1 + i2 + len(fail.history), fail.history + h1 + h2


def make_frame_problem(
    structure: Structure,
    free: NDArray[np.int64],
    alpha: float,
    forces: TimeLoadModel | None = None,
    load_history: Callable[[float], float] | None = None,
    tol_residual: float = 1e-10,
    tol_increment: float = 1e-11,
    max_iterations: int = 20,
) -> _Problem:
    """The step problem (loads, Newmark constants, tolerances) on the unknown DOFs ``free``."""
    gamma, beta_N = newmark_parameters(alpha)
    return _Problem(structure, inertia_bodies(structure), free, load_history, forces, gamma,
                    beta_N, tol_residual, tol_increment, max_iterations)  # fmt: skip


def attached_dofs_free(structure: Structure, reference_node: int | None) -> NDArray[np.int64]:
    """The unknown structural DOFs: all but the clamps, or all but the reference node's (free)."""
    if not structure.is_free:
        return free_dofs(structure)
    ref = default_reference_node(structure) if reference_node is None else int(reference_node)
    if not 0 <= ref < structure.n_nodes:
        raise CaseError("reference_node", ref, f"a node index in [0, {structure.n_nodes})")
    return np.setdiff1d(np.arange(structure.n_dof), 6 * ref + np.arange(6))


def start_state(structure: Structure, initial: BodyFrameState, mask: NDArray,
                prescribed: FrameMotion | None) -> BodyFrameState:  # fmt: skip
    """The initial state checked (attached nodes at rest in A), chi normalised, beta the
    prescribed one at t = 0."""
    if initial.eta_dot.shape != (structure.n_dof,):
        raise CaseError("initial.eta_dot", initial.eta_dot.shape, f"shape ({structure.n_dof},)")
    _check_attached(structure, initial, mask)
    chi0 = np.asarray(initial.chi, float)
    beta = initial.beta if prescribed is None else prescribed(0.0)[0]
    return BodyFrameState(initial.eta, np.asarray(initial.eta_dot, float) * mask,
                          np.asarray(beta, float), chi0 / np.linalg.norm(chi0),
                          np.asarray(initial.pos_G, float))  # fmt: skip


# the per-step records of a structural run streamed to HDF5 (io.history): name -> shape
RECORDS = {
    "time_s": (),
    "kinetic_energy": (),
    "strain_energy": (),
    "linear_momentum": (3,),
    "angular_momentum": (3,),
    "newton_iterations": (),
    "newton_residual": (),
    "rigid_velocity": (6,),  # beta = (v_A, omega_A)
    "beta_dot": (6,),
    "quaternion": (4,),  # chi
    "frame_pos_G": (3,),
}


@dataclass
class FrameMarch:
    """The marching state after step k (what a checkpoint holds besides the histories)."""

    k: int
    state: BodyFrameState
    a_rel: NDArray  # eta_ddot
    beta_dot: NDArray
    uv: None = None  # no aerodynamic state (the coupled march carries one)


def frame_arrays(m) -> dict[str, NDArray]:
    """The structural marching state as named float arrays (exact round trip through HDF5)."""
    st = m.state
    return {"k": np.array(m.k), "pos_A": st.eta.pos_A, "psi": st.eta.psi, "eta_dot": st.eta_dot,
            "beta": st.beta, "chi": st.chi, "pos_G": np.asarray(st.pos_G, float),
            "a_rel": m.a_rel, "beta_dot": m.beta_dot}  # fmt: skip


def frame_march_from(a: Mapping[str, NDArray]) -> FrameMarch:
    """Inverse of frame_arrays."""
    eta = BeamState(np.asarray(a["pos_A"]), np.asarray(a["psi"]))
    st = BodyFrameState(eta, np.asarray(a["eta_dot"]), np.asarray(a["beta"]),
                        np.asarray(a["chi"]), np.asarray(a["pos_G"]))  # fmt: skip
    return FrameMarch(int(a["k"]), st, np.asarray(a["a_rel"]), np.asarray(a["beta_dot"]))


def _row(prob: _Problem, monitors: Mapping[str, int], m: FrameMarch, t: float,
         iterations: int = 0, residual: float = 0.0) -> dict:  # fmt: skip
    """One row of the histories at step m.k, time t: energies, momenta (in G), Newton diagnostics,
    the motion of A and the monitored displacements (relative to A)."""
    s, st = prob.structure, m.state
    Phi = rigid_body_modes(s, st.eta)
    P, H = inertial_momenta(prob.bodies, st, Phi)
    u = st.eta.displacement(s)
    return {
        "time_s": float(t),
        "kinetic_energy": kinetic_energy(
            prob.bodies, st.eta.R, absolute_velocity(Phi, st.eta_dot, st.beta)
        ),
        "strain_energy": strain_energy(s, st.eta),
        "linear_momentum": P,
        "angular_momentum": H,
        "newton_iterations": int(iterations),
        "newton_residual": float(residual),
        "rigid_velocity": st.beta.copy(),
        "beta_dot": np.array(m.beta_dot, float),
        "quaternion": st.chi.copy(),
        "frame_pos_G": np.asarray(st.pos_G, float).copy(),
        "monitors": {name: u[n].copy() for name, n in monitors.items()},
    }


def _run(structure: Structure, t_end: float, dt: float, initial: BodyFrameState, free, prescribed,
         forces: TimeLoadModel | None = None, gravity: NDArray | Sequence[float] | None = None,
         alpha: float = 0.0, load_history: Callable[[float], float] | None = None,
         monitor_nodes: Mapping[str, int] | Sequence[int] | None = None,
         tol_residual: float = 1e-10, tol_increment: float = 1e-11, max_iterations: int = 20,
         max_halvings: int = 4, out_h5=None, checkpoint_every: int = 100, checkpoint_path=None,
         resume: bool = False, flush_every: int = 10, progress: bool = False,
         on_step=None) -> DynamicResult:  # fmt: skip
    """March the structure from ``initial`` (module docstring) with run.march: histories,
    checkpoints and resume as the coupled runs; ``on_step(k, t, eta, None)`` after each step
    (and at a fresh start), as the coupled runs' (no aerodynamic state). Its keywords from
    ``forces`` on are those of simulate_free_flight and simulate_prescribed_frame."""
    from flexwing.io import history as hio

    if not (dt > 0 and t_end > 0 and np.isfinite(dt) and np.isfinite(t_end)):
        raise CaseError("dt, t_end", (dt, t_end), "positive time step and end time")
    if alpha < 0:
        raise CaseError("alpha", alpha, "numerical damping alpha >= 0")
    prob = make_frame_problem(structure, free, alpha, forces, load_history, tol_residual,
                         tol_increment, max_iterations)  # fmt: skip
    grav = FrameGravity(None if gravity is None else np.asarray(gravity, float))
    mons = _monitors(structure, monitor_nodes)
    mask = np.zeros(structure.n_dof)
    mask[free] = 1.0
    model = physics_digest(structure, forces, gravity, sampled(load_history, dt))
    params = {"dt_s": float(dt), "alpha_newmark": float(alpha), "n_dof": int(structure.n_dof),
              "free": bool(prescribed is None), "monitors": mons, "model": model}  # fmt: skip
    ckpt, saved, _ = resume_point(out_h5, checkpoint_path, resume, RECORDS, dt)
    n_steps, time_of = landing_times(t_end, dt)  # the last step shortened to land on t_end
    if saved is not None:
        hio.check_parameters(saved["parameters"], params)
        m, rows = frame_march_from(saved["arrays"]), saved["rows"]
        t_saved = float(rows[-1]["time_s"])
        if m.k > n_steps or (t_saved != m.k * dt and t_saved != time_of(m.k)):
            expected = f"a time at or beyond the checkpoint's t = {t_saved:.6g} s"
            if t_saved != m.k * dt:  # a run that landed on its end time goes no further
                expected = (f"the checkpoint's end time {t_saved:.6g} s (its last step was "
                            "shortened to land on it; --overwrite to rerun)")  # fmt: skip
            raise CaseError("t_end", t_end, expected)
    else:
        state = start_state(structure, initial, mask, prescribed)
        a_rel, beta_dot = initial_accelerations(prob, grav, state, 0.0, prescribed)
        m = FrameMarch(0, state, a_rel, beta_dot)
        rows = [_row(prob, mons, m, 0.0)]
    beam_on_step = None
    if on_step is not None:

        def beam_on_step(k, t, st, uv):  # the callers' (k, t, BeamState, None)
            on_step(k, t, st.eta, uv)

        if not resume:
            beam_on_step(0, 0.0, m.state, None)
    residuals = [[r["newton_residual"]] for r in rows[1:]]
    k0 = m.k

    def step(m: FrameMarch):
        t, t1 = time_of(m.k), time_of(m.k + 1)
        st = make_frame_step(prob, grav, m.state, m.a_rel, m.beta_dot, t1 - t, mask, t, prescribed)
        try:
            state, a_rel, beta_dot, its, hist = advance_halving(prob, st, grav, t1, max_halvings)
        except NewtonStepFailed as fail:
            raise StepFailed(f"no convergence after {max_halvings} step halvings",
                             fail.history) from None  # fmt: skip
        residuals.append(hist)
        return FrameMarch(m.k + 1, state, a_rel, beta_dot), None, 0, hist[-1], its

    def failure(m: FrameMarch, fail: StepFailed, where) -> ConvergenceError:
        t = time_of(m.k)
        kept = f"; the history up to t = {t:.6g} s is in {out_h5}" if out_h5 is not None else ""
        return ConvergenceError(
            f"dynamic step {m.k + 1} (t = {t:.6g} -> {time_of(m.k + 1):.6g} s) did not converge "
            f"after {max_halvings} step halvings{kept}",
            fail.history, step=m.k + 1, time_s=t, state=m.state.eta, velocity=m.state.eta_dot,
            checkpoint=str(where) if where else None,
        )  # fmt: skip

    def record(m: FrameMarch, _loads, _sub, res, newton) -> dict:
        return _row(prob, mons, m, time_of(m.k), newton, res)

    plan = MarchFiles(out_h5, ckpt, RECORDS, params, checkpoint_every, flush_every)
    wall0 = time.perf_counter()
    m = march(m, n_steps, dt, step, record, frame_arrays, rows, mons, plan, failure,
              beam_on_step, progress=progress, label="simulate")  # fmt: skip
    wall = time.perf_counter() - wall0
    return _result(structure, rows, mons, m, residuals, alpha, dt, prescribed is None, k0, wall)


def _result(structure, rows, monitors, m: FrameMarch, residuals, alpha, dt, free, k0, wall):
    """The DynamicResult of a march from its history rows."""
    col = {k: np.asarray([r[k] for r in rows]) for k in RECORDS}
    iterations = [int(i) for i in col["newton_iterations"][1:]]
    disp = {n: np.asarray([r["monitors"][n] for r in rows]) for n in monitors}
    C = np.stack([quat_to_rot(q) for q in col["quaternion"]])
    x_A = {n: structure.node_pos_A[node] + disp[n] for n, node in monitors.items()}
    pos_G = {n: col["frame_pos_G"] + np.einsum("tij,tj->ti", C, x) for n, x in x_A.items()}
    st = m.state
    y = absolute_velocity(rigid_body_modes(structure, st.eta), st.eta_dot, st.beta)
    return DynamicResult(
        time_s=col["time_s"].astype(float), displacements=disp, positions_G=pos_G,
        kinetic_energy=col["kinetic_energy"].astype(float),
        strain_energy=col["strain_energy"].astype(float),
        linear_momentum=col["linear_momentum"], angular_momentum=col["angular_momentum"],
        beta=col["rigid_velocity"], beta_dot=col["beta_dot"], chi=col["quaternion"],
        frame_pos_G=col["frame_pos_G"], iterations=iterations, residuals=residuals, final=st,
        final_velocity=y, monitor_nodes=dict(monitors), alpha=alpha, dt=dt, free=free,
        wall_time_s=wall, extra={"wall_time_s": wall},
        message=f"{m.k - k0} steps, {sum(iterations[k0:])} Newton iterations, {wall:.2f} s wall",
    )  # fmt: skip


def simulate_structure(
    structure: Structure,
    t_end: float,
    dt: float,
    load_history: Callable[[float], float] | None = None,
    extra_loads: TimeLoadModel | None = None,
    alpha: float = 0.01,
    monitor_nodes: Mapping[str, int] | Sequence[int] | None = None,
    initial_state: BeamState | None = None,
    initial_velocity: NDArray | None = None,
    progress: bool = True,
    tol_residual: float = 1e-9,
    tol_increment: float = 1e-10,
    max_iterations: int = 20,
    max_halvings: int = 6,
    out_h5: str | os.PathLike | None = None,
    checkpoint_every: int = 100,
    checkpoint_path: str | os.PathLike | None = None,
    resume: bool = False,
    flush_every: int = 10,
    gravity: NDArray | Sequence[float] | None = None,
    reference_node: int | None = None,
    on_step: Callable[[int, float, BeamState, None], None] | None = None,
) -> DynamicResult:
    """Nonlinear time history of the beam from t = 0 to t_end with step dt, in frame A: held at
    rest for a clamped structure (structure.clamped_nodes), attached to ``reference_node``
    (default the node nearest A's origin) of a free one, A = G at t = 0.

    External loads at time t: ``load_history(t)`` times the case's nodal loads (constant 1 if
    None) plus ``extra_loads(t, state)``; ``gravity`` g in G (3,). ``initial_velocity`` (6N,)
    holds the inertial nodal (v, w), w the spatial angular velocity.

    Files, as the aeroelastic runs (run.march): ``out_h5`` streams the histories (RECORDS and
    the monitors, flushed every ``flush_every`` steps), checkpoints every ``checkpoint_every``
    steps to ``checkpoint_path`` (default ``<out_h5>.checkpoint.h5``); ``resume=True`` goes on
    from the checkpoint and reproduces an uninterrupted run exactly (the per-step residual
    lists of resumed steps are then their last residual only); ``on_step(k, t, eta, None)``
    is called at the start and after every step (a VTK series: io.history.VTKSeries). Raises
    ConvergenceError(step=..., state=..., checkpoint=...) with the residual history if a step
    fails after ``max_halvings`` step halvings, the last good step saved.
    """
    free = attached_dofs_free(structure, reference_node)
    eta = reference_state(structure) if initial_state is None else initial_state
    y = np.zeros(structure.n_dof) if initial_velocity is None else np.array(initial_velocity, float)
    if y.shape != (structure.n_dof,):
        raise CaseError("initial_velocity", y.shape, f"shape ({structure.n_dof},)")
    if structure.is_free:
        ref = int(np.setdiff1d(np.arange(structure.n_nodes), free // 6)[0])
        initial = initial_from_inertial(structure, y, ref, eta)
        prescribed = None
    else:
        mask = np.zeros(structure.n_dof)
        mask[free] = 1.0
        initial = BodyFrameState(eta, y * mask, np.zeros(6), np.array([1.0, 0.0, 0.0, 0.0]))
        prescribed = frame_at_rest
    return _run(structure, t_end, dt, initial, free, prescribed, extra_loads, gravity, alpha,
                load_history, monitor_nodes, tol_residual, tol_increment, max_iterations,
                max_halvings, out_h5, checkpoint_every, checkpoint_path, resume, flush_every,
                progress, on_step)  # fmt: skip


def _checked_options(driver: str, options: Mapping[str, Any]) -> None:
    """A name of ``options`` that ``_run`` does not take: TypeError naming ``driver`` (the
    public function called, not _run), before any work."""
    unknown = sorted(set(options) - set(list(inspect.signature(_run).parameters)[6:]))
    if unknown:
        raise TypeError(f"{driver}() got an unexpected keyword argument {unknown[0]!r}")


def simulate_free_flight(
    structure: Structure,
    t_end: float,
    dt: float,
    initial: BodyFrameState,
    *,
    reference_node: int | None = None,
    **options: Any,
) -> DynamicResult:
    """Free flight of the flexible body, Eqs. (1)-(2) with the rigid-body rows (module docstring).

    ``options`` (the keywords of ``_run``, shared with simulate_prescribed_frame):
    ``forces(t, eta)`` returns nodal loads in A (6N,) and their tangent (or None); the case's
    nodal loads (times ``load_history(t)``) are loads fixed in A; ``gravity`` is g in G (3,);
    ``alpha`` the numerical damping, ``monitor_nodes``, Newton's ``tol_residual``,
    ``tol_increment``, ``max_iterations`` and ``max_halvings``; and the files, ``progress`` and
    ``on_step`` as simulate_structure's (out_h5 ... flush_every). Frame A is attached to
    ``reference_node`` (default: the node nearest A's origin), whose eta stays at its reference.
    Raises ConvergenceError with the residual history if a step fails.
    """
    _checked_options("simulate_free_flight", options)
    if not structure.is_free:
        raise CaseError("structure.clamped_nodes", structure.clamped_nodes, "none (free flight)")
    free = attached_dofs_free(structure, reference_node)
    return _run(structure, t_end, dt, initial, free, None, **options)


def simulate_prescribed_frame(
    structure: Structure,
    t_end: float,
    dt: float,
    frame_motion: FrameMotion,
    initial: BodyFrameState | None = None,
    **options: Any,
) -> DynamicResult:
    """Clamped structure (clamps fixed in A) in a frame moving with prescribed beta(t):
    the structural rows of Eq. (1) with (beta, beta_dot) = ``frame_motion(t)``; ``options`` as
    simulate_free_flight's."""
    _checked_options("simulate_prescribed_frame", options)
    if structure.is_free:
        raise CaseError("structure.clamped_nodes", (), "at least one clamped node")
    if initial is None:
        initial = BodyFrameState(reference_state(structure), np.zeros(structure.n_dof),
                                 np.zeros(6), np.array([1.0, 0, 0, 0]))  # fmt: skip
    return _run(structure, t_end, dt, initial, free_dofs(structure), frame_motion, **options)
