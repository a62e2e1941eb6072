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
