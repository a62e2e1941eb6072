"""The peak growth rate of a tracked free-flight root (analysis/free_damping.py): its derivative
against central differences of the changed case, on a small SFW mesh (5 elements a wing, 2
chordwise panels, masses at 20 % span, 6 modes, a 3-chord wake: 216 states), and the first-peak
rule."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from flexwing.analysis import free_damping as D
from flexwing.analysis import sensitivity as S
from flexwing.cases import get_case
from flexwing.linear.beam import linear_beam
from flexwing.structure.assembly import reference_state

SMALL = {"n_elements": 5, "m_chordwise": 2, "mass_span_fraction": 0.2}
RHO, N_MODES, WAKE = 1.225, 6, 3.0


def _cache(aircraft, seed=None) -> D.TrimCache:
    basis = linear_beam(aircraft.structure, reference_state(aircraft.structure), N_MODES)
    return D.TrimCache(aircraft, RHO, basis, WAKE, seed=seed)


def test_peak_growth_rate_derivative_matches_central_differences():
    """g = Re s of the BFF root where its track ends rising (36-38 m/s, crossing near 39):
    dg/dp (Eq. B, dA by re-trimmed differences) and dg/dt = Re ds/dV against central
    differences of ``branch_peak`` on fresh cases (their own modes, trims continued from the
    design point's), h = 1e-3 relative: the step study of docs/sensitivity.md puts truncation
    and round-off near 1e-6 there, so 1e-4 relative is the method's margin."""
    sfw = get_case("sfw", SMALL)
    tc = _cache(sfw)
    A, dt, _ = tc.model(36.0)
    s = np.log(scipy.linalg.eigvals(A).astype(complex)) / dt
    bff = s[(s.imag > 2 * np.pi * 1.0) & (s.imag < 2 * np.pi * 3.0)]
    s0 = complex(bff[np.argmax(bff.real)])
    speeds = [36.0, 37.0, 38.0]
    peak = D.branch_peak(tc, s0, speeds)
    assert peak.at_end and peak.speed_ms == 38.0  # still rising: the constraint is Re s(t)
    path = "lumped_masses.*.mass"
    variables = S.parse_variables(sfw, [path])
    g, g_t, re_ds_dV = D.peak_gradient(sfw, peak.root, True, variables, RHO, WAKE)
    assert g_t == re_ds_dV > 0

    def g_at(total: float, speeds_ms) -> float:
        moved = _cache(S.apply_design(sfw, {path: total}), seed=tc.trims)
        return D.branch_peak(moved, s0, speeds_ms).value

    h = 1e-3 * 80.0
    fd = (g_at(80.0 + h, speeds) - g_at(80.0 - h, speeds)) / (2 * h)
    assert g[0] == pytest.approx(fd, rel=1e-4)
    dV = 1e-3 * 38.0
    fd_t = (D.branch_peak(tc, s0, [36, 37, 38 + dV]).value
            - D.branch_peak(tc, s0, [36, 37, 38 - dV]).value) / (2 * dV)  # fmt: skip
    assert g_t == pytest.approx(fd_t, rel=1e-4)


def test_the_first_peak_is_taken_not_the_global_one(monkeypatch):
    """A root that peaks, falls and then rises again (it meets another root and leaves on its
    path) gives its first local maximum, refined between the grid points about it (Brent to
    PEAK_TOL_MS): here Re s = -(V - 61.3)^2 / 10 up to 63, then steeply up; the peak is -0 at
    61.3 m/s, not the 4 /s at the end."""

    def re(V: float) -> float:
        return -((V - 61.3) ** 2) / 10 if V < 63 else 2.0 * (V - 63)

    class Fake:
        def root(self, V, s_guess):
            return S.FreeOnset(V, complex(re(V), 3.0), 0j, 1e-3, None, None, None, None, None)

    peak = D.branch_peak(Fake(), 3j, np.arange(58.0, 65.1, 1.0))
    assert not peak.at_end
    assert peak.speed_ms == pytest.approx(61.3, abs=2 * D.PEAK_TOL_MS)
    assert peak.value == pytest.approx(0.0, abs=1e-6)
    assert peak.end.s.real == pytest.approx(4.0)


def test_an_interior_peak_is_refined_by_newton_past_brents_tolerance():
    """Re s = 0.3 sin((V - 60) / 2), maximum 0.3 at 60 + pi: Brent's bracket alone (PEAK_TOL_MS
    = 1e-3) leaves the peak up to 4e-8 /s low, which central differences of the peak over a
    design step of 3e-5 read as 1e-3; Newton on d(Re s)/dV = 0 puts the maximiser within 1e-6
    m/s (central differences of half-step NEWTON_STEP_MS: truncation ~ h^2 / 6 ~ 7e-7 of the
    offset, which Newton then removes) and the peak within 1e-12 /s."""

    class Fake:
        calls = 0

        def root(self, V, s_guess):
            Fake.calls += 1
            return S.FreeOnset(V, complex(0.3 * np.sin((V - 60) / 2), 3.0), 0j, 1e-3, None,
                               None, None, None, None)  # fmt: skip

    peak = D.branch_peak(Fake(), 3j, np.arange(58.0, 66.1, 1.0))
    assert not peak.at_end
    assert abs(peak.speed_ms - (60 + np.pi)) < 1e-6
    assert abs(peak.value - 0.3) < 1e-12


def test_a_scattered_peak_is_refined_on_the_exact_slope():
    """Re s = 0.3 sin((V - 60) / 2) plus a scatter of 5e-7 /s from one speed to the next (the
    SFW optimum's trims, at their residual floor, times the root's condition ~1e4): Newton on
    differences of Re s over NEWTON_STEP_MS places the maximiser only to ~1e-3 m/s (the
    scatter / (2 h) / |Re s''| = 5e-7 / 4e-3 / 0.075), which moves the envelope gradient
    dg/dp = Re ds/dp there (0.33 % per mm/s on the SFW); on the cache's exact slope ds_dV
    (Eq. B, not a difference of roots) to 1e-6 m/s."""

    def re_s(V):
        return 0.3 * np.sin((V - 60) / 2) + 5e-7 * np.sin(1e7 * V)  # uncorrelated on 1e-3 m/s

    class ValuesOnly:
        def root(self, V, s_guess):
            return S.FreeOnset(V, complex(re_s(V), 3.0), 0j, 1e-3, None, None, None, None,
                               None)  # fmt: skip

    class WithSlope(ValuesOnly):
        def ds_dV(self, root):
            return complex(0.15 * np.cos((root.speed_ms - 60) / 2), 0.0)

    speeds, V_star = np.arange(58.0, 66.1, 1.0), 60 + np.pi
    assert abs(D.branch_peak(WithSlope(), 3j, speeds).speed_ms - V_star) < 1e-6
    assert abs(D.branch_peak(ValuesOnly(), 3j, speeds).speed_ms - V_star) > 1e-5


def test_a_peak_without_a_finite_slope_is_left_where_brent_put_it():
    """Where two roots meet, w^H v -> 0 and Eq. B's ds/dV is not finite: the refinement keeps
    the peak it was given (no Newton step to a NaN speed)."""

    class NoSlope:
        def root(self, V, s_guess):
            assert np.isfinite(V), "a root asked at a speed that is not finite"
            return S.FreeOnset(V, complex(-abs(V - 60.0), 3.0), 0j, 1e-3, None, None, None,
                               None, None)  # fmt: skip

        def ds_dV(self, root):
            return complex(np.inf, 0.0)  # its differences inf - inf: NaN

    best = NoSlope().root(60.0, 3j)
    assert D.refined_peak(NoSlope(), best) is best


def test_a_root_that_first_falls_is_bounded_by_its_later_rise():
    """Re s falls from the range's start, then rises through 0 (the SFW's wing-bending root
    from 35 m/s with the masses at 10 % span: -1.89 /s at 35, a dip, +1.6 at 43): the first
    peak is the later one (here the end, still rising), not the start, which bounded nothing
    before; a start above the later peak is still the range's maximum."""

    def fake(re):
        class Fake:
            def root(self, V, s_guess):
                return S.FreeOnset(V, complex(re(V), 3.0), 0j, 1e-3, None, None, None, None,
                                   None)  # fmt: skip

        return Fake()

    speeds = np.arange(35.0, 43.1, 0.5)
    rising = D.branch_peak(fake(lambda V: 0.2 * (V - 36) ** 2 - 1.9), 3j, speeds)
    assert rising.at_end and rising.speed_ms == 43.0
    assert rising.value == pytest.approx(0.2 * 49 - 1.9)
    dip = lambda V: 1 - 2 * (V - 35) if V <= 36 else -1 + 0.1 * (V - 36)  # noqa: E731
    high_start = D.branch_peak(fake(dip), 3j, speeds)
    assert not high_start.at_end and high_start.speed_ms == 35.0
