"""Columns of the reference-loading jacobian (linear/loading.py): the folded layout the kernel
writes (images onto their points) against the unfolded layout folded afterwards (the layout
before the kernel folded them itself: lattice, its image, then per wake row the trailing edge
and its image)."""

from __future__ import annotations

import numpy as np

from flexwing.linear.loading import FLIP, _Columns


def test_folded_columns_match_the_unfolded_layout():
    cols = _Columns(P=7, n_tp=3, K=4)
    rng = np.random.default_rng(0)
    J = rng.normal(size=(2, 3, cols.n, 3))
    # the unfolded fold: x_image = S x, so d/dx = d/dx_image S
    lat = J[:, :, :7] + J[:, :, 7:14] * FLIP
    w = J[:, :, 14:].reshape(2, 3, 4, 2, 3, 3)
    wake = w[:, :, :, 0] + w[:, :, :, 1] * FLIP
    c = np.arange(cols.n)
    out, image = cols.folded(c)
    sign = np.where(image[:, None], FLIP, 1.0)  # (n, 3): the y column of an image negated
    F = np.zeros((2, 3, cols.n_folded, 3))
    np.add.at(F.transpose(2, 0, 1, 3), out, J.transpose(2, 0, 1, 3) * sign[:, None, None, :])
    lat_f, wake_f = cols.split(F)
    assert np.allclose(lat_f, lat, rtol=0, atol=1e-15)
    assert np.allclose(wake_f, wake, rtol=0, atol=1e-15)
    assert cols.folded(np.array([-1]))[0][0] == -1 and not cols.folded(np.array([-1]))[1][0]


def test_scaled_cross_columns_are_the_cross_product():
    """_cross_cols(J, l, g) = g (J x l) along axis 1, on the strided views the loading terms pass
    (a column slice, a reshaped wake block), bitwise equal to the numpy products in the same
    order: a * b - c * d, then times g."""
    from flexwing.linear.loading import _cross_cols

    rng = np.random.default_rng(0)
    big = rng.standard_normal((7, 3, 20, 3))
    l, g = rng.standard_normal((7, 3)), rng.standard_normal(7)
    for J in (big[:, :, :8], big[:, :, 8:].reshape(7, 3, 3, 4, 3), big[:, :, 0, 0]):
        lb = l.reshape(7, 3, *([1] * (J.ndim - 2)))
        want = np.stack([J[:, 1] * lb[:, 2] - J[:, 2] * lb[:, 1],
                         J[:, 2] * lb[:, 0] - J[:, 0] * lb[:, 2],
                         J[:, 0] * lb[:, 1] - J[:, 1] * lb[:, 0]], axis=1)  # fmt: skip
        got = _cross_cols(J, l, g)
        gb = g.reshape(7, *([1] * (J.ndim - 1)))
        assert np.array_equal(got, gb * want)
        np.testing.assert_allclose(got, gb * np.cross(J, lb, axis=1), rtol=0, atol=1e-14)


def test_cross_to_ends_is_the_half_to_ends_product_of_the_cross_columns():
    """_cross_to_ends (one pass, written into the (K, 3P, T) layout of F_wake_geom) against the
    two-step form it replaced: _cross_cols, then the sparse half-to-ends matrix. Summed over
    the segments in the same order, so equal to round-off (a few ulp: 1e-14 of the largest)."""
    from flexwing.linear.loading import _cross_cols, _cross_to_ends, _half_to_ends

    rng = np.random.default_rng(1)
    E, P, K, T = 9, 5, 4, 6
    big = rng.standard_normal((E, 3, 2 + K * T // 3, 3))  # a column slice, as cols.split passes
    J = big[:, :, 2:].reshape(E, 3, K, T)
    l, g = rng.standard_normal((E, 3)), rng.standard_normal(E)
    a, b = rng.integers(0, P, E), rng.integers(0, P, E)
    want = _half_to_ends(a, b, P) @ _cross_cols(J, l, g).reshape(3 * E, K * T)
    out = np.zeros((K, 3 * P, T))
    _cross_to_ends(J, l, g, a, b, out)
    got = out.transpose(1, 0, 2).reshape(3 * P, K * T)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-14 * np.abs(want).max())


def test_full_csr_stores_every_entry_and_keeps_the_products():
    """full_csr: the dense matrix with its zeros stored; products bitwise those of csr_matrix
    (a stored zero adds 0 to the same sums in the same order)."""
    import scipy.sparse as sp

    from flexwing.linear.uvlm import full_csr

    rng = np.random.default_rng(2)
    x = rng.standard_normal((6, 5))
    x[2, 3] = x[0, 0] = 0.0
    y = rng.standard_normal((5, 4))
    s = full_csr(x)
    assert s.nnz == x.size and np.array_equal(s.toarray(), x)
    assert np.array_equal(s @ y, sp.csr_matrix(x) @ y)
    assert np.array_equal(s.T @ x, sp.csr_matrix(x).T @ x)
