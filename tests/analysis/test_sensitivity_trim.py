"""The free-flight model's exact fixed-trim rate and the trim's sensitivity (analysis/
sensitivity_trim.py) against central differences, on a small SFW mesh (10 x 2, 6 modes, wake 3
chords) about its trim at 40 m/s."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from flexwing.analysis import sensitivity as S
from flexwing.analysis import sensitivity_trim as T
from flexwing.cases import get_case
from flexwing.coupling.trim import trim_sweep
from flexwing.linear.beam import linear_beam
from flexwing.structure.assembly import reference_state

V, RHO, WAKE, ALPHA = 40.0, 1.225, 3.0, 0.01
PATHS = ["mass_span_fraction", "lumped_masses.*.mass", "beams.*.stiffness.GJ"]


@pytest.fixture(scope="module")
def point():
    """(case, TrimPoint, z, v, w): the trim, its model and its least damped oscillatory root."""
    ac = get_case("sfw", {"n_elements": 10, "m_chordwise": 2})
    basis = linear_beam(ac.structure, reference_state(ac.structure), 6)
    tr = trim_sweep(ac, [V], RHO, tol=1e-10, tol_residual=1e-10)[0]
    pt = T.trim_point(ac, tr, basis, V, RHO, WAKE, ALPHA)
    A, dt = pt.model.state_space(V, RHO).A, pt.model.dt(V)
    s = np.log(np.linalg.eigvals(A)) / dt
    z0 = np.exp(s[np.argmax(np.where(np.abs(s.imag) > 3.0, s.real, -np.inf))] * dt)
    z, v, w = S.eigenpair(A, z0)
    return ac, pt, *S.eigenpair(A, z)


def _moved(ac, path: str, h: float):
    """(p + h, p - h, half the step) of ``path``; the masses' position one-sided (outboard)."""
    var = S.parse_variables(ac, [path])[0]
    plus = S.apply_design(ac, {path: var.value + h})
    if var.kind == "span_fraction":
        return plus, ac, h / 2
    return plus, S.apply_design(ac, {path: var.value - h}), h


@pytest.mark.parametrize("path", PATHS)
def test_fixed_trim_eigenvalue_rate_matches_differences_of_the_state_space(point, path):
    """dz at the fixed trim and basis (Newmark accelerations differentiated) against central
    differences of state_space with M +- e dM, K +- e dK: 1e-6 (the difference's e^2 ~ 1e-8 and
    its round-off ~1e-16 / e)."""
    ac, pt, z, v, w = point
    dM, dK = T.structural_rates(pt.model, *_moved(ac, path, 1e-3))
    exact = T.eigenvalue_rate(pt.model, V, RHO, z, v, w, dM, dK)
    e, b = 1e-4, pt.model.beam
    A = [dataclasses.replace(pt.model, beam=dataclasses.replace(b, M=b.M + k * dM, K=b.K + k * dK))
         .state_space(V, RHO).A @ v for k in (e, -e)]  # fmt: skip
    fd = np.vdot(w, (A[0] - A[1]) / (2 * e)) / np.vdot(w, v)
    assert abs(fd - exact) <= 1e-6 * abs(exact)


@pytest.mark.parametrize("path", PATHS)
def test_trim_rate_matches_retrimmed_differences(point, path):
    """dx_trim/dp = -R_x^-1 R_p against central differences of trims re-converged to 1e-10
    at p +- h (h = 1e-3; the position forward, second order: its rate at a node is the
    outboard one): incidence and elevon to 1e-4 relative (the differences' h^2 and trim
    tolerance / h). The thrust's rate is small (the induced-drag balance): the differences of
    trims converged to 1e-10 of the weight leave it 1.1e-2 off (GJ), trims to 1e-12 6e-4:
    2e-2 here."""
    ac, pt, *_ = point
    h = 1e-3
    plus, minus, hh = _moved(ac, path, h)
    dq, dx = T.trim_rate(pt.jacobian, pt.trim, plus, minus, hh)

    def x_of(c):
        r = trim_sweep(c, [V], RHO, start=pt.trim, tol=1e-10, tol_residual=1e-10)[0]
        return np.array([np.radians(r.alpha_deg), np.radians(r.elevon_deg), r.thrust_N])

    x0 = x_of(ac)
    if minus is ac:  # forward, second order: (-3 f0 + 4 f1 - f2) / 2h
        far = S.apply_design(ac, {path: S.parse_variables(ac, [path])[0].value + 2 * h})
        fd = (-3 * x0 + 4 * x_of(plus) - x_of(far)) / (2 * h)
    else:
        fd = (x_of(plus) - x_of(minus)) / (2 * h)
    assert np.allclose(dx[:2], fd[:2], rtol=1e-4, atol=1e-4 * np.abs(fd[:2]).max())
    assert abs(dx[2] - fd[2]) <= 2e-2 * abs(fd[2])


def test_unknown_method_refused_before_any_work():
    """A bad --method is named on one line before the free-flight search."""
    from flexwing.errors import CaseError

    ac = get_case("sfw", {"n_elements": 10, "m_chordwise": 2})
    vs = S.parse_variables(ac, PATHS[:1])
    with pytest.raises(CaseError, match="--method"):
        S.free_onset_sensitivity(ac, vs, [38.0, 42.0], method="newton")


def _onset(point):
    """The fixture's aircraft and its least damped root at V as a FreeOnset."""
    ac, pt, z, v, w = point
    dt = pt.model.dt(V)
    return ac, S.FreeOnset(V, complex(np.log(z) / dt), z, dt, v, w, pt.trim, pt.basis, None)


def test_ift_rate_matches_the_retrimmed_differences(point):
    """ds/dp of a root about the trim with the trim's rate by the implicit function theorem
    (models about the moved trim, modes rebuilt) against the re-trimmed differences (both
    central, h = 1e-3): 3e-4 of |ds/dp|. Both difference models whose modes are rebuilt at
    every point, so both carry the eigen-solver's noise in the modes over h: ds/dGJ of this
    root differs by 8e-5 at h = 1e-3 and 1.5e-5 at 3e-3 with every trim converged to 1e-12
    (1.2e-4 with the differences' trims at 1e-9); 5e-6 on the 10 x 4 mesh's BFF onset."""
    ac, root = _onset(point)
    vs = S.parse_variables(ac, PATHS)
    fd = S.free_onset_gradient(ac, root, vs, RHO, WAKE, ALPHA, method="fd")[2]
    ift = S.free_onset_gradient(ac, root, vs, RHO, WAKE, ALPHA, method="ift")[2]
    for a, b in zip(ift, fd, strict=True):
        assert abs(a - b) <= 3e-4 * abs(b)


def _polished(ac, pt, case):
    """The model of ``case`` about the design point's trim, its modes rebuilt and refined to
    round-off (``polished_model``: the eigensolver's own shapes carry ~1e-8, which a
    difference over h = 1e-4 turns into 1e-4)."""
    from flexwing.analysis.trimmed import model_about_trim

    m = model_about_trim(case, pt.trim, pt.basis, WAKE, ALPHA)
    return T.polished_model(m, pt.trim)


def _step(ac, path: str, h: float) -> float:
    """h relative to the variable's size (as free_onset_gradient's steps)."""
    var = S.parse_variables(ac, [path])[0]
    return h if var.kind == "span_fraction" else h * max(abs(var.value), 1.0)


def _fixed_trim_differences(ac, pt, path, h, of):
    """Central (the position: forward, second order) difference over p of ``of(model)`` for
    the polished models about the fixed trim."""
    var = S.parse_variables(ac, [path])[0]
    if var.kind == "span_fraction":
        f = [of(_polished(ac, pt, S.apply_design(ac, {path: var.value + k * h}))) for k in (1, 2)]
        return (-3 * of(_polished(ac, pt, ac)) + 4 * f[0] - f[1]) / (2 * h)
    f = [of(_polished(ac, pt, S.apply_design(ac, {path: var.value + k * h}))) for k in (1, -1)]
    return (f[0] - f[1]) / (2 * h)


def test_polished_basis_is_the_constrained_eigenbasis(point):
    """Newton on the bordered system leaves each elastic mode's residual (K - lam M) x + M R mu
    at round-off and moves the eigensolver's shapes by ~1e-8 of their size (its noise), not
    more (the same modes, in the same order and sign)."""
    _, pt, *_ = point
    Phi, P = pt.model.beam.Phi, T.polished_basis(pt.model)
    moved = np.linalg.norm(P - Phi, axis=0)[6:] / np.linalg.norm(Phi, axis=0)[6:]
    assert moved.max() < 1e-6
    again = T.polished_basis(T.projected_model(pt.model, pt.projection, P))
    assert np.linalg.norm(again - P) <= 1e-9 * np.linalg.norm(P)


def test_polished_basis_of_another_design_is_its_rebuilt_polished_basis(point):
    """``polished_basis(modes_of=p + h)`` from the design point's modes (exact's models about
    the moved trim) is the basis rebuilt for p + h and polished, to 1e-9 (Newton converges
    quadratically from O(h) = 1e-3 away: 1e-6, 1e-12 after two of its three steps)."""
    ac, pt, *_ = point
    plus = _moved(ac, "beams.*.stiffness.GJ", 1e-3)[0]
    P = T.polished_basis(pt.model, 3, plus)
    ref = T.polished_basis(_polished(ac, pt, plus))
    assert np.linalg.norm(P - ref) <= 1e-9 * np.linalg.norm(ref)
    assert np.linalg.norm(P - pt.model.beam.Phi) > 1e-5 * np.linalg.norm(ref)  # it moved


@pytest.mark.parametrize("path", ["beams.*.stiffness.GJ", "lumped_masses.*.mass"])
def test_mode_rates_match_differences_of_polished_modes(point, path):
    """Nelson's dPhi/dp at the fixed trim against central differences of the rebuilt, polished
    modes at h = 1e-4 relative: 1e-5 of |dPhi| (measured 8e-8 and 1.1e-7: the differences' h^2; the
    unpolished modes give 2e-4 and 3e-2 here)."""
    ac, pt, *_ = point
    h = _step(ac, path, 1e-4)
    dM, dK = T.physical_rates(pt.model, *_moved(ac, path, h))
    dPhi = T.mode_rates(pt.modes, pt.model.beam.Phi, dM, dK)
    fd = _fixed_trim_differences(ac, pt, path, h, lambda m: m.beam.Phi)
    assert np.linalg.norm(dPhi - fd) <= 1e-5 * np.linalg.norm(dPhi)


@pytest.mark.parametrize("path", [*PATHS, "beams.*.mass_per_length"])
def test_fixed_trim_rate_with_the_modes_change_matches_rebuilt_models(point, path):
    """dz at the fixed trim, structure and modes' change (``fixed_trim_rate``) against central
    differences of the models rebuilt at p +- h about the same trim, modes polished, h = 1e-4
    relative:
    5e-6 of |dz| (measured 1e-7 to 1e-6: the basis difference's round-off; the frozen modes
    alone are 6e-4 to 0.46 off)."""
    ac, pt, z, v, w = point
    h = _step(ac, path, 1e-4)
    frozen, modes = T.fixed_trim_rate(pt, z, v, w, *_moved(ac, path, h))
    fd = _fixed_trim_differences(
        ac, pt, path, h, lambda m: np.vdot(w, m.state_space(V, RHO).A @ v) / np.vdot(w, v)
    )
    assert abs(frozen + modes - fd) <= 5e-6 * abs(fd)


@pytest.mark.slow  # two gradients of 3 variables, each re-trimming or rebuilding 6 models
def test_exact_rate_matches_the_retrimmed_differences_with_polished_modes(point):
    """ds/dp by ``method="exact"`` (structure and modes' change exact at the fixed trim, the
    trim's part by the model about the moved trim) against the re-trimmed central differences
    with every model's modes polished (h = 1e-3): 2e-5 of |ds/dp| (measured 7.7e-6 for the
    masses' position, whose reference is one-sided, 1.1e-6 their mass, 2.4e-7 GJ: the
    differences' h^2). Before the modes' change the fixed-trim part alone was 6e-4 to 0.46
    off."""
    ac, root = _onset(point)
    vs = S.parse_variables(ac, PATHS)
    fd = S.free_onset_gradient(ac, root, vs, RHO, WAKE, ALPHA, method="fd", polish=True)[2]
    exact = S.free_onset_gradient(ac, root, vs, RHO, WAKE, ALPHA, method="exact")[2]
    for a, b in zip(exact, fd, strict=True):
        assert abs(a - b) <= 2e-5 * abs(b)


def _jacobian_matrix(jac: T.TrimJacobian) -> np.ndarray:
    """R_x from its LU factors (P L U)."""
    lu, piv = jac.lu
    perm = np.arange(len(lu))
    for i, p in enumerate(piv):
        perm[i], perm[p] = perm[p], perm[i]
    J = np.empty_like(lu)
    J[perm] = (np.tril(lu, -1) + np.eye(len(lu))) @ np.triu(lu)
    return J


def test_trim_jacobian_matches_differences_of_the_trim_residual(point):
    """R_x (K_T - dF_a/dq, dR/d(alpha, delta, T)) against central differences of the trim
    residual of coupling/trim.py along a random direction of (q, alpha, delta, T): the
    differences' e^2 (measured 1.35e-5 / 1.35e-7 / 1.35e-9 at e = 1e-2 / 1e-3 / 1e-4 on the
    10 x 4 mesh), so 1e-6 at e = 1e-3 (R_x is exact: the trim rate's error is not in it)."""
    from flexwing.coupling.trim import trim_problem

    ac, pt, *_ = point
    p, tr = trim_problem(ac, pt.trim.elevons, 0), pt.trim
    x0 = np.array([np.radians(tr.alpha_deg), np.radians(tr.elevon_deg), tr.thrust_N])
    d = np.random.default_rng(0).standard_normal(len(p.rows)) * 1e-2
    n = len(p.free)

    def R(e: float) -> np.ndarray:
        dq = np.zeros(ac.structure.n_dof)
        dq[p.free] = e * d[:n]
        x = x0 + e * d[n:]
        return p.residual(tr.equilibrium.state.updated(dq), p.flow(V, RHO, x), x)[0][p.rows]

    e = 1e-3
    Jd = _jacobian_matrix(pt.jacobian) @ d
    assert np.linalg.norm((R(e) - R(-e)) / (2 * e) - Jd) <= 1e-6 * np.linalg.norm(Jd)


def test_trim_rate_per_element_matches_tightly_converged_retrims(point):
    """d(alpha, delta)/dp of one element's mass by the implicit function theorem against
    trims re-converged to 1e-12 at p +- h (h = 1e-3): 1e-5 (measured ~2e-7 on the 10 x 4
    mesh). The re-trimmed differences (trimmed_state_matrix, RETRIM_TOL 1e-9) stop after one
    Newton step on the start's approximate Jacobian, 2.8e-3 off in alpha there at h = 1e-3
    and 1e-4 alike: the implicit function theorem's rate is the right one."""
    ac, pt, *_ = point
    path, h = "beams.*.mass_per_length[7]", 1e-3
    plus, minus, hh = _moved(ac, path, h)
    _, dx = T.trim_rate(pt.jacobian, pt.trim, plus, minus, hh)
    tr = [trim_sweep(c, [V], RHO, start=pt.trim, tol=1e-12, tol_residual=1e-12)[0]
          for c in (plus, minus)]  # fmt: skip
    x = [np.radians([t.alpha_deg, t.elevon_deg]) for t in tr]
    assert np.allclose((x[0] - x[1]) / (2 * h), dx[:2], rtol=1e-5, atol=0.0)


def test_ift_rate_with_polished_modes_matches_exact(point):
    """``method="ift", polish=True`` (the whole dA/dp by the models about the moved trim, their
    modes refined; ``polish`` was ignored by "ift") against "exact": 2e-5 of |ds/dp| (both
    differences' h^2 at h = 1e-3; the position's forward difference second order)."""
    ac, root = _onset(point)
    vs = S.parse_variables(ac, PATHS)
    ift = S.free_onset_gradient(ac, root, vs, RHO, WAKE, ALPHA, method="ift", polish=True)[2]
    exact = S.free_onset_gradient(ac, root, vs, RHO, WAKE, ALPHA, method="exact")[2]
    for a, b in zip(ift, exact, strict=True):
        assert abs(a - b) <= 2e-5 * abs(b)


def test_exact_is_the_default_free_flight_method(monkeypatch):
    """The Python API (sensitivity, free_onset_sensitivity, free_onset_gradient) and
    ``flexwing sensitivity --method`` default to "exact"; "fd" and "ift" stay selectable
    (the analysis is replaced by a stub that records the method it was given)."""
    import inspect

    from click.testing import CliRunner

    from flexwing.cli import main

    assert S.FREE_METHOD == "exact" and set(S.FREE_METHODS) == {"fd", "ift", "exact"}
    defaults = [inspect.signature(S.sensitivity).parameters["free_method"].default] + [
        inspect.signature(f).parameters["method"].default
        for f in (S.free_onset_sensitivity, S.free_onset_gradient)
    ]
    assert defaults == ["exact"] * 3
    given = []

    class Stub:
        def to_dict(self):
            return {}

    def stub(aircraft, of, wrt, **kw):
        given.append(kw["free_method"])
        return Stub()

    monkeypatch.setattr(S, "sensitivity", stub)
    args = ["sensitivity", "sfw", "--set", "n_elements=10", "--of", "bff_speed", "--wrt",
            "mass_span_fraction", "--speeds", "38:42:4", "--json"]  # fmt: skip
    for extra in ([], ["--method", "fd"], ["--method", "ift"]):
        assert CliRunner().invoke(main, args + extra).exit_code == 0
    assert given == ["exact", "fd", "ift"]


def test_default_rate_matches_differences_of_tightly_retrimmed_models(point, monkeypatch):
    """ds/dp of one element's mass by the default method against central differences of the
    model re-trimmed to 1e-12 (``RETRIM_TOL``; this element's trims converge there) with
    every model's modes polished (h = 1e-3): 1e-5 of |ds/dp| (measured 1.2e-6: the
    differences' h^2). The old default "fd" (re-trims at 1e-9, one Newton step) is 7.3e-5
    off here (3.8e-3 of dV/dp on the 10 x 4 mesh's BFF onset)."""
    ac, root = _onset(point)
    vs = S.parse_variables(ac, ["beams.*.mass_per_length[7]"])
    monkeypatch.setattr(S, "root_speed_rate", lambda *a, **k: 1.0 + 0j)  # ds/dp needs no ds/dV
    default = S.free_onset_gradient(ac, root, vs, RHO, WAKE, ALPHA)[2][0]
    monkeypatch.setattr(S, "RETRIM_TOL", 1e-12)
    ref = S.free_onset_gradient(ac, root, vs, RHO, WAKE, ALPHA, method="fd", polish=True)[2][0]
    assert abs(default - ref) <= 1e-5 * abs(ref)
