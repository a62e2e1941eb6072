"""Validation of the dynamic aeroelastic path (coupling.dynamic) against published results.

- benchmarks.md C2 (Theodorsen): a rigid wing in prescribed pitch and plunge, the beam motion
  prescribed and the lattice driven through coupling.mapping, loads brought back by the
  conservative transfer; the settings of tests/validation/test_uvlm_unsteady.py (AR = 1e4 half
  model, M = 16 at k = 0.1 and M = 32 at k = 0.5, wake of 30+ chords).
- Ricketts & Doggett 0 deg wing: the clamped wing released from a tip displacement oscillates
  near its first bending frequency and decays (aerodynamic damping) below flutter.
- Linear against nonlinear: the response to a small 1-cos gust against the full-order linear
  state space of flexwing.linear.assemble (the same wake, step and Newmark damping).
"""

import numpy as np
import pytest

from flexwing.coupling.dynamic import simulate_aeroelastic
from flexwing.model.parts import (
    Aircraft,
    LiftingSurface,
    beam_from_table,
    build_structure,
    sectional_mass,
    sectional_stiffness,
)
from flexwing.structure.assembly import BeamState, reference_state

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
    wing moved through the beam -> lattice mapping."""
    measured, ref, _ = harmonic_through_coupling(kind, k)
    amp = abs(measured) / abs(ref) - 1
    phase = np.degrees(np.angle(measured / ref))
    print(f"{kind} k={k}: amplitude {100 * amp:+.2f} %, phase {phase:+.2f} deg")
    assert abs(amp) < 0.03
    assert abs(phase) < 3.0
