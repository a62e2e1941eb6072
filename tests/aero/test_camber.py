"""Cambered lifting surfaces: the zero-lift angle of a NACA four-digit mean line against thin
aerofoil theory, alpha_L0 = -(1/pi) int_0^pi dz/dx (cos t - 1) dt (Abbott & von Doenhoff 4.3)."""

import numpy as np
import pytest
from scipy.integrate import quad

from flexwing.aero.lattice import naca_mean_line, surface_grid
from flexwing.aero.steady import steady_rigid
from flexwing.errors import CaseError
from flexwing.model import (
    LiftingSurface,
    beam_from_table,
    build_structure,
    sectional_mass,
    sectional_stiffness,
)


def _thin_aerofoil_alpha_l0(m, p):
    def slope(x):
        h = 1e-7
        return (naca_mean_line(np.array(x + h), m, p) - naca_mean_line(np.array(x - h), m, p)) / (
            2 * h
        )

    f = lambda t: float(slope(0.5 * (1 - np.cos(t)))) * (np.cos(t) - 1)  # noqa: E731
    return -quad(f, 0, np.pi, points=[np.arccos(1 - 2 * p)], limit=200)[0] / np.pi


def _wing(camber, semi_span=20.0, n=20, m=64):
    S = sectional_stiffness(1, 1, 1, 1, 1, 1)
    b = beam_from_table("w", (0, 0, 0), (0, semi_span, 0), n, S, sectional_mass(1.0))
    st = build_structure([b], clamped_nodes=[0])
    ns = n + 1
    surf = LiftingSurface(
        "w",
        st.beam_nodes["w"],
        np.ones(ns),
        np.full(ns, 0.25),
        m_chordwise=m,
        chordwise_spacing="cosine",
        mirror=True,
        camber=camber,
    )
    return surface_grid(surf, st.node_pos_A)


def test_naca_2412_zero_lift_angle_matches_thin_aerofoil_theory():
    """Within 3 % at 64 cosine-spaced chordwise panels (measured -2.035 deg against -2.077 deg;
    the error falls roughly as 1/M: -1.73, -1.89, -1.99, -2.04 deg at M = 8, 16, 32, 64)."""
    grid = _wing((0.02, 0.4))
    cl0 = steady_rigid(grid, 10.0, 0.0).CL
    cl2 = steady_rigid(grid, 10.0, np.radians(2.0)).CL
    alpha_l0 = -cl0 / ((cl2 - cl0) / np.radians(2.0))
    ref = _thin_aerofoil_alpha_l0(0.02, 0.4)  # -2.08 deg
    assert np.degrees(ref) == pytest.approx(-2.08, abs=0.01)
    assert abs(alpha_l0 / ref - 1) < 0.03, (np.degrees(alpha_l0), np.degrees(ref))


def test_flat_plate_is_the_zero_camber_limit():
    flat, zero = _wing(None, n=8, m=4), _wing((0.0, 0.4), n=8, m=4)
    assert np.allclose(flat.zeta_A, zero.zeta_A, atol=1e-15)


def test_bad_camber_is_refused():
    with pytest.raises(CaseError, match="camber"):
        _wing((0.02, 1.5), n=4, m=4)
