"""Geometrically-exact beam against exact and published solutions (benchmarks.md B1-B3).

Each test states its reference and tolerance. Meshes are the stated ones; the convergence rate
of the 2-noded mid-point element (second order in the element length) is shown on B1.
"""

import numpy as np
import pytest

from flexwing.model import (
    Beam,
    NodalLoad,
    beam_from_table,
    build_structure,
    element_frames,
    sectional_mass,
    sectional_stiffness,
)
from flexwing.structure.static import solve_static


def _cantilever(n, load, EI=1.0, L=1.0, EA=1e8):
    S = sectional_stiffness(EA, EA, EA, EI, EI, EI)
    b = beam_from_table(
        "b", (0, 0, 0), (L, 0, 0), n, S, sectional_mass(1.0), e2_hint_A=(0.0, 1.0, 0.0)
    )
    return build_structure([b], clamped_nodes=[0], loads=[load])


def _tip_moment_error(lam, n):
    """B1 (exact): M = lam pi EI/L bends the beam into an arc of radius EI/M."""
    M = lam * np.pi
    s = _cantilever(n, NodalLoad(n, moment_A=np.array([0.0, 0.0, M])))
    r = solve_static(s)
    rho = 1.0 / M
    exact = np.array([rho * np.sin(1 / rho) - 1.0, rho * (1 - np.cos(1 / rho)), 0.0])
    return np.linalg.norm(r.displacement_A[-1] - exact)  # relative to L = 1


@pytest.mark.parametrize("lam", [0.5, 1.0, 2.0])
def test_tip_moment_arc_within_0p1_percent_at_40_elements(lam):
    assert _tip_moment_error(lam, 40) < 1e-3


@pytest.mark.parametrize("lam", [0.5, 1.0])
def test_tip_moment_converges_at_second_order(lam):
    errors = [_tip_moment_error(lam, n) for n in (10, 20, 40, 80)]
    rates = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(np.abs(rates - 2.0) < 0.05), rates


def test_full_circle_closes_exactly():
    """lam = 2: the tip returns to the root, for any mesh (the discrete arc closes)."""
    assert _tip_moment_error(2.0, 10) < 1e-12


ELASTICA = {  # Mattiasson (1981): lam: (v/L, (L-x)/L, tip rotation)
    1: (0.30172, 0.05643, 0.46135),
    2: (0.49346, 0.16064, 0.78175),
    3: (0.60325, 0.25442, 0.98602),
    4: (0.66996, 0.32894, 1.12124),
    5: (0.71379, 0.38763, 1.21537),
    6: (0.74457, 0.43459, 1.28370),
    7: (0.76737, 0.47293, 1.33496),
    8: (0.78498, 0.50483, 1.37443),
    9: (0.79906, 0.53182, 1.40547),
    10: (0.81061, 0.55500, 1.43029),
}


@pytest.mark.parametrize("lam", sorted(ELASTICA))
def test_elastica_within_0p1_percent(lam):
    """B2: dead tip load P = lam EI/L^2 on an inextensible cantilever (EA, GA = 1e8 EI/L^2)."""
    n = 40
    r = solve_static(_cantilever(n, NodalLoad(n, force_A=np.array([0.0, 0.0, -float(lam)]))))
    v_ref, short_ref, rot_ref = ELASTICA[lam]
    u = r.displacement_A[-1]
    assert abs(-u[2] / v_ref - 1) < 1e-3
    assert abs(-u[0] / short_ref - 1) < 1e-3
    assert abs(np.linalg.norm(r.rotation_crv[-1]) / rot_ref - 1) < 1e-3


def _bend(n, P):
    angle = np.linspace(0.0, np.pi / 4, n + 1)
    pos = np.stack([100 * np.sin(angle), 100 * (1 - np.cos(angle)), 0 * angle], axis=1)
    S = sectional_stiffness(1e7, 4.16667e6, 4.16667e6, 8.333e5, 8.333e5, 8.333e5)
    beam = Beam(
        "arc",
        pos,
        np.tile(S, (n, 1, 1)),
        np.tile(sectional_mass(1.0), (n, 1, 1)),
        element_frames(pos, (0.0, 0.0, 1.0)),
    )
    return build_structure([beam], clamped_nodes=[0], loads=[NodalLoad(n, np.array([0, 0, P]))])


@pytest.mark.parametrize(
    "P, ref",
    [
        (300.0, (58.84, 22.33, 40.08)),  # Simo & Vu-Quoc (1986), 8 elements
        (450.0, (52.32, 18.62, 48.39)),
        (600.0, (47.23, 15.79, 53.37)),
        (600.0, (46.90, 15.56, 53.60)),  # their 32-element value
    ],
)
def test_45_degree_bend_within_1_percent(P, ref):
    """B3 (Bathe & Bolourchi 1979): tip position within 1 % of the reference, 32 elements."""
    r = solve_static(_bend(32, P))
    tip = r.state.pos_A[-1]
    assert np.all(np.abs(tip / np.array(ref) - 1) < 0.01), tip
