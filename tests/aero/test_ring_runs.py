"""The segment-list influence kernels add each segment's wash into its rings' columns by runs
(``biot_savart._ring_runs``): the same sums as the plain scatter in segment order, bit for bit,
and the Biot-Savart law of a plain numpy oracle to round-off."""

import numba
import numpy as np
import pytest
from tests.aero.test_kernel_balance import _run

from flexwing.aero.biot_savart import (
    _ring_runs,
    _ring_sign_views,
    normalwash_influence,
    velocity_influence,
)
from flexwing.aero.lattice import Segments, rectangular_wing, ring_segments, with_images
from flexwing.aero.system import build_system

POOL = numba.config.NUMBA_NUM_THREADS
FOUR_PI_INV = 1.0 / (4.0 * np.pi)


def bits(a: np.ndarray) -> np.ndarray:
    """The float64 array's bits (signed zeros told apart)."""
    return np.ascontiguousarray(a).view(np.int64)


def lattice(rng, mirror: bool):
    """Collocation points and normals of a perturbed wing, the segment mid-points (on their own
    lines: washes of exactly 0), and the segments of the wing and of a wake (images when
    mirrored; the wake's rings after the wing's, its first row on the trailing-edge rings as a
    steady wake's)."""
    m, n, rows = 3, 5, 4
    grid = rectangular_wing(6.0, 1.0, m, n, mirror=mirror)
    system = build_system([grid])
    zw = grid.zeta_A[-1][None] + (np.arange(rows + 1) / m)[:, None, None] * [1.0, 0.0, 0.0]
    zw[1:, :, 2] += 0.02 * rng.normal(size=zw[1:, :, 2].shape)
    te = np.broadcast_to(system.te_rings(0), (rows, n))
    parts = [ring_segments(grid.zeta_A), ring_segments(zw, offset=m * n), ring_segments(zw, te)]
    segs = Segments.concat([with_images(s, mirror) for s in parts])
    mid = 0.5 * (segs.a + segs.b)[::7]
    pts = np.concatenate([system.colloc_A, mid])
    nrm = np.concatenate([system.normal_A, rng.normal(size=mid.shape)])
    return pts, nrm, segs, m * n + rows * n


def random_list(rng):
    """Points and segments at random with random rings (repeated, in no order) and signs
    (0 among them)."""
    p, nrm = rng.normal(size=(40, 3)), rng.normal(size=(40, 3))
    a, b = rng.normal(size=(200, 3)), rng.normal(size=(200, 3))
    ring = rng.integers(0, 30, size=(200, 2))
    ring[50:120, 0] = np.arange(70) % 30  # runs that wrap onto columns they touched
    ring[60:130, 1] = (np.arange(70) + 3) % 30
    sign = rng.choice([-1.0, 0.0, 1.0], size=(200, 2))
    sign[50:130] = [1.0, -1.0]
    return p, nrm, Segments(a, b, ring, sign), 30


def scatter(washes: np.ndarray, segs: Segments, n_cols: int) -> np.ndarray:
    """The plain scatter: (..., S) washes added into (..., n_cols), segment after segment, ring
    slot 0 then 1, sign-0 slots included (as the kernel did before its runs)."""
    out = np.zeros(washes.shape[:-1] + (n_cols,))
    for s in range(len(segs)):
        for c in range(2):
            out[..., segs.ring[s, c]] += segs.sign[s, c] * washes[..., s]
    return out


def own_rings(segs: Segments) -> tuple[np.ndarray, np.ndarray]:
    """Each segment its own ring of sign +1: the kernels then return each segment's wash."""
    ring = np.stack([np.arange(len(segs)), np.zeros(len(segs), np.int64)], axis=1)
    return ring, np.tile([1.0, 0.0], (len(segs), 1))


def numpy_velocity(pts, a, b, core_radius) -> np.ndarray:
    """(P, S, 3) velocity of unit segments: Katz & Plotkin Eq. 10.115 with the cut-off core
    of the module docstring, in plain numpy."""
    r1 = pts[:, None, :] - a[None]
    r2 = pts[:, None, :] - b[None]
    r0 = r1 - r2
    cross = np.cross(r1, r2)
    c2, l2 = (cross**2).sum(-1), (r0**2).sum(-1)
    n1, n2 = np.linalg.norm(r1, axis=-1), np.linalg.norm(r2, axis=-1)
    den = np.maximum(c2, np.maximum(core_radius**2, 1e-12 * l2) * l2)
    proj = (r0 * (r1 / n1[..., None] - r2 / n2[..., None])).sum(-1)
    k = np.where(c2 < 1e-20 * l2 * l2, 0.0, FOUR_PI_INV * proj / den)
    return k[..., None] * cross


CASES = [("wing and wake", False), ("wing and wake mirrored", True), ("random list", None)]


def case(rng, mirror):
    return random_list(rng) if mirror is None else lattice(rng, mirror)


@pytest.mark.parametrize("n_threads", sorted({1, min(2, POOL)}))
@pytest.mark.parametrize("name, mirror", CASES)
def test_influence_kernels_equal_the_plain_scatter_bit_for_bit(name, mirror, n_threads, rng,
                                                               monkeypatch):  # fmt: skip
    pts, nrm, segs, n_cols = case(rng, mirror)
    own = (*own_rings(segs), len(segs))  # each segment's own wash, velocity
    A, W, U, V = _run(lambda: (
        normalwash_influence(pts, nrm, segs.a, segs.b, segs.ring, segs.sign, n_cols, 1e-3),
        normalwash_influence(pts, nrm, segs.a, segs.b, *own, 1e-3),
        velocity_influence(pts, segs.a, segs.b, segs.ring, segs.sign, n_cols, 1e-3),
        velocity_influence(pts, segs.a, segs.b, *own, 1e-3),
    ), n_threads, 3, monkeypatch)  # fmt: skip
    assert (W == 0.0).any() or mirror is None  # the mid-points: on their own segment's line
    assert np.array_equal(bits(A), bits(scatter(W, segs, n_cols)))
    assert np.array_equal(bits(U), bits(scatter(V, segs, n_cols)))


@pytest.mark.parametrize("name, mirror", CASES)
def test_influence_kernels_equal_the_numpy_law(name, mirror, rng):
    pts, nrm, segs, n_cols = case(rng, mirror)
    V = numpy_velocity(pts, segs.a, segs.b, 1e-3)  # (P, S, 3)
    ref_U = scatter(np.moveaxis(V, 2, 1), segs, n_cols)  # (P, 3, R)
    ref_A = np.einsum("pkr,pk->pr", ref_U, nrm)
    A = normalwash_influence(pts, nrm, segs.a, segs.b, segs.ring, segs.sign, n_cols, 1e-3)
    U = velocity_influence(pts, segs.a, segs.b, segs.ring, segs.sign, n_cols, 1e-3)
    assert np.abs(A - ref_A).max() <= 1e-12 * np.abs(ref_A).max()
    assert np.abs(U - ref_U).max() <= 1e-12 * np.abs(ref_U).max()


@pytest.mark.parametrize("name, mirror", CASES)
def test_runs_give_each_column_its_terms_in_segment_order(name, mirror, rng):
    _, _, segs, n_cols = case(rng, mirror)
    runs, run_sign = _ring_runs(*_ring_sign_views(segs.ring, segs.sign), n_cols)  # as the kernels
    order = {}  # column -> the (segment, slot) keys in the order the runs add them
    taken = np.zeros((len(segs), 2), bool)
    for (s0, c0, n), g in zip(runs, run_sign, strict=True):
        for s, col in zip(range(s0, s0 + n), range(c0, c0 + n), strict=True):
            fits = (segs.ring[s] == col) & (segs.sign[s] == g) & ~taken[s] & (g != 0.0)
            slot = int(np.flatnonzero(fits)[0])  # both slots alike: the same term either way
            taken[s, slot] = True
            order.setdefault(col, []).append(2 * s + slot)
    keys = {int(c): [] for c in np.unique(segs.ring)}
    for s, c in zip(*np.nonzero(segs.sign), strict=True):
        keys[segs.ring[s, c]].append(2 * s + c)
    assert {c: k for c, k in keys.items() if k} == order  # every signed entry, in order


def test_a_lattice_is_a_few_long_runs():
    zw = np.zeros((161, 65, 3))
    zw[..., 0], zw[..., 1] = np.arange(161)[:, None], np.arange(65)[None, :]
    # spanwise: two runs of all lines; chordwise: two a row; mirrored, the same for the images
    # and the root's row of chordwise segments in the plane left out (a run of 63 and of 1)
    for mirror, expected in ((False, 2 + 2 * 160), (True, 2 * (2 + 2 * 160 + 1))):
        segs = with_images(ring_segments(zw), mirror)
        runs, _ = _ring_runs(*_ring_sign_views(segs.ring, segs.sign), 160 * 64)
        assert len(runs) == expected
        assert runs[:, 2].sum() == np.count_nonzero(segs.sign)


def test_a_ring_outside_the_columns_is_rejected(rng):
    p, nrm, segs, n_cols = random_list(rng)
    with pytest.raises(ValueError, match="ring"):
        normalwash_influence(p, nrm, segs.a, segs.b, segs.ring, segs.sign, n_cols - 1, 1e-3)
