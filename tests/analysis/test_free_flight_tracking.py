"""One root tracker for the clamped and the free-flight searches (analysis/stability.py): the
free-flight roots are followed by Newton on T(lambda) with dense eigensolves only where the rigid
set may change, and a ScheduledModel's roots use the time step of its own model at each speed."""

from __future__ import annotations

import numpy as np
import pytest

from flexwing.analysis.free_flight import free_flight_stability
from flexwing.analysis.stability import track_branches
from flexwing.cases import ricketts_doggett
from flexwing.cases.sfw import sfw
from flexwing.linear.assemble import coupled_model
from flexwing.linear.scheduled import ScheduledModel

TINY = {"n_elements": 10, "m_chordwise": 2}


def test_free_flight_roots_are_eigenvalues_of_A_without_a_dense_solve_per_speed():
    """Tiny SFW about the undeformed lattice, 5 speeds: fewer dense eigensolves than speeds,
    and every tracked root (elastic and rigid) is an eigenvalue z = exp(lambda dt) of the full
    discrete A. Tolerance 1e-7 in z: Newton stops at |d lambda| <= 1e-10 max(|lambda|, 1) and
    the dense eigenvalues carry round-off of a few 1e-12 |A|."""
    ac = sfw(0.1, **TINY)
    model = coupled_model(ac, 6, 2.0, 0.01, 2)
    speeds = np.arange(30.0, 46.5, 4.0)
    r = free_flight_stability(ac, speeds, n_modes=6, model=model)
    assert r.parameters["n_dense_solves"] < len(speeds)
    assert "short period" in r.branch_names
    out = r.to_dict()  # the lowest-speed instability of any kind is in the result, not the CLI
    assert {"first_instability_ms", "first_instability"} <= out.keys()
    for V, row in zip(speeds, r.eigenvalues, strict=True):
        ss = model.state_space(float(V), 1.225)
        z = np.linalg.eigvals(ss.A)
        for lam in row[np.isfinite(row)]:
            assert np.min(np.abs(z - np.exp(lam * ss.dt))) < 1e-7, (V, lam)


@pytest.fixture(scope="module")
def two_lattices():
    """One wing on 2 and on 4 chordwise panels: the same beam, wake panels of different ds."""
    wing = ricketts_doggett(0.0, n_elements=6, m_chordwise=2)
    fine = ricketts_doggett(0.0, n_elements=6, m_chordwise=4)
    return coupled_model(wing, 4, 2.0, 0.01, 2), coupled_model(fine, 4, 2.0, 0.01, 2)


def test_scheduled_model_roots_use_its_model_time_step(two_lattices):
    """A ScheduledModel whose model at every speed has another wake panel than its reference:
    its roots are those of that model (lambda = ln z / dt with that model's dt = ds / V), not
    rescaled by the reference's ds (before: off by ds ratio 2). Tolerance: Newton's 1e-10
    relative stop, times the conditioning of the roots."""
    coarse, fine = two_lattices
    assert fine.ds != pytest.approx(coarse.ds)
    scheduled = ScheduledModel(lambda V: fine, coarse)
    speeds = np.array([40.0, 50.0])
    lam_s, _ = track_branches(scheduled, speeds, 1.0)
    lam_f, _ = track_branches(fine, speeds, 1.0)
    ok = np.isfinite(lam_f)
    assert np.array_equal(np.isfinite(lam_s), ok) and ok.any()
    np.testing.assert_allclose(lam_s[ok], lam_f[ok], rtol=1e-8)


def test_scheduled_model_time_step_is_its_model_at_that_speed(two_lattices):
    """ScheduledModel.dt(V) is the time step of its model at V (was the reference's ds / V,
    a factor 2 off here; every caller of dt then read a wrong lambda = ln z / dt)."""
    coarse, fine = two_lattices
    scheduled = ScheduledModel(lambda V: fine, coarse)
    assert scheduled.dt(40.0) == fine.dt(40.0) != coarse.dt(40.0)
