"""Input and output maps of the coupled linear model for control design (issue 5, item 3).

Inputs: control-surface deflections delta (rad, trailing edge down positive, as
``aero.lattice.section_offsets``). About a reference deflection delta0 (default 0) the lattice
moves by

    dzeta = Z_delta delta,   Z_delta[:, c] = d zeta / d delta_c,                         (S1)

Z_delta (3P, n_cs) in the lattice point order of ``linear.uvlm`` (every surface of
``aircraft_grids`` flattened surface by surface, point (i, j) of surface k at
``point_offsets[k] + i (N + 1) + j``, then x, y, z; frame A; metres per radian). Points aft of
a hinge rotate about the hinge axis (the nose-up station axis through the hinge line), so
d zeta = R_s Rot(a_s, delta0) (a_s x r_s) at a station s of the flap, with a_s the unit hinge
axis, r_s the point's arm from the hinge and R_s the rotation of the station's node; columns
between stations interpolate linearly as the lattice does (the flap fades out over the strip
next to its last station).

Outputs: y = C_q q from the generalised coordinates q (nodal DOFs eta = Phi q, ``LinearBeam``):
a node's displacement (metres per unit q, frame A) and the internal force and moment resultants
at an element end (``section_resultant``: the load of the part beyond the section on the part
before it, moment about the end node, N and N m, frame A or the section's material triad B).

Wiring into ``CoupledModel.state_space`` (x = (Gamma, Gamma*, Gamma_dot[, Gamma_prev], q, qd),
s = (q, qd), inputs at step k + 1):

* The control inputs u_c = (delta, delta_dot) (2 n_cs, rad and rad/s) enter Eq. (7) exactly
  like the structural motion, through the normal wash (``control_normalwash``)

      w = V B_disp dzeta - B_vel dzeta_dot,   dzeta = Z_delta delta,
      dzeta_dot = Z_delta delta_dot.                                                     (S2)

  ``state_space`` writes Gamma' = Eg x + Es s' + Eu ug with Es = [-V X1, X2]
  (X1 = A^-1 B_disp Z, X2 = A^-1 B_vel Z, Z = T_s Phi); the controls add Ed u_c with

      Ed = [-V A^-1 B_disp Z_delta,  A^-1 B_vel Z_delta]                  (R, 2 n_cs),

  and the generalised force Q' = LA Gamma' + ... gains Qd = LA Ed. Then, as for the gust
  columns: Sd = solve(E, Nb Minv Qd), B[iG] = Ed + Es Sd, B[iD] = c1 B[iG],
  B[iS] = Sd (and nothing in the wake rows). Names: ``control_input_names``.
  About a lifting reference (``uvlm.loaded``) the lattice motion also has direct force terms,
  f += rho V (V F_disp dzeta + F_vel dzeta_dot): Qd gains rho V TfPhi [V F_disp Z_delta,
  F_vel Z_delta] (TfPhi = Phi^T T_f), plus rho V^2 Phi^T d(T_f f_0)/d delta, the flap's turn of
  the load-transfer arms (``control_transfer_moments``); and the force at step k (``Qcur``, used
  in the Newmark acceleration a_k) then needs u_c at step k, which is not a state: u_c is
  appended as n_c = 2 n_cs states (A rows 0, B rows I) whose direct force enters Qcur. The wake
  row shed d steps before k + 1 sits where the flap's trailing edge was, so the flap's TE motion
  Z_delta,TE delta_{k+1-d} adds V B_wake_geom[d-1] to the normal wash and rho V^2
  F_wake_geom[d-1] to the forces (d = 1..K), as the q history does for the structure: the delta
  history delta_{k-1..k-K} is appended as n_cs K states. With Gamma_0 = 0 these terms vanish and
  no extra state is needed. Implemented in ``assemble.CoupledModel.state_space(controls=...)``
  with the terms of ``assemble.control_terms``.
* Structural outputs are rows on the q block: C[:, iq] = C_q with C_q from
  ``node_displacement_output`` (3, n) or ``root_load_output`` (6, n), D = 0 (the qd block
  is zero: the maps are static); names from ``output_names``
  (``CoupledModel.state_space(outputs=...)``, docs/state-space.md).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from flexwing.aero.lattice import (
    aircraft_grids,
    chordwise_fractions,
    flap_station_shares,
    nose_up_axes,
    ring_fractions,
    rotate_about,
    section_offsets,
    station_flap_angles,
)
from flexwing.errors import CaseError
from flexwing.linear.uvlm import LinearUVLM, flatten_grids
from flexwing.model.parts import Aircraft, ControlSurface, LiftingSurface, Structure, skew
from flexwing.structure.assembly import BeamState, element_dofs, reference_state
from flexwing.structure.element import element_forces, element_tangent

LOAD_COMPONENTS = {
    "A": ("Fx", "Fy", "Fz", "Mx", "My", "Mz"),
    "B": ("F1", "F2", "F3", "M1", "M2", "M3"),
}


# ---------------------------------------------------------------------------------------------
# control-surface inputs


def control_surface_names(aircraft: Aircraft) -> list[str]:
    """Names of every control surface, surface by surface, in the case's order."""
    return [cs.name for s in aircraft.surfaces for cs in s.control_surfaces]


def _find_control_surface(aircraft: Aircraft, name: str) -> tuple[int, ControlSurface]:
    """(surface index, control surface) of ``name``; CaseError listing the known names."""
    for k, s in enumerate(aircraft.surfaces):
        for cs in s.control_surfaces:
            if cs.name == name:
                return k, cs
    known = control_surface_names(aircraft)
    raise CaseError("control surface", name, f"one of {known}" if known else "no control surfaces")


def hinge_rates(
    surface: LiftingSurface,
    node_pos0_A: NDArray,
    cs: ControlSurface,
    delta0: float = 0.0,
    deflections: dict[str, float] | None = None,
) -> NDArray:
    """d o / d delta (ns, M+1, 3) of the reference ring-corner offsets of ``section_offsets``
    at the deflection ``delta0`` (rad): Rot(a_s, delta_s) (a_s x r_si) / n_s aft of the hinge on
    the flap's stations, 0 elsewhere (frame A, m/rad).

    a_s is the station's nose-up axis and r_si = (xi_i - hinge) c_s d_s the flat chord arm from
    the hinge, as ``section_offsets`` rotates them (camber does not enter the flap's rotation);
    n_s is the number of flaps sharing station s and delta_s its turn, the mean of their
    deflections in ``deflections`` (``station_flap_angles``; default: ``delta0`` everywhere).
    """
    p0 = np.asarray(node_pos0_A, dtype=float)
    xi_r = ring_fractions(chordwise_fractions(int(surface.m_chordwise), surface.chordwise_spacing))
    flat = replace(surface, camber=None, control_surfaces=())
    chord_vec = _chord_vectors(flat, p0, xi_r)  # c_s d_s, twisted
    untwisted = _chord_vectors(replace(flat, twist=None), p0, xi_r)
    tangent = np.gradient(p0[np.asarray(surface.nodes)], axis=0)
    axes = nose_up_axes(tangent / np.linalg.norm(tangent, axis=1, keepdims=True), untwisted)
    arm = np.where(xi_r > cs.hinge_chord, xi_r - cs.hinge_chord, 0.0)  # (M+1,)
    rates = np.zeros((len(chord_vec), len(xi_r), 3))
    a, b = cs.stations
    flap = slice(a, b + 1)
    ax = axes[flap]
    ns = len(chord_vec)
    turn = np.full(ns, float(delta0))
    if deflections is not None:
        turn = station_flap_angles(surface, ns, deflections).get(float(cs.hinge_chord), 0 * turn)
    share = flap_station_shares(surface, ns)[flap]
    rate = rotate_about(np.cross(ax, chord_vec[flap]), ax, turn[flap]) / share[:, None]
    rates[flap] = arm[None, :, None] * rate[:, None, :]
    return rates


def _chord_vectors(flat: LiftingSurface, node_pos0_A: NDArray, xi_r: NDArray) -> NDArray:
    """c_s d_s (ns, 3), leading to trailing edge, of a flat surface from its section offsets
    (xi - ea) c_s d_s."""
    off = section_offsets(flat, node_pos0_A)
    return (off[:, -1] - off[:, 0]) / (xi_r[-1] - xi_r[0])


def _station_rates(
    aircraft: Aircraft, state: BeamState, name: str, deflections: dict[str, float] | None
) -> tuple[int, NDArray]:
    """(surface index, R_s d o_s / d delta (ns, M+1, 3)): the hinge rates of ``name`` at its
    reference deflection turned with the station nodes of ``state``."""
    k, cs = _find_control_surface(aircraft, name)
    delta0 = 0.0 if deflections is None else float(deflections.get(name, 0.0))
    surface = aircraft.surfaces[k]
    rates0 = hinge_rates(surface, aircraft.structure.node_pos_A, cs, delta0, deflections)
    return k, np.einsum("sab,sib->sia", state.R[np.asarray(surface.nodes)], rates0)


def control_surface_lattice_map(
    aircraft: Aircraft,
    state: BeamState | None,
    name: str,
    deflections: dict[str, float] | None = None,
) -> NDArray:
    """Z_delta (3P,) of Eq. (S1): lattice motion per radian of ``name`` about its deflection in
    ``deflections`` (default 0) on the lattice ``aircraft_grids(aircraft, state.pos_A, state.R)``
    (default the reference)."""
    state = reference_state(aircraft.structure) if state is None else state
    k, rates = _station_rates(aircraft, state, name, deflections)
    grids = aircraft_grids(aircraft, pos_A=state.pos_A, R=state.R)
    g = grids[k]
    w = g.span_weight[:, None, None]
    cols = (1 - w) * rates[g.span_station] + w * rates[g.span_station + 1]  # (N+1, M+1, 3)
    fields = [np.zeros_like(gr.zeta_A) for gr in grids]
    fields[k] = cols.transpose(1, 0, 2)
    return flatten_grids(fields)


def control_surface_lattice_maps(
    aircraft: Aircraft,
    state: BeamState | None = None,
    names: list[str] | None = None,
    deflections: dict[str, float] | None = None,
) -> tuple[list[str], NDArray]:
    """(names, Z_delta (3P, n_cs)) of Eq. (S1) for ``names`` (default every control surface of
    the aircraft) about ``deflections`` (default 0)."""
    names = control_surface_names(aircraft) if names is None else list(names)
    if not names:
        return names, np.zeros((3 * _n_points(aircraft), 0))
    cols = [control_surface_lattice_map(aircraft, state, n, deflections) for n in names]
    return names, np.stack(cols, axis=1)


def control_transfer_moments(
    aircraft: Aircraft,
    state: BeamState | None,
    node_forces: NDArray,
    names: list[str],
    deflections: dict[str, float] | None = None,
) -> NDArray:
    """d(T_f f_0)/d delta (6N, n_cs) at fixed lattice forces f_0 (3P,): the flap's rotation
    turns the moment arms of Eq. (2) of aero/mapping.py, d((R o) x f) = (R do/ddelta) x f;
    the counterpart of ``assemble.transfer_stiffness`` for the control surfaces."""
    structure = aircraft.structure
    state = reference_state(structure) if state is None else state
    grids = aircraft_grids(aircraft, pos_A=state.pos_A, R=state.R)
    offsets = np.concatenate([[0], np.cumsum([g.zeta_A.shape[0] * g.zeta_A.shape[1]
                                              for g in grids])])  # fmt: skip
    f_all = np.asarray(node_forces, dtype=float)
    out = np.zeros((structure.n_nodes, 6, len(names)))
    for c, name in enumerate(names):
        k, rates = _station_rates(aircraft, state, name, deflections)
        g, nodes = grids[k], np.asarray(aircraft.surfaces[k].nodes)
        f = f_all[3 * offsets[k] : 3 * offsets[k + 1]].reshape(g.zeta_A.shape)  # (M+1, N+1, 3)
        w = g.span_weight[None, :, None]
        for s, wt in ((g.span_station, 1 - w), (g.span_station + 1, w)):
            moment = wt * np.cross(rates[s].transpose(1, 0, 2), f)  # (M+1, N+1, 3)
            np.add.at(out[:, 3:, c], nodes[s], moment.sum(axis=0))
    return out.reshape(6 * structure.n_nodes, len(names))


def _n_points(aircraft: Aircraft) -> int:
    return sum(g.zeta_A.shape[0] * g.zeta_A.shape[1] for g in aircraft_grids(aircraft))


def control_normalwash(
    uvlm: LinearUVLM,
    V: float,
    lattice_map: NDArray,
    delta: NDArray | float,
    delta_dot: NDArray | float,
) -> NDArray:
    """w (R,) of Eq. (S2): V B_disp Z_delta delta - B_vel Z_delta delta_dot; ``lattice_map``
    (3P,) with scalar deflections or (3P, n_cs) with (n_cs,) deflections (rad, rad/s)."""
    Z = np.asarray(lattice_map, dtype=float)
    dzeta = Z * delta if Z.ndim == 1 else Z @ np.asarray(delta, dtype=float)
    dzeta_dot = Z * delta_dot if Z.ndim == 1 else Z @ np.asarray(delta_dot, dtype=float)
    return V * (uvlm.B_disp @ dzeta) - uvlm.B_vel @ dzeta_dot


def control_input_names(names: list[str]) -> list[str]:
    """Input names of u_c = (delta, delta_dot): ``delta_<cs>`` then ``delta_dot_<cs>``."""
    return [f"delta_{n}" for n in names] + [f"delta_dot_{n}" for n in names]


# ---------------------------------------------------------------------------------------------
# structural outputs


def node_displacement_output(structure: Structure, Phi: NDArray, node: int) -> NDArray:
    """C_q (3, n): displacement u_A of ``node`` (m) per unit q, eta = Phi q."""
    if not 0 <= int(node) < structure.n_nodes:
        raise CaseError("node", node, f"a node id in 0..{structure.n_nodes - 1}")
    return np.asarray(Phi, dtype=float)[6 * int(node) : 6 * int(node) + 3].copy()


def _element_end(structure: Structure, element: int, end: int) -> tuple[int, int]:
    if not 0 <= int(element) < structure.n_elements:
        raise CaseError("element", element, f"an element id in 0..{structure.n_elements - 1}")
    if end not in (1, 2):
        raise CaseError("end", end, "1 (the element's first node) or 2 (its second node)")
    return int(element), int(structure.elements[int(element), end - 1])


def _one_element(structure: Structure, state: BeamState, e: int) -> tuple[NDArray, ...]:
    """The arguments of ``element_forces`` / ``element_tangent`` for element e alone."""
    n1, n2 = structure.elements[e]
    R = state.R
    return (
        state.pos_A[[n1]],
        state.pos_A[[n2]],
        R[[n1]],
        R[[n2]],
        structure.frame_B[[e]],
        structure.element_length[[e]],
        structure.stiffness[[e]],
    )


def _check_frame(frame: str) -> None:
    if frame not in LOAD_COMPONENTS:
        raise CaseError("frame", frame, "'A' (frame A) or 'B' (material triad of the section)")


def section_resultant(
    structure: Structure, state: BeamState, element: int, end: int, frame: str = "A"
) -> NDArray:
    """[F; M] (6,) at an element end: the load the part of the beam beyond the section (towards
    node 2) exerts on the part before it, moment about the end node (N, N m).

    From the element's internal nodal forces f (element.py): end 2: (f_x2, f_theta2); end 1:
    -(f_x1, f_theta1). ``frame`` 'A', or 'B': components on the section's material triad
    R_end Lam0 (1 along the beam: F1 axial, F2/F3 shear, M1 torsion, M2/M3 bending).
    """
    _check_frame(frame)
    e, node = _element_end(structure, element, end)
    f, _ = element_forces(*_one_element(structure, state, e))
    load = f[0, 6:] if end == 2 else -f[0, :6]
    if frame == "A":
        return load
    T = (state.R[node] @ structure.frame_B[e]).T
    return np.concatenate([T @ load[:3], T @ load[3:]])


def root_load_output(
    structure: Structure,
    state: BeamState | None,
    Phi: NDArray,
    element: int,
    end: int = 1,
    frame: str = "A",
) -> NDArray:
    """C_q (6, n): linearised ``section_resultant`` per unit q about ``state`` (default the
    reference), d[F; M] = S K_e Phi_e dq from the element tangent K_e; in frame B the rotation
    of the triad adds T ([F]^, [M]^) dtheta_end (T = (R_end Lam0)^T)."""
    _check_frame(frame)
    state = reference_state(structure) if state is None else state
    e, node = _element_end(structure, element, end)
    Ke = element_tangent(*_one_element(structure, state, e))[0]  # (12, 12)
    rows = Ke[6:] if end == 2 else -Ke[:6]
    Phi = np.asarray(Phi, dtype=float)
    C = rows @ Phi[element_dofs(structure)[e]]  # (6, n), frame A
    if frame == "A":
        return C
    load = section_resultant(structure, state, e, end, "A")
    spin = Phi[6 * node + 3 : 6 * node + 6]  # dtheta_end (3, n)
    T = (state.R[node] @ structure.frame_B[e]).T
    return np.vstack([T @ (C[:3] + skew(load[:3]) @ spin), T @ (C[3:] + skew(load[3:]) @ spin)])


def output_names(prefix: str, quantity: str, frame: str = "A") -> list[str]:
    """Output names: 'displacement' -> <prefix>_ux, _uy, _uz; 'load' -> <prefix>_Fx ... _Mz
    (frame A) or <prefix>_F1 ... _M3 (frame B)."""
    if quantity == "displacement":
        return [f"{prefix}_u{c}" for c in "xyz"]
    if quantity == "load":
        _check_frame(frame)
        return [f"{prefix}_{c}" for c in LOAD_COMPONENTS[frame]]
    raise CaseError("quantity", quantity, "'displacement' or 'load'")
