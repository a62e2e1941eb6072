"""Geometric derivatives of the Biot-Savart velocity against central differences.

Reference: central differences (step 1e-6, error O(1e-12)) of ``induced_velocity``; a point on
the extension of a segment (the collinear limit) against differences at 1e-4 off the line.
"""

from __future__ import annotations

import numpy as np

from flexwing.aero.biot_savart import induced_velocity, velocity_geometry_jacobian


def _fd(fun, x, h):
    out = []
    for k in range(x.size):
        xp, xm = x.copy(), x.copy()
        xp.flat[k] += h
        xm.flat[k] -= h
        out.append((fun(xp) - fun(xm)) / (2 * h))
    return np.stack(out, -1)


def test_jacobian_matches_central_differences():
    rng = np.random.default_rng(0)
    pts, X = rng.normal(size=(5, 3)), rng.normal(size=(4, 3))
    ia = rng.integers(0, 4, 7)
    ib = (ia + 1 + rng.integers(0, 3, 7)) % 4
    g = rng.normal(size=7)
    jx, jg = velocity_geometry_jacobian(pts, X[ia], X[ib], g, ia, ib, 4, core_radius=1e-9)
    fd_g = _fd(lambda Y: induced_velocity(pts, Y[ia], Y[ib], g, 1e-9), X, 1e-6)
    assert np.allclose(jg.reshape(5, 3, 12), fd_g, atol=1e-9)
    for i in range(5):
        fd_x = _fd(lambda p, i=i: induced_velocity(p[None], X[ia], X[ib], g, 1e-9)[0], pts[i], 1e-6)
        assert np.allclose(jx[i], fd_x, atol=1e-9)


def test_collinear_limit_and_self_segment():
    a, b = np.array([[0.0, 0.0, 0.0]]), np.array([[1.0, 0.0, 0.0]])
    one = np.array([1.0])
    p = np.array([[2.5, 0.0, 0.0]])
    jx, jg = velocity_geometry_jacobian(p, a, b, one, [0], [1], 2, core_radius=1e-9)
    fd_x = _fd(lambda q: induced_velocity(q[None], a, b, one, 1e-9)[0], p[0], 1e-4)
    fd_b = _fd(lambda q: induced_velocity(p, a, q[None], one, 1e-9)[0], b[0], 1e-4)
    assert np.allclose(jx[0], fd_x, atol=1e-8)
    assert np.allclose(jg[0, :, 1], fd_b, atol=1e-8)
    # the segment's own mid-point: no self-induction, no derivative
    jx, jg = velocity_geometry_jacobian([[0.5, 0.0, 0.0]], a, b, one, [0], [1], 2)
    assert not jx.any() and not jg.any()


def _array_derivatives(r1, r2, core2):
    """The array form of the derivatives (the kernel before it was written in scalars)."""
    z = np.zeros((3, 3))
    r0 = r1 - r2
    n1, n2, l2 = np.linalg.norm(r1), np.linalg.norm(r2), r0 @ r0
    if n1 < 1e-300 or n2 < 1e-300 or l2 < 1e-300:
        return z, z
    c = np.cross(r1, r2)
    c2 = c @ c
    if c2 <= 1e-24 * (n1 * n2) ** 2:
        if r1 @ r2 <= 0.0:
            return z, z
        f, gf1, gf2 = (n1 + n2) / (8 * np.pi * n1**2 * n2**2), np.zeros(3), np.zeros(3)
    else:
        if c2 < max(core2, 1e-12 * l2) * l2:
            return z, z
        h1, h2 = r1 / n1, r2 / n2
        g = r0 @ (h1 - h2)
        f = g / (4 * np.pi * c2)
        dg1 = (h1 - h2) + (r0 - (r0 @ h1) * h1) / n1
        dg2 = -(h1 - h2) - (r0 - (r0 @ h2) * h2) / n2
        gf1 = (dg1 / c2 - g * 2 * np.cross(r2, c) / c2**2) / (4 * np.pi)
        gf2 = (dg2 / c2 - g * 2 * np.cross(c, r1) / c2**2) / (4 * np.pi)

    def skew(v):
        return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])

    return np.outer(c, gf1) - f * skew(r2), np.outer(c, gf2) + f * skew(r1)


def test_scalar_kernel_matches_the_array_formulas():
    """Random, collinear, on-segment and in-core points: the scalar kernel equals the array
    formulas to round-off (1e-13 of the largest entry: the same operations, reordered)."""
    rng = np.random.default_rng(3)
    X = rng.normal(size=(6, 3))
    ia = np.array([0, 1, 2, 3, 4, 0, 5])
    ib = np.array([1, 2, 3, 4, 5, 2, -1])
    a, b = X[ia], np.where(ib[:, None] >= 0, X[ib], [0.3, 0.2, 0.1])
    g = rng.normal(size=7)
    pts = np.vstack([rng.normal(size=(6, 3)), 2.5 * X[1] - 1.5 * X[0], 0.5 * (X[1] + X[2]),
                     X[3] + 1e-5 * rng.normal(size=3)])  # fmt: skip
    core2 = 1e-6
    jx, jg = velocity_geometry_jacobian(pts, a, b, g, ia, ib, 6, core_radius=1e-3)
    ref_x, ref_g = np.zeros((len(pts), 3, 3)), np.zeros((len(pts), 3, 6, 3))
    for i, p in enumerate(pts):
        for s in range(7):
            d1, d2 = _array_derivatives(p - a[s], p - b[s], core2)
            ref_x[i] += g[s] * (d1 + d2)
            ref_g[i, :, ia[s]] -= g[s] * d1
            if ib[s] >= 0:
                ref_g[i, :, ib[s]] -= g[s] * d2
    assert np.allclose(jx, ref_x, rtol=0, atol=1e-13 * np.abs(ref_x).max())
    assert np.allclose(jg, ref_g, rtol=0, atol=1e-13 * np.abs(ref_g).max())


def test_image_ends_fold_onto_their_points():
    """Ends riding on the mirror image (x, -y, z) give the unfolded columns folded,
    d/dx = d/dx_image S, exactly as when the image points are separate columns."""
    rng = np.random.default_rng(4)
    X = rng.normal(size=(5, 3))
    ia, ib = rng.integers(0, 5, 9), rng.integers(0, 5, 9)
    ima, imb = rng.random(9) < 0.5, rng.random(9) < 0.5
    S = np.array([1.0, -1.0, 1.0])
    a = np.where(ima[:, None], X[ia] * S, X[ia])
    b = np.where(imb[:, None], X[ib] * S, X[ib])
    g, pts = rng.normal(size=9), rng.normal(size=(4, 3))
    _, unfolded = velocity_geometry_jacobian(pts, a, b, g, ia + 5 * ima, ib + 5 * imb, 10)
    _, folded = velocity_geometry_jacobian(pts, a, b, g, ia, ib, 5, image_a=ima, image_b=imb)
    assert np.allclose(folded, unfolded[:, :, :5] + unfolded[:, :, 5:] * S, rtol=0, atol=1e-14)
