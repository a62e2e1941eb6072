"""The wake full-velocity influence matrix A*_U reproduces the direct Biot-Savart sum."""

import numpy as np

from flexwing.aero.lattice import rectangular_wing
from flexwing.aero.system import Wake, build_system, induced_by_all, wake_velocity_aic


def test_wake_velocity_aic_matches_direct_sum(rng):
    for mirror in (False, True):
        grid = rectangular_wing(4.0, 1.0, 3, 5, mirror=mirror)
        system = build_system([grid])
        te = grid.zeta_A[-1]
        rows = np.stack([te + np.array([0.3 * k, 0.0, 0.02 * k]) for k in range(5)])
        wake = Wake(rows, rng.normal(size=(4, grid.shape[1])), mirror)
        pts = system.colloc_A + np.array([0.0, 0.0, 0.05])
        AU = wake_velocity_aic([wake], pts, 1e-6)
        direct = induced_by_all(pts, system, np.zeros(system.n_rings), [wake], 1e-6, bound=False)
        assert np.allclose(np.einsum("pir,r->pi", AU, wake.gamma.ravel()), direct, atol=1e-12)
