"""The coupled step's packing fast paths (issue 19, seventh session) equal the paths they
replace bit for bit: ring_grids' sides and mirror-plane weights from the corners (not the
segment list), the image's strengths shared with its grid, gradient_bound's segment lengths
shared with the image."""

import numpy as np

from flexwing.aero import biot_savart as bs
from flexwing.aero.lattice import in_mirror_plane, ring_segments
from flexwing.aero.unsteady import _FLIP_Y

FLIP = np.array([1.0, -1.0, 1.0])


def _grid(shape, seed):
    """A random ring grid with a line of corners in y = 0 and one a round-off off it."""
    z = np.random.default_rng(seed).normal(size=shape)
    z[:, 0, 1] = 0.0
    z[:, 1, 1] = 1e-14
    return z


def _old_sides_and_weights(zeta, mirror):
    """The packing before: the segment list's b - a and in_mirror_plane, padded."""
    m, n = zeta.shape[0] - 1, zeta.shape[1] - 1
    s = ring_segments(zeta)
    keep = (~in_mirror_plane(s)).astype(float) if mirror else np.ones(len(s))
    out = []
    for w in (1.0, -1.0) if mirror else (1.0,):
        r0 = s.b - s.a if w > 0 else (s.b - s.a) * FLIP
        out.append((bs._pad_spanwise(r0, m, n), bs._pad_spanwise(w * keep, m, n)))
    return out


def _bits(x):
    return np.asarray(x, dtype=np.float64).view(np.int64)


def test_ring_grids_sides_and_weights_equal_the_segment_list_bit_for_bit():
    for shape, mirror in [((9, 33, 3), True), ((5, 7, 3), False), ((2, 4, 3), True)]:
        zeta = _grid(shape, 1)
        g = bs.ring_grids([zeta], [mirror], 1e-3)
        old = _old_sides_and_weights(zeta, mirror)
        r0 = np.concatenate([o[0] for o in old])
        l2 = np.einsum("si,si->s", r0, r0)
        weight = np.concatenate([o[1] for o in old]) * (l2 > 0.0)
        # bits, so that a sign of zero counts too
        np.testing.assert_array_equal(_bits(np.stack([g.r0x, g.r0y, g.r0z], 1)), _bits(r0))
        np.testing.assert_array_equal(_bits(g.weight), _bits(weight))
        assert g.n_plain == int(old[0][1].astype(bool).sum()) * len(old)


def test_image_strengths_equal_its_grids():
    zeta = _grid((6, 9, 3), 2)
    gamma = np.random.default_rng(3).normal(size=(5, 8))
    g = bs.ring_grids([zeta], [True], 1e-3)
    s = bs._segment_strengths(g, [gamma])
    half = len(s) // 2
    np.testing.assert_array_equal(s[:half], s[half:])
    flat = ring_segments(zeta).strengths(gamma)
    np.testing.assert_array_equal(s[:half], bs._pad_spanwise(flat, 5, 8))


def test_image_segment_lengths_equal_the_grids_bit_for_bit():
    """gradient_bound takes the image's lengths from its grid: |(x, -y, z)| = |(x, y, z)|."""
    zeta = _grid((12, 9, 3), 4)
    for ax in (0, 1):
        mine = np.linalg.norm(np.diff(zeta, axis=ax), axis=-1)
        image = np.linalg.norm(np.diff(zeta * _FLIP_Y, axis=ax), axis=-1)
        np.testing.assert_array_equal(_bits(mine), _bits(image))


def test_lazy_bound_segments_with_images_equal_the_eager_build():
    """build_system leaves segments_all to when it is asked; it and its count equal the eager
    per-surface build (with_images of each surface's ring_segments) bit for bit."""
    from flexwing.aero.lattice import Segments, SurfaceGrid, with_images
    from flexwing.aero.system import build_system

    grids = [
        SurfaceGrid("wing", _grid((5, 9, 3), 5), np.zeros((5, 9, 3)), True),
        SurfaceGrid("fin", _grid((3, 4, 3), 6) + [0.0, 2.0, 0.0], np.zeros((3, 4, 3))),
    ]
    system = build_system(grids)
    offsets = [0, 4 * 8]
    eager = Segments.concat(
        [
            with_images(ring_segments(g.zeta_A, offset=o), g.mirror)
            for g, o in zip(grids, offsets, strict=True)
        ]
    )
    for name in ("a", "b", "ring", "sign"):
        np.testing.assert_array_equal(getattr(system.segments_all, name), getattr(eager, name))
    assert system.n_segments_all == len(eager)


def test_gradient_bound_unchanged_by_the_padding_and_shared_lengths():
    """gradient_bound (zero rings padded by hand, the image's lengths its grid's) equals the
    bound built with np.pad and the image's own lengths, bit for bit."""
    from flexwing.aero.system import Wake
    from flexwing.aero.unsteady import gradient_bound

    rng = np.random.default_rng(7)
    zeta = np.stack(np.meshgrid(np.arange(13.0), np.arange(1.0, 8.0), [0.5], indexing="ij"), -1)
    zeta = zeta[..., 0, :] + 0.01 * rng.normal(size=(13, 7, 3))
    wake = Wake(zeta, rng.normal(size=(12, 6)), True)
    points = rng.normal(size=(20, 3)) - [3.0, 0.0, 0.0]
    got = gradient_bound(points, [wake], 2, 9, 1e-3)

    # the same sum built the old way, term by term
    e = zeta[-1].mean(0) - zeta[2].mean(0)
    e = e / np.linalg.norm(e)
    front = float((points @ e).max())
    gamma, zw, rear = wake.gamma[2:9], zeta[2:10], wake.gamma[9]
    g_span = np.abs(np.diff(np.vstack([0.0 * rear, gamma, rear]), axis=0))
    g_span[0] = 0.0
    g_chord = np.abs(np.diff(np.pad(gamma, ((0, 0), (1, 1))), axis=1))
    from scipy.spatial import cKDTree

    tree, dist, weight = cKDTree(points), [], []
    for z in (zw, zw * _FLIP_Y):
        d = z @ e - front
        d[:8] = tree.query(z[:8].reshape(-1, 3))[0].reshape(z[:8].shape[:2])
        for ax, g in ((1, g_span), (0, g_chord)):
            length = np.linalg.norm(np.diff(z, axis=ax), axis=-1)
            ends = d[:, :-1] + d[:, 1:] if ax == 1 else d[:-1] + d[1:]
            dist.append((0.5 * (ends - length)).ravel())
            weight.append((g * length).ravel() / (2.0 * np.pi))
    dist, weight = np.concatenate(dist), np.concatenate(weight)
    keep = weight > 0.0
    for delta in (0.0, 0.1):
        r = dist[keep] - delta
        assert got(delta) == float(np.sum(weight[keep] / r**3))
