"""What the sub-iterations of a coupled step reuse of the bound lattice (aero.unsteady.BOUND_RTOL):
the LU of its AIC; the same converged history as refactorising every sub-iteration."""

import numpy as np
import pytest
import scipy.linalg

from flexwing.aero import unsteady
from flexwing.aero.lattice import aircraft_grids, moved
from flexwing.cases import ricketts_doggett
from flexwing.coupling.dynamic import GustSpec, simulate_aeroelastic

V = 30.0
STEPS = 8


@pytest.fixture(scope="module")
def wing():
    return ricketts_doggett(0.0, n_elements=4, m_chordwise=4)


def _run(wing, monkeypatch):
    """A strongly coupled gust run; returns the history and the LU factorisations it made."""
    calls: list = []
    real = scipy.linalg.lu_factor

    def counting(*a, **k):
        calls.append(1)
        return real(*a, **k)

    monkeypatch.setattr(unsteady.scipy.linalg, "lu_factor", counting)
    dt = 0.127 / 4 / V
    h = simulate_aeroelastic(wing, V, t_end=STEPS * dt, alpha_deg=2.0, initial="undeformed",
                             gust=GustSpec("1-cos", 1.0, 0.5), progress=False)  # fmt: skip
    return h, len(calls)


def test_reused_bound_factor_keeps_the_converged_history(wing, monkeypatch):
    """The sub-iterations move the lattice by ~1e-8 of a panel: reusing the step's LU moves
    the tip history by far less than the coupling tolerance (1e-6 of the loads; 1e-9 of the
    motion checked), with fewer factorisations than one a sub-iteration (here the last pass of
    every step reuses the step's LU; on the R&D wing 8 x 32 the second one too)."""
    h, n_reused = _run(wing, monkeypatch)
    monkeypatch.setattr(unsteady, "BOUND_RTOL", -1.0)  # refactorise every sub-iteration
    exact, n_exact = _run(wing, monkeypatch)
    scale = np.abs(exact.tip_displacement).max()
    assert scale > 1e-6
    np.testing.assert_allclose(h.tip_displacement, exact.tip_displacement, atol=1e-9 * scale)
    np.testing.assert_array_equal(h.subiterations, exact.subiterations)
    assert n_exact == int(exact.subiterations[1:].sum())  # the old path: one LU a pass
    assert n_reused <= n_exact - STEPS, (n_reused, n_exact)


def test_shape_change_sees_strain_and_mirror_motion_not_translation(wing):
    """A rigid translation along x or z leaves a mirrored surface's AIC as it is (0); a
    chordwise stretch by e gives e; a sideways shift s gives 2 s / shortest side (the image
    moves)."""
    (g,) = aircraft_grids(wing)
    z = g.zeta_A
    zd = g.zeta_dot_A
    ref = unsteady._ShapeRef((g,))  # the bound AIC's geometry change from g
    shifted = moved(g, z + [1e-3, 0.0, 2e-3], zd)
    assert ref.change((shifted,)) == pytest.approx(0.0, abs=1e-12)
    stretched = moved(g, z * [1.0 + 1e-5, 1.0, 1.0], zd)  # chordwise: no sideways motion
    assert ref.change((stretched,)) == pytest.approx(1e-5, rel=1e-6)
    sideways = moved(g, z + [0.0, 1e-6, 0.0], zd)
    side = min(np.linalg.norm(np.diff(z, axis=a), axis=-1).min() for a in (0, 1))
    assert ref.change((sideways,)) == pytest.approx(2e-6 / side, rel=1e-6)
