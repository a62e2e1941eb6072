"""The distant wake's velocity with float32 terms (biot_savart.grid_induced_velocity_mixed): its
error at every point within the bound (M1)-(M4) it returns, float64 where the bound's premise
fails or exceeds the allowance, and on the R&D gust case the bound below the coupling budget."""

import numpy as np
import pytest

from flexwing.aero import biot_savart, unsteady
from flexwing.aero.biot_savart import grid_induced_velocity, grid_induced_velocity_mixed, ring_grids
from flexwing.aero.unsteady import UVLMOptions
from flexwing.cases import ricketts_doggett
from flexwing.coupling.dynamic import GustSpec, simulate_aeroelastic


def _wake(rng, rows=12, cols=9, chord=0.1):
    """A rippled wake grid (rows + 1, cols + 1, 3) behind x = 0 and strengths of both signs."""
    x, y = np.meshgrid(chord * np.arange(rows + 1), np.linspace(0.0, 0.6, cols + 1), indexing="ij")
    z = 0.01 * rng.standard_normal(x.shape)
    return np.stack([x, y, z], axis=-1), rng.uniform(-1.0, 1.0, (rows, cols))


@pytest.mark.parametrize("mirror", [False, True])
def test_float32_error_is_within_the_bound_it_returns(mirror):
    rng = np.random.default_rng(19)
    zeta, gamma = _wake(rng)
    grids = ring_grids([zeta], [mirror], 1e-6)
    # points ahead of the wake at 0.05-30 of its length, and beside its side edge
    dist = np.geomspace(0.05, 30.0, 40)[:, None] * 1.2
    pts = np.concatenate([
        np.column_stack([-dist[:, 0], rng.uniform(0.0, 0.6, 40), rng.uniform(-0.2, 0.2, 40)]),
        np.column_stack([rng.uniform(0.0, 1.2, 20), 0.6 + np.geomspace(0.02, 3.0, 20),
                         rng.uniform(-0.1, 0.1, 20)]),
    ])  # fmt: skip
    v64 = grid_induced_velocity(pts, grids, [gamma])
    v32, bound = grid_induced_velocity_mixed(pts, grids, [gamma], np.inf)
    err = np.linalg.norm(v32 - v64, axis=1)
    used = bound > 0.0
    # every point beyond the segments it sees at less than 90 degrees takes float32
    assert used[:40].all()
    # the bound holds (the float64 reference's own round-off, ~1e-16 relative, is far below u)
    assert (err[used] <= bound[used]).all()
    # and is not vacuous: its largest within 1e3 of the largest error (it sums |terms|, so
    # where the terms cancel it is looser point by point)
    assert bound[used].max() <= 1e3 * err[used].max()
    # float64 (bound 0) exactly where the premise t' >= 0 fails: points beside a segment
    np.testing.assert_array_equal(v32[~used], v64[~used])


def _ahead(seed):
    """A mirrored rippled wake, 30 points ahead of it at 0.2-20 of its length, the float64
    velocity there, and the float32 one with its bound at no allowance."""
    zeta, gamma = _wake(np.random.default_rng(seed))
    grids = ring_grids([zeta], [True], 1e-6)
    pts = np.column_stack([-np.geomspace(0.2, 20.0, 30), np.full(30, 0.3), np.zeros(30)])
    v32, bound = grid_induced_velocity_mixed(pts, grids, [gamma], np.inf)
    return grids, [gamma], pts, grid_induced_velocity(pts, grids, [gamma]), v32, bound


def test_float32_falls_back_to_float64_where_the_bound_exceeds_the_allowance():
    grids, gamma, pts, v64, _, bound = _ahead(3)
    gamma = gamma[0]
    allowance = float(np.median(bound))
    v, b = grid_induced_velocity_mixed(pts, grids, [gamma], allowance)
    over = bound > allowance
    assert over.any() and (~over).any()
    np.testing.assert_array_equal(v[over], v64[over])
    assert (b[over] == 0.0).all() and (b[~over] <= allowance).all()


def test_dropped_front_line_is_the_rows_less_their_first_spanwise_line():
    rng = np.random.default_rng(5)
    zeta, gamma = _wake(rng)
    grids = ring_grids([zeta], [True], 1e-6)
    pts = np.column_stack([-np.geomspace(0.5, 5.0, 10), np.full(10, 0.2), np.zeros(10)])
    front = biot_savart.induced_velocity(pts, zeta[0, :-1], zeta[0, 1:], gamma[0], 1e-6)
    front += biot_savart.induced_velocity(pts, zeta[0, 1:] * [1, -1, 1], zeta[0, :-1] * [1, -1, 1],
                                          gamma[0], 1e-6)  # fmt: skip
    v, bound = grid_induced_velocity_mixed(pts, grids, [gamma], np.inf, drop_front=True)
    ref = grid_induced_velocity(pts, grids, [gamma]) - front
    assert (np.linalg.norm(v - ref, axis=1) <= bound + 1e-14 * np.abs(ref).max()).all()


def test_rd_gust_distant_rows_bound_is_below_the_coupling_budget(monkeypatch):
    """R&D wing 8 x 32, 10-chord wake, 60 m/s into a 1-cos gust: at every evaluation of the
    distant rows the float32 error is within its bound, and the bound within MIXED_SHARE of
    FAR_WAKE_RTOL of the wind (0.1 of the coupling tolerance), so the reuse test keeps room."""
    seen = []
    mixed = unsteady._FarWake._mixed

    def checked(self, points, allowance, core_radius):
        fresh = mixed(self, points, allowance, core_radius)
        rows = self.rows(self.split, None)
        grids = ring_grids([w.zeta_A for w in rows], [w.mirror for w in rows], core_radius)
        _, bound = grid_induced_velocity_mixed(points, grids, [w.gamma for w in rows], np.inf,
                                               drop_front=True)  # fmt: skip
        front = self.front_segments(self.split)
        ref = grid_induced_velocity(points, grids, [w.gamma for w in rows])
        ref -= biot_savart.induced_velocity(points, *front, core_radius)
        seen.append((np.linalg.norm(fresh - ref, axis=1), bound, allowance))
        return fresh

    monkeypatch.setattr(unsteady._FarWake, "_mixed", checked)
    monkeypatch.setattr(unsteady, "MIXED_PRECISION", True)
    chord, speed, m = 0.127, 60.0, 8
    ac = ricketts_doggett(0.0, n_elements=32, m_chordwise=m, n_span_per_element=1)
    dt = chord / (m * speed)
    simulate_aeroelastic(ac, speed, t_end=12 * dt, alpha_deg=1.0, rho=1.0, dt=dt,
                         gust=GustSpec("1-cos", 1.0, 5 * chord), coupling="strong",
                         initial="undeformed", progress=False,
                         uvlm_options=UVLMOptions(rho=1.0, wake_length_chords=10.0))  # fmt: skip
    assert len(seen) >= 10
    budget = unsteady.FAR_WAKE_RTOL * speed  # the wind at the collocation points ~ V
    for err, bound, allowance in seen:
        assert allowance <= unsteady.MIXED_SHARE * budget * 1.05
        assert (bound <= allowance).all() and (err <= bound).all()
        assert bound.min() > 0.0  # float32 at every point


def test_failing_probe_points_send_every_point_to_float64():
    grids, gamma, pts, v64, v_all, b_all = _ahead(7)
    gamma = gamma[0]
    # the nearest points fail a tight allowance: all points in float64 (bound 0)
    tight = float(np.median(b_all))
    v, b = grid_induced_velocity_mixed(pts, grids, [gamma], tight, probe=np.arange(4))
    np.testing.assert_array_equal(v, v64)
    assert (b == 0.0).all()
    # probes that pass change nothing: each point is evaluated on its own
    v, b = grid_induced_velocity_mixed(pts, grids, [gamma], np.inf, probe=np.arange(25, 30))
    np.testing.assert_array_equal(v, v_all)
    np.testing.assert_array_equal(b, b_all)
