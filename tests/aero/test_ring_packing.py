"""RingPacking (issue 19, ninth session): a lattice repacked with the topology kept equals
ring_grids bit for bit, and the kept topology is dropped when the shapes, mirrors, the
segments in y = 0 or the zero-length segments change."""

import dataclasses

import numpy as np
import pytest

from flexwing.aero import biot_savart as bs
from flexwing.aero.biot_savart import RingPacking, ring_grids


def _grid(shape, seed):
    """A random ring grid with its first line of corners in y = 0."""
    z = np.random.default_rng(seed).normal(size=shape)
    z[:, 0, 1] = 0.0
    return z


def _assert_same(a: bs.RingGrids, b: bs.RingGrids):
    for f in dataclasses.fields(bs.RingGrids):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray):
            assert x.dtype == y.dtype and x.shape == y.shape, f.name
            assert np.array_equal(x.view(np.uint8), y.view(np.uint8)), f.name  # bit for bit
        else:
            assert x == y, f.name


@pytest.mark.parametrize("mirrors", [(True,), (False,), (True, False)])
def test_repacked_lattices_equal_ring_grids_bit_for_bit(mirrors):
    packing = RingPacking(1e-3)
    zetas = [_grid((5 + k, 7 + 2 * k, 3), k) for k in range(len(mirrors))]
    rng = np.random.default_rng(7)
    for _ in range(4):  # a strained lattice each pass: the topology kept, the geometry new
        zetas = [z + 1e-6 * rng.normal(size=z.shape) * [1.0, 0.0, 1.0] for z in zetas]
        grids = packing(zetas, mirrors)
        _assert_same(grids, ring_grids(zetas, mirrors, 1e-3))


def _repacks(packing, zetas, mirrors, monkeypatch) -> bool:
    """Whether ``packing`` called ring_grids anew (the kept topology dropped)."""
    calls = []
    real = bs.ring_grids
    monkeypatch.setattr(bs, "ring_grids", lambda *a, **k: calls.append(1) or real(*a, **k))
    grids = packing(zetas, mirrors)
    monkeypatch.setattr(bs, "ring_grids", real)
    _assert_same(grids, ring_grids(zetas, mirrors, 1e-3))
    return bool(calls)


def test_kept_topology_is_dropped_when_it_must_be(monkeypatch):
    packing, z = RingPacking(1e-3), _grid((5, 7, 3), 1)
    assert _repacks(packing, [z], [True], monkeypatch)  # the first call packs
    assert not _repacks(packing, [z * 1.01], [True], monkeypatch)  # geometry only
    off = z.copy()
    off[2, 0, 1] = 1e-3  # a corner leaves y = 0: the mirror-plane weights change
    assert _repacks(packing, [off], [True], monkeypatch)
    on = off.copy()
    on[3, 4, 1] = 0.0  # and one more enters it (a spanwise segment's end only: still off)
    on[3, 5, 1] = 0.0  # its neighbour too: the segment between lies in y = 0
    assert _repacks(packing, [on], [True], monkeypatch)
    assert _repacks(packing, [on], [False], monkeypatch)  # mirror off
    assert _repacks(packing, [_grid((6, 7, 3), 2)], [False], monkeypatch)  # another shape
    zero = _grid((6, 7, 3), 2)
    zero[1, 3] = zero[1, 2]  # a spanwise segment of zero length: its weight drops to 0
    assert _repacks(packing, [zero], [False], monkeypatch)
    assert not _repacks(packing, [zero + 1e-3], [False], monkeypatch)


def test_side_lengths_equal_the_norm_of_the_differences_bit_for_bit():
    """unsteady._side_lengths (gradient_bound's and the shape check's panel sides) sums the
    same squares in the same order as np.linalg.norm(np.diff(...), axis=-1)."""
    from flexwing.aero.unsteady import _side_lengths

    rng = np.random.default_rng(3)
    for k in range(60):
        shape = (int(rng.integers(2, 40)), int(rng.integers(2, 40)), 3)
        x = rng.normal(size=shape) * 10.0 ** rng.uniform(-150, 150)
        for ax in (0, 1):
            want = np.linalg.norm(np.diff(x, axis=ax), axis=-1)
            assert np.array_equal(_side_lengths(x, ax).view(np.int64), want.view(np.int64)), k


def test_a_packing_is_kept_only_for_its_core_radius(monkeypatch):
    """RingPacking's own rule, the one of both UVLM packings (the bound lattice's, the distant
    rows'): a call at another core radius packs anew, as the packed cores are the radius's;
    the packing then equals ring_grids at the radius asked."""
    packing, z = RingPacking(1e-3), _grid((5, 7, 3), 4)
    assert _repacks(packing, [z], [True], monkeypatch)
    calls = []
    real = bs.ring_grids
    monkeypatch.setattr(bs, "ring_grids", lambda *a, **k: calls.append(1) or real(*a, **k))
    packing([z * 1.01], [True], 1e-3)  # the same radius: kept
    assert not calls
    grids = packing([z], [True], 2e-3)
    monkeypatch.setattr(bs, "ring_grids", real)
    assert calls and packing.core_radius == 2e-3
    _assert_same(grids, ring_grids([z], [True], 2e-3))
