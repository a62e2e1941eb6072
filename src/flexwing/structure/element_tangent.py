"""Closed-form tangent of the two-noded mid-point geometrically-exact beam element: the
derivation and the Taylor series of its coefficients; ``element_kernels.element_tangent_kernel``
computes it (``element.element_tangent``).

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
  where D[X](psi; v) = d(X(psi) v)/d psi (3 x 3), see ``element_kernels._d_tangent``.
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

_SERIES_T2 = 0.25  # t^2 below which the coefficients use their Taylor series in t^2
_N_SERIES = 9  # terms kept: the remainder at t = 0.5 is below 1e-17 relative

# |B_2m| for m = 1..9 (Bernoulli numbers), for the series of c = sum |B_2m+2| t^2m / (2m+2)!
_BERNOULLI_ABS = (1 / 6, 1 / 30, 1 / 42, 1 / 30, 5 / 66, 691 / 2730, 7 / 6, 3617 / 510, 43867 / 798)
_A_SER = np.array([(-1) ** k / math.factorial(2 * k + 2) for k in range(_N_SERIES + 1)])
_B_SER = np.array([(-1) ** k / math.factorial(2 * k + 3) for k in range(_N_SERIES + 1)])
_C_SER = np.array([_BERNOULLI_ABS[m] / math.factorial(2 * m + 2) for m in range(_N_SERIES)] + [0.0])


def _series_derivative(coef: NDArray) -> NDArray:
    """(dx/dt)/t = 2 dx/d(t^2) of x = sum coef_k t^2k, as ascending coefficients in t^2."""
    k = np.arange(1, len(coef))
    return 2.0 * k * coef[1:]


_A1_SER, _B1_SER, _C1_SER = (_series_derivative(c) for c in (_A_SER, _B_SER, _C_SER))
# the six series as rows (zero-padded), for the compiled tangent (element_kernels)
SERIES = np.zeros((6, len(_A_SER)))
for _k, _c in enumerate((_A_SER, _B_SER, _C_SER, _A1_SER, _B1_SER, _C1_SER)):
    SERIES[_k, : len(_c)] = _c
