"""Coupled linear model: the exact frequency-domain roots against the full-order dense model,
the Newmark beam, the labelled state-space object."""

from __future__ import annotations

import numpy as np
import pytest

from flexwing.analysis.stability import track_branches
from flexwing.cases import ricketts_doggett
from flexwing.linear.assemble import coupled_model
from flexwing.linear.beam import linear_beam, newmark_pz, newmark_state_space
from flexwing.linear.statespace import continuous_eigenvalues, frequency_damping, load_npz


@pytest.fixture(scope="module")
def small():
    ac = ricketts_doggett(0.0, n_elements=8, m_chordwise=4)
    return coupled_model(ac, n_modes=6, wake_chords=4.0)


@pytest.mark.parametrize("V", [60.0, 115.0])
def test_tracked_roots_are_full_order_dense_eigenvalues(small, V):
    """Issue 5: no approximation may move the critical eigenvalue by more than 0.1 % against the
    full-order dense solution. The branch roots (Woodbury frequency-domain form) agree with
    LAPACK eigenvalues of the assembled A to ~1e-9 relative."""
    ss = small.state_space(V, 1.0)
    lam_dense = continuous_eigenvalues(ss.eigenvalues(), ss.dt)
    lam, _ = track_branches(small, np.array([40.0, 50.0, V]), 1.0)
    for l in lam[-1]:
        err = np.min(np.abs(lam_dense - l)) / abs(l)
        assert err < 1e-3 * 1e-3, (l, err)


def test_dense_model_is_stable_at_rest_and_named(small, tmp_path):
    ss = small.state_space(30.0, 1.0)
    assert len(ss.state_names) == ss.n_states == ss.A.shape[0]
    assert len(ss.input_names) == ss.B.shape[1]
    assert len(ss.output_names) == ss.C.shape[0]
    assert np.abs(ss.eigenvalues()).max() < 1.0
    sys = ss.to_control()
    assert sys.dt == ss.dt and sys.nstates == ss.n_states
    paths = ss.save(tmp_path / "model")
    assert all(p.exists() for p in paths)
    back = load_npz(paths[0])
    assert np.allclose(back.A, ss.A) and back.state_names == ss.state_names


def test_newmark_state_space_matches_z_domain_roots():
    """Eigenvalues of the Newmark beam alone are the roots of M / (dt^2 s(z)) + K = 0."""
    beam = linear_beam(ricketts_doggett(0.0, n_elements=6).structure, n_modes=3)
    dt, alpha = 1e-3, 0.01
    z = np.linalg.eigvals(newmark_state_space(beam, dt, alpha).A)
    for w2 in np.diag(beam.K):
        res = [abs(1.0 / (dt**2 * newmark_pz(zz, alpha)[1]) + w2) / w2 for zz in z]
        assert min(res) < 1e-8
    f, zeta = frequency_damping(continuous_eigenvalues(z, dt))
    assert np.all(zeta > 0) and np.all(zeta < 0.05)  # numerical damping, small


def test_coupling_is_conservative(small):
    """Phi^T T_f = (T_s Phi)^T: the load transfer does the work of the lattice forces."""
    assert np.allclose(small.TfPhi, small.Z.T, atol=1e-12 * np.abs(small.Z).max())
