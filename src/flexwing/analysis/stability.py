"""Eigen-stability of the coupled discrete model restricted to the structural branches.

The eigenvalues z of the full discrete model x(k+1) = A x(k) whose eigenvector has a structural
part are exactly the roots of the n x n problem T(z) q = 0 (linear/assemble.py, frequency-domain
form). Each structural branch is followed in lambda = ln(z) / dt by Newton's method on

    T(lambda) v = 0,   c^H v = 1                                                    (N)

(derivative dT/dlambda by central differences of the analytic T), continued in speed from the
previous solution with a linear predictor and step halving when the eigenvector changes (MAC)
or Newton fails. The first speed is reached by a continuation in density from the in-vacuo
Newmark roots (rho = 0), so every branch starts on its vibration mode.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from flexwing.linear.assemble import CoupledModel
from flexwing.linear.statespace import frequency_damping


@dataclass
class BranchPoint:
    """One root of (N): lambda (1/s), structural eigenvector v (n,), Newton iterations."""

    lam: complex
    v: NDArray
    iterations: int
    converged: bool


def mac(a: NDArray, b: NDArray) -> float:
    """Modal assurance criterion |a^H b|^2 / (|a|^2 |b|^2)."""
    return float(abs(np.vdot(a, b)) ** 2 / (np.vdot(a, a).real * np.vdot(b, b).real))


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
    dt = model.dt(V)
    n = len(v0)
    c = v0 / np.vdot(v0, v0)
    v = v0 / np.vdot(c, v0)
    lam = complex(lam0)
    scale = max(abs(lam), 1.0)

    for it in range(1, max_iter + 1):
        h = 1e-6 * scale
        Tl, Tp, Tm = model.dynamic_matrices(np.exp(np.array([lam, lam + h, lam - h]) * dt), V, rho)
        dT = (Tp - Tm) / (2 * h)
        J = np.zeros((n + 1, n + 1), dtype=complex)
        J[:n, :n] = Tl
        J[:n, n] = dT @ v
        J[n, :n] = c.conj()
        r = np.concatenate([Tl @ v, [np.vdot(c, v) - 1.0]])
        try:
            d = np.linalg.solve(J, -r)
        except np.linalg.LinAlgError:
            return BranchPoint(lam, v, it, False)
        v = v + d[:n]
        lam = lam + d[n]
        if not np.isfinite(lam):
            return BranchPoint(lam, v, it, False)
        if abs(d[n]) <= tol * scale:
            return BranchPoint(lam, v, it, True)
        if it > 4 and abs(d[n]) <= 1e3 * tol * scale:  # round-off floor of large wake delays
            last = abs(d[n])
            if it > 6 and last <= 1e2 * tol * scale:
                return BranchPoint(lam, v, it, True)
    return BranchPoint(lam, v, max_iter, abs(d[n]) <= 1e3 * tol * scale)


def invacuo_roots(model: CoupledModel, V: float, max_hz: float | None = None) -> list[BranchPoint]:
    """The Newmark roots without aerodynamics (rho = 0), upper half plane, of every mode below
    ``max_hz``."""
    b = model.beam
    w, vec = np.linalg.eig(np.linalg.solve(b.M, b.K))
    order = np.argsort(w.real)
    if max_hz is not None:
        order = [j for j in order if np.sqrt(max(w[j].real, 0.0)) / (2 * np.pi) <= max_hz]
    out = []
    for j in order:
        om = np.sqrt(max(w[j].real, 0.0))
        out.append(solve_root(model, V, 0.0, 1j * om, vec[:, j].astype(complex)))
    return out


def start_branches(
    model: CoupledModel, V: float, rho: float, steps: int = 8, max_hz: float | None = None
) -> list[BranchPoint]:
    """Structural branches at (V, rho) by continuation in density from rho = 0."""
    pts = invacuo_roots(model, V, max_hz)
    for r in np.linspace(0.0, rho, steps + 1)[1:]:
        pts = [solve_root(model, V, r, p.lam, p.v) for p in pts]
    return pts


def continue_root(
    model: CoupledModel,
    rho: float,
    V0: float,
    p0: BranchPoint,
    V1: float,
    slope: complex = 0.0,
    min_mac: float = 0.8,
    depth: int = 5,
) -> BranchPoint:
    """The branch through (V0, p0) at V1: predictor lam0 + slope (V1 - V0), Newton, and
    step halving while Newton fails, the eigenvector jumps (MAC < min_mac) or the root moves
    by more than a quarter of its modulus."""
    guess = p0.lam + slope * (V1 - V0)
    p1 = solve_root(model, V1, rho, guess, p0.v)
    ok = (
        p1.converged
        and mac(p0.v, p1.v) >= min_mac
        and abs(p1.lam - p0.lam) <= 0.25 * max(abs(p0.lam), 1.0)
    )
    if ok or depth == 0:
        return p1
    Vm = 0.5 * (V0 + V1)
    pm = continue_root(model, rho, V0, p0, Vm, slope, min_mac, depth - 1)
    s = (pm.lam - p0.lam) / (Vm - V0)
    return continue_root(model, rho, Vm, pm, V1, s, min_mac, depth - 1)


def track_branches(
    model: CoupledModel,
    speeds: NDArray,
    rho: float,
    progress=None,
    max_hz: float | None = None,
) -> tuple[NDArray, list[list[BranchPoint]]]:
    """The structural branches (in-vacuo frequency below ``max_hz``, default an eighth of the
    sampling rate 1 / dt at the lowest speed, where a discrete root is still resolved) at every
    speed: lambda (n_speeds, n_branches) and the branch points. All modes stay in the model."""
    speeds = np.asarray(speeds, float)
    if max_hz is None:
        max_hz = 0.125 / model.dt(speeds[0])
    pts = start_branches(model, speeds[0], rho, max_hz=max_hz)
    history = [pts]
    slopes = [0.0] * len(pts)
    for i in range(1, len(speeds)):
        new = [
            continue_root(model, rho, speeds[i - 1], p, speeds[i], s)
            for p, s in zip(pts, slopes, strict=True)
        ]
        slopes = [
            (q.lam - p.lam) / (speeds[i] - speeds[i - 1]) for p, q in zip(pts, new, strict=True)
        ]
        pts = new
        history.append(pts)
        if progress is not None:
            progress()
    lam = np.array([[p.lam for p in row] for row in history])
    return lam, history


def damping(lam: NDArray) -> NDArray:
    """Damping ratio -Re lambda / |lambda|."""
    return frequency_damping(lam)[1]


def participation(v: NDArray, beam) -> NDArray:
    """Share of every structural coordinate in an eigenvector: |v_j|^2 M_jj / sum (modal: the
    kinetic-energy share of each vibration mode)."""
    w = np.abs(v) ** 2 * np.real(np.diag(beam.M))
    return w / w.sum()
