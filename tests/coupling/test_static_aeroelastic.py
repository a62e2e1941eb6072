"""Static aeroelastic equilibrium (coupling.static): the two methods agree, the small-load limit is
the linear aeroelastic solution (K_s - q K_a) u = f within 1 % (issue 4), gravity, and past
divergence a clear error instead of NaNs or a hang."""

import time

import numpy as np
import pytest

from flexwing.analysis.divergence import aero_stiffness, linear_divergence
from flexwing.cases import ricketts_doggett
from flexwing.coupling import Flow, aero_loads, aircraft_maps, static_aeroelastic
from flexwing.errors import CaseError, ConvergenceError
from flexwing.structure.assembly import free_dofs, reference_state, tangent_stiffness


@pytest.fixture(scope="module")
def wing():
    return ricketts_doggett(-15, n_elements=10, m_chordwise=4)


@pytest.fixture(scope="module")
def K_a(wing):
    return aero_stiffness(wing)


@pytest.fixture(scope="module")
def q_D(wing, K_a):
    return linear_divergence(wing, K_a).q_divergence_pa


def test_fixed_point_and_newton_agree(wing, q_D):
    V = np.sqrt(2 * 0.5 * q_D / 1.0)
    fp = static_aeroelastic(wing, V, 1.0, method="fixed-point")
    nw = static_aeroelastic(wing, V, 1.0, method="newton")
    assert fp.converged and nw.converged
    np.testing.assert_allclose(fp.tip_displacement_A, nw.tip_displacement_A, rtol=1e-6, atol=1e-9)
    assert fp.tip_twist_rad == pytest.approx(nw.tip_twist_rad, rel=1e-6)
    assert fp.CL == pytest.approx(nw.CL, rel=1e-7)
    # a forward-swept wing washes in: more lift than rigid, tip up and nose up
    assert fp.CL > 1.5 * fp.CL_rigid
    assert fp.tip_displacement_A[2] > 0 and fp.tip_twist_rad > 0
    # histories reported, load change decreasing to the tolerance
    assert len(fp.load_change_history) == fp.iterations
    assert fp.load_change_history[-1] < 1e-6 * fp.load_change_history[0]
    # the clamp carries the whole aerodynamic force
    assert np.linalg.norm(fp.root_force_A - fp.aero.force_A) < 1e-6 * np.linalg.norm(
        fp.aero.force_A
    )


def test_quasi_newton_reaches_the_fixed_point_answer_in_fewer_iterations(wing, q_D):
    # both stop at tol_load = 1e-8 of the load norm: the answers agree to about that
    V = np.sqrt(2 * 0.6 * q_D / 1.0)
    fp = static_aeroelastic(wing, V, 1.0, method="fixed-point")
    qn = static_aeroelastic(wing, V, 1.0, method="quasi-newton")
    assert qn.converged and qn.method == "quasi-newton"
    np.testing.assert_allclose(qn.tip_displacement_A, fp.tip_displacement_A, rtol=1e-6, atol=1e-9)
    assert qn.CL == pytest.approx(fp.CL, rel=1e-7)
    assert qn.iterations < fp.iterations
    assert len(qn.load_change_history) == qn.iterations


def test_small_load_limit_is_the_linear_solution(wing, K_a, q_D):
    """Issue 4 'must show': alpha = 0.1 deg, q = 0.3 q_D: nonlinear within 1 % of
    (K_s - q K_a) u = f_rigid (measured: tip deflection and twist within 1e-5)."""
    q, alpha = 0.3 * q_D, 0.1
    flow = Flow(np.sqrt(2 * q), np.radians(alpha), 1.0)
    structure = wing.structure
    free = free_dofs(structure)
    f_rigid, _ = aero_loads(wing, aircraft_maps(wing), reference_state(structure), flow)
    Ks = tangent_stiffness(structure, reference_state(structure))[free][:, free].toarray()
    u = np.zeros(structure.n_dof)
    u[free] = np.linalg.solve(Ks - q * K_a[free], f_rigid[free])
    u = u.reshape(-1, 6)
    nl = static_aeroelastic(wing, flow.speed, alpha, 1.0)
    tip = nl.tip_node
    assert nl.tip_displacement_A[2] == pytest.approx(u[tip, 2], rel=0.01)
    assert nl.tip_twist_rad == pytest.approx(u[tip, 3:] @ _axis(wing), rel=0.01)
    lin_z = u[:, 2]
    nl_z = nl.state.displacement(structure)[:, 2]
    assert np.max(np.abs(nl_z - lin_z)) < 0.01 * np.max(np.abs(lin_z))


def _axis(wing):
    p = wing.structure.node_pos_A
    t = p[-1] - p[-2]
    return t / np.linalg.norm(t)


@pytest.mark.parametrize("method", ["fixed-point", "quasi-newton", "newton"])
@pytest.mark.parametrize("factor", [1.2, 3.0])
def test_past_divergence_is_a_clear_error(wing, K_a, q_D, method, factor):
    """Issue 4: above q_D the solver stops with 'the wing diverges', quickly, without NaNs."""
    V = np.sqrt(2 * factor * q_D)
    t0 = time.perf_counter()
    with pytest.raises(ConvergenceError, match="no static aeroelastic equilibrium: the wing dive"):
        static_aeroelastic(wing, V, 1.0, method=method, aero_stiffness=K_a)
    assert time.perf_counter() - t0 < 120  # generous: it stops, it does not hang


def test_gravity_bends_the_wing_down_at_low_speed(wing):
    still = static_aeroelastic(wing, 1.0, 0.0, gravity_A=(0, 0, -9.81))
    m = 2712.0 * 0.127 * np.cos(np.radians(15)) * 0.00229  # kg/m
    L = 0.508 / np.cos(np.radians(15))
    EI = 2 * 26e9 * 1.32 * 0.127 * np.cos(np.radians(15)) * 0.00229**3 / 12
    w_tip = m * 9.81 * L**4 / (8 * EI)  # Euler-Bernoulli cantilever under its weight
    assert still.tip_displacement_A[2] == pytest.approx(-w_tip, rel=0.02)


def test_bad_input():
    wing = ricketts_doggett(0, n_elements=4, m_chordwise=2)
    with pytest.raises(CaseError, match="method"):
        static_aeroelastic(wing, 10.0, 1.0, method="secant")
    with pytest.raises(CaseError, match=r"speed: got -1.0; expected a finite positive speed"):
        static_aeroelastic(wing, -1.0, 1.0)
    # each input's message names only its own range (was one message for all three)
    with pytest.raises(CaseError, match=r"alpha_deg: got 95.0; expected a finite incidence") as e:
        static_aeroelastic(wing, 10.0, 95.0)
    assert "speed" not in str(e.value)
    with pytest.raises(CaseError, match=r"rho: got 0.0; expected a finite positive air density"):
        static_aeroelastic(wing, 10.0, 1.0, rho=0.0)


def test_quasi_newton_on_sharpys_pazy_case_matches_the_fixed_point_and_sharpy():
    # SHARPy's discretisation (64 elements, 16 x 64 lattice), 50 m/s, alpha 7 deg, gravity on:
    # a 20 % tip deflection, so the load map is nonlinear; SHARPy's tip z 0.20343 m within 2 %
    # (its quadratic elements, our linear ones: test_import_sharpy), the two methods within
    # their 1e-8 load tolerance (measured 1.7e-9 of max |q|)
    from pathlib import Path

    from flexwing.io.sharpy import import_case

    imported = import_case(Path(__file__).parents[1] / "fixtures/sharpy/pazy", refine=1)
    f, wing = imported.flight, imported.aircraft()
    runs = [
        static_aeroelastic(
            wing, f.speed_ms, f.alpha_deg, f.rho, method=m, gravity_A=(0, 0, -f.gravity)
        )
        for m in ("fixed-point", "quasi-newton")
    ]
    fp, qn = (r.state.as_vector(wing.structure) for r in runs)
    assert np.abs(qn - fp).max() < 1e-7 * np.abs(fp).max()
    assert runs[1].tip_displacement_A[2] == pytest.approx(0.20343, rel=2e-2)
    assert runs[1].iterations < runs[0].iterations


def test_load_map_growth_is_the_largest_real_eigenvalue_of_a_linear_map():
    # H(f) = J f + b with eigenvalues 1.3 (past divergence), 0.5, 0.2: three pairs of
    # iterates span the space, so the explored map is J itself (to round-off)
    from flexwing.coupling.static import _load_map_growth

    rng = np.random.default_rng(19)
    P = rng.standard_normal((3, 3))
    J = P @ np.diag([1.3, 0.5, 0.2]) @ np.linalg.inv(P)
    b = rng.standard_normal(3)
    xs = [rng.standard_normal(3) for _ in range(4)]
    H = [J @ x + b for x in xs]
    r = [h - x for h, x in zip(H, xs, strict=True)]
    V = [r[i + 1] - r[i] for i in range(3)]
    W = [H[i + 1] - H[i] for i in range(3)]
    assert _load_map_growth(V, W) == pytest.approx(1.3, rel=1e-9)
    assert _load_map_growth([], []) == 0.0


@pytest.mark.parametrize("method", ["fixed-point", "newton"])  # load passes; tangent columns
def test_every_vlm_solve_of_a_static_solve_reuses_one_aic_buffer_bit_for_bit(
    wing, q_D, method, monkeypatch
):
    """Issue 19: the load iterations and the tangent's columns build the AIC in one scratch
    buffer (aic_scratch); the answer is the fresh-matrix one bit for bit (same kernel, same
    order, nothing reads the buffer between solves)."""
    from flexwing.aero import steady
    from flexwing.coupling import static

    V = np.sqrt(2 * 0.5 * q_D / 1.0)
    buffers = []
    solve = steady.steady_rigid

    def spy(*args, aic_out=None, **kw):
        buffers.append(aic_out)
        return solve(*args, aic_out=aic_out, **kw)

    monkeypatch.setattr(static, "steady_rigid", spy)
    reused = static_aeroelastic(wing, V, 1.0, method=method)
    assert len(buffers) > 3 and buffers[0] is not None
    assert all(b is buffers[0] for b in buffers)
    monkeypatch.setattr(static, "aic_scratch", lambda aircraft: None)  # a fresh AIC every solve
    fresh = static_aeroelastic(wing, V, 1.0, method=method)
    assert reused.iterations == fresh.iterations
    assert reused.load_change_history == fresh.load_change_history
    assert reused.CL == fresh.CL and np.array_equal(reused.aero.gamma[0], fresh.aero.gamma[0])
    for name in ("pos_A", "psi"):
        assert np.array_equal(getattr(reused.state, name), getattr(fresh.state, name))
