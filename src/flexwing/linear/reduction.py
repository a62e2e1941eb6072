"""Optional model reduction of a stable discrete state-space model: square-root balanced
truncation (Moore 1981; Laub et al. 1987), with its a-priori error bound.

For x(k+1) = A x + B u, y = C x + D u with |z_i(A)| < 1 the Gramians solve the discrete
Lyapunov equations

    P = A P A^T + B B^T,     Q = A^T Q A + C^T C,

P = L_P L_P^T and Q = L_Q L_Q^T (Cholesky, from symmetric eigen-decompositions so that
semi-definite Gramians are allowed); the SVD L_Q^T L_P = U S V^T gives the Hankel singular values
sigma = diag(S) and the balancing projections T_r = L_P V_r S_r^-1/2, W_r = L_Q U_r S_r^-1/2
(W_r^T T_r = I). The reduced model (W_r^T A T_r, W_r^T B, C T_r, D) keeps the r largest sigma;
its H-infinity error is at most 2 sum of the discarded sigma. Nothing is reduced silently: the
caller asks for it and receives the bound and the singular values.

Dense O(N^3): meant for models up to a few thousand states (the aerodynamic states of a
coarse-to-medium lattice). Unstable or neutral models (free flight with its rigid-body roots)
must be split first (reduce the stable part); ``balanced_truncation`` refuses them.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from flexwing.errors import CaseError
from flexwing.linear.statespace import DiscreteStateSpace


@dataclass
class ReducedModel:
    """The reduced model, the Hankel singular values of the full one and the error bound."""

    model: DiscreteStateSpace
    hankel_singular_values: NDArray
    error_bound: float
    T: NDArray  # (N, r): x ~ T x_r
    W: NDArray  # (N, r): x_r = W^T x


def _factor(G: NDArray) -> NDArray:
    """L with G = L L^T for a symmetric positive semi-definite G."""
    w, V = np.linalg.eigh(0.5 * (G + G.T))
    return V * np.sqrt(np.clip(w, 0.0, None))


def balanced_truncation(
    ss: DiscreteStateSpace, order: int | None = None, tol: float | None = None
) -> ReducedModel:
    """Balanced truncation to ``order`` states, or to the fewest states whose error bound is
    below ``tol`` relative to the largest Hankel singular value (module docstring)."""
    rho = float(np.max(np.abs(np.linalg.eigvals(ss.A))))
    if not rho < 1.0:
        raise CaseError(
            "state-space model", f"spectral radius {rho:.6g}", "a stable model (|z| < 1)"
        )
    P = scipy.linalg.solve_discrete_lyapunov(ss.A, ss.B @ ss.B.T)
    Q = scipy.linalg.solve_discrete_lyapunov(ss.A.T, ss.C.T @ ss.C)
    LP, LQ = _factor(P), _factor(Q)
    U, s, Vt = np.linalg.svd(LQ.T @ LP)
    tail = 2.0 * np.concatenate([np.cumsum(s[::-1])[::-1][1:], [0.0]])  # bound if r = i + 1
    if order is None:
        if tol is None:
            raise CaseError("order, tol", (order, tol), "a number of states or a tolerance")
        order = int(np.argmax(tail <= tol * s[0])) + 1
    if not 1 <= order <= len(s) or s[order - 1] <= 0.0:
        raise CaseError("order", order, f"1..{int(np.sum(s > 0))} (non-zero Hankel values)")
    r = int(order)
    Sr = 1.0 / np.sqrt(s[:r])
    T = LP @ Vt[:r].T * Sr
    W = LQ @ U[:, :r] * Sr
    red = replace(
        ss,
        A=W.T @ ss.A @ T,
        B=W.T @ ss.B,
        C=ss.C @ T,
        state_names=[f"balanced_{i}" for i in range(r)],
        info={**ss.info, "reduced_from": ss.n_states, "method": "balanced truncation"},
    )
    return ReducedModel(red, s, float(tail[r - 1]), T, W)
