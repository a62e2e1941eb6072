"""The coupled linear model about a lifting reference (incidence): load-transfer stiffness and
the steady generalised aerodynamic stiffness H(1).

References: central differences of ``transfer_loads`` (aero/mapping.py) at fixed lattice
forces; central differences of the nonlinear steady VLM loads on the beam (coupling/static.py
``aero_loads``, wake as long as the linear model's) for the Ricketts & Doggett wing at 4 deg.
Tolerance 0.02 % of the largest entry of H(1) (measured 0.004 %; without the reference-loading
terms 0.55 %, and 0.13 % with a wake frozen beyond its first row instead of following the
trailing edge's history).
"""

from __future__ import annotations

import numpy as np

from flexwing.aero.mapping import aircraft_maps, transfer_loads
from flexwing.cases import ricketts_doggett
from flexwing.coupling.static import Flow, aero_loads
from flexwing.linear.assemble import coupled_model, transfer_stiffness
from flexwing.structure.assembly import reference_state

ALPHA = np.radians(4.0)
E = (np.cos(ALPHA), 0.0, np.sin(ALPHA))


def test_transfer_stiffness_matches_differences():
    ac = ricketts_doggett(-15.0, n_elements=4, m_chordwise=3)
    st = reference_state(ac.structure)
    maps = aircraft_maps(ac)
    P = sum(m.shape[0] * m.shape[1] for m in maps)
    f0 = np.random.default_rng(1).normal(size=3 * P)
    K = transfer_stiffness(ac, st, f0).toarray()

    def T(dq):
        s = st.updated(dq)
        out, start = 0.0, 0
        for m in maps:
            n = m.shape[0] * m.shape[1]
            out = out + transfer_loads(m, s, f0[3 * start : 3 * (start + n)].reshape(*m.shape, 3))
            start += n
        return out

    h = 1e-6
    fd = np.zeros_like(K)
    for i in range(K.shape[1]):
        d = np.zeros(K.shape[1])
        d[i] = h
        fd[:, i] = (T(d) - T(-d)) / (2 * h)
    assert np.allclose(K, fd, atol=1e-7 * np.abs(fd).max())


def test_steady_aero_stiffness_about_incidence_matches_nonlinear_vlm():
    ac = ricketts_doggett(0.0, n_elements=8, m_chordwise=4)
    model = coupled_model(ac, n_modes=4, wake_chords=10.0, V_dir_A=E)
    assert model.uvlm.loaded
    H1 = model.steady_aero_stiffness()
    st, maps = reference_state(ac.structure), aircraft_maps(ac)
    V, rho, h = 30.0, 1.0, 1e-5
    flow = Flow(V, ALPHA, rho)
    length = model.uvlm.wake_delay.max() * model.ds
    Phi = model.beam.Phi
    fd = np.zeros_like(H1)
    for j in range(Phi.shape[1]):
        fp, _ = aero_loads(ac, maps, st.updated(h * Phi[:, j]), flow, wake_length=length)
        fm, _ = aero_loads(ac, maps, st.updated(-h * Phi[:, j]), flow, wake_length=length)
        fd[:, j] = Phi.T @ (fp - fm) / (2 * h) / (rho * V * V)
    err = np.abs(H1 - fd).max() / np.abs(fd).max()
    assert err < 2e-4, err


def test_loaded_state_space_eigenvalues_are_roots_of_the_frequency_domain_form():
    """The full-order state space of a lifting reference (reference-loading terms, wake-geometry
    history states) and the exact frequency-domain T(z) describe the same model: every tracked
    structural root is an eigenvalue of the dense A (relative 1e-6)."""
    from flexwing.analysis.stability import track_branches
    from flexwing.linear.statespace import continuous_eigenvalues

    ac = ricketts_doggett(0.0, n_elements=8, m_chordwise=4)
    model = coupled_model(ac, n_modes=6, wake_chords=4.0, V_dir_A=E)
    V = 90.0
    ss = model.state_space(V, 1.0)
    lam_dense = continuous_eigenvalues(ss.eigenvalues(), ss.dt)
    lam, _ = track_branches(model, np.array([40.0, 60.0, V]), 1.0)
    for root in lam[-1]:
        assert np.min(np.abs(lam_dense - root)) / abs(root) < 1e-6, root
