"""Nonlinear static solution of the beam: Newton-Raphson with adaptive load stepping.

Solves Q_stif(q) - lambda Q_ext(q) = 0 for lambda rising from 0 to 1, each load step by Newton
iterations on the consistent tangent K - lambda dQ_ext/dq, converged on both the residual and the
increment. A step that fails is halved and retried; the residual history is kept.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import NDArray

from flexwing.errors import CaseError, ConvergenceError
from flexwing.model.parts import Structure
from flexwing.structure.assembly import (
    BeamState,
    LoadModel,
    free_dofs,
    internal_forces,
    nodal_loads,
    reference_state,
    sectional_loads,
    tangent_stiffness,
)


@dataclass
class StaticResult:
    """Equilibrium state and diagnostics of a static solve (SI units, frame A)."""

    state: BeamState
    displacement_A: NDArray[np.float64]  # (N, 3) nodal displacements
    rotation_crv: NDArray[np.float64]  # (N, 3) nodal rotation vectors
    sectional_loads: NDArray[np.float64]  # (E, 6) [N; M] at element mid-points, frame B
    converged: bool
    load_steps: list[float]
    iterations: int
    residual_history: list[float] = field(default_factory=list)
    message: str = ""
    clamp_loads_A: NDArray[np.float64] | None = None  # (n_clamped, 6) beam on each clamp, frame A
    root_loads_B: NDArray[np.float64] | None = None  # (6,) [N; M] at the first clamp, frame B
    warnings: list[str] = field(default_factory=list)  # outside the beam model (structure.validity)


def external_loads(
    structure: Structure,
    state: BeamState,
    extra: LoadModel | None = None,
    scale: float = 1.0,
    tangent: bool = True,
) -> tuple[NDArray, sp.spmatrix | None]:
    """Q_ext: the nodal loads in A at a state, the case's times ``scale`` plus ``extra(state)``,
    and their tangent d Q_ext / d q (``tangent`` False: None where no part has one)."""
    n = structure.n_dof
    if structure.loads:
        f, K = nodal_loads(structure, state)
    else:  # no case loads: nothing to assemble (an empty sparse matrix costs ~20 us)
        f, K = np.zeros(n), None
    if scale != 1.0:
        f, K = scale * f, None if K is None else scale * K
    if extra is not None:
        f2, K2 = extra(state)
        f = f + f2
        if K2 is not None:
            K = K2 if K is None else K + K2
    return f, sp.csr_matrix((n, n)) if K is None and tangent else K


def newton_step_solve(K: sp.spmatrix, r: NDArray) -> NDArray:
    """Solve K dq = -r with a sparse LU factorisation; raises if singular."""
    try:
        lu = spla.splu(sp.csc_matrix(K))
    except RuntimeError as exc:  # exactly singular
        raise ConvergenceError(f"singular tangent stiffness ({exc})") from exc
    dq = lu.solve(-r)
    if not np.all(np.isfinite(dq)):
        raise ConvergenceError("tangent stiffness is singular or ill-conditioned (non-finite step)")
    return dq


def solve_static(
    structure: Structure,
    extra_loads: LoadModel | None = None,
    n_load_steps: int = 1,
    tol_residual: float = 1e-9,
    tol_increment: float = 1e-10,
    max_iterations: int = 30,
    max_halvings: int = 12,
    initial: BeamState | None = None,
) -> StaticResult:
    """Equilibrium of the structure under its nodal loads (and ``extra_loads``).

    Convergence: the Newton increment ||dq|| <= tol_increment * (1 + ||q||) (lengths in m,
    rotations in rad) and the residual ||r_free|| <= tol_residual * max(||f_ext||, ||Q_stif||, 1)
    or, for stiff members, below the round-off floor 1e3 eps max|K| (1 + ||q||). Raises
    ConvergenceError with the residual history if the full load cannot be reached.
    """
    if structure.is_free:
        raise CaseError(
            "structure.clamped_nodes", [], "at least one clamped node for a static solution"
        )
    if n_load_steps < 1:
        raise CaseError("n_load_steps", n_load_steps, "an integer >= 1")
    free = free_dofs(structure)
    state = reference_state(structure) if initial is None else initial
    history: list[float] = []
    steps: list[float] = []
    lam, dlam = 0.0, 1.0 / n_load_steps
    total_iter = 0
    halvings = 0
    while lam < 1.0 - 1e-14:
        target = min(1.0, lam + dlam)
        trial, ok, it = state, False, 0
        for it in range(1, max_iterations + 1):  # noqa: B007 (it is read after the loop)
            f_ext, K_ext = external_loads(structure, trial, extra_loads)
            q_int = internal_forces(structure, trial)
            r = (q_int - target * f_ext)[free]
            scale = max(np.linalg.norm(target * f_ext[free]), np.linalg.norm(q_int[free]), 1.0)
            rn = float(np.linalg.norm(r))
            history.append(rn)
            if not np.isfinite(rn):
                break
            K = (tangent_stiffness(structure, trial) - target * K_ext)[free][:, free]
            # round-off floor of the residual: stiff terms (EA/L) times the size of the state
            size0 = 1.0 + float(np.linalg.norm(trial.as_vector(structure)))
            floor = 1e3 * np.finfo(float).eps * float(abs(K).max()) * size0
            try:
                dq_free = newton_step_solve(K, r)
            except ConvergenceError:
                break
            dq = np.zeros(structure.n_dof)
            dq[free] = dq_free
            trial = trial.updated(dq)
            inc = float(np.linalg.norm(dq_free))
            size = 1.0 + float(np.linalg.norm(trial.as_vector(structure)))
            if inc <= tol_increment * size and rn <= max(tol_residual * scale, floor):
                ok = True
                break
        total_iter += it
        if ok:
            state, lam = trial, target
            steps.append(lam)
            if it <= 6:
                dlam = min(2 * dlam, 1.0)
        else:
            halvings += 1
            if halvings > max_halvings:
                raise ConvergenceError(
                    f"static solution did not converge at load factor {target:.4g} "
                    f"(reached {lam:.4g}) after {halvings - 1} step halvings",
                    history,
                    load_factor=lam,
                    state=state,
                )
            dlam *= 0.5
    from flexwing.structure.validity import beam_strain_warnings

    f_ext, _ = external_loads(structure, state, extra_loads)
    clamp_A = clamp_loads(structure, state, f_ext)
    loads = sectional_loads(structure, state)
    return StaticResult(
        state=state,
        displacement_A=state.displacement(structure),
        rotation_crv=state.psi.copy(),
        sectional_loads=loads,
        converged=True,
        load_steps=steps,
        iterations=total_iter,
        residual_history=history,
        message=f"converged in {len(steps)} load steps, {total_iter} Newton iterations",
        clamp_loads_A=clamp_A,
        root_loads_B=root_section_loads(structure, clamp_A[0]),
        warnings=beam_strain_warnings(structure, state),
    )


def clamp_loads(structure: Structure, state: BeamState, f_ext: NDArray) -> NDArray:
    """Load [F; M] (n_clamped, 6) of the beam on each clamp, frame A, moment about the clamped
    node: minus the clamp's reaction Q_stif - f_ext at its DOFs (equilibrium of the whole
    beam, so it equals the applied total, not a section load inside an element)."""
    reaction = (internal_forces(structure, state) - f_ext).reshape(-1, 6)
    return -reaction[np.asarray(structure.clamped_nodes, dtype=int)]


def root_section_loads(structure: Structure, load_A: NDArray) -> NDArray:
    """Sectional [N; M] (6,) at the first clamp, frame B of the element at the clamp (the
    clamped section does not rotate): the clamp load with the sign of the section law (the
    part away from the clamp acting on it, N1 > 0 in tension)."""
    node = int(structure.clamped_nodes[0])
    e = int(np.nonzero((structure.elements == node).any(axis=1))[0][0])
    sign = 1.0 if structure.elements[e, 0] == node else -1.0  # cut normal along -e1 at node 2
    Lam0 = structure.frame_B[e]
    return sign * np.concatenate([Lam0.T @ load_A[:3], Lam0.T @ load_A[3:]])
