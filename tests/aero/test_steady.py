"""Steady VLM: invariances, symmetry, mirror images, the Aircraft entry point, induced drag."""

import json

import numpy as np
import pytest

from flexwing.aero import rigid_steady_analysis, steady_rigid
from flexwing.aero.lattice import SurfaceGrid, rectangular_wing, surface_grid
from flexwing.errors import CaseError
from flexwing.model.parts import (
    Aircraft,
    LiftingSurface,
    beam_from_table,
    build_structure,
    sectional_mass,
    sectional_stiffness,
)

ALPHA = np.radians(3.0)


def test_zero_incidence_gives_zero_lift():
    r = steady_rigid(rectangular_wing(6.0, 1.0, 6, 12), 20.0, 0.0)
    assert abs(r.CL) < 1e-12 and abs(r.CM) < 1e-12 and abs(r.CDi) < 1e-15


def test_symmetric_lattice_has_symmetric_loads():
    r = steady_rigid(rectangular_wing(6.0, 1.0, 6, 12, span_spacing="cosine"), 20.0, ALPHA)
    lift = r.spanwise_lift[0]
    assert np.allclose(lift, lift[::-1], rtol=1e-10)
    assert abs(r.CY) < 1e-12
    assert abs(r.moment_A[0]) < 1e-10 * abs(r.force_A[2])  # no rolling moment
    nodes = r.loads.node_forces_A[0]
    assert np.allclose(nodes[..., 2], nodes[:, ::-1, 2], rtol=1e-10)
    assert np.allclose(nodes[..., 1], -nodes[:, ::-1, 1], atol=1e-12 * abs(nodes[..., 2]).max())


def test_mirrored_half_wing_equals_full_wing():
    """Image vortices in y = 0 (the Ricketts & Doggett wall) give the full wing's loads."""
    full = steady_rigid(rectangular_wing(6.0, 1.0, 6, 16, span_spacing="cosine"), 20.0, ALPHA)
    half = steady_rigid(
        rectangular_wing(6.0, 1.0, 6, 8, mirror=True, span_spacing="cosine"), 20.0, ALPHA
    )
    for key in ("CL", "CDi", "CDi_joukowski", "CM"):
        assert getattr(half, key) == pytest.approx(getattr(full, key), rel=1e-10)
    assert np.allclose(half.spanwise_lift[0], full.spanwise_lift[0][8:], rtol=1e-10)


def test_lift_is_linear_and_scales_with_dynamic_pressure():
    g = rectangular_wing(6.0, 1.0, 4, 8)
    r1 = steady_rigid(g, 10.0, 0.01, rho=1.0)
    r2 = steady_rigid(g, 30.0, 0.01, rho=0.5)
    assert r2.force_A[2] == pytest.approx(r1.force_A[2] * 9 * 0.5, rel=1e-6)
    assert r2.CL == pytest.approx(r1.CL, rel=1e-6)


def test_trefftz_and_near_field_drag_agree():
    """Induced drag two ways: Trefftz plane and 3-D Joukowski forces, within 1 % (AR = 6)."""
    r = steady_rigid(rectangular_wing(6.0, 1.0, 8, 40, span_spacing="cosine"), 20.0, ALPHA)
    assert r.CDi_joukowski == pytest.approx(r.CDi, rel=1e-2)
    assert r.CDi == pytest.approx(r.CL**2 / (np.pi * 6.0 * r.e), rel=1e-12)


def elliptic_wing(aspect_ratio: float, n_stations: int = 41, m: int = 8) -> SurfaceGrid:
    """Elliptic planform with a straight quarter-chord line, stations at y = b/2 sin(theta)."""
    b = 1.0
    c0 = 4 * b / (np.pi * aspect_ratio)
    th = np.linspace(0.0, 0.5 * np.pi, n_stations)
    y = 0.5 * b * np.sin(th)
    chord = np.maximum(c0 * np.sqrt(np.clip(1 - (2 * y / b) ** 2, 0, 1)), 1e-3 * c0)
    p0 = np.stack([np.zeros_like(y), y, np.zeros_like(y)], axis=1)
    s = LiftingSurface(
        "ellipse", np.arange(n_stations), chord, np.full(n_stations, 0.25), m_chordwise=m,
        mirror=True,
    )  # fmt: skip
    return surface_grid(s, p0)


def test_elliptic_wing_has_span_efficiency_one():
    """Benchmarks C1, elliptic planform: CD_i = CL^2 / (pi AR), so e = 1 within 1 % (measured
    1.0307 / 1.0132 / 1.0043 / 1.0001 with 21 / 41 / 81 / 161 stations: e converges to 1).
    CL_alpha within 5 % of lifting line 2 pi / (1 + 2 / AR), which neglects the chordwise
    loading and overestimates it at AR = 8 (measured 4.80 against 5.03, -4.5 %)."""
    AR = 8.0
    r = steady_rigid(elliptic_wing(AR, n_stations=161), 20.0, ALPHA)
    print(f"elliptic AR={AR}: CL_alpha={r.CL / ALPHA:.4f} e={r.e:.4f}")
    assert r.e == pytest.approx(1.0, abs=0.01)
    assert r.CL / ALPHA == pytest.approx(2 * np.pi / (1 + 2 / AR), rel=0.05)


def small_aircraft(n_elem=8, span=4.0, chord=0.5):
    K = sectional_stiffness(1e7, 1e6, 1e6, 1e4, 2e4, 4e5)
    Ms = sectional_mass(0.75)
    beam = beam_from_table("wing", (0, 0, 0), (0, span, 0), n_elem, K, Ms)
    st = build_structure([beam], clamped_nodes=[0])
    nodes = st.beam_nodes["wing"]
    surf = LiftingSurface(
        "wing", nodes, np.full(len(nodes), chord), np.full(len(nodes), 0.25), m_chordwise=6,
        n_span_per_element=2, mirror=True,
    )  # fmt: skip
    return Aircraft("test", st, (surf,))


def test_rigid_steady_analysis_of_an_aircraft():
    """CLI entry point: equals the rigid-wing VLM of the same planform; JSON has CL and CDi."""
    ac = small_aircraft()
    r = rigid_steady_analysis(ac, speed_ms=30.0, alpha_deg=3.0)
    ref = steady_rigid(rectangular_wing(8.0, 0.5, 6, 16, mirror=True), 30.0, ALPHA,
                       ref_point_A=(0.125, 0, 0), c_ref=0.5)  # fmt: skip
    assert r.CL == pytest.approx(ref.CL, rel=1e-10)
    assert r.CDi == pytest.approx(ref.CDi, rel=1e-10)
    d = json.loads(json.dumps(r.to_dict()))
    assert {"CL", "CDi", "CM", "spanwise_lift"} <= set(d)
    assert len(d["spanwise_lift"]["wing"]["lift_per_span"]) == 16
    assert r.CM == pytest.approx(ref.CM, rel=1e-8)


def test_aircraft_without_surfaces_and_bad_speed():
    ac = small_aircraft()
    with pytest.raises(CaseError):
        rigid_steady_analysis(Aircraft("bare", ac.structure, ()), 30.0, 3.0)
    with pytest.raises(CaseError) as err:
        rigid_steady_analysis(ac, 0.0, 3.0)
    assert err.value.field == "speed"
    with pytest.raises(CaseError):
        steady_rigid(rectangular_wing(4.0, 1.0, 2, 2), 10.0, 0.1, core_radius=-1.0)


def test_flap_deflection_adds_lift_and_nose_down_moment():
    """A trailing-edge-down flap (deflection > 0) raises CL and lowers CM about the quarter
    chord, linearly for small deflections (thin-aerofoil behaviour)."""
    from dataclasses import replace as dc_replace

    from flexwing.aero import aircraft_grids
    from flexwing.model.parts import ControlSurface

    ac = small_aircraft()
    surf = dc_replace(ac.surfaces[0], control_surfaces=(ControlSurface("flap", (0, 8), 0.75),),
                      m_chordwise=8)  # fmt: skip
    ac = Aircraft("flapped", ac.structure, (surf,))
    base = steady_rigid(aircraft_grids(ac), 30.0, 0.0)
    d1 = steady_rigid(aircraft_grids(ac, deflections={"flap": np.radians(1.0)}), 30.0, 0.0)
    d2 = steady_rigid(aircraft_grids(ac, deflections={"flap": np.radians(2.0)}), 30.0, 0.0)
    assert abs(base.CL) < 1e-12
    assert d1.CL > 0 and d1.CM < 0
    assert d2.CL == pytest.approx(2 * d1.CL, rel=1e-3)


def test_krylov_steady_solve_equals_the_direct_solve(monkeypatch):
    """Above KRYLOV_ABOVE rings GMRES (block-Jacobi by spanwise strips) replaces the LU: Gamma
    within cond(A) x STEADY_RTOL (cond ~20 here: 1e-8 leaves room) and the loads the same."""
    from flexwing.aero import steady

    grid = rectangular_wing(8.0, 1.0, 6, 40, span_spacing="cosine")
    direct = steady_rigid(grid, 20.0, ALPHA)
    monkeypatch.setattr(steady, "KRYLOV_ABOVE", 0)
    monkeypatch.setattr(steady, "STRIP_BLOCK", 30)  # 8 blocks of 5 strips
    system = steady.build_system([grid])
    assert len(steady.strip_blocks(system)) == 8
    A = np.arange(240.0**2).reshape(240, 240)
    for idx, block in steady.strip_diagonal_blocks(A, system):  # the strided cut is the gather
        assert np.array_equal(block, A[np.ix_(idx, idx)])
    krylov = steady_rigid(grid, 20.0, ALPHA)
    g0, g1 = direct.gamma[0], krylov.gamma[0]
    assert np.abs(g1 - g0).max() <= 1e-8 * np.abs(g0).max()
    for key in ("CL", "CDi", "CM"):
        assert getattr(krylov, key) == pytest.approx(getattr(direct, key), rel=1e-8)


def test_steady_aic_is_bound_plus_trailing_edge_wake():
    """The one-pass steady AIC equals bound_aic + wake_aic_on_te to round-off, with images."""
    from flexwing.aero.steady import steady_aic, steady_wakes
    from flexwing.aero.system import bound_aic, build_system, wake_aic_on_te

    system = build_system([rectangular_wing(6.0, 1.0, 4, 10, mirror=True)])
    wakes = steady_wakes(system, np.array([20.0, 0.0, 1.0]), 100.0)
    ref = bound_aic(system, 1e-6) + wake_aic_on_te(system, wakes, 1e-6)
    assert np.abs(steady_aic(system, wakes, 1e-6) - ref).max() <= 1e-14 * np.abs(ref).max()


def test_krylov_steady_solve_that_does_not_converge_raises_with_its_history(monkeypatch):
    """Too few iterations for STEADY_RTOL: ConvergenceError with the residuals, no answer."""
    from flexwing.aero import steady
    from flexwing.errors import ConvergenceError

    monkeypatch.setattr(steady, "KRYLOV_ABOVE", 0)
    monkeypatch.setattr(steady, "STRIP_BLOCK", 30)
    monkeypatch.setattr(steady, "KRYLOV_MAX_ITER", 2)
    with pytest.raises(ConvergenceError) as err:
        steady_rigid(rectangular_wing(8.0, 1.0, 6, 40), 20.0, ALPHA)
    assert len(err.value.residual_history) == 4 and err.value.residual_history[-1] > 1e-10


@pytest.mark.parametrize("krylov_above", [0, 10**9])  # GMRES on the buffer; the LU in it
def test_steady_solve_in_a_reused_aic_buffer_is_the_fresh_solve(krylov_above, monkeypatch):
    """``aic_out``: the AIC is built in the caller's dirty (NaN) buffer, solve after solve, and
    the answer is the fresh one bit for bit (same kernel, same order); a wrong buffer is
    refused naming ``out``."""
    from flexwing.aero import steady
    from flexwing.aero.system import bound_aic, build_system, wake_aic, wake_aic_on_te

    monkeypatch.setattr(steady, "KRYLOV_ABOVE", krylov_above)
    monkeypatch.setattr(steady, "STRIP_BLOCK", 30)
    grid = rectangular_wing(6.0, 1.0, 4, 10, mirror=True)
    fresh = steady_rigid(grid, 20.0, ALPHA)
    buf = np.full((40, 40), np.nan)
    for alpha in (2 * ALPHA, ALPHA):  # the second solve finds the first one's leftovers
        reused = steady_rigid(grid, 20.0, alpha, aic_out=buf)
    assert np.array_equal(reused.gamma[0], fresh.gamma[0]) and reused.CL == fresh.CL
    system = build_system([grid])
    wakes = steady.steady_wakes(system, np.array([20.0, 0.0, 1.0]), 100.0)
    for build, n_cols in ((bound_aic, 40), (wake_aic_on_te, 40), (wake_aic, 10)):
        args = (system, 1e-6) if build is bound_aic else (system, wakes, 1e-6)
        out = np.full((40, n_cols), np.nan)
        assert build(*args, out=out) is out and np.array_equal(out, build(*args))
    out = np.full((40, 40), np.nan)
    ref = steady.steady_aic(system, wakes, 1e-6)
    assert steady.steady_aic(system, wakes, 1e-6, out=out) is out and np.array_equal(out, ref)
    with pytest.raises(ValueError, match="out: got"):
        steady_rigid(grid, 20.0, ALPHA, aic_out=np.empty((40, 39)))
