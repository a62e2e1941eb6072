"""Far-field expansion of vortex segments (aero.far_field) and its use for the distant wake of
the UVLM stepper (aero.unsteady._FarWake): the error against the direct Biot-Savart sum within
the proven bound (F5), the bound near the error, and the budget kept."""

import numpy as np
import pytest

from flexwing.aero import rectangular_wing, unsteady
from flexwing.aero.biot_savart import induced_velocity
from flexwing.aero.far_field import cluster_velocity, far_field_velocity
from flexwing.aero.gust import one_minus_cosine_gust
from flexwing.aero.lattice import ring_segments
from flexwing.aero.system import Wake, build_system, induced_by_all
from flexwing.aero.unsteady import UVLM, UVLMOptions

CORE = 1e-6


def _ring_cluster(rng):
    """A 4 x 4 patch of rings with wavy corners and strengths about 1 (net segment strengths)."""
    y, x = np.meshgrid(np.linspace(0, 1, 5), np.linspace(0, 1, 5))
    zeta = np.stack([x, y, 0.05 * rng.normal(size=x.shape)], -1) - 0.5
    segs = ring_segments(zeta)
    return segs.a, segs.b, segs.strengths(rng.normal(1.0, 0.3, (4, 4)))


def _random_cluster(rng):
    a = rng.uniform(-0.4, 0.4, (30, 3))
    return a, a + rng.normal(0.0, 0.1, (30, 3)), rng.normal(0.0, 1.0, 30)


@pytest.mark.parametrize("make", [_ring_cluster, _random_cluster])
def test_cluster_expansion_error_is_within_its_bound_and_near_it(make):
    """(F4) of one cluster at orders 0-10 and distances 1.5-8 cluster radii: the error against
    the direct sum never exceeds (F5), and the largest error over 200 directions is at least
    1/200 of the largest bound (measured: 1/120 to 1/5; (F5) sums |Gamma| l with no
    cancellation and takes |P_n| = 1)."""
    rng = np.random.default_rng(1)
    a, b, g = make(rng)
    centre = 0.5 * (np.minimum(a, b).min(0) + np.maximum(a, b).max(0))
    rho = max(np.linalg.norm(a - centre, axis=1).max(), np.linalg.norm(b - centre, axis=1).max())
    unit = rng.normal(size=(200, 3))
    unit /= np.linalg.norm(unit, axis=1)[:, None]
    for distance in (1.5, 2.0, 4.0, 8.0):
        x = centre + distance * rho * unit
        ref = induced_velocity(x, a, b, g, CORE)
        for p in (0, 2, 4, 6, 8, 10):
            u, bound = cluster_velocity(x, a, b, g, p)
            err = np.linalg.norm(u - ref, axis=1)
            # round-off of the sums: 1e-13 of the velocity
            assert np.all(err <= bound + 1e-13 * np.abs(ref).max()), (distance, p)
            assert err.max() >= bound.max() / 200.0, (distance, p)


def _mirrored_wake(rng, rows=30, span=8):
    """A wake of rows x span rings behind a unit-chord wing of semi-span 2, mirrored in y = 0,
    sagging and rolling up a little, its strengths an elliptic loading shed with a gust."""
    x = 1.0 + 0.25 * np.arange(rows + 1)
    y = np.linspace(0.0, 2.0, span + 1)
    X, Y = np.meshgrid(x, y, indexing="ij")
    Z = -0.02 * (X - 1.0) + 0.01 * np.sin(3.0 * Y) * (X - 1.0) ** 0.5
    zeta = np.stack([X, Y, Z], -1)
    ym = 0.5 * (y[:-1] + y[1:])
    gamma = np.sqrt(1.0 - (ym / 2.0) ** 2)[None, :] * (1.0 + 0.2 * np.sin(0.4 * np.arange(rows)))[
        :, None
    ] + 0.01 * rng.normal(size=(rows, span))
    return Wake(zeta, gamma, True)


def test_far_field_of_a_mirrored_wake_within_its_budget():
    """The distant rows (behind row 6) of a mirrored wake at the points of a wing ahead of it:
    the expansion and the direct sum of the same rows, images included, differ by no more
    than the bound at each point, and the bound stays within the budget."""
    rng = np.random.default_rng(2)
    wake = _mirrored_wake(rng)
    split = 6
    a, b, g, images = unsteady._distant_segments([wake], split)
    assert images  # a mirrored wake: the images by (F9)
    # the same rows by the lattice kernel (their rings, images included) less their front line
    rows = Wake(wake.zeta_A[split:], wake.gamma[split:], True)
    front = wake.zeta_A[split]
    pts = np.stack(np.meshgrid(np.linspace(0.0, 1.0, 6), np.linspace(0.05, 1.95, 20),
                               [0.0], indexing="ij"), -1).reshape(-1, 3)  # fmt: skip
    system = build_system([rectangular_wing(4.0, 1.0, 2, 4)])  # unused bound part (bound=False)
    ref = induced_by_all(pts, system, np.zeros(system.n_rings), [rows], CORE, False)
    fa, fb = (
        np.concatenate([front[:-1], front[1:] * [1, -1, 1]]),
        np.concatenate([front[1:], front[:-1] * [1, -1, 1]]),
    )
    ref -= induced_velocity(pts, fa, fb, np.concatenate([wake.gamma[split]] * 2), CORE)
    flip = np.array([1.0, -1.0, 1.0])
    both = np.concatenate([a, b * flip]), np.concatenate([b, a * flip]), np.concatenate([g, g])
    np.testing.assert_allclose(induced_velocity(pts, *both, CORE), ref, atol=1e-14)
    budget = 1e-6 * np.abs(ref).max()
    u, bound = far_field_velocity(pts, a, b, g, budget, CORE, images=True)
    u_list, bound_list = far_field_velocity(pts, *both, budget, CORE)  # images in the list
    np.testing.assert_allclose(u_list, ref, atol=np.max(bound_list) + 1e-13 * np.abs(ref).max())
    err = np.linalg.norm(u - ref, axis=1)
    assert bound.max() > 0.0  # the expansion was used
    assert np.all(err <= bound + 1e-13 * np.abs(ref).max())
    assert bound.max() <= budget


def test_far_wake_with_and_without_the_expansion_agree_within_the_budget(monkeypatch):
    """A wing in a gust with a 16-chord wake: the distant tier by the expansion and by the
    direct sum differ at the step's points by at most the expansion's bound, itself at most
    FAR_FIELD_SHARE of FAR_WAKE_RTOL of the wind; the steps' strengths agree to that order."""
    monkeypatch.setattr(unsteady, "FAR_FIELD_ABOVE", 0)
    g = rectangular_wing(8.0, 1.0, 4, 8)
    alpha = np.radians(4.0)
    flow = one_minus_cosine_gust(12.0 * np.array([np.cos(alpha), 0, np.sin(alpha)]), 2.0, 0.5,
                                 (0.0, 0.0, 1.0), 0.0)  # fmt: skip

    def stepped(far_field: bool):
        monkeypatch.setattr(unsteady, "FAR_FIELD", far_field)
        uv = UVLM(g, flow, options=UVLMOptions(wake_length_chords=16.0))
        st = uv.initial_state("steady")
        for _ in range(3):
            st, _ = uv.step(st)
        return uv, st

    uv_on, st_on = stepped(True)
    uv_off, st_off = stepped(False)
    far = uv_on._far  # the last step's: its distant tier by the expansion
    points, v_on = far.cache["distant"][0], far.cache["distant"][1]
    # the direct sum of _FarWake.velocity: the distant rows less their front line
    a, b, gam = far.front_segments(far.split)
    ref = induced_by_all(points, far.system, far.state.gamma, far.rows(far.split, None), CORE,
                         False) - induced_velocity(points, a, b, gam, CORE)  # fmt: skip
    system = build_system([g])
    wind = uv_on.flow(system.colloc_A, st_on.t) - system.colloc_vel_A
    budget = unsteady.FAR_WAKE_RTOL * np.abs(wind).max()
    assert far.far_error > 0.0
    assert np.linalg.norm(v_on - ref, axis=1).max() <= far.far_error
    assert far.far_error <= unsteady.FAR_FIELD_SHARE * budget
    # a velocity change of at most 5e-8 of the wind moves the strengths by about as much
    np.testing.assert_allclose(st_on.gamma, st_off.gamma, atol=1e-6 * np.abs(st_off.gamma).max())
