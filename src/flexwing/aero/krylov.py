"""Right-preconditioned GMRES (Saad & Schultz 1986) for the dense influence systems of the VLM.

The steady AIC of a large lattice is well conditioned (about 50 for a 16 x 128 wing): GMRES
with a block-Jacobi preconditioner on groups of spanwise strips converges in about 20 products
with A, against the O(R^3) of an LU factorisation. Right preconditioning keeps the residual
GMRES minimises the true one, ||b - A x|| / ||b||, which is checked once more at the end.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import scipy.linalg
import scipy.linalg.lapack
from numpy.typing import NDArray

from flexwing.errors import ConvergenceError


def gmres(
    matvec: Callable[[NDArray], NDArray],
    b: NDArray,
    precond: Callable[[NDArray], NDArray],
    rtol: float,
    max_iter: int,
) -> tuple[NDArray, list[float]]:
    """x with ||b - A x|| <= rtol ||b|| (A x = ``matvec(x)``, x = M y, M = ``precond``), and the
    relative residual after each iteration; ConvergenceError (with the history) if max_iter
    iterations do not reach rtol. Arnoldi by classical Gram-Schmidt, twice (CGS2: orthogonal to
    round-off with matrix-vector products), Givens rotations for the least-squares problem."""
    b = np.asarray(b, dtype=np.float64)
    norm_b = float(np.linalg.norm(b))
    if norm_b == 0.0:
        return np.zeros_like(b), [0.0]
    Q = np.empty((max_iter + 1, len(b)))
    H = np.zeros((max_iter + 1, max_iter))
    cs, sn = np.zeros(max_iter), np.zeros(max_iter)
    g = np.zeros(max_iter + 1)
    g[0] = norm_b
    Q[0] = b / norm_b
    history = [1.0]
    k = 0
    while k < max_iter:
        w = matvec(precond(Q[k]))
        for _ in range(2):  # CGS2
            h = Q[: k + 1] @ w
            w -= h @ Q[: k + 1]
            H[: k + 1, k] += h
        H[k + 1, k] = np.linalg.norm(w)
        Q[k + 1] = w / H[k + 1, k] if H[k + 1, k] > 0.0 else 0.0
        for j in range(k):  # the earlier rotations on the new column
            hj, hj1 = H[j, k], H[j + 1, k]
            H[j, k], H[j + 1, k] = cs[j] * hj + sn[j] * hj1, -sn[j] * hj + cs[j] * hj1
        r = np.hypot(H[k, k], H[k + 1, k])
        cs[k], sn[k] = H[k, k] / r, H[k + 1, k] / r
        H[k, k], H[k + 1, k] = r, 0.0
        g[k + 1], g[k] = -sn[k] * g[k], cs[k] * g[k]
        k += 1
        history.append(abs(g[k]) / norm_b)
        if history[-1] <= rtol:
            break
    y = scipy.linalg.solve_triangular(H[:k, :k], g[:k])
    x = precond(y @ Q[:k])
    true = float(np.linalg.norm(b - matvec(x))) / norm_b
    if true > rtol:
        raise ConvergenceError(
            f"GMRES: relative residual {true:.3e} after {k} iterations; expected <= {rtol:.1e}",
            history + [true],
        )
    return x, history


def block_jacobi(blocks: Sequence[tuple[NDArray, NDArray]]) -> Callable[[NDArray], NDArray]:
    """M v: the LU solves of the diagonal blocks (indices idx, the matrix A[idx, idx]) of each
    index group (LAPACK getrf/getrs called directly: scipy's checking wrappers cost more than a
    256-block solve)."""
    lus = []
    for idx, block in blocks:
        lu, piv, info = scipy.linalg.lapack.dgetrf(block)
        if info != 0:
            raise ValueError(f"block_jacobi: diagonal block of {len(idx)} unknowns is singular")
        lus.append((idx, lu, piv))

    def apply(v: NDArray) -> NDArray:
        out = np.empty_like(v)
        for idx, lu, piv in lus:
            out[idx] = scipy.linalg.lapack.dgetrs(lu, piv, v[idx])[0]
        return out

    return apply
