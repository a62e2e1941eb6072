"""Closed-form tangent of the two-noded mid-point geometrically-exact beam element.

Exact linearisation of ``element.element_forces`` (the Crisfield & Jelenic 1999 objective
interpolation, one-point rule), derived here; the rotation identities are those of
Geradin & Cardona, *Flexible Multibody Dynamics*, Wiley 2001, ch. 4 (spatial tangent T,
T(-psi) = T(psi)^T, E^T T(phi/2) = T(phi/2)^T,
delta exp(psi^) v = -(exp(psi^) v)^ T(psi) delta psi).

Notation (all local quantities in the frame of node 1, R1): Lam = Lam0, L = L0, S = [[S11, S12],
[S21, S22]], E = exp(phi^/2), Th = T(phi/2), Ti = T(phi)^-1, e = E^T d, h = g x d, and
a_i = R1^T dtheta_i the node spins seen in frame R1.

(1) Kinematics (delta R_i = dtheta_i^ R_i):
    delta d   = R1^T (dx2 - dx1) + d^ a1,        delta phi = Ti (a2 - a1).
(2) Strains:
    delta gamma = Gd delta d + Gp delta phi,     Gd = Lam^T E^T / L,   Gp = Lam^T e^ Th^T / (2 L)
    delta kappa = Kp delta phi,                  Kp = Lam^T / L
    delta N = Nd delta d + Np delta phi,         Nd = S11 Gd,  Np = S11 Gp + S12 Kp
    delta M = Md delta d + Mp delta phi,         Md = S21 Gd,  Mp = S21 Gp + S22 Kp
(3) Local forces F = (-g, h - ql, g, ql), ql = Ti^T p, as functions of (d, phi):
    gd = E Lam Nd,                       gp = E Lam Np - g^ Th / 2
    hd = g^ - d^ gd,                     hp = -d^ gp
    pd = Lam Md + Th^T hd / 2,           pp = Lam Mp + Th^T hp / 2 + D[T^T](phi/2; h) / 4
    qd = Ti^T pd,                        qp = Ti^T pp + D[T^-T](phi; p)
    F_d = (-gd, hd - qd, gd, qd),        F_p = (-gp, hp - qp, gp, qp)          (12 x 3 each)
  where D[X](psi; v) = d(X(psi) v)/d psi (3 x 3), see ``_dTt`` and ``_dTinvt``.
(4) Global tangent, f = blockdiag(R1) F and delta R1 = dtheta1^ R1:
    A = [ -F_d | F_d d^ - F_p Ti - [F_k^]_k | F_d | F_p Ti ]                  (12 x 12)
    K = blockdiag(R1, R1, R1, R1) A blockdiag(R1, R1, R1, R1)^T
  [F_k^]_k stacks the skew matrices of the four 3-blocks of F (the rotation of R1 itself).
  Row x1 = -row x2 and column dx1 = -column dx2, so only 9 distinct 3x3 blocks are computed.

Tangent-operator derivatives, psi = t n, v fixed (a, b, c as in ``rotations``):
    T^T v    = v + a v^ psi + b (psi (psi.v) - t^2 v)
    T^-T v   = v - v^ psi / 2 + c (psi (psi.v) - t^2 v)
    D[T^T]   = a v^ + a' (v^ psi) psi^T + b W + b' (psi (psi.v) - t^2 v) psi^T
    D[T^-T]  = -v^ / 2 + c W + c' (psi (psi.v) - t^2 v) psi^T
    W = psi v^T + (psi.v) I - 2 v psi^T,   x' = (dx/dt) / t:
    a' = (sin t / t - 2 a) / t^2,   b' = (a - 3 b) / t^2,
    c' = 1/(2 t^2 (1 - cos t)) + (1 + cos t)/(2 t^3 sin t) - 2/t^4,
  with Taylor series in t^2 for t < 0.5 (the closed forms cancel as 1/t^4); c = 1/t^2 -
  cot(t/2)/(2 t) is used in the regular cot form (same value).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from flexwing.model.parts import skew
from flexwing.structure.rotations import crv_to_rot, rot_to_crv, tangent, tangent_inv

_SERIES_T2 = 0.25  # t^2 below which the coefficients use their Taylor series in t^2
_N_SERIES = 9  # terms kept: the remainder at t = 0.5 is below 1e-17 relative

# |B_2m| for m = 1..9 (Bernoulli numbers), for the series of c = sum |B_2m+2| t^2m / (2m+2)!
_BERNOULLI_ABS = (1 / 6, 1 / 30, 1 / 42, 1 / 30, 5 / 66, 691 / 2730, 7 / 6, 3617 / 510, 43867 / 798)
_A_SER = np.array([(-1) ** k / math.factorial(2 * k + 2) for k in range(_N_SERIES + 1)])
_B_SER = np.array([(-1) ** k / math.factorial(2 * k + 3) for k in range(_N_SERIES + 1)])
_C_SER = np.array([_BERNOULLI_ABS[m] / math.factorial(2 * m + 2) for m in range(_N_SERIES)] + [0.0])


# full 4 x 4 block layout (x1, theta1, x2, theta2) from the distinct blocks, sign -1 on x1
_ROW_MAP = (0, 1, 0, 2)  # rows x1, theta1, x2, theta2 <- (g, h - ql, ql)
_COL_MAP = (1, 0, 1, 2)  # columns dx1, a1, dx2, a2 <- (a1, dx2, a2)


def _series_derivative(coef: NDArray) -> NDArray:
    """(dx/dt)/t = 2 dx/d(t^2) of x = sum coef_k t^2k, as ascending coefficients in t^2."""
    k = np.arange(1, len(coef))
    return 2.0 * k * coef[1:]


_A1_SER, _B1_SER, _C1_SER = (_series_derivative(c) for c in (_A_SER, _B_SER, _C_SER))
# the six series as rows (zero-padded), for the compiled tangent (element_kernels)
SERIES = np.zeros((6, len(_A_SER)))
for _k, _c in enumerate((_A_SER, _B_SER, _C_SER, _A1_SER, _B1_SER, _C1_SER)):
    SERIES[_k, : len(_c)] = _c


def _coefficients(t2: NDArray) -> tuple[NDArray, ...]:
    """Eq. (T^T v, T^-T v, D[.]): a, b, c and a', b', c' as functions of t^2 (module docstring)."""
    t2 = np.asarray(t2, dtype=float)
    small = t2 < _SERIES_T2
    ts2 = np.where(small, 1.0, t2)
    t = np.sqrt(ts2)
    sh, ch = np.sin(0.5 * t), np.cos(0.5 * t)
    sinc = 2.0 * sh * ch / t
    omc = 2.0 * sh * sh  # 1 - cos t without cancellation
    a = omc / ts2
    b = (1.0 - sinc) / ts2
    c = 1.0 / ts2 - ch / (2.0 * t * sh)  # 1/t^2 - cot(t/2)/(2t), regular up to t < 2 pi
    a1 = (sinc - 2.0 * a) / ts2
    b1 = (a - 3.0 * b) / ts2
    c1 = 1.0 / (2.0 * ts2 * omc) + ch / (2.0 * ts2 * t * sh) - 2.0 / (ts2 * ts2)
    pv = np.polynomial.polynomial.polyval
    closed = (a, b, c, a1, b1, c1)
    series = (_A_SER, _B_SER, _C_SER, _A1_SER, _B1_SER, _C1_SER)
    return tuple(np.where(small, pv(t2, ser), x) for x, ser in zip(closed, series, strict=True))


def _dTt(psi: NDArray, v: NDArray) -> NDArray:
    """Eq. D[T^T](psi; v) = d(T(psi)^T v)/d psi, (..., 3, 3)."""
    t2 = np.einsum("...i,...i->...", psi, psi)
    a, b, _, a1, b1, _ = _coefficients(t2)
    pv = np.einsum("...i,...i->...", psi, v)
    V = skew(v)
    Vpsi = np.einsum("...ij,...j->...i", V, psi)
    r = psi * pv[..., None] - v * t2[..., None]
    W = _w_matrix(psi, v, pv)
    return (
        a[..., None, None] * V
        + a1[..., None, None] * (Vpsi[..., :, None] * psi[..., None, :])
        + b[..., None, None] * W
        + b1[..., None, None] * (r[..., :, None] * psi[..., None, :])
    )


def _dTinvt(psi: NDArray, v: NDArray) -> NDArray:
    """Eq. D[T^-T](psi; v) = d(T(psi)^-T v)/d psi, (..., 3, 3)."""
    t2 = np.einsum("...i,...i->...", psi, psi)
    _, _, c, _, _, c1 = _coefficients(t2)
    pv = np.einsum("...i,...i->...", psi, v)
    r = psi * pv[..., None] - v * t2[..., None]
    W = _w_matrix(psi, v, pv)
    return (
        -0.5 * skew(v)
        + c[..., None, None] * W
        + c1[..., None, None] * (r[..., :, None] * psi[..., None, :])
    )


def _w_matrix(psi: NDArray, v: NDArray, pv: NDArray) -> NDArray:
    """Eq. W = d(psi (psi.v) - t^2 v)/d psi = psi v^T + (psi.v) I - 2 v psi^T."""
    eye = np.eye(3)
    return (
        psi[..., :, None] * v[..., None, :]
        + pv[..., None, None] * eye
        - 2.0 * v[..., :, None] * psi[..., None, :]
    )


def _mv(A: NDArray, x: NDArray) -> NDArray:
    """A x over leading axes."""
    return np.einsum("...ij,...j->...i", A, x)


def _T(A: NDArray) -> NDArray:
    """A^T over leading axes."""
    return np.swapaxes(A, -1, -2)


def element_tangent_analytic(
    x1: NDArray, x2: NDArray, R1: NDArray, R2: NDArray, Lam0: NDArray, L0: NDArray, S: NDArray
) -> NDArray:
    """Closed-form element tangent K = d f / d q (E, 12, 12), q = (x1, theta1, x2, theta2) with
    spin variations (delta R = dtheta^ R); eqs. (1)-(4) of the module docstring."""
    L = np.asarray(L0, dtype=np.result_type(L0, float))[..., None, None]  # complex: a step in L0
    Lam = Lam0
    LamT = _T(Lam)
    # --- state (as element_forces) ---
    phi = rot_to_crv(_T(R1) @ R2)
    E = crv_to_rot(0.5 * phi)
    ET = _T(E)
    d = np.einsum("...ji,...j->...i", R1, x2 - x1)
    e = _mv(ET, d)
    gamma = _mv(LamT, e) / L[..., 0] - np.array([1.0, 0.0, 0.0])
    kappa = _mv(LamT, phi) / L[..., 0]
    stress = _mv(S, np.concatenate([gamma, kappa], axis=-1))
    N, M = stress[..., :3], stress[..., 3:]
    ELam = E @ Lam
    g = _mv(ELam, N)
    h = np.cross(g, d)
    Th = tangent(0.5 * phi)
    ThT = _T(Th)
    p = _mv(Lam, M) + 0.5 * _mv(ThT, h)
    Ti = tangent_inv(phi)
    TiT = _T(Ti)
    ql = _mv(TiT, p)
    # --- (2) strain and stress variations ---
    Gd = LamT @ ET / L
    Gp = LamT @ skew(e) @ ThT / (2.0 * L)
    Kp = LamT / L
    S11, S12 = S[..., :3, :3], S[..., :3, 3:]
    S21, S22 = S[..., 3:, :3], S[..., 3:, 3:]
    Nd, Np = S11 @ Gd, S11 @ Gp + S12 @ Kp
    Md, Mp = S21 @ Gd, S21 @ Gp + S22 @ Kp
    # --- (3) local force derivatives ---
    G, Dm = skew(g), skew(d)
    gd = ELam @ Nd
    gp = ELam @ Np - 0.5 * G @ Th
    hd = G - Dm @ gd
    hp = -Dm @ gp
    pd = Lam @ Md + 0.5 * ThT @ hd
    pp = Lam @ Mp + 0.5 * ThT @ hp + 0.25 * _dTt(0.5 * phi, h)
    qd = TiT @ pd
    qp = TiT @ pp + _dTinvt(phi, p)
    # --- (4) distinct blocks: rows (g, h - ql, ql), columns (a1, dx2, a2); the x1 row and the
    # dx1 column are the negatives of the x2 ones ---
    Fd = np.stack([gd, hd - qd, qd], axis=-3)  # (..., 3, 3, 3)
    Fp = np.stack([gp, hp - qp, qp], axis=-3)
    Floc = np.stack([g, h - ql, ql], axis=-2)  # (..., 3, 3)
    col_a2 = Fp @ Ti[..., None, :, :]
    col_a1 = Fd @ Dm[..., None, :, :] - col_a2 - skew(Floc)
    X = np.stack([col_a1, Fd, col_a2], axis=-3)  # (..., r, c, a, b)
    # rotate every block, R1 X R1^T, as two batched matmuls (..., 3, 27) and (..., 27, 3)
    lead = X.shape[:-4]
    Y = np.moveaxis(X, -2, -4).reshape(lead + (3, 27))  # (..., a, (r, c, b))
    Y = (R1 @ Y).reshape(lead + (3, 3, 3, 3))  # (..., i, r, c, b)
    Y = np.moveaxis(Y, -4, -2).reshape(lead + (27, 3))  # ((r, c, i), b)
    Y = (Y @ _T(R1)).reshape(lead + (3, 3, 3, 3))  # (..., r, c, i, j)
    K = np.empty(lead + (4, 3, 4, 3), dtype=Y.dtype)
    for row in range(4):
        for col in range(4):
            blk = Y[..., _ROW_MAP[row], _COL_MAP[col], :, :]
            K[..., row, :, col, :] = -blk if (row == 0) != (col == 0) else blk
    return K.reshape(lead + (12, 12))
