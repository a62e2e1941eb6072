"""Eigen-stability of the coupled discrete model restricted to the structural branches.

The eigenvalues z of the full discrete model x(k+1) = A x(k) whose eigenvector has a structural
part are exactly the roots of the n x n problem T(z) q = 0 (linear/assemble.py, frequency-domain
form). Each structural branch is followed in lambda = ln(z) / dt by Newton's method on

    T(lambda) v = 0,   c^H v = 1                                                    (N)

(derivative dT/dlambda by a one-sided difference of the analytic T, kept once the steps are
small: ``solve_roots``), continued in speed from the previous solution with a linear predictor
and step halving when the eigenvector changes (MAC) or Newton fails. Each branch starts at the
first speed whose time step resolves it (analysis/crossings.py) by a continuation in density
from its in-vacuo Newmark root (rho = 0), so every branch starts on its vibration mode and none
is dropped for the grid's lowest speed.
The one tracker of the clamped (analysis/flutter.py) and the free-flight (analysis/free_flight.py:
its elastic branches and its rigid-body roots) searches, crossings included (``branch_crossings``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from contextlib import AbstractContextManager
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from flexwing.analysis.crossings import (
    RESOLVED_OMEGA_DT,
    Crossing,
    Describe,
    bisect,
    branch_lambdas,
    find_crossings,
    mac,
)
from flexwing.linear.assemble import CoupledModel
from flexwing.linear.statespace import frequency_damping
from flexwing.progress import progress_bar
from flexwing.threads import blas_threads  # noqa: F401 (moved there; old imports work)


@dataclass
class BranchPoint:
    """One root of (N): lambda (1/s), structural eigenvector v (n,), Newton iterations."""

    lam: complex
    v: NDArray
    iterations: int
    converged: bool


def time_step(model: CoupledModel, V: float) -> float:
    """dt = ds / V of the model at speed V (a ScheduledModel's own model: its wake panel ds
    follows the equilibrium, as in its state space)."""
    at = getattr(model, "at", None)
    return (model if at is None else at(V)).dt(V)


DT_REFRESH = 1e-4  # relative: dT/dlambda re-evaluated while the last step was above this
CONTRACTION = 0.01  # steps shrinking at least this fast: the next one is the error left
MIN_MAC = 0.8  # a continuation step whose eigenvector MAC falls below this has jumped branch


def solve_roots(
    model: CoupledModel,
    V: float,
    rho: float,
    lams0: NDArray,
    vs0: list[NDArray],
    tol: float = 1e-10,
    max_iter: int = 25,
) -> list[BranchPoint]:
    """Newton on (N) from every (lam0, v0) at speed V and density rho, all roots together: each
    iteration evaluates T at lam of every unconverged root and, where the last step was above
    DT_REFRESH (relative), at lam + h for dT/dlambda (one-sided), in one batched call; below it
    the last dT is kept (a chord step: the error still falls by ~ DT_REFRESH an iteration, and
    the converged root is the same, T v = 0 to ``tol``: only the Jacobian is approximate).
    Converged when a step is below ``tol`` (relative) or, the steps contracting by
    CONTRACTION or faster, when the error it leaves (the step times the contraction, Newton's
    a posteriori estimate) is: one evaluation of T fewer a root."""
    dt = time_step(model, V)
    m = len(vs0)
    with np.errstate(all="ignore"):  # a non-finite guess stays NaN and ends not converged
        cs = [v / np.vdot(v, v) for v in vs0]
        vs = [v / np.vdot(c, v) for v, c in zip(vs0, cs, strict=True)]
    lams = np.array(lams0, dtype=complex)
    scale = np.maximum(np.abs(lams), 1.0)
    done: list[BranchPoint | None] = [None] * m
    last = np.full(m, np.inf)
    dTs: list[NDArray | None] = [None] * m
    for it in range(1, max_iter + 1):
        active = [k for k in range(m) if done[k] is None]
        if not active:
            break
        # dT at every root without one yet (a non-finite guess compares False with the
        # threshold and must still get its dT, so it ends as not converged, not as a crash)
        fresh = [k for k in active if dTs[k] is None or not last[k] <= DT_REFRESH * scale[k]]
        h = 1e-6 * scale[fresh]
        with np.errstate(all="ignore"):  # a diverging iterate ends as not converged
            zs = np.exp(np.concatenate([lams[active], lams[fresh] + h]) * dt)
            Ts = model.dynamic_matrices(zs, V, rho)
        Tl = Ts[: len(active)]
        at = {k: a for a, k in enumerate(active)}
        with np.errstate(all="ignore"):
            for f, k in enumerate(fresh):
                dTs[k] = (Ts[len(active) + f] - Tl[at[k]]) / h[f]
        steps = _newton_steps(Tl, np.array([dTs[k] for k in active]),
                              [vs[k] for k in active], [cs[k] for k in active])  # fmt: skip
        for a, k in enumerate(active):
            v, d = vs[k], steps[a]
            n = len(v)
            if d is None:  # singular Jacobian
                done[k] = BranchPoint(lams[k], v, it, False)
                continue
            vs[k] = v + d[:n]
            lams[k] += d[n]
            rate = abs(d[n]) / last[k] if np.isfinite(last[k]) else np.inf  # 1st: no rate
            last[k] = abs(d[n])
            if not np.isfinite(lams[k]):
                done[k] = BranchPoint(lams[k], vs[k], it, False)
            elif last[k] <= tol * scale[k] or (it > 6 and last[k] <= 1e2 * tol * scale[k]) \
                    or (rate <= CONTRACTION and rate * last[k] <= tol * scale[k]):  # fmt: skip
                # (the second test: the round-off floor of large wake delays; the third: the
                # error left after this step, its size times the contraction of the last two)
                done[k] = BranchPoint(complex(lams[k]), vs[k], it, True)
    return [
        p if p is not None else BranchPoint(complex(lams[k]), vs[k], max_iter,
                                            bool(last[k] <= 1e3 * tol * scale[k]))
        for k, p in enumerate(done)
    ]  # fmt: skip


def _newton_steps(Tl: NDArray, dT: NDArray, vs: list[NDArray], cs: list[NDArray]) -> list:
    """Newton steps (dv, dlambda) of (N) for every root, one stacked solve: ``Tl`` T at lam and
    ``dT`` dT/dlambda of the ``na`` roots (na, n, n); None where J is singular."""
    na = len(vs)
    Tl = np.asarray(Tl)
    n = Tl.shape[1]
    V, C = np.array(vs), np.array(cs)
    J = np.zeros((na, n + 1, n + 1), dtype=complex)
    J[:, :n, :n] = Tl
    J[:, :n, n] = np.einsum("aij,aj->ai", dT, V)
    J[:, n, :n] = C.conj()
    r = np.concatenate([np.einsum("aij,aj->ai", Tl, V),
                        np.einsum("ai,ai->a", C.conj(), V)[:, None] - 1.0], axis=1)  # fmt: skip
    try:
        return list(np.linalg.solve(J, -r[:, :, None])[:, :, 0])
    except np.linalg.LinAlgError:  # one singular J: solve them one by one
        out = []
        for a in range(na):
            try:
                out.append(np.linalg.solve(J[a], -r[a]))
            except np.linalg.LinAlgError:
                out.append(None)
        return out


def solve_root(
    model: CoupledModel,
    V: float,
    rho: float,
    lam0: complex,
    v0: NDArray,
    tol: float = 1e-10,
    max_iter: int = 25,
) -> BranchPoint:
    """Newton on (N) from (lam0, v0) at speed V and density rho."""
    return solve_roots(model, V, rho, np.array([lam0]), [v0], tol, max_iter)[0]


def invacuo_modes(model: CoupledModel) -> tuple[NDArray, NDArray]:
    """Angular frequencies (rad/s, ascending) and vectors of the structural modes without
    aerodynamics: the eigenpairs of M^-1 K."""
    b = model.beam
    w, vec = np.linalg.eig(np.linalg.solve(b.M, b.K))
    order = np.argsort(w.real)
    return np.sqrt(np.maximum(w.real[order], 0.0)), vec[:, order]


def invacuo_roots(model: CoupledModel, V: float, modes: Sequence[int]) -> list[BranchPoint]:
    """The Newmark roots without aerodynamics (rho = 0), upper half plane, of the modes
    ``modes`` (indices in ascending frequency)."""
    omega, vec = invacuo_modes(model)
    return solve_roots(model, V, 0.0, 1j * omega[modes], [vec[:, j].astype(complex) for j in modes])


def start_branches(
    model: CoupledModel, V: float, rho: float, pts: list[BranchPoint], steps: int = 8
) -> list[BranchPoint]:
    """Structural branches at (V, rho) by continuation in density from their in-vacuo roots
    ``pts`` (rho = 0)."""
    for r in np.linspace(0.0, rho, steps + 1)[1:]:
        pts = solve_roots(model, V, r, np.array([p.lam for p in pts]), [p.v for p in pts])
    return pts


def accepted(p0: BranchPoint, p1: BranchPoint) -> bool:
    """A continuation step is accepted when Newton converged, the eigenvector did not jump
    (MAC >= MIN_MAC) and the root moved by less than a quarter of its modulus."""
    return (
        p1.converged
        and mac(p0.v, p1.v) >= MIN_MAC
        and abs(p1.lam - p0.lam) <= 0.25 * max(abs(p0.lam), 1.0)
    )


def continue_root(
    model: CoupledModel,
    rho: float,
    V0: float,
    p0: BranchPoint,
    V1: float,
    slope: complex = 0.0,
    depth: int = 5,
) -> BranchPoint:
    """The branch through (V0, p0) at V1: predictor lam0 + slope (V1 - V0), Newton, and
    step halving while the step is not ``accepted`` (at most ``depth`` halvings)."""
    guess = p0.lam + slope * (V1 - V0)
    p1 = solve_root(model, V1, rho, guess, p0.v)
    if accepted(p0, p1) or depth == 0:
        return p1
    Vm = 0.5 * (V0 + V1)
    pm = continue_root(model, rho, V0, p0, Vm, slope, depth - 1)
    s = (pm.lam - p0.lam) / (Vm - V0)
    return continue_root(model, rho, Vm, pm, V1, s, depth - 1)


def continue_branches(
    model: CoupledModel,
    rho: float,
    V0: float,
    pts: list[BranchPoint],
    V1: float,
    slopes: list[complex],
    halve: bool = True,
) -> list[BranchPoint]:
    """Every branch through (V0, pts) at V1: one batched Newton from the linear predictors
    lam + slope (V1 - V0); a root that fails or jumps (``_accept``) is continued alone with step
    halving (``continue_root``), or with ``halve=False`` left as Newton ended (the caller looks
    for it afresh)."""
    guess = np.array([p.lam + s * (V1 - V0) for p, s in zip(pts, slopes, strict=True)])
    roots = solve_roots(model, V1, rho, guess, [p.v for p in pts])
    return [
        q if not halve or accepted(p, q)
        else continue_root(model, rho, V0, p, V1, s)
        for p, q, s in zip(pts, roots, slopes, strict=True)
    ]  # fmt: skip


def quadratic_slope(slope: complex, curvature: complex, V1: float, Vm: float) -> complex:
    """d lambda / dV of the predictor from V0 to V1 along the parabola through the last three
    roots at V-2 < Vm < V0: lambda(V1) = lambda_0 + slope (V1 - V0) + curvature (V1 - V0)
    (V1 - Vm), ``slope`` and ``curvature`` their first and second divided differences (Newton's
    form). Its error is third order in the speed step: Newton then needs one step fewer."""
    return slope + curvature * (V1 - Vm)


def speed_progress(show: bool, what: str, total: int) -> AbstractContextManager:
    """A tick a speed of the search: a transient progress bar on stderr (``show``) or nothing."""
    return progress_bar(show, what, total, transient=True)


Invacuo = Callable[[float, list[int]], list[BranchPoint]]  # (V, branches) -> rho = 0 roots


def track_branches(
    model: CoupledModel,
    speeds: NDArray,
    rho: float,
    progress=None,
    invacuo: tuple[NDArray, Invacuo] | None = None,
    each_speed: Callable[[int, list[BranchPoint | None]], None] | None = None,
) -> tuple[NDArray, list[list[BranchPoint | None]]]:
    """Every structural branch at every speed: lambda (n_speeds, n_branches) and the points.
    A branch starts, by continuation in density from its in-vacuo root, at the first speed whose
    time step resolves it (omega dt <= RESOLVED_OMEGA_DT, analysis/crossings.py); before that its
    lambda is NaN and its point None, whatever the lowest speed of the grid. ``invacuo``: the
    branches' in-vacuo angular frequencies and their rho = 0 roots at a speed (default: the
    modes of M^-1 K, ``invacuo_roots``; a free aircraft gives its elastic branches).
    ``each_speed(i, points)``: called with the points at every speed, while its model is hot."""
    speeds = np.asarray(speeds, float)
    if invacuo is None:
        omega = invacuo_modes(model)[0]
        invacuo = (omega, lambda V, modes: invacuo_roots(model, V, modes))
    omega, roots_at_rest = invacuo
    nb = len(omega)
    pts: list[BranchPoint | None] = [None] * nb
    slopes: list[complex] = [0.0] * nb
    curvatures: list[complex] = [0.0] * nb  # second divided differences (``quadratic_slope``)
    history: list[list[BranchPoint | None]] = []
    for i, V1 in enumerate(speeds):
        live = [j for j in range(nb) if pts[j] is not None]
        new = list(pts)
        if live and i > 0:
            V0 = speeds[i - 1]
            Vm = speeds[i - 2] if i > 1 else V0
            guess = [quadratic_slope(slopes[j], curvatures[j], V1, Vm) for j in live]
            cont = continue_branches(model, rho, V0, [pts[j] for j in live], V1, guess)
            for j, q in zip(live, cont, strict=True):
                s = (q.lam - pts[j].lam) / (V1 - V0)
                curvatures[j] = (s - slopes[j]) / (V1 - Vm) if i > 1 and slopes[j] else 0.0
                slopes[j] = s
                new[j] = q
        dt = time_step(model, V1)
        born = [j for j in range(nb) if pts[j] is None and omega[j] * dt <= RESOLVED_OMEGA_DT]
        if born:
            start = start_branches(model, V1, rho, roots_at_rest(V1, born))
            for j, p in zip(born, start, strict=True):
                new[j] = p
        pts = new
        history.append(list(pts))
        if each_speed is not None:
            each_speed(i, list(pts))
        if progress is not None and i > 0:
            progress()
    return branch_lambdas(history, nb), history


def branch_crossings(
    model: CoupledModel,
    speeds: NDArray,
    rho: float,
    history: list[list[BranchPoint | None]],
    known: NDArray,
    unstable: Callable[[complex], bool],
    describe: Describe,
    tol_ms: float,
    make: type[Crossing],
    refine: Callable = bisect,
) -> list[Crossing]:
    """Every crossing of the tracked branches (analysis/crossings.py ``find_crossings``), each
    probed speed of ``refine`` continued by Newton from the known side (``continue_root``)."""

    def root_at(j: int, Va: float, pa: BranchPoint, Vb: float) -> BranchPoint:
        return continue_root(model, rho, Va, pa, Vb)

    return find_crossings(speeds, history, known, unstable, root_at, describe, tol_ms, make, refine)


def model_parameters(aircraft, model: CoupledModel, wake_chords: float, alpha: float,
                     gamma_dot_order: int, **extra) -> dict:  # fmt: skip
    """The case's parameters and the coupled model's, for a stability result's JSON."""
    return {
        **aircraft.parameters,
        "n_modes": model.n,
        "wake_chords": wake_chords,
        "newmark_alpha": alpha,
        "alpha": alpha,  # deprecated alias of newmark_alpha (kept for one release)
        "gamma_dot_order": gamma_dot_order,
        "n_bound_rings": model.uvlm.n_rings,
        "n_wake_rings": model.uvlm.n_wake,
        **extra,
    }


def damping(lam: NDArray) -> NDArray:
    """Damping ratio -Re lambda / |lambda|."""
    return frequency_damping(lam)[1]


def participation(v: NDArray, beam) -> NDArray:
    """Share of every structural coordinate in an eigenvector: |v_j|^2 M_jj / sum (modal: the
    kinetic-energy share of each vibration mode)."""
    w = np.abs(v) ** 2 * np.real(np.diag(beam.M))
    return w / w.sum()
