"""The compiled Newmark kinematics and convergence norms of the moving-frame Newton step
(issue 19: a free-flight step's beam Newton, ~10 numpy calls a residual) against the numpy
formulas they replace (here, as their oracles)."""

import numpy as np
import pytest

from flexwing.cases import sfw
from flexwing.structure import body_frame as bf
from flexwing.structure.assembly import BeamState, nodal_rotations
from flexwing.structure.frame_kernels import (
    free_norm_max_kernel,
    newmark_kinematics_kernel,
    newton_measures_kernel,
    trial_update_kernel,
)
from flexwing.structure.rotations import rot_to_crv

# the same element-wise operations as numpy; only R R_n^T (a 3-term sum per entry, BLAS in
# numpy) and the norms' sums (BLAS dot) are summed in another order: round-off of unit terms
ROUND = 1e-13


@pytest.fixture(scope="module")
def states():
    ac = sfw(0.125, n_elements=8, m_chordwise=3)
    rng = np.random.default_rng(0)
    p = ac.structure.node_pos_A
    N = len(p)
    st0 = BeamState(p + 0.01 * rng.standard_normal(p.shape), 0.05 * rng.standard_normal(p.shape))
    st1 = BeamState(st0.pos_A + 1e-3 * rng.standard_normal(p.shape),
                    st0.psi + 1e-2 * rng.standard_normal(p.shape))  # fmt: skip
    mask = np.ones(6 * N)
    mask[:6] = 0.0  # one attached node
    return ac, st0, st1, mask, rng


def _numpy_kinematics(st0, st1, mask, ed, ar, dt, b, g):
    """D = (x - x_n, log(R R_n^T)) per node and the Newmark relations, vectorised."""
    dth = rot_to_crv(st1.R @ np.swapaxes(st0.R, -1, -2))
    D = np.concatenate([st1.pos_A - st0.pos_A, dth], axis=1).ravel() * mask
    a1 = (D - dt * ed - dt**2 * (0.5 - b) * ar) / (b * dt**2)
    y1 = ed + dt * ((1 - g) * ar + g * a1)
    return D, y1 * mask, a1 * mask


def test_newmark_kinematics_kernel_matches_numpy(states):
    ac, st0, st1, mask, rng = states
    n = 6 * len(st0.pos_A)
    ed, ar = rng.standard_normal(n), 10 * rng.standard_normal(n)
    dt, (g, b) = 0.01, bf.newmark_parameters(0.02)
    got = newmark_kinematics_kernel(st1.R, st0.R, st1.pos_A, st0.pos_A, mask, ed, ar, dt, b, g)
    want = _numpy_kinematics(st0, st1, mask, ed, ar, dt, b, g)
    for x, y in zip(got, want, strict=True):
        # a1 scales D by 1/(b dt^2) ~ 4e4: round-off of D times that
        np.testing.assert_allclose(x, y, rtol=0, atol=ROUND * max(1.0, np.abs(y).max()))


def test_norm_kernels_match_numpy(states):
    ac, st0, st1, mask, rng = states
    n = 6 * len(st0.pos_A)
    free = np.flatnonzero(mask)
    a, b, c = (rng.standard_normal(n) * s for s in (1.0, 30.0, 2.0))
    assert free_norm_max_kernel(free, a, b, c) == pytest.approx(
        max(np.linalg.norm(v[free]) for v in (a, b, c)), rel=ROUND
    )
    r, dz, beta = rng.standard_normal(n + 6), rng.standard_normal(len(free) + 6), rng.random(6)
    rn, r_S, r_R, dz_n, size = newton_measures_kernel(
        r, free, n, dz, st1.pos_A, ac.structure.node_pos_A, st1.psi, beta
    )
    unk = np.concatenate([free, n + np.arange(6)])
    want_size = 1 + np.linalg.norm(st1.as_vector(ac.structure)) + np.linalg.norm(beta)
    want = (np.linalg.norm(r[unk]), np.linalg.norm(r[free]), np.linalg.norm(r[n:]),
            np.linalg.norm(dz), want_size)  # fmt: skip
    np.testing.assert_allclose((rn, r_S, r_R, dz_n, size), want, rtol=ROUND, atol=0)


def test_trial_update_kernel_matches_beam_state_updated(states):
    """x + dx, the composed rotation's CRV (rescaled past pi) and its R, as the numpy path."""
    ac, st0, st1, mask, rng = states
    dq = 0.1 * rng.standard_normal(6 * len(st1.pos_A)) * mask
    dq[9:12] = [2.0, 2.5, 1.0]  # a spin composing to near pi (the log's far branch)
    pos, psi, R = trial_update_kernel(st1.pos_A, st1.R, dq)
    want = st1.updated(dq)
    np.testing.assert_array_equal(pos, want.pos_A)
    np.testing.assert_allclose(psi, want.psi, rtol=0, atol=ROUND)
    np.testing.assert_allclose(R, nodal_rotations(want.psi), rtol=0, atol=ROUND)
    assert np.all(np.linalg.norm(psi, axis=1) <= np.pi + 1e-12)
