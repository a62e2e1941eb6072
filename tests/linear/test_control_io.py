"""Control-surface inputs and structural outputs of the coupled state space (issue 5, item 3).

References: (a) the steady aeroelastic answer K q = Phi^T T_f f(Z q + Z_delta delta) of the
linear VLM built independently from the LinearUVLM matrices (every wake ring at its trailing-edge
strength), and LinearUVLM.simulate driven by the lattice motion Z q(t) + Z_delta delta(t) with
the Newmark recurrence checked on the generalised forces; (b) central differences of the
nonlinear static aeroelastic equilibrium (the beam under the steady VLM loads of its own deformed
lattice, coupling/static.py ``aero_loads``, wake as long as the linear model's); (c) the maps of
linear/signals.py.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.sparse as sp

from flexwing.aero.mapping import aircraft_maps
from flexwing.cases import ricketts_doggett
from flexwing.coupling.static import Flow, aero_loads
from flexwing.errors import CaseError
from flexwing.linear.assemble import coupled_model, transfer_stiffness
from flexwing.linear.beam import newmark_matrices
from flexwing.linear.signals import (
    control_surface_lattice_map,
    control_transfer_moments,
    node_displacement_output,
    root_load_output,
    section_resultant,
)
from flexwing.linear.statespace import load_npz
from flexwing.model.parts import ControlSurface
from flexwing.structure.static import solve_static

ALPHA = np.radians(4.0)
E = (np.cos(ALPHA), 0.0, np.sin(ALPHA))
FLAP = "flap"


@pytest.fixture(scope="module")
def wing():
    """The clamped Ricketts & Doggett wing (0 deg, 8 elements, 4 panels) with an outboard flap
    (stations 4..7, hinge at 75 % chord)."""
    ac = ricketts_doggett(0.0, n_elements=8, m_chordwise=4)
    surf = dataclasses.replace(
        ac.surfaces[0], control_surfaces=(ControlSurface(FLAP, (4, 7), 0.75),)
    )
    return dataclasses.replace(ac, surfaces=(surf,))


def dc_gain(ss, column: int) -> np.ndarray:
    """Steady output per unit step of input ``column``: C (I - A)^-1 B + D."""
    x = np.linalg.solve(np.eye(ss.n_states) - ss.A, ss.B[:, column])
    return ss.C @ x + ss.D[:, column]


def test_unloaded_dc_gain_is_the_steady_aeroelastic_solution(wing):
    """Unloaded wing: the DC gain delta -> (q, tip displacement, root loads) equals the linear
    static aeroelastic solution K q = rho V^2 (H q + H_delta) assembled independently (measured
    3.5e-16 relative: exact, the steady Newmark step is K q = Q)."""
    m = coupled_model(wing, n_modes=6, wake_chords=4.0)
    assert not m.uvlm.loaded and m.control_names == [FLAP]
    V, rho = 40.0, 1.2
    ss = m.state_space(V, rho, controls="all", outputs="clamped")
    g = dc_gain(ss, ss.input_names.index(f"delta_{FLAP}"))
    uv = m.uvlm
    S = sp.csr_matrix(
        (np.ones(uv.n_wake), (np.arange(uv.n_wake), uv.te[uv.wake_source])),
        shape=(uv.n_wake, uv.n_rings),
    ).toarray()

    def forces(dzeta):  # steady linear VLM, per unit rho V^2 (Gamma per unit V)
        gamma = np.linalg.solve(uv.A + uv.A_wake @ S, -(uv.B_disp @ dzeta))
        return uv.F_gamma @ gamma + uv.F_wake @ (S @ gamma)

    H = np.stack([m.TfPhi @ forces(m.Z[:, j]) for j in range(m.n)], axis=1)
    H_delta = m.TfPhi @ forces(m.Z_delta[:, 0])
    q = np.linalg.solve(m.beam.K - rho * V * V * H, rho * V * V * H_delta)
    st = wing.structure
    tip = int(np.asarray(wing.surfaces[0].nodes)[-1])
    expected = np.concatenate(
        [
            q,
            node_displacement_output(st, m.beam.Phi, tip) @ q,
            root_load_output(st, None, m.beam.Phi, 0, 1, "A") @ q,
        ]
    )
    got = np.concatenate([g[: m.n], g[-9:]])
    err = np.abs(got - expected).max() / np.abs(expected).max()
    assert err < 1e-10, err
    assert g[ss.output_names.index("tip_uz")] > 0  # trailing edge down bends the wing up


@pytest.mark.parametrize("V_dir_A", [(1.0, 0.0, 0.0), E], ids=["unloaded", "loaded"])
def test_flap_response_reproduces_the_linear_uvlm_and_newmark(wing, V_dir_A):
    """A flap oscillation through the coupled state space: its aerodynamic force equals
    LinearUVLM.simulate driven by dzeta = Z q_k + Z_delta delta_k (q_k from the state space), and
    (q, qd) satisfy the Newmark step under Q_k = Phi^T T_f f_k plus, about the loaded reference,
    the load-transfer arms rho V^2 (Phi^T K_t Phi q + Phi^T dT_f/ddelta f_0 delta). First-order
    Gamma_dot as the stepper. Measured 5e-16 (force) and 4e-16 (Newmark) relative, both cases;
    about 4 deg the direct and wake-geometry flap terms carry the delta states."""
    m = coupled_model(wing, n_modes=6, wake_chords=3.0, gamma_dot_order=1, V_dir_A=V_dir_A)
    V, rho = 40.0, 1.2
    ss = m.state_space(V, rho, controls=[FLAP])
    loaded = m.uvlm.loaded
    assert loaded == (V_dir_A == E)
    K = len(m.uvlm.B_wake_geom)
    assert ss.info["n_control_states"] == ((2 + K) if loaded else 0)
    n_steps = 40
    t = ss.dt * np.arange(1, n_steps + 1)
    om = 2 * np.pi / (12 * ss.dt)
    delta, delta_dot = 0.01 * np.sin(om * t), 0.01 * om * np.cos(om * t)
    Bc = ss.B[:, [ss.input_names.index(f"delta_{FLAP}"), ss.input_names.index(f"delta_dot_{FLAP}")]]
    x, ys = np.zeros(ss.n_states), []
    for k in range(n_steps):
        x = ss.A @ x + Bc @ np.array([delta[k], delta_dot[k]])
        ys.append(ss.C @ x)
    y = np.array(ys)
    n = m.n
    q, qd = y[:, :n], y[:, n : 2 * n]
    Zd = m.Z_delta[:, 0]
    f, _ = m.uvlm.simulate(
        V, rho, q @ m.Z.T + delta[:, None] * Zd, qd @ m.Z.T + delta_dot[:, None] * Zd
    )
    lift = f[:, 2::3].sum(axis=1)
    assert np.abs(y[:, ss.output_names.index("Fz_aero")] - lift).max() < 1e-12 * np.abs(lift).max()
    # the structure: Newmark under the generalised forces of those lattice forces
    Q = f @ m.TfPhi.T
    if loaded:
        Phi = m.beam.Phi
        Kt = Phi.T @ (transfer_stiffness(wing, m.state, m.uvlm.f0) @ Phi)
        Kd = Phi.T @ control_transfer_moments(wing, m.state, m.uvlm.f0, [FLAP])[:, 0]
        Q = Q + rho * V * V * (q @ Kt.T + delta[:, None] * Kd)
    b = m.beam
    N0, Na, Nb, Minv = newmark_matrices(b, ss.dt, m.alpha)
    s = np.vstack([np.zeros((1, 2 * n)), y[:, : 2 * n]])
    acc = np.vstack([np.zeros((1, n)), (Q - q @ b.K.T - qd @ b.C.T) @ Minv.T])
    step = s[:-1] @ N0.T + acc[:-1] @ Na.T + acc[1:] @ Nb.T
    assert np.abs(step - s[1:]).max() < 1e-12 * np.abs(s).max()


def _nonlinear_root_load(wing, V, rho, delta, wake_length, state=False):
    """Root section resultant (frame A) of the nonlinear static aeroelastic equilibrium: the beam
    under the steady VLM loads of its deformed lattice (static_aeroelastic's residual, with the
    wake as long as the linear model's), solved by solve_static with state-dependent loads."""
    flow = Flow(V, ALPHA, rho, ((FLAP, delta),))
    maps = aircraft_maps(wing, {FLAP: delta})
    res = solve_static(
        wing.structure,
        extra_loads=lambda s: (aero_loads(wing, maps, s, flow, wake_length=wake_length)[0], None),
        max_iterations=60,
        tol_residual=1e-13,
        tol_increment=1e-14,
    )
    return res.state if state else section_resultant(wing.structure, res.state, 0, 1, "A")


@pytest.fixture(scope="module")
def loaded_reference(wing):
    """(model about the undeformed wing at 4 deg, V, rho, wake length, the central difference
    d(root [F; M])/d delta of the nonlinear equilibrium, h = 1e-3 rad)."""
    model = coupled_model(wing, n_modes=None, wake_chords=5.0, V_dir_A=E)
    assert model.uvlm.loaded
    V, rho, h = 10.0, 1.0, 1e-3
    length = model.uvlm.wake_delay.max() * model.ds
    up = _nonlinear_root_load(wing, V, rho, h, length)
    down = _nonlinear_root_load(wing, V, rho, -h, length)
    return model, V, rho, length, (up - down) / (2 * h)


def _root_dc(model, V, rho):
    ss = model.state_space(V, rho, controls="all", outputs="clamped")
    g = dc_gain(ss, ss.input_names.index(f"delta_{FLAP}"))
    i = ss.output_names.index("root_Fx")
    assert ss.output_names[i : i + 6][3] == "root_Mx"
    return g[i : i + 6]


def test_loaded_dc_root_moment_matches_nonlinear_statics(loaded_reference):
    """About the undeformed wing at 4 deg (reference loading), V = 10 m/s (about 1/10 of the
    flutter speed at rho = 1): the DC gain delta -> root bending moment Mx (1.367 N m/rad)
    matches the nonlinear central difference to 2e-4 (measured 8.9e-5). The residual is the
    reference deformation the linear model leaves out: it grows as V^2 (measured 6.6e-4 at
    20 m/s, 2.8e-3 at 30 m/s) and vanishes about the equilibrium (next test)."""
    model, V, rho, _, fd = loaded_reference
    g = _root_dc(model, V, rho)
    assert g[3] == pytest.approx(fd[3], rel=2e-4), (g[3], fd[3])


def test_dc_about_the_nonlinear_equilibrium_needs_the_loaded_flap_terms(wing, loaded_reference):
    """Linearised about the nonlinear equilibrium at 4 deg and 10 m/s: the DC root loads match
    the nonlinear central difference to 5e-6 of the largest force and 1e-6 of the largest moment
    (measured 1.4e-6 on the forces with freshly compiled kernels, 6e-8 on Mx, 2.5e-6 on My).
    Without the flap's reference-loading terms
    (direct forces, wake geometry, load-transfer arms) Fy would be 8e-3 and Mx 1.2e-4 off. The
    in-plane moment Mz (0.045 N m/rad) agrees to 2.5e-4 of the largest moment only (0.8 % of Mz)
    and is left out: on the rigid lattice the flap's nodal loads (Mz included) match the
    nonlinear difference to 3e-9, and the Mz gap grows as V^2 (0.19 %, 0.77 %, 3.1 % of Mz at 5,
    10, 20 m/s), so it comes from the elastic in-plane response (the structural H(1)), not from
    the control wiring."""
    _, V, rho, length, fd = loaded_reference
    s0 = _nonlinear_root_load(wing, V, rho, 0.0, length, state=True)
    model = coupled_model(wing, n_modes=None, wake_chords=5.0, V_dir_A=E, state=s0)
    g = _root_dc(model, V, rho)
    F, M = np.abs(fd[:3]).max(), np.abs(fd[3:]).max()
    # the central difference of two equilibria is as good as their last bits: with the numba
    # Biot-Savart kernels freshly compiled (a fresh clone) Fz agrees to 1.4e-6 of F, with the
    # kernels from numba's cache to 8e-8 (fastmath reassociation differs between the two
    # builds), amplified by 1 / (2 h) = 500; 5e-6 of F still rejects the 8e-3 error above
    assert np.abs(g[:3] - fd[:3]).max() < 5e-6 * F
    assert np.abs(g[3:5] - fd[3:5]).max() < 1e-5 * M
    assert abs(g[3] - fd[3]) < 1e-6 * M
    plain = dataclasses.replace(
        model,
        control={
            k: (0 * v if k in ("K_load", "C_load", "X1_wake", "K_wake") else v)
            for k, v in model.control.items()
        },
    )
    g0 = _root_dc(plain, V, rho)
    assert abs(g0[1] - fd[1]) > 1e-3 * F and abs(g0[3] - fd[3]) > 5e-5 * M


def test_outputs_names_and_exports(wing, tmp_path):
    """Structural output rows are the signals.py maps on the q block; the default call is the
    model without controls and outputs (the same A and leading B); names and sizes consistent;
    to_control() and save() carry the new inputs and outputs."""
    m = coupled_model(wing, n_modes=4, wake_chords=2.0, V_dir_A=E)
    V, rho = 30.0, 1.0
    base = m.state_space(V, rho)
    outs = [("displacement", 8, "tip"), ("load", 0, 1, "B"), ("load", 3, 2, "A", "mid")]
    ss = m.state_space(V, rho, controls=FLAP, outputs=outs)
    nb, ni, no = base.n_states, len(base.input_names), len(base.output_names)
    assert ss.state_names[:nb] == base.state_names
    assert ss.input_names == base.input_names + [f"delta_{FLAP}", f"delta_dot_{FLAP}"]
    assert np.array_equal(ss.A[:nb, :nb], base.A) and np.array_equal(ss.B[:nb, :ni], base.B)
    assert np.array_equal(ss.C[:no, :nb], base.C)
    K = len(m.K_wake)
    assert ss.state_names[nb:] == [f"delta_{FLAP}_k", f"delta_dot_{FLAP}_k"] + [
        f"delta_{FLAP}_lag{j}" for j in range(1, K + 1)
    ]
    names = ["tip_ux", "tip_uy", "tip_uz"] + [f"element0_end1_{c}" for c in
                                              ("F1", "F2", "F3", "M1", "M2", "M3")]  # fmt: skip
    names += [f"mid_{c}" for c in ("Fx", "Fy", "Fz", "Mx", "My", "Mz")]
    assert ss.output_names == base.output_names + names
    assert ss.C.shape == (no + 15, ss.n_states) and ss.D.shape == (no + 15, ni + 2)
    st, Phi = wing.structure, m.beam.Phi
    iq = slice(base.state_names.index(m.beam.names[0]), None)
    Cq = np.vstack(
        [
            node_displacement_output(st, Phi, 8),
            root_load_output(st, None, Phi, 0, 1, "B"),
            root_load_output(st, None, Phi, 3, 2, "A"),
        ]
    )
    rows = ss.C[no:]
    assert np.array_equal(rows[:, iq][:, : m.n], Cq)
    assert np.count_nonzero(rows) == np.count_nonzero(Cq)  # nothing outside the q block
    q = np.random.default_rng(2).normal(size=m.n)
    x = np.zeros(ss.n_states)
    x[iq.start : iq.start + m.n] = q
    assert np.allclose((ss.C @ x)[no : no + 3], (Phi @ q)[48:51], rtol=0, atol=1e-15)
    sys = ss.to_control()
    assert sys.ninputs == ni + 2 and sys.noutputs == no + 15 and sys.dt == ss.dt
    assert sys.input_labels[-1] == f"delta_dot_{FLAP}" and sys.output_labels[-1] == "mid_Mz"
    npz, mat = ss.save(tmp_path / "ss")
    back = load_npz(npz)
    assert mat.exists() and back.input_names == ss.input_names
    assert back.output_names == ss.output_names and np.array_equal(back.B, ss.B)


def test_model_maps_about_reference_deflections(wing):
    """coupled_model keeps the maps of ``controls`` about its ``deflections`` (a trimmed flap):
    the signals.py map about 0.1 rad, not the one about 0."""
    m = coupled_model(wing, n_modes=2, wake_chords=1.0, deflections={FLAP: 0.1}, controls=[FLAP])
    assert m.control_names == [FLAP]
    Z = control_surface_lattice_map(wing, None, FLAP, {FLAP: 0.1})
    assert np.array_equal(m.Z_delta[:, 0], Z)
    assert not np.allclose(Z, control_surface_lattice_map(wing, None, FLAP))
    none = coupled_model(wing, n_modes=2, wake_chords=1.0, controls=[])
    assert none.control_names == [] and none.Z_delta.shape == (m.Z_delta.shape[0], 0)


def test_bad_control_and_output_specs_raise_case_errors(wing):
    m = coupled_model(wing, n_modes=2, wake_chords=1.0)
    with pytest.raises(CaseError) as err:
        m.state_space(30.0, 1.0, controls=["aileron"])
    assert err.value.field == "controls" and FLAP in err.value.expected
    for bad in ("everything", [("strain", 0)], [("load",)], [("displacement", 99)]):
        with pytest.raises(CaseError):
            m.state_space(30.0, 1.0, outputs=bad)
    plain = coupled_model(ricketts_doggett(0.0, n_elements=4, m_chordwise=2), n_modes=2)
    assert plain.control_names == [] and plain.Z_delta.shape[1] == 0
    ss = plain.state_space(30.0, 1.0, controls="all")
    assert ss.input_names[-1].startswith("gust_")
    with pytest.raises(CaseError) as err:
        plain.state_space(30.0, 1.0, controls=[FLAP])
    assert "no control surfaces" in err.value.expected
