"""Swept Flying Wing above its body-freedom-flutter speed: the nonlinear free flight against the
linear model about the trim (issue 6, linear against nonlinear; issue 7, BFF).

Baseline SFW on the coarse mesh of test_sfw_bff.py (10 elements per wing, 4 chordwise panels,
here a 10-chord wake in both models), rho = 1.225, 45 m/s: above this mesh's BFF onset (40.4
m/s). The nonlinear run (coupling.body_frame_dynamic: moving body frame, UVLM, trim start,
gravity and thrust, strong coupling, dt = c / (M V)) gets a 0.5 deg, 0.1 s 1-cos pulse on the
trim elevons; after the pulse its pitch rate holds the growing BFF mode, whose growth rate and
frequency (matrix pencil on 0.3-1.2 s) are compared with the unstable root of the linear model
about the trim (analysis.free_flight, the 1sfb / short-period branch). Measured: nonlinear
2.4731 1/s, 3.5163 Hz; linear 2.4863 1/s, 3.5208 Hz (-0.53 %, -0.13 %). Tolerances: growth rate
5 % (issue 6 asks 5 % above flutter), frequency 1 %. Left to grow, the oscillation reaches the
amplitude where the Newton iterations of a step fail (1.65 s after the pulse at 45 m/s with the
earlier section data), and the run stops with a ConvergenceError and the state of the last
step.
"""

from __future__ import annotations

import numpy as np
import pytest

from flexwing.analysis.free_flight import free_flight_stability
from flexwing.analysis.identify import matrix_pencil
from flexwing.analysis.stability import blas_threads
from flexwing.cases.sfw import sfw
from flexwing.coupling.body_frame_dynamic import simulate_free_flight_aeroelastic
from flexwing.coupling.trim import trim

SPEED, RHO = 45.0, 1.225


@pytest.mark.slow
def test_bff_grows_at_the_linear_rate_in_nonlinear_free_flight():
    ac = sfw(0.1, n_elements=10, m_chordwise=4)
    lin = free_flight_stability(ac, [SPEED], RHO, n_modes=16, wake_chords=10.0)
    k = lin.branch_names.index("1sfb")
    lam = lin.eigenvalues[-1, k]
    assert lam.real > 0  # above the onset
    with blas_threads(1):
        tr = trim(ac, SPEED, RHO)
    d0, amp, width = np.radians(tr.elevon_deg), np.radians(0.5), 0.1

    def pulse(t: float) -> float:
        return d0 + (0.5 * amp * (1 - np.cos(2 * np.pi * t / width)) if t < width else 0.0)

    r = simulate_free_flight_aeroelastic(
        ac, 1.2, trim_result=tr, control_history=dict.fromkeys(tr.elevons, pulse)
    )
    k0 = int(round(0.3 / r.dt))
    q = r.beta[k0:, 4] - r.beta[k0:, 4].mean()
    poles, amps = matrix_pencil(q, r.dt, 10, amplitudes=True)
    osc = np.abs(poles.imag) > 2 * np.pi * 1.0
    pole = poles[osc][np.argmax(np.abs(amps[osc]))]
    f_nl, f_lin = abs(pole.imag) / (2 * np.pi), abs(lam.imag) / (2 * np.pi)
    print(f"BFF at {SPEED} m/s: nonlinear {pole.real:.4f} 1/s, {f_nl:.4f} Hz; linear "
          f"{lam.real:.4f} 1/s, {f_lin:.4f} Hz")  # fmt: skip
    assert pole.real == pytest.approx(lam.real, rel=0.05)
    assert f_nl == pytest.approx(f_lin, rel=0.01)
