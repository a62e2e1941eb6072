"""The rigid roots' chaining into branches (free_flight._rigid_branches): a real root that moves
far relative to its |lambda| between two speeds, with the same shape, stays one branch, so its
crossing of Re lambda = 0 is bisected (a "crossing" run), not only bracketed as a new branch
that starts unstable ("first_resolved")."""

from __future__ import annotations

import numpy as np

from flexwing.analysis.crossings import unstable_runs
from flexwing.analysis.free_flight import _rigid_branches


def test_a_real_root_crossing_zero_in_one_step_stays_one_branch():
    # the SFW's open-loop real root: -0.09 1/s at 75 m/s, +1.62 1/s at 80 m/s, a heave shape;
    # next to it a short-period pair of another (pitch) shape, unmoved
    heave, pitch = np.eye(4)[0], np.eye(4)[1]
    sp = complex(-1.0, 6.0)
    rig = [[(complex(-0.3), heave), (sp, pitch)],
           [(complex(-0.09), heave), (sp, pitch)],
           [(complex(1.62), heave), (sp, pitch)]]  # fmt: skip
    lam, qs = _rigid_branches(rig)
    assert lam.shape == (3, 2)  # was (3, 3): the +1.62 root started a third branch
    real = int(np.argmin(np.abs(lam[0] - (-0.3))))
    assert np.allclose(lam[:, real], [-0.3, -0.09, 1.62])
    runs = unstable_runs(lam[:, real].real > 0, np.isfinite(lam[:, real]))
    assert [r.onset for r in runs] == ["crossing"]  # bisected by find_crossings


def test_roots_of_different_shape_are_not_chained_by_the_leftover_pass():
    heave, roll = np.eye(4)[0], np.eye(4)[3]
    rig = [[(complex(-0.09), heave)], [(complex(1.62), roll)]]
    lam, _ = _rigid_branches(rig)
    assert lam.shape == (2, 2)  # a new branch: its onset stays honestly bracketed


def test_closed_loop_real_root_crossing_is_bisected_where_dense_eigenvalues_change_sign():
    """The tiny SFW (10 x 2, 6 modes, 2-chord wake) with the LQG of 75 m/s on 25:80:5: its real
    heave root goes from -0.09 (75 m/s) to +1.62 1/s (80 m/s), next to the neutral heave root
    at z = 1 that Newton from it falls onto; it was reported only as "first_resolved" in
    (75, 80) (then, chained, at 79.996 m/s); it is bisected where the dense eigenvalues of
    Eq. (L1) change sign (75.3: -0.031, 75.5: +0.011 1/s)."""
    from flexwing.cases.sfw import sfw
    from flexwing.control.closed_loop import closed_loop_matrices, closed_loop_stability
    from flexwing.control.design import design_controller
    from flexwing.control.plant import control_plant, parse_actuators
    from flexwing.linear.assemble import coupled_model

    sensors = ["q", "az_cg", "az_0.9", "az_left_0.9"]
    ac = sfw(0.1, n_elements=10, m_chordwise=2)
    m = coupled_model(ac, 6, 2.0, 0.01, 2)
    acts = parse_actuators(ac, None)
    ctrl = design_controller(m, ac, "lqg", [75.0], acts, sensors)[0]
    cl = closed_loop_stability(m, ac, ctrl, np.arange(25.0, 80.1, 5.0), margins=False)
    real = [i for i in cl.instabilities if i.frequency_hz == 0.0 and i.kind != "flutter"]
    assert len(real) == 1 and real[0].onset == "crossing", real

    def slow_real_root(V: float) -> float:
        p = control_plant(m, ac, V, 1.225, acts, sensors)
        with np.errstate(divide="ignore", invalid="ignore"):
            lam = np.log(np.linalg.eigvals(closed_loop_matrices(p, ctrl)[0]).astype(complex))
            lam = lam / p.dt
        pick = np.isfinite(lam) & (np.abs(lam.imag) < 1e-6) & (np.abs(lam) > 1e-3)
        pick &= np.abs(lam.real) < 3.0
        return float(lam.real[pick][np.argmin(np.abs(lam.real[pick]))])

    V_on = real[0].speed_ms
    assert slow_real_root(V_on - 0.1) < 0 < slow_real_root(V_on + 0.1)  # 0.1: bisection tol
