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
