"""Far-field expansion of vortex segments: a dual-tree Cartesian multipole method with a proven
truncation bound (for the distant wake of ``aero.unsteady``).

Straight segments s (ends a_s, b_s, net circulation Gamma_s, length l_s) induce at x

  (F1)  u(x) = (1 / 4 pi) sum_s Gamma_s int_s grad G(x - y) x dl(y),   G(r) = 1 / |r|

(the Biot-Savart law, ``biot_savart``'s kernel outside its core). About a source centre c, with
r = x - c, d = y - c and |d| <= rho < |r|, the kernel's Taylor series in d is

  (F2)  d_i G(r - d) = sum_alpha (alpha_i + 1) b_{alpha + e_i}(r) (-d)^alpha,
        b_k(r) = d^k G(r) / k!  (multi-indices k, alpha; |k| = n),

the Taylor coefficients b_k by the recurrence (Lindsay & Krasny 2001, for d/dr instead of d/dy)

  (F3)  |r|^2 b_k + (2 - 1/n) sum_i r_i b_{k - e_i} + (1 - 1/n) sum_i b_{k - 2 e_i} = 0,
        b_0 = 1 / |r|,

so that a cluster's velocity truncated at order p is (multipole to point, M2P)

  (F4)  u_p(x) = (1 / 4 pi) sum_{|alpha| <= p} D^alpha(r) x M^alpha,
        D_i^alpha = (alpha_i + 1) b_{alpha + e_i},   M^alpha = sum_s Gamma_s int_s (-d)^alpha dl,

the moments M exact by Gauss-Legendre quadrature of ceil((p + 1) / 2) nodes a segment (P2M).
A vortex ring has no monopole (M^0 = 0 for a closed loop); a cluster of segments with net
strengths may have one, which (F4) carries.

Truncation bound. The degree-n terms of the series of G(r - d) are the n-th term of the
Legendre series, |d|^n P_n(cos theta) / |r|^{n+1}, an exterior solid harmonic whose gradient has
norm <= (n + 1) |d|^n / |r|^{n+2} (radial part (n + 1) P_n, tangential sin(theta) P_n', and
n (n + 1) P_n^2 + sin^2(theta) P_n'^2 <= n (n + 1) on [-1, 1], Szego). Summed over n > p, with
t = rho / R, R = |r|:

  (F5)  |u(x) - u_p(x)| <= (1 / 4 pi) sum_s |Gamma_s| l_s E_p(R, rho),
        E_p(R, rho) = t^{p+1} ((p + 2) - (p + 1) t) / (R - rho)^2.

Local expansions (M2L). For a target cluster of centre t and radius rho_T, x = t + e,
R0 = t - c and w = e - d (|w| <= rho_T + rho_S), the vector potential A = (1 / 4 pi)
sum_s Gamma_s int_s G dl expanded in w to total degree p + 1 about R0,

  (F6)  A_p(t + e) = sum_beta e^beta Lambda^beta,
        Lambda^beta = (1 / 4 pi) sum_{|beta + gamma| <= p + 1} C(beta + gamma, beta)
                      b_{beta+gamma}(R0) M^gamma,      u_p = curl A_p

(Lambda^0 has no curl), is the kernel's series in w to degree p: (F5) holds with R = |R0| and
rho = rho_T + rho_S (the same Legendre series, in w). Moments of children move to their
parent's centre c' (M2M, h = c - c'):

  (F7)  M^alpha(c') = sum_{gamma <= alpha} C(alpha, gamma) (-h)^{alpha - gamma} M^gamma(c).

Mirror images. The image of a segment in y = 0 (F = diag(1, -1, 1); reflected and reversed,
y' = F y, dl' = -F dl) has, about the reflected centre F c, the moments

  (F9)  M'^alpha_j = -F_jj (-1)^{alpha_y} M^alpha_j,

so an image tree (the reflection of the segments' tree) costs no moments of its own.

Acceptance. The sources are a binary tree of segments (their mid-points split at the median of
the longest side), the points another; a pair of clusters (T, S) is expanded at the smallest
order p <= ORDER whose bound meets its share of the budget B, the share of S's weight
W_S = sum_{s in S} |Gamma_s| l_s in the whole W:

  (F8)  W_S E_p(|R0|, rho_T + rho_S) / (4 pi) <= B W_S / W,

else the larger cluster is split, and two leaves that fail are summed directly (the kernel of
``biot_savart``). Each segment lies in exactly one pair of every point, so the bounds at a point
sum to at most B (returned, point by point, with the velocity). Small target clusters (at most
M2P_BELOW points) take (F4) at each point instead of (F6): its bound is no larger (|x - c| >=
|R0| - rho_T, and E_p grows with rho / R and falls with R - rho).
"""

from __future__ import annotations

from math import comb

import numpy as np
from numba import njit, prange
from numpy.typing import NDArray

from flexwing.aero.biot_savart import segment_factor
from flexwing.threads import numba_threads_for

# the highest expansion order the tables hold (moments to P_MAX, Taylor coefficients to P_MAX + 1)
P_MAX = 10
# the highest order used (moments of every source node to ORDER): the R&D 8 x 32 gust case's
# distant wake (5,568 segments of nonzero strength with the images, 808 points, budget 3e-6 m/s)
# takes every pair at the highest order it is allowed; at 6, 7, 8 and 10 the expansion cost 14,
# 12, 13 and 19 ms with the images as segments (the moments 2.2, 3.4, 5.6 and 11.6; the walk
# 8.2, 5.2, 3.7 and 2.7), the direct sum 16 (docs/performance.md)
ORDER = 8
# segments (points) a leaf of the source (target) tree holds at most
SOURCE_LEAF = 48
TARGET_LEAF = 24
# target clusters of at most this many points take the point-by-point expansion (F4); larger
# ones a local expansion (F6): the M2L of order 8 costs about as much as (F4) at ~10 points
M2P_BELOW = 10
FOUR_PI_INV = 1.0 / (4.0 * np.pi)


def _tables(n_max: int, p_max: int):
    """Multi-indices to degree n_max ordered by degree (those of degree <= d first: the first
    C(d + 3, 3)), with the recurrence's neighbours (F3), the D^alpha lookups of (F4) and, for
    each beta, the indices and coefficients C(beta + gamma, beta) of beta + gamma over the
    gamma of degree <= n_max - |beta| (F6, F7)."""
    mi = [(i, j, k) for i in range(n_max + 1) for j in range(n_max + 1 - i)
          for k in range(n_max + 1 - i - j)]  # fmt: skip
    mi = sorted(mi, key=lambda k: (sum(k), -k[0], -k[1]))
    index = {k: q for q, k in enumerate(mi)}
    n = len(mi)
    down1 = -np.ones((n, 3), np.int64)  # k - e_i
    down2 = -np.ones((n, 3), np.int64)  # k - 2 e_i
    mono_parent = np.zeros(n, np.int64)  # k - e_axis, the first nonzero axis
    mono_axis = np.zeros(n, np.int64)
    degree = np.array([sum(m) for m in mi], np.int64)
    for q, m in enumerate(mi):
        for i in range(3):
            if m[i] >= 1:
                down1[q, i] = index[tuple(v - (j == i) for j, v in enumerate(m))]
            if m[i] >= 2:
                down2[q, i] = index[tuple(v - 2 * (j == i) for j, v in enumerate(m))]
        nz = [i for i in range(3) if m[i] > 0]
        if nz:
            mono_axis[q], mono_parent[q] = nz[0], down1[q, nz[0]]
    n_p = comb(p_max + 3, 3)
    up = np.zeros((n_p, 3), np.int64)  # alpha + e_i
    up_factor = np.zeros((n_p, 3))
    for q in range(n_p):
        for i in range(3):
            up[q, i] = index[tuple(v + (j == i) for j, v in enumerate(mi[q]))]
            up_factor[q, i] = mi[q][i] + 1.0
    offset, sums, coefs = np.zeros(n + 1, np.int64), [], []
    for q, beta in enumerate(mi):
        for gamma in mi[: comb(n_max - sum(beta) + 3, 3)]:
            alpha = tuple(x + y for x, y in zip(beta, gamma, strict=True))
            sums.append(index[alpha])
            coefs.append(float(np.prod([comb(alpha[i], beta[i]) for i in range(3)])))
        offset[q + 1] = len(sums)
    term_count = np.array([comb(d + 3, 3) for d in range(n_max + 1)], np.int64)
    return (degree, down1, down2, mono_parent, mono_axis, up, up_factor, offset,
            np.array(sums, np.int64), np.array(coefs), term_count)  # fmt: skip


_TABLES = _tables(P_MAX + 1, P_MAX)


def gauss_legendre(p: int) -> tuple[NDArray, NDArray]:
    """Nodes and weights on [0, 1] exact to degree p (p // 2 + 1 nodes)."""
    x, w = np.polynomial.legendre.leggauss(p // 2 + 1)
    return 0.5 * (x + 1.0), 0.5 * w


def truncation_bound(R: float, rho: float, p: int) -> float:
    """E_p(R, rho) of (F5): the velocity error per unit sum |Gamma| l / (4 pi); inf for R <= rho."""
    if R <= rho:
        return np.inf
    t = rho / R
    return t ** (p + 1) * ((p + 2) - (p + 1) * t) / (R - rho) ** 2


@njit(cache=True, inline="always")
def _bound(R, rho, p):
    t = rho / R
    return t ** (p + 1) * ((p + 2) - (p + 1) * t) / ((R - rho) * (R - rho))


@njit(cache=True)
def _taylor(rx, ry, rz, n_terms, tab, out):
    """b_k(r) of (F3) for the first n_terms multi-indices."""
    degree, down1, down2 = tab[0], tab[1], tab[2]
    r2 = rx * rx + ry * ry + rz * rz
    out[0] = 1.0 / np.sqrt(r2)
    inv_r2 = 1.0 / r2
    for q in range(1, n_terms):
        n = degree[q]
        s1 = 0.0
        j = down1[q, 0]
        if j >= 0:
            s1 += rx * out[j]
        j = down1[q, 1]
        if j >= 0:
            s1 += ry * out[j]
        j = down1[q, 2]
        if j >= 0:
            s1 += rz * out[j]
        s2 = 0.0
        for i in range(3):
            j = down2[q, i]
            if j >= 0:
                s2 += out[j]
        out[q] = -((2.0 - 1.0 / n) * s1 + (1.0 - 1.0 / n) * s2) * inv_r2


@njit(cache=True, inline="always")
def _monomials(ex, ey, ez, n_terms, tab, out):
    """e^k for the first n_terms multi-indices."""
    mono_parent, mono_axis = tab[3], tab[4]
    out[0] = 1.0
    for q in range(1, n_terms):
        ax = mono_axis[q]
        v = ex if ax == 0 else (ey if ax == 1 else ez)
        out[q] = out[mono_parent[q]] * v


@njit(cache=True, fastmath=True)
def _leaf_moments(a, b, g, s0, s1, c, tau, w_tau, tab, d, q, mono, M):
    """M^alpha (F4) (3, terms) of segments s0..s1 - 1 about c, by Gauss-Legendre on each
    segment (P2M): the monomials of all quadrature nodes a row at a time (``d``, ``q``,
    ``mono``: scratch)."""
    mono_parent, mono_axis = tab[3], tab[4]
    n_terms = M.shape[1]
    n_tau = tau.shape[0]
    n = (s1 - s0) * n_tau
    for s in range(s0, s1):
        lx, ly, lz = b[s, 0] - a[s, 0], b[s, 1] - a[s, 1], b[s, 2] - a[s, 2]
        for k in range(n_tau):
            j = (s - s0) * n_tau + k
            d[0, j] = c[0] - (a[s, 0] + tau[k] * lx)  # -d
            d[1, j] = c[1] - (a[s, 1] + tau[k] * ly)
            d[2, j] = c[2] - (a[s, 2] + tau[k] * lz)
            f = g[s] * w_tau[k]
            q[0, j], q[1, j], q[2, j] = f * lx, f * ly, f * lz
            mono[0, j] = 1.0
    for r in range(1, n_terms):
        par, ax = mono_parent[r], mono_axis[r]
        for j in range(n):
            mono[r, j] = mono[par, j] * d[ax, j]
    for r in range(n_terms):
        sx = sy = sz = 0.0
        for j in range(n):
            sx += mono[r, j] * q[0, j]
            sy += mono[r, j] * q[1, j]
            sz += mono[r, j] * q[2, j]
        M[0, r] += sx
        M[1, r] += sy
        M[2, r] += sz


@njit(cache=True, fastmath=True)
def _shift_moments(M_child, h, p, tab, mono, M):
    """Add a child's moments moved to its parent's centre, h = c_child - c_parent (F7)."""
    degree, offset, sums, coefs, term_count = tab[0], tab[7], tab[8], tab[9], tab[10]
    _monomials(-h[0], -h[1], -h[2], term_count[p], tab, mono)
    for qb in range(term_count[p]):
        o, hb = offset[qb], mono[qb]
        for q in range(term_count[p - degree[qb]]):
            f = coefs[o + q] * hb
            qa = sums[o + q]
            M[0, qa] += f * M_child[0, q]
            M[1, qa] += f * M_child[1, q]
            M[2, qa] += f * M_child[2, q]


@njit(cache=True, fastmath=True)
def _local(bk, M, p, tab, w_inv4pi, L):
    """L += Lambda (F6) of the vector potential from moments M, b_k(R0) in bk."""
    degree, offset, sums, coefs, term_count = tab[0], tab[7], tab[8], tab[9], tab[10]
    for qb in range(1, term_count[p + 1]):
        o = offset[qb]
        sx = sy = sz = 0.0
        for q in range(term_count[p + 1 - degree[qb]]):
            f = coefs[o + q] * bk[sums[o + q]]
            sx += f * M[0, q]
            sy += f * M[1, q]
            sz += f * M[2, q]
        L[0, qb] += w_inv4pi * sx
        L[1, qb] += w_inv4pi * sy
        L[2, qb] += w_inv4pi * sz


@njit(cache=True, fastmath=True)
def _m2p(x, k0, k1, c, M, p, tab, bk, u):
    """u += (F4) of moments M about c at points x[k0:k1] (``bk``: scratch)."""
    up, up_factor, term_count = tab[5], tab[6], tab[10]
    for k in range(k0, k1):
        _taylor(x[k, 0] - c[0], x[k, 1] - c[1], x[k, 2] - c[2], term_count[p + 1], tab, bk)
        vx = vy = vz = 0.0
        for q in range(term_count[p]):
            dx = up_factor[q, 0] * bk[up[q, 0]]
            dy = up_factor[q, 1] * bk[up[q, 1]]
            dz = up_factor[q, 2] * bk[up[q, 2]]
            vx += dy * M[2, q] - dz * M[1, q]
            vy += dz * M[0, q] - dx * M[2, q]
            vz += dx * M[1, q] - dy * M[0, q]
        u[k, 0] += FOUR_PI_INV * vx
        u[k, 1] += FOUR_PI_INV * vy
        u[k, 2] += FOUR_PI_INV * vz


@njit(cache=True)
def _build_tree(x, leaf):
    """A binary tree of the rows of x (n, 3): (perm, start, end, child), the nodes in
    breadth-first order (children after their parent), split at the median of the longest side."""
    n = x.shape[0]
    perm = np.arange(n)
    cap = 2 * n + 1
    start = np.zeros(cap, np.int64)
    end = np.zeros(cap, np.int64)
    child = -np.ones(cap, np.int64)  # the first child; the second is child + 1
    end[0] = n
    count = 1
    i = 0
    while i < count:
        s, e = start[i], end[i]
        if e - s > leaf:
            lo = np.full(3, np.inf)
            hi = np.full(3, -np.inf)
            for k in range(s, e):
                for d in range(3):
                    v = x[perm[k], d]
                    lo[d] = min(lo[d], v)
                    hi[d] = max(hi[d], v)
            ax = int(np.argmax(hi - lo))
            keys = np.empty(e - s)
            for k in range(s, e):
                keys[k - s] = x[perm[k], ax]
            order = np.argsort(keys, kind="mergesort")
            perm[s:e] = perm[s:e][order]
            m = s + (e - s) // 2
            child[i] = count
            start[count], end[count] = s, m
            start[count + 1], end[count + 1] = m, e
            count += 2
        i += 1
    return perm, start[:count], end[:count], child[:count]


@njit(cache=True)
def _spheres(p_a, p_b, start, end):
    """Centre (box middle) and radius of each node's points or segments (ends p_a, p_b)."""
    n = start.shape[0]
    centre = np.zeros((n, 3))
    radius = np.zeros(n)
    for i in range(n):
        lo = np.full(3, np.inf)
        hi = np.full(3, -np.inf)
        for k in range(start[i], end[i]):
            for d in range(3):
                lo[d] = min(lo[d], p_a[k, d], p_b[k, d])
                hi[d] = max(hi[d], p_a[k, d], p_b[k, d])
        c = 0.5 * (lo + hi)
        r2 = 0.0
        for k in range(start[i], end[i]):
            ra = (p_a[k, 0] - c[0]) ** 2 + (p_a[k, 1] - c[1]) ** 2 + (p_a[k, 2] - c[2]) ** 2
            rb = (p_b[k, 0] - c[0]) ** 2 + (p_b[k, 1] - c[1]) ** 2 + (p_b[k, 2] - c[2]) ** 2
            r2 = max(r2, ra, rb)
        centre[i] = c
        radius[i] = np.sqrt(r2)
    return centre, radius


@njit(cache=True)
def _source_moments(a, b, g, start, end, child, centre, tau, w_tau, tab, p):
    """Moments (3, terms) of every source node to order p: P2M at the leaves, M2M upwards
    (F4, F7)."""
    n = start.shape[0]
    n_terms = tab[10][p]
    M = np.zeros((n, 3, n_terms))
    mono = np.zeros(n_terms)
    width = 0
    for i in range(n):
        width = max(width, (end[i] - start[i]) * tau.shape[0] if child[i] < 0 else 0)
    d, q, mono_nodes = np.zeros((3, width)), np.zeros((3, width)), np.zeros((n_terms, width))
    for i in range(n - 1, -1, -1):  # children after parents: reversed is bottom-up
        if child[i] < 0:
            _leaf_moments(a, b, g, start[i], end[i], centre[i], tau, w_tau, tab, d, q,
                          mono_nodes, M[i])  # fmt: skip
        else:
            for c in (child[i], child[i] + 1):
                _shift_moments(M[c], centre[c] - centre[i], p, tab, mono, M[i])
    return M


@njit(cache=True)
def _order(R, rho, beta, p_max):
    """The smallest p <= p_max with E_p(R, rho) <= beta (F8), or -1."""
    if R <= rho:
        return -1
    for p in range(p_max + 1):
        if _bound(R, rho, p) <= beta:
            return p
    return -1


@njit(cache=True)
def _traverse(t_root, x, t_start, t_end, t_child, t_c, t_r, a, b, g, w, s_start, s_end,
              s_child, s_c, s_r, M, beta, w_inv4pi, p_max, m2p_below, core2, tab,
              L, L_order, L_bound, u, bound):  # fmt: skip
    """The dual-tree walk from target node t_root against the source root (module docstring):
    M2P, M2L into L or direct sums; writes only t_root's subtree's nodes and points."""
    term_count = tab[10]
    bk = np.zeros(term_count[p_max + 1])
    stack_t = np.zeros(4096, np.int64)
    stack_s = np.zeros(4096, np.int64)
    stack_t[0], stack_s[0], top = t_root, 0, 1
    while top > 0:
        top -= 1
        T, S = stack_t[top], stack_s[top]
        rx = t_c[T, 0] - s_c[S, 0]
        ry = t_c[T, 1] - s_c[S, 1]
        rz = t_c[T, 2] - s_c[S, 2]
        R = np.sqrt(rx * rx + ry * ry + rz * rz)
        rho = t_r[T] + s_r[S]
        p = _order(R, rho, beta, p_max)
        if p >= 0:
            e_pair = w[S] * w_inv4pi * _bound(R, rho, p)
            if t_end[T] - t_start[T] <= m2p_below:
                _m2p(x, t_start[T], t_end[T], s_c[S], M[S], p, tab, bk, u)
                for k in range(t_start[T], t_end[T]):
                    bound[k] += e_pair
            else:  # (F6) into T's local expansion of the vector potential
                _taylor(rx, ry, rz, term_count[p + 1], tab, bk)
                _local(bk, M[S], p, tab, w_inv4pi, L[T])
                L_order[T] = max(L_order[T], p)
                L_bound[T] += e_pair
            continue
        t_leaf, s_leaf = t_child[T] < 0, s_child[S] < 0
        if t_leaf and s_leaf:  # direct sums, biot_savart's law
            for k in range(t_start[T], t_end[T]):
                vx = vy = vz = 0.0
                for s in range(s_start[S], s_end[S]):
                    f, cx, cy, cz = segment_factor(x[k, 0], x[k, 1], x[k, 2], a[s, 0], a[s, 1],
                                                   a[s, 2], b[s, 0], b[s, 1], b[s, 2],
                                                   core2)  # fmt: skip
                    f *= g[s]
                    vx += f * cx
                    vy += f * cy
                    vz += f * cz
                u[k, 0] += vx
                u[k, 1] += vy
                u[k, 2] += vz
        elif not s_leaf and (s_r[S] >= t_r[T] or t_leaf):
            stack_t[top], stack_s[top] = T, s_child[S]
            stack_t[top + 1], stack_s[top + 1] = T, s_child[S] + 1
            top += 2
        else:
            stack_t[top], stack_s[top] = t_child[T], S
            stack_t[top + 1], stack_s[top + 1] = t_child[T] + 1, S
            top += 2


@njit(cache=True)
def _evaluate_locals(x, t_start, t_end, t_c, L, L_order, L_bound, tab, u, bound):
    """u += sum_beta e^beta L^beta (F6) at the points of every node with a local expansion."""
    up, up_factor, term_count = tab[5], tab[6], tab[10]
    mono = np.zeros(L.shape[2])
    Lv = np.zeros((L.shape[2], 3))  # to degree p_max (of L's p_max + 1)
    for T in range(t_start.shape[0]):
        p = L_order[T]
        if p < 0:
            continue
        n = term_count[p]
        for q in range(n):  # the velocity's coefficients: the curl of Lambda's
            jx, jy, jz = up[q, 0], up[q, 1], up[q, 2]
            fx, fy, fz = up_factor[q, 0], up_factor[q, 1], up_factor[q, 2]
            Lv[q, 0] = fy * L[T, 2, jy] - fz * L[T, 1, jz]
            Lv[q, 1] = fz * L[T, 0, jz] - fx * L[T, 2, jx]
            Lv[q, 2] = fx * L[T, 1, jx] - fy * L[T, 0, jy]
        for k in range(t_start[T], t_end[T]):
            _monomials(x[k, 0] - t_c[T, 0], x[k, 1] - t_c[T, 1], x[k, 2] - t_c[T, 2], n, tab,
                       mono)  # fmt: skip
            vx = vy = vz = 0.0
            for q in range(n):
                vx += mono[q] * Lv[q, 0]
                vy += mono[q] * Lv[q, 1]
                vz += mono[q] * Lv[q, 2]
            u[k, 0] += vx
            u[k, 1] += vy
            u[k, 2] += vz
            bound[k] += L_bound[T]


@njit(parallel=True, cache=True)
def _walk(roots, x, t_start, t_end, t_child, t_c, t_r, a, b, g, w, s_start, s_end, s_child,
          s_c, s_r, M, beta, w_inv4pi, p_max, m2p_below, core2, tab, L, L_order, L_bound, u,
          bound):  # fmt: skip
    """The walks of disjoint target subtrees, one a thread."""
    for i in prange(roots.shape[0]):
        _traverse(roots[i], x, t_start, t_end, t_child, t_c, t_r, a, b, g, w, s_start, s_end,
                  s_child, s_c, s_r, M, beta, w_inv4pi, p_max, m2p_below, core2, tab, L,
                  L_order, L_bound, u, bound)  # fmt: skip


def far_field_velocity(
    points: NDArray,
    a: NDArray,
    b: NDArray,
    gamma: NDArray,
    budget: float,
    core_radius: float,
    p_max: int = ORDER,
    images: bool = False,
) -> tuple[NDArray, NDArray]:
    """Velocity (P, 3) that segments a -> b (S, 3) of circulations gamma (S,) induce at points
    (P, 3), by the expansions (F4)/(F6) where (F8) admits them and directly elsewhere, and the
    bound (F5) on its error at each point (P,), at most ``budget`` (m/s). ``images``: the
    segments' images in y = 0 (reflected and reversed) induce too, their tree the reflection of
    the segments' and their moments the segments' by (F9)."""
    points = np.ascontiguousarray(points, dtype=np.float64)
    out = np.zeros((len(points), 3))
    err = np.zeros(len(points))
    keep = np.asarray(gamma) != 0.0
    a, b, g = (np.ascontiguousarray(v[keep], dtype=np.float64) for v in (a, b, gamma))
    if not len(points) or not len(g):
        return out, err
    if not 0 <= p_max <= P_MAX:
        raise ValueError(f"p_max {p_max}: expected 0..{P_MAX}")
    if not budget > 0.0:
        raise ValueError(f"budget {budget}: expected a velocity > 0 (m/s)")
    s_perm, s_start, s_end, s_child = _build_tree(0.5 * (a + b), SOURCE_LEAF)
    a, b, g = a[s_perm], b[s_perm], g[s_perm]
    s_c, s_r = _spheres(a, b, s_start, s_end)
    w_seg = np.abs(g) * np.linalg.norm(b - a, axis=1)
    w_cum = np.concatenate([[0.0], np.cumsum(w_seg)])
    w_node = w_cum[s_end] - w_cum[s_start]
    total = float(w_cum[-1]) * (2.0 if images else 1.0)
    t_perm, t_start, t_end, t_child = _build_tree(points, TARGET_LEAF)
    x = points[t_perm]
    t_c, t_r = _spheres(x, x, t_start, t_end)
    tau, w_tau = gauss_legendre(p_max)
    M = _source_moments(a, b, g, s_start, s_end, s_child, s_c, tau, w_tau, _TABLES, p_max)
    L = np.zeros((len(t_start), 3, int(_TABLES[10][p_max + 1])))
    L_order = -np.ones(len(t_start), np.int64)
    L_bound = np.zeros(len(t_start))
    u = np.zeros((len(x), 3))
    bound = np.zeros(len(x))
    roots = _subtree_roots(t_child)
    beta = 4.0 * np.pi * budget / total  # (F8) per unit weight
    sources = [(a, b, s_c, M)]
    if images:  # (F9): reflected and reversed, about the reflected centres
        sources.append((b * _FLIP_Y, a * _FLIP_Y, s_c * _FLIP_Y, M * _image_signs(p_max)))
    with numba_threads_for(len(points) * len(g) * len(sources)):
        for a_s, b_s, c_s, M_s in sources:
            _walk(roots, x, t_start, t_end, t_child, t_c, t_r, a_s, b_s, g, w_node, s_start,
                  s_end, s_child, c_s, s_r, M_s, beta, FOUR_PI_INV, p_max, M2P_BELOW,
                  float(core_radius) ** 2, _TABLES, L, L_order, L_bound, u, bound)  # fmt: skip
    _evaluate_locals(x, t_start, t_end, t_c, L, L_order, L_bound, _TABLES, u, bound)
    out[t_perm], err[t_perm] = u, bound
    return out, err


_FLIP_Y = np.array([1.0, -1.0, 1.0])


def _image_signs(p: int) -> NDArray:
    """(F9) -F_jj (-1)^{alpha_y} (3, terms to p): the images' moments over the segments'."""
    alpha_y = _TABLES[6][: _TABLES[10][p], 1] - 1.0
    return -_FLIP_Y[:, None] * (-1.0) ** alpha_y[None, :]


def cluster_velocity(points: NDArray, a: NDArray, b: NDArray, gamma: NDArray, p: int
                     ) -> tuple[NDArray, NDArray]:  # fmt: skip
    """The velocity (P, 3) of one cluster of segments at points by (F4) of order p about the
    centre of their box, and the bound (F5) at each point (P,; inf where (F5) does not hold)."""
    if not 0 <= p <= P_MAX:
        raise ValueError(f"p {p}: expected 0..{P_MAX}")
    a, b, g = (np.ascontiguousarray(v, dtype=np.float64) for v in (a, b, gamma))
    x = np.ascontiguousarray(points, dtype=np.float64)
    whole = np.array([0], np.int64), np.array([len(g)], np.int64)
    centre, radius = _spheres(a, b, *whole)
    tau, w_tau = gauss_legendre(p)
    M = _source_moments(a, b, g, *whole, -np.ones(1, np.int64), centre, tau, w_tau, _TABLES, p)
    u = np.zeros((len(x), 3))
    _m2p(x, 0, len(x), centre[0], M[0], p, _TABLES, np.zeros(_TABLES[10][p + 1]), u)
    weight = float(np.sum(np.abs(g) * np.linalg.norm(b - a, axis=1)))
    R = np.linalg.norm(x - centre[0], axis=1)
    bound = np.array([weight * FOUR_PI_INV * truncation_bound(r, radius[0], p) for r in R])
    return u, bound


def _subtree_roots(child: NDArray) -> NDArray:
    """Disjoint target subtrees covering the tree, at least as many as threads (up to 8)."""
    import numba

    roots = [0]
    while len(roots) < min(8, numba.get_num_threads()) and any(child[r] >= 0 for r in roots):
        r = next(r for r in roots if child[r] >= 0)
        roots.remove(r)
        roots += [int(child[r]), int(child[r]) + 1]
    return np.array(roots, np.int64)
