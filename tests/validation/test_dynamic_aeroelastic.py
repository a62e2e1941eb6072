"""Validation of the dynamic aeroelastic path (coupling.dynamic) against published results.

- docs/references.md C2 (Theodorsen): a rigid wing in prescribed pitch and plunge, the beam motion
  prescribed and the lattice driven through aero.mapping, loads brought back by the
  conservative transfer; the settings of tests/validation/test_uvlm_unsteady.py (AR = 1e4 half
  model, M = 16 at k = 0.1 and M = 32 at k = 0.5, wake of 30+ chords).
- Ricketts & Doggett 0 deg wing: the clamped wing released from a tip displacement oscillates
  near its first bending frequency and decays (aerodynamic damping) below flutter.
- Linear against nonlinear: the response to a small 1-cos gust against the full-order linear
  state space of flexwing.linear.assemble (the same wake, step and Newmark damping).
"""

import numpy as np
import pytest
from numpy.typing import NDArray

from flexwing.aero.gust import free_stream
from flexwing.aero.lattice import aircraft_grids
from flexwing.aero.system import build_system
from flexwing.analysis.identify import matrix_pencil
from flexwing.cases import ricketts_doggett
from flexwing.coupling.dynamic import GustSpec, simulate_aeroelastic
from flexwing.model.parts import (
    Aircraft,
    LiftingSurface,
    beam_from_table,
    build_structure,
    sectional_mass,
    sectional_stiffness,
)
from flexwing.structure.assembly import BeamState, reference_state
from flexwing.structure.modal import modal_analysis
from flexwing.structure.static import solve_static

U, C, RHO = 1.0, 1.0, 1.225
SPAN = 1e4 * C  # half span 5e3 c with its image
THEODORSEN = {0.1: 0.83192 - 0.17230j, 0.5: 0.59794 - 0.15071j}
PANELS = {0.1: 16, 0.5: 32}


def strip_aircraft(m: int) -> Aircraft:
    """One-element beam along the quarter chord of an AR = 1e4 half wing (image in y = 0)."""
    S = sectional_stiffness(1e9, 1e9, 1e9, 1e9, 1e9, 1e9)
    Ms = sectional_mass(1.0, (0, 0, 0), (1.0, 0.5, 0.5))
    beam = beam_from_table("wing", (0.0, 0.0, 0.0), (0.0, 0.5 * SPAN, 0.0), 1, S, Ms,
                           e2_hint_A=(1.0, 0.0, 0.0))  # fmt: skip
    structure = build_structure([beam], clamped_nodes=[0])
    nodes = structure.beam_nodes["wing"]
    surf = LiftingSurface("wing", nodes, np.full(2, C), np.full(2, 0.25), m_chordwise=m,
                          mirror=True)  # fmt: skip
    return Aircraft("strip", structure, (surf,))


def prescribed(aircraft: Aircraft, kind: str, omega: float, a0: float, h0: float):
    """(t -> (BeamState, y)): pitch about the beam (quarter chord) or plunge of every node."""
    s = aircraft.structure
    ref = reference_state(s)
    N = s.n_nodes

    def motion(t: float):
        y = np.zeros((N, 6))
        if kind == "pitch":
            psi = np.zeros((N, 3))
            psi[:, 1] = a0 * np.sin(omega * t)  # +y rotation: nose up
            y[:, 4] = a0 * omega * np.cos(omega * t)
            return BeamState(ref.pos_A.copy(), psi), y.ravel()
        pos = ref.pos_A + [0.0, 0.0, h0 * np.sin(omega * t)]
        y[:, 2] = h0 * omega * np.cos(omega * t)
        return BeamState(pos, np.zeros((N, 3))), y.ravel()

    return motion


def harmonic_through_coupling(kind: str, k: float, periods: int = 3):
    m = PANELS[k]
    ac = strip_aircraft(m)
    om = 2 * k * U / C
    a0, h0 = np.radians(1.0), 0.01 * C
    T = 2 * np.pi / om
    wake = max(30.0, 2 * T * U / C)
    from flexwing.aero.unsteady import UVLMOptions

    dt = C / (m * U)
    n_per = int(round(T / dt))
    h = simulate_aeroelastic(
        ac, U, t_end=periods * n_per * dt, dt=dt, rho=RHO, initial="undeformed",
        prescribed=prescribed(ac, kind, om, a0, h0), progress=False,
        uvlm_options=UVLMOptions(rho=RHO, wake_length_chords=wake),
    )  # fmt: skip
    # lift from the transferred nodal loads: the root loads carry it; use the total force
    ts, cl = h.time_s[-n_per:], h.CL[-n_per:]
    X = np.stack([np.sin(om * ts), np.cos(om * ts), np.ones_like(ts)], axis=1)
    A, B, _ = np.linalg.lstsq(X, cl, rcond=None)[0]
    measured = B - 1j * A
    Ck = THEODORSEN[k]
    if kind == "pitch":
        ref = (np.pi * (1j * k - k**2 / 2) + 2 * np.pi * Ck * (1 + 1j * k)) * (-1j * a0)
    else:
        ref = (np.pi * k**2 - 2j * np.pi * k * Ck) * (-1j * h0 / (0.5 * C))
    return measured, ref, h


@pytest.mark.parametrize("kind", ["pitch", "plunge"])
@pytest.mark.parametrize("k", [pytest.param(0.1, marks=pytest.mark.slow), 0.5])
def test_theodorsen_through_the_coupled_path(kind, k):
    """benchmarks C2: lift amplitude within 3 % and phase within 3 deg of Theodorsen, with the
    wing moved through the beam -> lattice mapping. Measured (amplitude, phase): k = 0.1
    pitch -0.09 %, -0.32 deg; plunge -0.09 %, -0.33 deg; k = 0.5 pitch -0.57 %, -0.61 deg;
    plunge -0.95 %, -0.81 deg (as the UVLM alone, tests/validation/test_uvlm_unsteady.py)."""
    measured, ref, _ = harmonic_through_coupling(kind, k)
    amp = abs(measured) / abs(ref) - 1
    phase = np.degrees(np.angle(measured / ref))
    print(f"{kind} k={k}: amplitude {100 * amp:+.2f} %, phase {phase:+.2f} deg")
    assert abs(amp) < 0.03
    assert abs(phase) < 3.0


# ---------------------------------------------------------------------------------------------
# Ricketts & Doggett 0 deg wing (10 elements, 4 chordwise rings, 10-chord wake, rho = 1)


@pytest.fixture(scope="module")
def rd():
    return ricketts_doggett(0.0, n_elements=10, m_chordwise=4)


@pytest.fixture(scope="module")
def rd_linear(rd):
    """The full-order linear coupled model (flexwing.linear.assemble) on the same mesh."""
    from flexwing.linear.assemble import coupled_model

    return coupled_model(rd, n_modes=None, wake_chords=10.0)


def tip_released(rd) -> BeamState:
    """The wing bent by a 0.1 N tip force (tip z about 0.5 mm, 0.1 % of the span)."""
    s = rd.structure
    f = np.zeros(s.n_dof)
    f[6 * (s.n_nodes - 1) + 2] = 0.1
    return solve_static(s, extra_loads=lambda state: (f, None)).state


def linear_tip_history(rd, model, V, n, x0=None, gust=None):
    """Tip z of the linear state space x' = A x + B u (u the gust at the collocation points at
    the next step) over n steps."""
    ss = model.state_space(V, 1.0)
    x = np.zeros(ss.n_states) if x0 is None else x0(ss)
    grids = aircraft_grids(rd)
    colloc = build_system(grids).colloc_A
    V_inf = free_stream(V).V_inf_A
    flow = gust.flow(V_inf, grids) if gust is not None else None
    row = ss.C[ss.output_names.index(f"n{rd.structure.n_nodes - 1}_uz")]
    out = [row @ x]
    for k in range(n):
        u = np.zeros(ss.B.shape[1])
        if flow is not None:
            u = (flow(colloc, (k + 1) * ss.dt) - V_inf).ravel()
        x = ss.A @ x + ss.B @ u
        out.append(row @ x)
    return np.asarray(out), ss


def structural_x0(rd, state: BeamState):
    """Linear initial state: the beam displacement on the full-order DOF states, at rest."""
    q = state.as_vector(rd.structure)
    comps = ("ux", "uy", "uz", "thx", "thy", "thz")

    def x0(ss):
        x = np.zeros(ss.n_states)
        for i, name in enumerate(ss.state_names):
            if name.startswith("n") and not name.endswith("_dot") and "_" in name:
                node, comp = name[1:].split("_")
                if node.isdigit() and comp in comps:
                    x[i] = q[6 * int(node) + comps.index(comp)]
        return x

    return x0


def first_bending(lam: NDArray, f_hz: float) -> complex:
    """The eigenvalue of the branch nearest f_hz (positive frequency)."""
    lam = lam[lam.imag > 0]
    return complex(lam[np.argmin(abs(lam.imag / (2 * np.pi) - f_hz))])


@pytest.mark.slow
@pytest.mark.parametrize("V", [30.0, 50.0])
def test_released_wing_decays_near_the_first_bending_frequency(rd, rd_linear, V):
    """Released from a tip displacement at 30 and 50 m/s (below flutter: on this mesh the weak
    torsion hump mode, 48-50 Hz, crosses between 50 and 60 m/s, linear sigma -0.43 1/s at 50,
    +1.35 at 60; the classical flutter is near 98 m/s): the tip oscillates at the first
    bending frequency (within 3 % of the in-vacuo 7.22 Hz, within 0.5 % of the linear model's
    aeroelastic branch), with a damping ratio within 5 % of that branch's; the amplitude over
    successive periods falls; the nonlinear history follows the linear model's within 2 % of
    the initial displacement. Measured: 30 m/s 7.206 Hz, zeta 0.0901 (linear 0.0901),
    deviation 2.9e-4; 50 m/s 7.140 Hz (-1.1 % from in vacuo: aerodynamic stiffness and mass),
    zeta 0.1723 (0.1722), deviation 1.5e-4."""
    f1 = modal_analysis(rd.structure, None, 2).frequencies_hz[0]
    st = tip_released(rd)
    h = simulate_aeroelastic(rd, V, t_end=0.3, initial=st, progress=False)
    z = h.tip_displacement[:, 2]
    zl, ss = linear_tip_history(rd, rd_linear, V, len(z) - 1, x0=structural_x0(rd, st))
    lam_fit = first_bending(matrix_pencil(z, h.dt, 10), f1)
    lam_lin = first_bending(ss.continuous_eigenvalues(), f1)
    f_fit, zeta_fit = lam_fit.imag / (2 * np.pi), -lam_fit.real / abs(lam_fit)
    zeta_lin = -lam_lin.real / abs(lam_lin)
    dev = np.abs(z - zl).max() / abs(z[0])
    print(f"V = {V}: f = {f_fit:.3f} Hz (in vacuo {f1:.3f}), zeta = {zeta_fit:.4f} "
          f"(linear branch {zeta_lin:.4f}, {lam_lin.imag / 2 / np.pi:.3f} Hz); "
          f"|z - z_lin| / z0 = {dev:.2e}")  # fmt: skip
    assert abs(f_fit / f1 - 1) < 0.03
    assert abs(f_fit / (lam_lin.imag / (2 * np.pi)) - 1) < 0.005
    assert zeta_fit > 0.01 and abs(zeta_fit / zeta_lin - 1) < 0.05
    n_per = int(round(1 / (f_fit * h.dt)))
    env = [np.abs(z[k : k + n_per]).max() for k in range(0, len(z) - n_per + 1, n_per // 2)]
    assert np.all(np.diff(env) <= 0) and env[-1] < 0.7 * abs(z[0])
    assert dev < 0.02


def test_gust_response_matches_the_linear_state_space(rd, rd_linear):
    """Small 1-cos gust (w0 = 0.01 m/s, 10 chords) at 50 m/s, undeformed start: the
    nonlinear tip history agrees with the full-order linear state space within 2 % of its
    peak (same wake, step, Newmark damping)."""
    V, g = 50.0, GustSpec("1-cos", 0.01, 10 * 0.127)
    h = simulate_aeroelastic(rd, V, t_end=0.1, gust=g, initial="undeformed", progress=False)
    zl, ss = linear_tip_history(rd, rd_linear, V, len(h.time_s) - 1, gust=g)
    assert ss.dt == pytest.approx(h.dt, rel=1e-12)
    z = h.tip_displacement[:, 2]
    dev = np.abs(z - zl).max() / np.abs(zl).max()
    print(f"gust: peak tip z {np.abs(z).max():.4e} m (linear {np.abs(zl).max():.4e}), "
          f"max |z - z_lin| / peak = {dev:.2e}")  # fmt: skip
    assert np.abs(zl).max() > 1e-6
    assert dev < 0.02


@pytest.mark.slow
def test_above_flutter_both_grow_at_the_same_rate(rd, rd_linear):
    """At 110 m/s, above this mesh's classical flutter onset (about 98 m/s; 109.5 m/s in Table
    3 on the fine mesh), the released wing's response holds a growing mode; its growth rate and
    frequency in the nonlinear history (matrix pencil) agree with the linear model's unstable
    branch within 5 % and 1 %. Measured: 18.271 1/s, 28.209 Hz in both (the bending part of
    the release still dominates the tip z at 0.12 s)."""
    V = 110.0
    h = simulate_aeroelastic(rd, V, t_end=0.12, initial=tip_released(rd), progress=False)
    z = h.tip_displacement[:, 2]
    lam_lin = rd_linear.state_space(V, 1.0).continuous_eigenvalues()
    lam_lin = lam_lin[lam_lin.imag > 0]
    flutter = complex(lam_lin[np.argmax(lam_lin.real)])
    fit = matrix_pencil(z, h.dt, 12)
    lam = complex(fit[np.argmin(abs(fit - flutter))])
    print(f"V = {V}: nonlinear sigma {lam.real:.3f} 1/s, {lam.imag / 2 / np.pi:.3f} Hz; "
          f"linear {flutter.real:.3f} 1/s, {flutter.imag / 2 / np.pi:.3f} Hz")  # fmt: skip
    assert flutter.real > 0 and lam.real > 0  # both grow
    assert abs(lam.real / flutter.real - 1) < 0.05
    assert abs(lam.imag / flutter.imag - 1) < 0.01
