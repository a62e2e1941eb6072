"""Linear against nonlinear for a control-surface input (issues 5 and 6).

The clamped Ricketts & Doggett 0 deg wing (10 elements, 4 chordwise rings, 10-chord wake,
rho = 1, the mesh of tests/validation/test_dynamic_aeroelastic.py) with a trailing-edge flap on
the outer half span (stations 5..10, hinge at 75 % chord), started undeformed at rest and
driven by a small smooth 1-cos flap pulse (1e-3 rad, 20 steps). The nonlinear coupled run
(coupling.dynamic.simulate_aeroelastic with a ``control_history``; the hinge rate comes from
the deflected lattice maps) against the full-order linear state space of
flexwing.linear.assemble driven by the same delta(t_k+1) and delta_dot(t_k+1) inputs, on the
same step (dt = ds / V), wake length and Newmark damping.
"""

import dataclasses

import numpy as np
import pytest

from flexwing.aero.unsteady import UVLMOptions
from flexwing.analysis.identify import matrix_pencil
from flexwing.analysis.stability import blas_threads
from flexwing.cases import ricketts_doggett
from flexwing.coupling.dynamic import simulate_aeroelastic
from flexwing.linear.assemble import coupled_model
from flexwing.linear.signals import section_resultant
from flexwing.model.parts import ControlSurface

FLAP = "flap"
AMPLITUDE = 1e-3  # rad, trailing edge down
PULSE_STEPS = 20
WAKE = 10.0  # chords, both models
OUTPUTS = ("tip_uz", "root_Mx", "Fz_aero")


@pytest.fixture(scope="module")
def wing():
    ac = ricketts_doggett(0.0, n_elements=10, m_chordwise=4)
    surf = dataclasses.replace(
        ac.surfaces[0], control_surfaces=(ControlSurface(FLAP, (5, 10), 0.75),)
    )
    return dataclasses.replace(ac, surfaces=(surf,))


@pytest.fixture(scope="module")
def linear(wing):
    """The full-order linear coupled model (all DOFs) about the undeformed, unloaded wing."""
    with blas_threads(1):
        return coupled_model(wing, n_modes=None, wake_chords=WAKE)


def pulse(dt: float, n: int = PULSE_STEPS, a: float = AMPLITUDE):
    """(delta(t), delta_dot(t)): a 1-cos pulse of height a over n steps from t = 0."""
    T = n * dt

    def delta(t: float) -> float:
        return 0.5 * a * (1.0 - np.cos(2 * np.pi * t / T)) if 0.0 <= t <= T else 0.0

    def delta_dot(t: float) -> float:
        return a * np.pi / T * np.sin(2 * np.pi * t / T) if 0.0 <= t <= T else 0.0

    return delta, delta_dot


def linear_history(model, wing, V: float, n_steps: int, names=OUTPUTS):
    """Outputs ``names`` (tip z, root bending moment Mx about frame A at the root end of element
    0, total lift) of x' = A x + B u over n_steps, u = (delta, delta_dot) at step k + 1."""
    tip = wing.structure.n_nodes - 1
    with blas_threads(1):
        outs = [("displacement", tip, "tip"), ("load", 0, 1, "A", "root")]
        ss = model.state_space(V, 1.0, controls=[FLAP], outputs=outs)
        delta, delta_dot = pulse(ss.dt)
        cols = [ss.input_names.index(f"delta_{FLAP}"), ss.input_names.index(f"delta_dot_{FLAP}")]
        Bc = ss.B[:, cols]
        C = ss.C[[ss.output_names.index(n) for n in names]]
        x = np.zeros(ss.n_states)
        out = [C @ x]
        for k in range(n_steps):
            t = (k + 1) * ss.dt
            x = ss.A @ x + Bc @ np.array([delta(t), delta_dot(t)])
            out.append(C @ x)
    return np.asarray(out), ss


def nonlinear_history(wing, V: float, dt: float, n_steps: int, uvlm_options=None):
    """(tip z, root Mx (frame A, root end of element 0, as the linear output), lift) of the
    nonlinear coupled run under the same flap pulse, undeformed start."""
    delta, _ = pulse(dt)
    Mx = []

    def on_step(k, t, state, uv):
        Mx.append(section_resultant(wing.structure, state, 0, 1, "A")[3])

    h = simulate_aeroelastic(
        wing, V, t_end=n_steps * dt, dt=dt, rho=1.0, control_history={FLAP: delta},
        initial="undeformed", progress=False, on_step=on_step,
        uvlm_options=uvlm_options or UVLMOptions(rho=1.0, wake_length_chords=WAKE),
    )  # fmt: skip
    assert h.dt == pytest.approx(dt, rel=1e-12) and len(h.time_s) == n_steps + 1
    return np.stack([h.tip_displacement[:, 2], np.asarray(Mx), h.force_A[:, 2]], axis=1), h


def test_flap_pulse_matches_the_linear_state_space(wing, linear):
    """50 m/s (below flutter on this mesh, test_dynamic_aeroelastic), 0.1 s (158 steps): the
    nonlinear tip z and root bending moment histories agree with the linear state space within
    2 % of their peaks (measured: tip z peak 6.762e-5 m against 6.775e-5, max deviation 0.21 %
    of the peak; root Mx peak 9.656e-3 N m against 9.664e-3, 0.27 %). The total lift agrees
    within 0.14 % of its peak (8.906e-2 N) from step 2 on; at step 1 alone the state space
    gives 7.85e-3 N against 5.27e-3 N (2.9 % of the peak): the start-up of the second-order
    Gamma_dot, which also accounts for the tip and root residuals (next test)."""
    V = 50.0
    dt = linear.dt(V)
    n = int(round(0.1 / dt))
    yl, ss = linear_history(linear, wing, V, n)
    assert ss.dt == pytest.approx(dt, rel=1e-12)
    yn, _ = nonlinear_history(wing, V, dt, n)
    peak = np.abs(yl).max(axis=0)
    dev = np.abs(yn - yl).max(axis=0) / peak
    dev_lift_2 = np.abs(yn[2:, 2] - yl[2:, 2]).max() / peak[2]
    print(f"peaks nonlinear {np.abs(yn).max(axis=0)}, linear {peak}; max deviation / peak "
          f"{dev} (lift from step 2: {dev_lift_2:.2e}); lift at step 1 {yn[1, 2]:.4e} "
          f"(linear {yl[1, 2]:.4e})")  # fmt: skip
    assert peak[0] > 1e-5 and peak[1] > 1e-3  # a response well above round-off
    assert yl[np.argmax(np.abs(yl[:, 0])), 0] > 0  # trailing edge down bends the wing up
    assert dev[0] < 0.02 and dev[1] < 0.02
    assert dev_lift_2 < 0.02


def test_the_residual_is_the_gamma_dot_start_up(wing):
    """The deviations above are the Gamma_dot start-up, not the flap wiring (hinge-rate map,
    flap lattice velocity, wake geometry) nor nonlinearity: the UVLM stepper (aero/unsteady.py
    gamma_rate, as LinearUVLM.simulate) takes its first step with the first-order difference
    (Gamma_1 - Gamma_0)/dt, the time-invariant state space with the second-order one from
    rest, (3 Gamma_1 - 4 Gamma_0 + Gamma_-1)/(2 dt) with Gamma_-1 = Gamma_0, i.e. 1.5 times
    it; the extra step-1 lift (2.9 % of the peak) is an impulse the structure keeps (0.2 % of
    the tip peak). With gamma_dot_order = 1 on both sides the whole 0.1 s histories agree to
    1e-4 of their peaks (measured: tip z 1.4e-6, root Mx 2.2e-6, lift 1.1e-5). (With the
    default order and the pulse 10 times smaller, 1e-4 rad, the relative deviations are the
    same 0.21 %, 0.27 %, 2.9 %: linear, not a large-amplitude effect.)"""
    V = 50.0
    with blas_threads(1):
        model = coupled_model(wing, n_modes=None, wake_chords=WAKE, gamma_dot_order=1)
    dt = model.dt(V)
    n = int(round(0.1 / dt))
    yl, _ = linear_history(model, wing, V, n)
    opts = UVLMOptions(rho=1.0, wake_length_chords=WAKE, gamma_dot_order=1)
    yn, _ = nonlinear_history(wing, V, dt, n, uvlm_options=opts)
    dev = np.abs(yn - yl).max(axis=0) / np.abs(yl).max(axis=0)
    print(f"first-order Gamma_dot: lift step 1 {yn[1, 2]:.4e} (linear {yl[1, 2]:.4e}), "
          f"max deviation / peak (tip z, root Mx, lift) {dev}")  # fmt: skip
    assert np.all(dev < 1e-4)


def test_above_flutter_pulse_grows_at_the_linear_rate(wing, linear):
    """110 m/s, above this mesh's classical flutter onset (about 98 m/s): after the pulse the
    tip response of both models holds the growing flutter mode; its growth rate and frequency
    fitted (matrix pencil, order 10) on the nonlinear history after the pulse agree with the
    linear model's unstable eigenvalue within 5 % and 1 % and with the same fit on the linear
    history within 1 % and 0.1 %. Measured over 0.08 s (278 steps): nonlinear 18.13 1/s,
    28.281 Hz; linear history 18.14 1/s, 28.282 Hz; linear eigenvalue 18.27 1/s, 28.209 Hz
    (the fit window is short: -0.8 % and +0.26 %); the whole histories within 1.7 % of the
    linear peak."""
    V = 110.0
    dt = linear.dt(V)
    n = int(round(0.08 / dt))
    yl, ss = linear_history(linear, wing, V, n, names=("tip_uz",))
    with blas_threads(1):
        lam = ss.continuous_eigenvalues()
    lam = lam[lam.imag > 0]
    flutter = complex(lam[np.argmax(lam.real)])
    yn, _ = nonlinear_history(wing, V, dt, n)
    z, zl = yn[:, 0], yl[:, 0]
    fits = []
    for y in (z, zl):
        with blas_threads(1):
            f = matrix_pencil(y[PULSE_STEPS + 1 :], dt, 10)
        fits.append(complex(f[np.argmin(abs(f - flutter))]))
    nl, lin = fits
    dev = np.abs(z - zl).max() / np.abs(zl).max()
    print(f"V = {V}: nonlinear {nl.real:.3f} 1/s, {nl.imag / 2 / np.pi:.3f} Hz; linear history "
          f"{lin.real:.3f} 1/s, {lin.imag / 2 / np.pi:.3f} Hz; linear eigenvalue "
          f"{flutter.real:.3f} 1/s, {flutter.imag / 2 / np.pi:.3f} Hz; dev {dev:.2e}")  # fmt: skip
    assert flutter.real > 0 and nl.real > 0 and lin.real > 0
    assert abs(nl.real / flutter.real - 1) < 0.05
    assert abs(nl.imag / flutter.imag - 1) < 0.01
    assert abs(nl.real / lin.real - 1) < 0.01
    assert abs(nl.imag / lin.imag - 1) < 0.001
    assert dev < 0.05
