"""What a coupled step reuses (coupling.dynamic, structure.body_frame): the step's factorised
structural tangent (modified Newton, same converged answer as full Newton), the interface
quasi-Newton secants of past steps (IQN-ILS), kept in the checkpoint."""

import numpy as np
import pytest

from flexwing.cases import ricketts_doggett
from flexwing.coupling import dynamic
from flexwing.coupling.dynamic import GustSpec, coupled_iterations, simulate_aeroelastic
from flexwing.run.march import StepFailed
from flexwing.structure import body_frame

V = 30.0


@pytest.fixture(scope="module")
def wing():
    return ricketts_doggett(0.0, n_elements=4, m_chordwise=4)


def _run(wing, n=8):
    dt = 0.127 / 4 / V
    return simulate_aeroelastic(wing, V, t_end=n * dt, alpha_deg=2.0, initial="undeformed",
                                gust=GustSpec("1-cos", 1.0, 0.5), progress=False)  # fmt: skip


def _counting_factors(monkeypatch) -> list:
    calls: list = []
    real = body_frame._Factor.of.__func__

    def of(cls, *a, **k):
        calls.append(1)
        return real(cls, *a, **k)

    monkeypatch.setattr(body_frame._Factor, "of", classmethod(of))
    return calls


def test_modified_newton_reaches_the_full_newton_answer(wing, monkeypatch):
    """One factorised tangent per step (refreshed only when the residual stalls) gives the
    tip history of a fresh tangent every iteration to the Newton tolerance (1e-10 of the
    state, relative increments), with far fewer factorisations."""
    reused = _counting_factors(monkeypatch)
    h = _run(wing)
    n_reused = len(reused)
    monkeypatch.setattr(body_frame, "_slow", lambda history: True)  # refresh every iteration
    full = _counting_factors(monkeypatch)
    h_full = _run(wing)
    scale = np.abs(h_full.tip_displacement).max()
    assert scale > 1e-6
    np.testing.assert_allclose(h.tip_displacement, h_full.tip_displacement, atol=1e-8 * scale)
    assert n_reused <= 8 + 2 and n_reused < len(full) / 2, (n_reused, len(full))


def test_clamped_steps_start_on_the_last_steps_tangent(wing, monkeypatch):
    """A clamped wing's step starts on the factor of the step before (the tangent, dominated
    by M / (beta dt^2), changes by O(dt) over a step; a stalled contraction refreshes it): fewer
    factorisations than steps, and the tip history of a fresh factor each step to the Newton
    tolerance (1e-10 of the state, relative increments)."""
    carried = _counting_factors(monkeypatch)
    h = _run(wing)
    n_carried = len(carried)
    monkeypatch.setattr(body_frame, "_carry_factor", lambda prob, step: None)
    fresh = _counting_factors(monkeypatch)
    h_fresh = _run(wing)
    scale = np.abs(h_fresh.tip_displacement).max()
    # 1e-8, not the 1e-10 Newton tolerance: each step's 1e-10 increments carry over 8 steps
    # (measured 4e-10 on the gust case, coupling/dynamic.py)
    np.testing.assert_allclose(h.tip_displacement, h_fresh.tip_displacement, atol=1e-8 * scale)
    assert n_carried < len(fresh), (n_carried, len(fresh))


def test_far_wake_reuse_keeps_the_converged_history(wing, monkeypatch):
    """Reusing the far wake's induced velocity within a step (aero.unsteady.FAR_WAKE_RTOL)
    moves the converged tip history by far less than the coupling tolerance (1e-6 of the
    loads): 1e-9 of the motion against recomputing it every sub-iteration."""
    from flexwing.aero import unsteady

    h = _run(wing)
    monkeypatch.setattr(unsteady, "FAR_WAKE_RTOL", 0.0)
    exact = _run(wing)
    scale = np.abs(exact.tip_displacement).max()
    np.testing.assert_allclose(h.tip_displacement, exact.tip_displacement, atol=1e-9 * scale)


def _linear_map(n: int = 6, seed: int = 1):
    rng = np.random.default_rng(seed)
    Q = np.linalg.qr(rng.normal(size=(n, n)))[0]
    A = Q @ np.diag(np.linspace(-0.6, 0.6, n)) @ Q.T  # a contraction: plain iteration converges

    def solve(b):
        return lambda F, it, history: (None, None, A @ F + b)

    return A, solve, rng


def test_iqn_ils_with_past_secants_converges_in_two_passes():
    """On a linear interface map G = A F + b, the secants of an earlier solve span the space:
    the next solve's first quasi-Newton update is exact, so it stops at the second pass."""
    A, solve, rng = _linear_map()
    b1, b2 = rng.normal(size=6), rng.normal(size=6)
    *_, it1, _, past = coupled_iterations(np.zeros(6), solve(b1), 1e-30, True, 1e-12, 30, 1.0)
    _, _, G, it2, rn, _ = coupled_iterations(np.zeros(6), solve(b2), 1e-30, True, 1e-12, 30,
                                             1.0, past)  # fmt: skip
    assert it1 > 2 and it2 == 2 and rn <= 1e-12
    np.testing.assert_allclose(G, np.linalg.solve(np.eye(6) - A, b2), rtol=1e-10)


def test_secant_coefficients_are_the_least_squares_solution():
    """The Gram-matrix solve of V c = -r equals numpy's least squares on full-rank secants, and
    a repeated secant (a dependent column) leaves the fit as good, with finite coefficients."""
    rng = np.random.default_rng(3)
    V, r = rng.normal(size=(300, 8)) * np.logspace(0, 3, 8), rng.normal(size=300)
    c = dynamic.secant_coefficients(V, r)
    np.testing.assert_allclose(c, np.linalg.lstsq(V, -r, rcond=None)[0], rtol=1e-9)
    c2 = dynamic.secant_coefficients(np.hstack([V, V[:, :1]]), r)
    assert np.all(np.isfinite(c2))
    np.testing.assert_allclose(np.linalg.norm(np.hstack([V, V[:, :1]]) @ c2 + r),
                               np.linalg.norm(V @ c + r), rtol=1e-9)  # fmt: skip


def test_preallocated_secants_give_the_stacked_least_squares_update():
    """The step's secant matrix (this step's columns added one by one in front of the past
    steps', the Gram matrix kept) gives the update W c of the stacked secants' least squares
    (the same normal equations: round-off apart), and hands back this step's pair first."""
    rng = np.random.default_rng(5)
    past = ((rng.normal(size=(40, 2)), rng.normal(size=(40, 2))),
            (rng.normal(size=(40, 1)), rng.normal(size=(40, 1))))  # fmt: skip
    sec = dynamic._Secants(40, 4, past)
    new = [(rng.normal(size=40), rng.normal(size=40)) for _ in range(2)]
    for dr, dg in new:
        sec.add(dr, dg)
    V = np.column_stack([new[1][0], new[0][0], past[0][0], past[1][0]])  # newest first
    W = np.column_stack([new[1][1], new[0][1], past[0][1], past[1][1]])
    r = rng.normal(size=40)
    np.testing.assert_allclose(sec.update(r), W @ dynamic.secant_coefficients(V, r), rtol=1e-10)
    mine, *rest = sec.pairs()
    np.testing.assert_array_equal(mine[0], V[:, :2])
    assert len(rest) == 2 and rest[0][0] is past[0][0]


def test_iqn_ils_failure_raises_with_the_residual_history():
    _, solve, rng = _linear_map()
    with pytest.raises(StepFailed) as e:
        coupled_iterations(np.zeros(6), solve(rng.normal(size=6)), 1e-30, True, 1e-30, 3, 1.0)
    assert len(e.value.history) == 3 and "did not converge in 3" in e.value.why


def test_the_checkpoint_keeps_the_secants(wing, tmp_path, monkeypatch):
    """The checkpoint holds the IQN-ILS secants of the last steps (newest first, at most
    SECANT_STEPS), so a resumed run takes the same quasi-Newton steps as an uninterrupted one;
    a checkpoint written before they were kept reads as none."""
    from flexwing.io.history import read_checkpoint

    monkeypatch.setattr(dynamic, "SECANT_STEPS", 4)  # below the run's 6 steps: the cap is hit
    dt = 0.127 / 4 / V
    h = simulate_aeroelastic(wing, V, t_end=6 * dt, alpha_deg=2.0, initial="undeformed",
                             progress=False, out_h5=tmp_path / "h.h5")  # fmt: skip
    a = read_checkpoint(h.files["checkpoint"])["arrays"]
    pairs = dynamic._secants_from(a)
    n = dynamic.SECANT_STEPS
    assert len(pairs) == n
    assert [v.shape[1] for v, _ in pairs] == [s - 1 for s in h.subiterations[-1 : -n - 1 : -1]]
    for v, w in pairs:
        assert v.shape == w.shape and v.shape[0] == len(a["F"])
    assert dynamic._secants_from({k: x for k, x in a.items() if "secant" not in k}) == ()
