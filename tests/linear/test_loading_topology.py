"""The reference-loading terms keep the index maps of a lattice's topology between models
(linear.loading: segment_nodes, ring_corners, the half-to-ends matrix): a kept map is read-only,
so no caller can change it under the next model, and each topology gets its own."""

import numpy as np
import pytest

from flexwing.linear.loading import _half_to_ends, _half_to_ends_csc, ring_corners, segment_nodes


class _Grid:
    def __init__(self, m, n):
        self.shape = (m, n)


def test_kept_maps_are_read_only():
    a, b = segment_nodes(4, 10, 55)
    ring, point = ring_corners([_Grid(4, 10)], np.array([0, 40]), np.array([0, 55]))
    D = _half_to_ends_csc(a, b, 110)
    for x in (a, b, ring, point, D.data, D.indices, D.indptr):
        with pytest.raises(ValueError):
            x[0] = 1


def test_each_topology_gets_its_own_maps():
    for m, n, off in ((4, 10, 0), (2, 3, 7), (4, 10, 55)):  # the third again after another
        a, b = segment_nodes(m, n, off)
        assert a.min() == off and b.max() == off + (m + 1) * (n + 1) - 1
        P = off + (m + 1) * (n + 1)
        want = _half_to_ends(np.array(a), np.array(b), P).toarray()
        assert np.array_equal(_half_to_ends_csc(a, b, P).toarray(), want)
    a, b = segment_nodes(2, 3)
    swapped = _half_to_ends_csc(b, a, 12).toarray()  # same sizes, other values: other matrix
    assert np.array_equal(swapped, _half_to_ends(b, a, 12).toarray())
    r1, p1 = ring_corners([_Grid(2, 3)], np.array([0, 6]), np.array([0, 12]))
    r2, p2 = ring_corners([_Grid(2, 3)], np.array([0, 6]), np.array([5, 17]))
    assert np.array_equal(r1, r2) and np.array_equal(p2, p1 + 5)
