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
    from flexwing.control.fixed_order import DesignPoint, Targets, _Problem

    ac, m = tiny
    acts = parse_actuators(ac, None)
    pts = []
    for V, margins in ((44.0, True), (30.0, False)):
        dm = design_model(control_plant(m, ac, V, 1.225, acts, SENSORS[:2]))
        pts.append(DesignPoint.of(dm.ss, V, acts[0].bandwidth_hz, f"@{V:g}", margins, n_freq=40))
    prob = _Problem(pts, selector(SENSORS[:2]), [35.0, 50.0], 2, np.array([10.0, 1.0]), Targets())
    rng = np.random.default_rng(1)
    x = np.concatenate([[-0.8, -3.0], [2.0, 0.6], 0.3 * rng.standard_normal(2 * 4 * 2)])
    return prob, x


def test_the_merit_gradient_is_the_derivative_of_the_merit(problem):
    """Eq. (F3)'s analytic gradient (K linear in B and rational in the poles, the roots by
    eigenvalue perturbation through the Tustin map) equals central differences of the merit
    in every parameter: poles and both knots' gains."""
    prob, x = problem
    F, g = prob.merit(x, 20.0)
    h = 1e-6  # central differences: error O(h^2 F''') ~ 1e-10 against gradients ~1e-3-1
    fd = np.array(
        [
            (prob.merit(x + h * e, 20.0, False) - prob.merit(x - h * e, 20.0, False)) / (2 * h)
            for e in np.eye(len(x))
        ]
    )
    np.testing.assert_allclose(g, fd, rtol=1e-5, atol=1e-7 * np.abs(fd).max())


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
        Ak, Bk, Ck, Dk = comp.discrete(p.V, p.dt)
        Acl = np.block([[p.A + p.Bu @ Dk @ p.C, p.Bu @ Ck], [Bk @ p.C, Ak]])
        lam = np.log(np.linalg.eigvals(Acl).astype(complex)) / p.dt
        lam = lam[np.abs(lam) > NEUTRAL_TOL]
        want = np.max(lam.real + np.minimum(DECAY_MARGIN, DAMPING_MARGIN * np.abs(lam)))
        assert evaluate(comp, p).root_excess == pytest.approx(want, rel=1e-9, abs=1e-9)
