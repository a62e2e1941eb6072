"""Divergence analysis (analysis.divergence): the Southwell fit recovers q_D of d = c q/(1 - q/q_D)
exactly (Eq. 2), the linear eigenvalue makes K_s - q_D K_a singular, and the DI and linear
values of a coarse wing agree."""

import numpy as np
import pytest

from flexwing.analysis.divergence import (
    aero_stiffness,
    divergence,
    linear_divergence,
    southwell_fit,
    zero_incidence_limit,
)
from flexwing.cases import ricketts_doggett
from flexwing.errors import CaseError
from flexwing.structure.assembly import free_dofs, reference_state, tangent_stiffness


def test_southwell_fit_is_exact_for_one_mode():
    q = np.array([500.0, 800.0, 1100.0, 1400.0])
    d = 2e-6 * q / (1 - q / 2000.0)
    fit = southwell_fit(q, d)
    assert fit.q_divergence_pa == pytest.approx(2000.0, rel=1e-12)
    assert fit.intercept == pytest.approx(2e-6, rel=1e-12)
    assert fit.r2 == pytest.approx(1.0, abs=1e-12)


def test_southwell_fit_with_a_second_mode():
    """A second mode (critical at 10 q_D, rigid deflection 5 % of the first's) biases the
    projection from points at 0.3-0.75 q_D by < 1 % (measured 0.8 %); with 50 % it is 8 %."""
    q = np.array([0.3, 0.45, 0.6, 0.75]) * 2000.0
    d = 2e-6 * q / (1 - q / 2000.0) + 1e-7 * q / (1 - q / 20000.0)
    fit = southwell_fit(q, d)
    assert fit.q_divergence_pa == pytest.approx(2000.0, rel=0.01)


def test_zero_incidence_limit():
    a = np.array([0.25, 0.5, 1.0])
    q0, b = zero_incidence_limit(a, 3000.0 + 120.0 * a**2)
    assert q0 == pytest.approx(3000.0, rel=1e-12) and b == pytest.approx(120.0, rel=1e-10)
    assert zero_incidence_limit(np.array([1.0]), np.array([5.0])) == (5.0, 0.0)


@pytest.fixture(scope="module")
def coarse():
    return ricketts_doggett(-20, n_elements=6, m_chordwise=3, n_span_per_element=2)


@pytest.fixture(scope="module")
def K_a(coarse):
    return aero_stiffness(coarse)


def test_linear_divergence_makes_the_stiffness_singular(coarse, K_a):
    lin = linear_divergence(coarse, K_a)
    free = free_dofs(coarse.structure)
    Ks = tangent_stiffness(coarse.structure, reference_state(coarse.structure))
    Ks = Ks[free][:, free].toarray()
    KT = Ks - lin.q_divergence_pa * K_a[free]
    residual = KT @ lin.mode[free]
    assert np.linalg.norm(residual) < 1e-8 * np.linalg.norm(Ks @ lin.mode[free])
    # the forward-swept wing's divergence mode is bending-dominated, tip up
    tip = lin.mode.reshape(-1, 6)[-1]
    assert abs(tip[2]) == pytest.approx(1.0)
    assert np.all(np.diff(lin.critical_q_pa) > 0)


def test_aero_stiffness_does_not_depend_on_the_step(coarse, K_a):
    K2 = aero_stiffness(coarse, step=1e-5)
    assert np.max(np.abs(K2 - K_a)) < 1e-4 * np.max(np.abs(K_a))


def test_divergence_index_agrees_with_linear_on_a_coarse_wing(coarse):
    r = divergence(coarse, alphas_deg=(0.25, 0.5))
    assert r.ratio == pytest.approx(1.0, abs=0.01)
    assert r.fit_r2 > 0.999
    assert len(r.points) == 8 and len(r.states) == 8
    d = r.to_dict()
    assert {"q_divergence_pa", "q_divergence_linear_pa", "fit", "points"} <= set(d)
    assert all(p["q_pa"] < r.q_divergence_linear_pa for p in d["points"])


def test_divergence_bad_input(coarse):
    with pytest.raises(CaseError, match="alphas_deg"):
        divergence(coarse, alphas_deg=(0.0,))
    with pytest.raises(CaseError, match="q_values_pa"):
        divergence(coarse, q_values_pa=[100.0])
