"""The scheduled fixed-order output feedback (control/fixed_order.py, design 'output-feedback'
with --order > 0): its realisation, its schedule, and its closed loop at the design points
(tiny SFW mesh, as tests/control/test_control_loop.py)."""

from __future__ import annotations

import numpy as np
import pytest

from flexwing.cases.sfw import sfw
from flexwing.control.closed_loop import NEUTRAL_TOL, closed_loop_matrices
from flexwing.control.controller import Controller, load_controller
from flexwing.control.design import design_controller
from flexwing.control.fixed_order import Compensator, selector
from flexwing.control.loops import frequency_responses
from flexwing.control.plant import control_plant, parse_actuators
from flexwing.linear.assemble import coupled_model

SENSORS = ["q", "az_cg", "az_0.9", "az_left_0.9"]


def _compensator() -> Compensator:
    rng = np.random.default_rng(3)
    B = rng.standard_normal((2, 4, 3))
    return Compensator(
        np.array([-8.0, -30.0]), np.array([20.0, 5.0]), B, np.array([40.0, 60.0]), selector(SENSORS)
    )


def test_a_symmetric_pair_is_one_channel_on_its_mean():
    assert selector(SENSORS).tolist() == [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 0.5, 0.5]]


def test_the_schedule_blends_to_one_realisation_of_the_interpolated_gains(tmp_path):
    """Eq. (F2): between two knots the blend of Eq. (S1) is the compensator with B linear in V,
    one realisation of the point order (A, C shared), the same transfer as the block-diagonal
    blend; and the Tustin response is Eq. (F1) at s = (2/dt)(z - 1)/(z + 1) exactly."""
    comp = _compensator()
    dts = [0.004, 0.003]
    pts = [
        Controller(*comp.discrete(V, dt), dt, SENSORS, ["c_outboard"], "output-feedback")
        for V, dt in zip(comp.knots_ms, dts, strict=True)
    ]
    p0 = pts[0]
    ctrl = Controller(
        p0.A, p0.B, p0.C, p0.D, dts[0], SENSORS, ["c_outboard"], "output-feedback", {}, pts,
        [40.0, 60.0],
    )  # fmt: skip
    ctrl.save(tmp_path / "c")
    mid = load_controller(tmp_path / "c.npz").at(45.0)
    assert mid.order == comp.order  # not 2 x: one realisation
    w = 0.25
    z = np.exp(1j * np.array([3.0, 25.0, 140.0]) * dts[0])
    got = frequency_responses(mid.A, mid.B, mid.C, z) + mid.D[:, :, None]
    A2, B2, C2, D2 = pts[1].resampled(dts[0])
    blend = (1 - w) * (frequency_responses(pts[0].A, pts[0].B, pts[0].C, z) + pts[0].D[..., None])
    blend += w * (frequency_responses(A2, B2, C2, z) + D2[..., None])
    np.testing.assert_allclose(got, blend, rtol=1e-8, atol=1e-12)  # round-off of two maps
    s = (2 / dts[0]) * (z - 1) / (z + 1)
    np.testing.assert_allclose(got[0], comp.response(45.0, s), rtol=1e-8, atol=1e-12)


@pytest.fixture(scope="module")
def tiny():
    ac = sfw(0.1, n_elements=10, m_chordwise=2)
    return ac, coupled_model(ac, 6, 2.0, 0.01, 2)


def test_the_fixed_order_design_is_stable_at_its_design_point(tiny):
    """The order-6 compensator designed at 44 m/s (above the tiny mesh's open-loop BFF near
    40 m/s) keeps the full-order closed loop of Eq. (L1) stable there (the design model's
    roots are what the merit damps; the full plant is the check)."""
    ac, m = tiny
    acts = parse_actuators(ac, None)
    ctrl, _ = design_controller(
        m, ac, "output-feedback", [44.0], acts, SENSORS, compensator_order=6,
        model_speeds_ms=[44.0], max_iter=300, fit_starts=3,
    )  # fmt: skip
    assert ctrl.order == 6 and ctrl.D.shape == (1, 4)
    p = control_plant(m, ac, 44.0, 1.225, acts, SENSORS)
    z = np.linalg.eigvals(closed_loop_matrices(p, ctrl)[0])
    z = z[np.abs(z) > 0]  # the exact zeros of the model's delay states
    lam = np.log(z.astype(complex)) / p.dt
    assert np.max(lam.real[np.abs(lam) > NEUTRAL_TOL]) < 0.0


def test_bad_order_and_mass_cases_are_refused_before_any_work():
    """--order must be even (pole pairs of Eq. F1); --mass-cases and --max-iter belong to
    output feedback."""
    from click.testing import CliRunner

    from flexwing.cli import main

    r = CliRunner().invoke(main, ["control", "sfw", "--order", "3"])
    assert r.exit_code == 2 and "--order" in r.output
    r = CliRunner().invoke(main, ["control", "sfw", "--design", "lqg", "--mass-cases", "0.2"])
    assert r.exit_code == 2 and "--mass-cases" in r.output
    r = CliRunner().invoke(main, ["control", "sfw", "--mass-cases", "0.2,x"])
    assert r.exit_code == 2 and "--mass-cases" in r.output
    r = CliRunner().invoke(main, ["control", "sfw", "--design", "lqg", "--max-iter", "5"])
    assert r.exit_code == 2 and "--max-iter" in r.output  # was a TypeError deep in lqg()


@pytest.fixture(scope="module")
def problem(tiny):
    """The optimiser's problem on two models of the tiny mesh (44 m/s with margins, 30 m/s
    held to stability), at a random compensator of order 4 with two knots."""
    from flexwing.control.design import design_model
    from flexwing.control.fixed_order import DesignPoint, Problem, Targets

    ac, m = tiny
    acts = parse_actuators(ac, None)
    pts = []
    for V, margins in ((44.0, True), (30.0, False)):
        dm = design_model(control_plant(m, ac, V, 1.225, acts, SENSORS[:2]))
        pts.append(DesignPoint.of(dm.ss, V, acts[0].bandwidth_hz, f"@{V:g}", margins, n_freq=40))
    prob = Problem(pts, selector(SENSORS[:2]), [35.0, 50.0], 2, np.array([10.0, 1.0]), Targets())
    rng = np.random.default_rng(1)
    x = np.concatenate([[-0.8, -3.0], [2.0, 0.6], 0.3 * rng.standard_normal(2 * 4 * 2)])
    return prob, x


def _merit_differences(prob, x: np.ndarray, h: float) -> np.ndarray:
    """Central differences of the merit (beta 20) in every parameter."""
    return np.array(
        [
            (prob.merit(x + h * e, 20.0, False) - prob.merit(x - h * e, 20.0, False)) / (2 * h)
            for e in np.eye(len(x))
        ]
    )


def _closed_loop(discrete, p) -> np.ndarray:
    """Eq. (F1): the plant of point p closed by the discrete compensator (A_k, B_k, C_k, D_k)."""
    Ak, Bk, Ck, Dk = discrete
    return np.block([[p.A + p.Bu @ Dk @ p.C, p.Bu @ Ck], [Bk @ p.C, Ak]])


def _closed_loop_roots(discrete, p) -> np.ndarray:
    """The closed loop's continuous roots log(z) / dt, the neutral ones left out."""
    lam = np.log(np.linalg.eigvals(_closed_loop(discrete, p)).astype(complex)) / p.dt
    return lam[np.abs(lam) > NEUTRAL_TOL]


def test_the_merit_gradient_is_the_derivative_of_the_merit(problem):
    """Eq. (F3)'s analytic gradient (K linear in B and rational in the poles, the roots by
    eigenvalue perturbation through the Tustin map) equals central differences of the merit
    in every parameter: poles and both knots' gains."""
    prob, x = problem
    F, g = prob.merit(x, 20.0)
    h = 1e-6  # central differences: error O(h^2 F''') ~ 1e-10 against gradients ~1e-3-1
    fd = _merit_differences(prob, x, h)
    np.testing.assert_allclose(g, fd, rtol=1e-5, atol=1e-7 * np.abs(fd).max())


def _variant(prob, **kw):
    from flexwing.control.fixed_order import Problem

    return Problem(prob.points, prob.S, list(prob.knots), prob.np, prob.bscale, prob.t, **kw)


@pytest.mark.parametrize("per_model, washout", [(True, ()), (False, (0,)), (True, (0, 1))])
def test_the_per_model_and_washout_gradients_are_the_derivatives_of_their_merits(
    problem, per_model, washout
):
    """Eq. (F4) (the mean of each model's soft max against zero) and the washout of Eq. (F5)
    (b_j projected off the basis at s = 0, which moves with the poles): the analytic gradient
    equals central differences in every parameter, as for Eq. (F3)."""
    base, x = problem
    prob = _variant(base, per_model=per_model, washout=washout)
    F, g = prob.merit(x, 20.0)
    h = 1e-6  # central differences: error O(h^2 F''') against gradients ~1e-3-1
    fd = _merit_differences(prob, x, h)
    np.testing.assert_allclose(g, fd, rtol=1e-5, atol=1e-7 * np.abs(fd).max())


def test_a_washed_out_channel_has_no_gain_at_zero_frequency(problem):
    """Eq. (F5): the channels named in ``washout`` have K_j(0) = 0 at every speed (between
    the knots too) and in the Tustin map at z = 1; the others keep their DC gain."""
    base, x = problem
    comp = _variant(base, washout=(0,)).comp(x)
    for V in (30.0, 42.0, 60.0):
        dc = comp.response(V, np.array([0j]))[:, 0]
        assert abs(dc[0]) < 1e-12 * np.abs(comp.B_knots).max()  # round-off of the projection
        assert abs(dc[1]) > 1e-6
        Ak, Bk, Ck, Dk = comp.discrete(V, 0.004)
        dz = Ck @ np.linalg.solve(np.eye(comp.order) - Ak, Bk) + Dk
        assert abs(dz[0, 0]) < 1e-9 * np.abs(dz).max()  # the Tustin map's solve round-off


def test_the_per_model_merit_tends_to_the_mean_of_each_models_excess(problem):
    """Eq. (F4): (1/beta) log(1 + sum exp(beta g)) lies between max(0, max g) and that plus
    log(1 + n_g) / beta, per model; the merit is their mean."""
    base, x = problem
    prob = _variant(base, per_model=True)
    tops = [max(0.0, w) for w in prob.worst_per_model(x)]
    n_g = [sum(len(f.g) for _, f in m) for m in prob.model_families(x, False)]
    for beta in (5.0, 60.0):
        F = prob.merit(x, beta, False)
        assert np.mean(tops) - 1e-12 <= F <= np.mean(tops) + np.mean(np.log1p(n_g)) / beta


def test_the_series_washout_is_one_realisation_with_the_washout_in_the_plant(problem):
    """Eq. (F6): ``WashedOut`` (poles of F1 plus -a, A and C fixed, B linear in B(V)) has the
    transfer K(s) s / (s + a) on the washed channel, and its closed loop on a design point has
    the roots of the plain compensator on ``washed_point`` (the washout taken into the plant):
    the Tustin map of a product is the product of the maps."""
    from flexwing.control.fixed_order import WashedOut, washed_point

    prob, x = problem
    comp = prob.comp(x)
    wo = WashedOut(comp, 0.7, (0,))
    s = 1j * np.array([0.1, 2.0, 30.0])
    A, B, C, _ = wo.continuous(44.0)
    G = np.array([C @ np.linalg.solve(si * np.eye(A.shape[0]) - A, B) for si in s])[:, 0].T
    np.testing.assert_allclose(G, wo.response(44.0, s), rtol=1e-10, atol=1e-14)
    for p in prob.points:
        q = washed_point(p, [0], 0.7)
        roots = []
        for (Ak, Bk, Ck, Dk), pl in ((wo.discrete(p.V, p.dt), p), (comp.discrete(p.V, p.dt), q)):
            Acl = _closed_loop((Ak, Bk, Ck, Dk), pl)
            roots.append(np.sort_complex(np.linalg.eigvals(Acl)))
        np.testing.assert_allclose(roots[0], roots[1], atol=1e-9)  # eigenvalue round-off


def test_a_decay_floor_asks_a_slow_root_to_decay_and_keeps_the_gradient(problem, monkeypatch):
    """DECAY_FLOOR: every root decays at least that fast whatever its damping ratio (0.02
    |lambda| asks nothing of a slow real root); the root values are those of the eigenvalues of
    A_cl with the floored margin, and the gradient still equals central differences."""
    import flexwing.control.fixed_order as fo

    monkeypatch.setattr(fo, "DECAY_FLOOR", 0.2)
    prob, x = problem
    comp = prob.comp(x)
    for p in prob.points:
        lam = _closed_loop_roots(comp.discrete(p.V, p.dt), p)
        margin = np.minimum(fo.DECAY_MARGIN, np.maximum(fo.DAMPING_MARGIN * np.abs(lam), 0.2))
        want = np.max(lam.real + margin)
        assert fo.evaluate(comp, p).root_excess == pytest.approx(want, rel=1e-9, abs=1e-9)
    F, g = prob.merit(x, 20.0)
    h = 1e-6  # central differences, as above
    fd = _merit_differences(prob, x, h)
    np.testing.assert_allclose(g, fd, rtol=1e-5, atol=1e-7 * np.abs(fd).max())


def test_a_washout_of_an_unknown_channel_is_refused(problem):
    from flexwing.errors import CaseError

    base, _ = problem
    with pytest.raises(CaseError, match="washout"):
        _variant(base, washout=(2,))


def test_the_soft_max_bounds_the_largest_constraint(problem):
    """max g <= F_beta <= max g + log(n_g) / beta (module docstring), and the worst value is
    what the figures say: the damping-margin excess of the roots over ROOT_SCALE."""
    from flexwing.control.fixed_order import ROOT_SCALE

    prob, x = problem
    top = prob.worst(x)
    n_g = sum(len(f.g) for _, f in prob.families(x, False))
    for beta in (5.0, 60.0):
        F = prob.merit(x, beta, False)
        assert top <= F <= top + np.log(n_g) / beta + 1e-12
    roots = max(q.root_excess for q in prob.figures(x)) / ROOT_SCALE
    assert roots <= top + 1e-12


def test_the_roots_of_the_merit_are_those_of_the_tustin_compensator(problem):
    """The merit's closed loop is Eq. (F1) by ``tustin`` (D_k = C B_k / 2, not C_k B_k / 2)
    on the design model: its largest root excess is that of the eigenvalues of A_cl built
    from ``Compensator.discrete``."""
    from flexwing.control.fixed_order import DAMPING_MARGIN, DECAY_MARGIN, evaluate

    prob, x = problem
    comp = prob.comp(x)
    for p in prob.points:
        lam = _closed_loop_roots(comp.discrete(p.V, p.dt), p)
        want = np.max(lam.real + np.minimum(DECAY_MARGIN, DAMPING_MARGIN * np.abs(lam)))
        assert evaluate(comp, p).root_excess == pytest.approx(want, rel=1e-9, abs=1e-9)


@pytest.mark.parametrize("merit, per_model", [("per-model", True), ("max", False)])
def test_the_command_lines_output_feedback_takes_the_merit_it_is_given(
    monkeypatch, merit, per_model
):
    """`flexwing control --merit`: the fixed-order design gets per_model (Eq. F4 by default,
    F3 with 'max'); a static gain (--order 0) gets no such weight."""
    import flexwing.control.design as design_mod
    import flexwing.linear.assemble as assemble
    from flexwing.cli.control import run_control

    seen = {}

    class Stop(Exception):
        pass

    def capture(*args, **kw):
        seen.update(kw)
        raise Stop

    monkeypatch.setattr(assemble, "coupled_model", lambda *a, **k: None)
    monkeypatch.setattr(design_mod, "design_controller", capture)
    ac = sfw(0.1, n_elements=10, m_chordwise=2)
    for order, want in ((6, per_model), (0, None)):
        seen.clear()
        with pytest.raises(Stop):
            run_control(
                ac, "output-feedback", np.array([40.0]), [45.0], "q,az_cg", None,
                compensator_order=order, merit=merit,
            )  # fmt: skip
        assert seen.get("per_model") == want
