"""Beam <-> lattice transfer (aero.mapping): geometry as the aerodynamic lattice, and the
virtual work of the transferred loads equal to that of the grid forces (Eq. 2, to round-off)."""

import numpy as np
import pytest

from flexwing.aero.lattice import aircraft_grids
from flexwing.aero.mapping import (
    aircraft_maps,
    grid_points,
    grid_velocities,
    lattice_limited_scale,
    transfer_loads,
)
from flexwing.cases import ricketts_doggett
from flexwing.structure.assembly import reference_state


def _random_state(structure, rng, scale=0.05):
    dq = scale * rng.standard_normal(structure.n_dof)
    return reference_state(structure).updated(dq)


@pytest.mark.parametrize("n_span", [1, 3])
def test_grid_points_are_the_aerodynamic_lattice(rng, n_span):
    wing = ricketts_doggett(-15, n_elements=6, m_chordwise=4, n_span_per_element=n_span)
    state = _random_state(wing.structure, rng)
    (smap,) = aircraft_maps(wing)
    (grid,) = aircraft_grids(wing, state.pos_A, state.R)
    np.testing.assert_allclose(grid_points(smap, state), grid.zeta_A, rtol=0, atol=1e-14)


@pytest.mark.parametrize("n_span", [1, 2])
def test_transfer_is_conservative(rng, n_span):
    """sum f . delta zeta = F . delta x + M . delta theta for random forces and virtual motions."""
    wing = ricketts_doggett(-20, n_elements=5, m_chordwise=3, n_span_per_element=n_span)
    structure = wing.structure
    state = _random_state(structure, rng)
    (smap,) = aircraft_maps(wing)
    for _ in range(5):
        f = rng.standard_normal(smap.shape + (3,))
        dq = rng.standard_normal(structure.n_dof)
        work_grid = np.sum(f * grid_velocities(smap, state, dq))
        work_beam = transfer_loads(smap, state, f) @ dq
        assert work_beam == pytest.approx(work_grid, rel=1e-12, abs=1e-12)


def test_grid_velocities_are_the_derivative_of_the_grid(rng):
    """delta zeta of a small spin/displacement increment matches finite differences of Eq. (1)."""
    wing = ricketts_doggett(0, n_elements=4, m_chordwise=2)
    state = _random_state(wing.structure, rng)
    (smap,) = aircraft_maps(wing)
    dq = rng.standard_normal(wing.structure.n_dof)
    h = 1e-6
    fd = (grid_points(smap, state.updated(h * dq)) - grid_points(smap, state.updated(-h * dq))) / (
        2 * h
    )
    np.testing.assert_allclose(grid_velocities(smap, state, dq), fd, rtol=0, atol=1e-8)


def test_resultant_force_and_moment_are_kept(rng):
    """Sum of nodal forces equals the sum of grid forces; moments about the origin agree."""
    wing = ricketts_doggett(-7.5, n_elements=4, m_chordwise=3)
    state = _random_state(wing.structure, rng)
    (smap,) = aircraft_maps(wing)
    f = rng.standard_normal(smap.shape + (3,))
    out = transfer_loads(smap, state, f).reshape(-1, 6)
    zeta = grid_points(smap, state)
    np.testing.assert_allclose(out[:, :3].sum(0), f.reshape(-1, 3).sum(0), atol=1e-12)
    m_grid = np.cross(zeta, f).reshape(-1, 3).sum(0)
    m_beam = out[:, 3:].sum(0) + np.cross(state.pos_A, out[:, :3]).sum(0)
    np.testing.assert_allclose(m_beam, m_grid, atol=1e-12)


def test_the_lattice_limits_the_drawing_scale_of_a_twist():
    """One scale for the mode figure and the ParaView lattice series (plot and io both call it):
    a pure tip twist barely moves the beam nodes but swings the chord, so the factor shrinks
    until the lattice's peak motion is the allowed peak; a shape the lattice follows less keeps
    the beam's factor."""
    wing = ricketts_doggett(0, n_elements=4, m_chordwise=2)
    maps, ref = aircraft_maps(wing), reference_state(wing.structure)
    twist = np.zeros(wing.structure.n_dof)
    twist[-5] = 1.0  # rotation about the span axis at the tip node (rad)
    factor = lattice_limited_scale(maps, ref, twist, beam_factor=10.0, peak_m=0.01)
    peak = max(np.abs(grid_velocities(m, ref, factor * twist)).max() for m in maps)
    assert factor < 10.0 and peak == pytest.approx(0.01, rel=1e-12)  # linear in the factor
    assert lattice_limited_scale(maps, ref, twist, beam_factor=1e-3, peak_m=0.01) == 1e-3


def test_complex_forces_keep_their_imaginary_part(rng):
    """A complex step through transfer_loads: Im T(f0 + i h df) / h = T_f df (transfer_matrix).
    Eq. (2) is linear in f, so the complex step is exact to round-off (no truncation error);
    the real state takes the compiled path for real forces and T_f for complex ones."""
    from flexwing.aero.mapping import transfer_matrix

    wing = ricketts_doggett(-10, n_elements=4, m_chordwise=3)
    state = _random_state(wing.structure, rng)
    (smap,) = aircraft_maps(wing)
    f0 = rng.standard_normal(smap.shape + (3,))
    df = rng.standard_normal(smap.shape + (3,))
    h = 1e-30
    loads = transfer_loads(smap, state, f0 + 1j * h * df)
    assert np.iscomplexobj(loads)
    np.testing.assert_allclose(loads.real, transfer_loads(smap, state, f0), rtol=0, atol=1e-12)
    np.testing.assert_allclose(loads.imag / h, transfer_matrix(smap, state) @ df.ravel(),
                               rtol=0, atol=1e-12)  # fmt: skip
