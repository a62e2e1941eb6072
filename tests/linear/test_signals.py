"""Signal maps of the linear model (linear/signals.py): control-surface lattice maps against
central differences of the lattice generator, their normal wash and steady lift against the
steady VLM, and the structural output maps against exact statics and the nonlinear element
forces."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.sparse as sp

from flexwing.aero.lattice import aircraft_grids
from flexwing.aero.mapping import aircraft_maps, transfer_loads
from flexwing.aero.steady import steady_rigid
from flexwing.cases import get_case
from flexwing.errors import CaseError
from flexwing.linear.beam import linear_beam
from flexwing.linear.signals import (
    control_input_names,
    control_normalwash,
    control_surface_lattice_map,
    control_surface_lattice_maps,
    control_surface_names,
    control_transfer_moments,
    node_displacement_output,
    output_names,
    root_load_output,
    section_resultant,
)
from flexwing.linear.uvlm import flatten_grids, linear_uvlm
from flexwing.model.parts import ControlSurface, NodalLoad
from flexwing.structure.assembly import BeamState, reference_state
from flexwing.structure.rotations import crv_to_rot
from flexwing.structure.static import solve_static

H = 1e-4  # rad, central-difference step


def _lattice(aircraft, state=None, deflections=None):
    st = reference_state(aircraft.structure) if state is None else state
    grids = aircraft_grids(aircraft, pos_A=st.pos_A, R=st.R, deflections=deflections)
    return flatten_grids([g.zeta_A for g in grids])


def _central_difference(aircraft, name, state=None, delta0=0.0):
    up = _lattice(aircraft, state, {name: delta0 + H})
    down = _lattice(aircraft, state, {name: delta0 - H})
    return (up - down) / (2 * H)


@pytest.fixture(scope="module")
def sfw():
    return get_case("sfw", {"n_elements": 10, "m_chordwise": 4})


@pytest.fixture(scope="module")
def flapped_rd():
    """Ricketts & Doggett at -15 deg sweep, twisted, with an outboard flap at 70 % chord."""
    ac = get_case("ricketts-doggett", {"sweep_deg": -15.0, "n_elements": 8, "m_chordwise": 6})
    surf = ac.surfaces[0]
    surf = dataclasses.replace(
        surf,
        twist=np.linspace(0.0, 0.05, len(surf.nodes)),
        control_surfaces=(ControlSurface("aileron", (4, 7), 0.7),),
        n_span_per_element=2,
    )
    return dataclasses.replace(ac, surfaces=(surf,))


def test_sfw_maps_match_central_differences_of_the_lattice(sfw):
    """All 8 SFW flaps: the analytic hinge rotation equals the central difference of
    aircraft_grids(deflections=+-h), to the h^2/6 truncation (measured 3.8e-10 m/rad)."""
    names, Z = control_surface_lattice_maps(sfw)
    assert len(names) == 8 and Z.shape == (_lattice(sfw).size, 8)
    for c, name in enumerate(names):
        fd = _central_difference(sfw, name)
        assert np.abs(fd - Z[:, c]).max() < 1e-8 * np.abs(Z[:, c]).max(), name
        assert np.array_equal(Z[:, c], control_surface_lattice_map(sfw, None, name))
    # trailing edge down on both wings (port flaps too): every moved point goes down (-z)
    dz = Z[2::3]
    assert np.all(dz <= 1e-15) and np.all(dz.min(axis=0) < 0)


def test_flaps_sharing_a_station_superpose_as_the_lattice_moves(sfw):
    """The SFW's outboard elevons share stations 13 and 17: a shared station turns by the mean
    of its flaps' deflections (station_flap_angles), so the sum of the group's maps is the
    central difference of the lattice with the whole group deflected, and each flap's map is
    exact about unequal deflections too. Before, a shared station turned fully for each flap
    alone while the linear maps summed both: the group's map was 1.29x the lattice's motion
    (-4.357 against -3.389 m/rad of summed z on the 10 x 2 mesh), the elevon effectiveness
    of every linear plant overstated by that factor."""
    group = [n for n in control_surface_names(sfw) if "outboard" in n]
    _, Z = control_surface_lattice_maps(sfw, None, group)
    up, down = (_lattice(sfw, None, dict.fromkeys(group, d)) for d in (H, -H))
    fd = (up - down) / (2 * H)
    assert np.abs(Z.sum(axis=1) - fd).max() < 1e-8 * np.abs(fd).max()
    d0 = {n: 0.05 * (k + 1) for k, n in enumerate(group)}
    _, Z0 = control_surface_lattice_maps(sfw, None, group, d0)
    for c, name in enumerate(group):
        up, down = (_lattice(sfw, None, {**d0, name: d0[name] + d}) for d in (H, -H))
        fd = (up - down) / (2 * H)
        assert np.abs(Z0[:, c] - fd).max() < 1e-7 * np.abs(fd).max(), name


def test_map_on_a_deformed_twisted_swept_wing(flapped_rd):
    """The map follows the deformed lattice (nodal rotations R) on a swept, twisted surface with
    two strips per element (columns interpolated between stations)."""
    st = flapped_rd.structure
    rng = np.random.default_rng(1)
    psi = 0.1 * rng.standard_normal((st.n_nodes, 3))
    state = BeamState(st.node_pos_A + 0.02 * rng.standard_normal((st.n_nodes, 3)), psi)
    Z = control_surface_lattice_map(flapped_rd, state, "aileron")
    fd = _central_difference(flapped_rd, "aileron", state)
    assert np.abs(fd - Z).max() < 1e-8 * np.abs(Z).max()
    moved = np.abs(Z.reshape(-1, 3)).sum(axis=1) > 0
    assert 0 < moved.sum() < moved.size  # only the flap's points


def test_map_on_a_cambered_wing_is_the_lattice_symmetric_derivative(flapped_rd):
    """section_offsets rotates the flat chord arm of a deflected flap and drops its camber (a
    jump of 3.6 mm at any delta != 0 for a 4 % camber), so the map is the symmetric derivative
    a x r_flat, which the central difference of the lattice reproduces."""
    surf = dataclasses.replace(flapped_rd.surfaces[0], camber=(0.04, 0.4))
    ac = dataclasses.replace(flapped_rd, surfaces=(surf,))
    Z = control_surface_lattice_map(ac, None, "aileron")
    assert np.abs(_central_difference(ac, "aileron") - Z).max() < 1e-8 * np.abs(Z).max()


def test_map_about_a_deflected_flap(flapped_rd):
    """About a reference deflection delta0 = 0.1 rad (a trimmed surface) the map is the rotated
    hinge rate Rot(a, delta0) (a x r), equal to the central difference about delta0 (measured
    1.7e-9 relative, the h^2/6 truncation); it differs from the map about 0 by about delta0."""
    Z = control_surface_lattice_map(flapped_rd, None, "aileron", {"aileron": 0.1})
    fd = _central_difference(flapped_rd, "aileron", None, 0.1)
    assert np.abs(fd - Z).max() < 1e-8 * np.abs(Z).max()
    Z0 = control_surface_lattice_map(flapped_rd, None, "aileron")
    assert np.abs(Z - Z0).max() > 0.05 * np.abs(Z0).max()
    names, Zs = control_surface_lattice_maps(flapped_rd, None, ["aileron"], {"aileron": 0.1})
    assert names == ["aileron"] and np.array_equal(Zs[:, 0], Z)


@pytest.mark.parametrize("delta0", [0.0, 0.1])
def test_control_transfer_moments_are_the_derivative_of_the_load_transfer(flapped_rd, delta0):
    """d(T_f f_0)/d delta at fixed random lattice forces on a deformed swept twisted wing equals
    the central difference of transfer_loads with the flap at delta0 +- h (measured 2e-11
    relative): the flap's rotation turns the moment arms; no force change."""
    st = flapped_rd.structure
    rng = np.random.default_rng(3)
    psi = 0.1 * rng.standard_normal((st.n_nodes, 3))
    state = BeamState(st.node_pos_A + 0.02 * rng.standard_normal((st.n_nodes, 3)), psi)
    f0 = rng.standard_normal(_lattice(flapped_rd).size)

    def transfer(delta):
        (m,) = aircraft_maps(flapped_rd, {"aileron": delta})
        return transfer_loads(m, state, f0.reshape(*m.shape, 3))

    fd = (transfer(delta0 + 1e-5) - transfer(delta0 - 1e-5)) / 2e-5
    d = control_transfer_moments(flapped_rd, state, f0, ["aileron"], {"aileron": delta0})
    assert d.shape == (st.n_dof, 1)
    assert np.abs(fd - d[:, 0]).max() < 1e-8 * np.abs(fd).max()
    assert np.abs(d.reshape(-1, 6)[:, :3]).max() == 0.0


def test_unknown_control_surface_lists_the_known_ones(sfw):
    with pytest.raises(CaseError) as err:
        control_surface_lattice_map(sfw, None, "rudder")
    assert "right_inboard" in err.value.expected
    rd = get_case("ricketts-doggett", {"n_elements": 4, "m_chordwise": 2})
    names, Z = control_surface_lattice_maps(rd)
    assert names == [] and Z.shape == (_lattice(rd).size, 0)
    assert control_input_names(["a", "b"]) == ["delta_a", "delta_b", "delta_dot_a", "delta_dot_b"]


def test_control_normalwash_and_steady_flap_lift(flapped_rd):
    """w = V B_disp Z delta - B_vel Z delta_dot as LinearUVLM.normalwash builds it; the steady
    lift per radian of the linear model (wake rings at their trailing-edge strength) equals the
    central difference of the steady VLM lift with the same wake length (measured 5e-10
    relative, 50.02 N/rad at 30 m/s, rho 1.2). Untwisted: about a
    loaded reference (the twisted wing) the lead's model lacks the reference-loading terms."""
    surf = dataclasses.replace(flapped_rd.surfaces[0], twist=None)
    ac = dataclasses.replace(flapped_rd, surfaces=(surf,))
    grids = aircraft_grids(ac)
    uv = linear_uvlm(grids, wake_chords=5.0)
    Z = control_surface_lattice_map(ac, None, "aileron")
    V, rho = 30.0, 1.2
    w = control_normalwash(uv, V, Z, 0.02, -0.5)
    assert np.allclose(w, uv.normalwash(V, 0.02 * Z, -0.5 * Z))
    w2 = control_normalwash(uv, V, np.stack([Z, 2 * Z], 1), [0.01, 0.005], [-0.25, -0.125])
    assert np.allclose(w2, w)
    # steady linear lift per radian: (A + A* S) Gamma = -w, S the TE source of every wake ring
    te_of_wake = uv.te[uv.wake_source]
    S = sp.csr_matrix(
        (np.ones(uv.n_wake), (np.arange(uv.n_wake), te_of_wake)), (uv.n_wake, uv.n_rings)
    )
    gamma = np.linalg.solve(uv.A + uv.A_wake @ S.toarray(), -control_normalwash(uv, V, Z, 1.0, 0.0))
    f = rho * V * (uv.F_gamma @ gamma + uv.F_wake @ (S @ gamma))
    lift_linear = f[2::3].sum()
    rows = int(uv.wake_delay.max())
    length = rows * uv.ds
    lift = [
        steady_rigid(aircraft_grids(ac, deflections={"aileron": d}), V, 0.0, rho,
                     wake_length=length).force_A[2]
        for d in (H, -H)
    ]  # fmt: skip
    lift_fd = (lift[0] - lift[1]) / (2 * H)
    assert lift_linear > 0  # trailing edge down adds lift
    assert lift_linear == pytest.approx(lift_fd, rel=1e-8), (lift_linear, lift_fd)


@pytest.fixture(scope="module")
def swept_cantilever():
    return get_case("ricketts-doggett", {"sweep_deg": -15.0, "n_elements": 8}).structure


@pytest.fixture(scope="module")
def loaded(swept_cantilever):
    """The swept cantilever under a 2 kN tip force and its nonlinear equilibrium."""
    tip = swept_cantilever.n_nodes - 1
    st = dataclasses.replace(
        swept_cantilever, loads=(NodalLoad(tip, force_A=np.array([0.0, 0.0, 2000.0])),)
    )
    return st, solve_static(st, n_load_steps=2).state


def test_root_loads_of_a_linear_tip_load_are_exact_statics(swept_cantilever):
    """Linear static tip force F on the clamped swept wing: root shear = F and root moment
    r x F (frame A), to round-off; in frame B the axial and torsion parts follow the triad."""
    st = swept_cantilever
    tip = st.n_nodes - 1
    F = np.array([10.0, -20.0, 100.0])
    beam = linear_beam(st, n_modes=None)
    f = np.zeros(st.n_dof)
    f[6 * tip : 6 * tip + 3] = F
    q = np.linalg.solve(beam.K, beam.Phi.T @ f)
    y = root_load_output(st, None, beam.Phi, 0, 1, "A") @ q
    r = st.node_pos_A[tip] - st.node_pos_A[0]
    M = np.cross(r, F)
    assert np.abs(y[:3] - F).max() < 1e-9 * np.abs(F).max()
    assert np.abs(y[3:] - M).max() < 1e-9 * np.abs(M).max()
    # straight-line statics: |M| = |F_perp| L for a force normal to the beam
    L = np.linalg.norm(r)
    Fz = np.array([0.0, 0.0, 100.0])
    yz = root_load_output(st, None, beam.Phi, 0, 1, "A") @ np.linalg.solve(
        beam.K, beam.Phi.T @ np.concatenate([np.zeros(6 * tip), Fz, np.zeros(3)])
    )
    assert np.linalg.norm(yz[3:]) == pytest.approx(100.0 * L, rel=1e-10)
    yb = root_load_output(st, None, beam.Phi, 0, 1, "B") @ q
    T = st.frame_B[0].T
    assert np.allclose(yb, np.concatenate([T @ F, T @ M]), rtol=0, atol=1e-8)
    # tip displacement output reproduces the static solution
    u = node_displacement_output(st, beam.Phi, tip) @ q
    assert np.array_equal(u, (beam.Phi @ q)[6 * tip : 6 * tip + 3])
    assert u[2] > 0


def _central_resultant(st, s0, Phi, dq, element, end, frame):
    """Central difference of the nonlinear section resultant along eta = +-Phi dq."""
    up = section_resultant(st, s0.updated(Phi @ dq), element, end, frame)
    down = section_resultant(st, s0.updated(-Phi @ dq), element, end, frame)
    return 0.5 * (up - down)


def _perturbation(beam, size=1e-5):
    """A random dq with max |Phi dq| = size (m or rad)."""
    dq = np.random.default_rng(0).standard_normal(beam.n)
    return dq * size / np.abs(beam.Phi @ dq).max()


@pytest.mark.parametrize("frame", ["A", "B"])
@pytest.mark.parametrize("element, end", [(0, 1), (3, 2), (7, 2)])
@pytest.mark.parametrize("n_modes, tol", [(None, 1e-9), (6, 1e-5)])
def test_load_map_is_the_derivative_of_the_nonlinear_resultant(
    loaded, frame, element, end, n_modes, tol
):
    """About a loaded, deformed equilibrium (2 kN tip force, tip deflection 0.49 m) the map
    equals the central difference of the nonlinear section resultant along a random
    perturbation Phi dq (max 1e-5 m or rad). Measured: 3e-11 relative on the free DOFs; 5e-7 to
    1.3e-6 on 6 modes, whose smooth motion barely changes the 2 kN resultant (truncation and
    round-off of the difference balance there)."""
    st, s0 = loaded
    beam = linear_beam(st, s0, n_modes=n_modes)
    dq = _perturbation(beam)
    C = root_load_output(st, s0, beam.Phi, element, end, frame)
    fd = _central_resultant(st, s0, beam.Phi, dq, element, end, frame)
    assert np.abs(fd - C @ dq).max() < tol * np.abs(fd).max()


def test_frame_b_triad_rotation_matters_at_a_loaded_state(loaded):
    """Without the rotation of the section triad, T (dF + F x dtheta), the frame-B map would be
    wrong about a loaded state: on modal coordinates the naive T dF misses the central
    difference by 25 % or more (measured 25 %, 30 % and 277 % at the three ends checked)."""
    st, s0 = loaded
    beam = linear_beam(st, s0, n_modes=6)
    dq = _perturbation(beam)
    for element, end in ((3, 1), (3, 2), (7, 2)):
        node = st.elements[element, end - 1]
        CA = root_load_output(st, s0, beam.Phi, element, end, "A")
        T = (crv_to_rot(s0.psi[node]) @ st.frame_B[element]).T
        naive = np.vstack([T @ CA[:3], T @ CA[3:]])
        fd = _central_resultant(st, s0, beam.Phi, dq, element, end, "B")
        assert np.abs(fd - naive @ dq).max() > 0.2 * np.abs(fd).max()


def test_bad_arguments_raise_case_errors(swept_cantilever):
    st = swept_cantilever
    Phi = np.eye(st.n_dof)
    for kw, field in (
        (dict(element=99), "element"),
        (dict(end=0), "end"),
        (dict(frame="C"), "frame"),
    ):
        args = dict(element=0, end=1, frame="A") | kw
        with pytest.raises(CaseError) as err:
            root_load_output(st, None, Phi, **args)
        assert err.value.field == field
    with pytest.raises(CaseError):
        node_displacement_output(st, Phi, st.n_nodes)
    assert output_names("tip", "displacement") == ["tip_ux", "tip_uy", "tip_uz"]
    assert output_names("root", "load")[3] == "root_Mx"
    assert output_names("root", "load", "B") == [
        "root_F1", "root_F2", "root_F3", "root_M1", "root_M2", "root_M3"
    ]  # fmt: skip
    with pytest.raises(CaseError):
        output_names("root", "strain")


def test_aero_state_space_control_columns_reproduce_the_stepper(flapped_rd):
    """Control columns of the aerodynamic state space, B_c = [B_dzeta Z_delta, B_dzeta_dot
    Z_delta] (inputs picked by name), give the same lift history as LinearUVLM.simulate driven
    by dzeta = Z_delta delta(t): the map plugs into the model's input convention (first-order
    Gamma_dot, which the stepper uses at its first step; measured 2e-16 relative)."""
    surf = dataclasses.replace(flapped_rd.surfaces[0], twist=None)
    ac = dataclasses.replace(flapped_rd, surfaces=(surf,))
    uv = linear_uvlm(aircraft_grids(ac), wake_chords=3.0, gamma_dot_order=1)  # as the stepper
    Z = control_surface_lattice_map(ac, None, "aileron")
    V, rho = 30.0, 1.2
    ss = uv.state_space(V, rho)
    col = {n: i for i, n in enumerate(ss.input_names)}
    xyz = [f"{c}{p}" for p in range(uv.n_points) for c in "xyz"]
    Bz = ss.B[:, [col[f"dzeta_{s}"] for s in xyz]] @ Z
    Bzd = ss.B[:, [col[f"dzeta_dot_{s}"] for s in xyz]] @ Z
    n = 30
    t = ss.dt * np.arange(1, n + 1)
    delta = 0.01 * np.sin(2 * np.pi * t / (10 * ss.dt))
    delta_dot = 0.01 * 2 * np.pi / (10 * ss.dt) * np.cos(2 * np.pi * t / (10 * ss.dt))
    f_ref, _ = uv.simulate(V, rho, delta[:, None] * Z, delta_dot[:, None] * Z)
    x = np.zeros(ss.n_states)
    lift = []
    for k in range(n):
        x = ss.A @ x + Bz * delta[k] + Bzd * delta_dot[k]
        lift.append((ss.C @ x)[2::3].sum())
    ref = f_ref[:, 2::3].sum(axis=1)
    assert np.abs(np.array(lift) - ref).max() < 1e-9 * np.abs(ref).max()
