"""Exact derivatives of the assembled linear model with respect to the elastic-axis position
(``beams.<b>.elastic_axis`` of analysis/sensitivity.py, docs/sensitivity.md).

Moving beam b's reference line by dx c along the (twisted) chord under a fixed lattice and a
fixed physical mass moves every moved node k by dx s_k (s_k = c_k d_k, the chord vector of its
station; a node shared with a beam outside the variable stays), which changes

- the structure: element lengths and section frames (a taper turns the line), the section
  centre-of-mass offsets and the lumped-mass offsets relative to the moved line. dK/dx and
  dM/dx are complex steps (h = 1e-30) of the element tangent and mass on the moved geometry
  (``axis_structure_rates``): exact to round-off;
- the lattice attachment: every grid point's offset from node k changes by -dx s_k, the same
  for every chordwise point of the station. So the grid motion of the nodal DOFs q at x + dx is
  that of q + dx D q at x, and the transferred moments gain dx (-s_k) x F_k:

      T_f(x + dx)^T = T_f(x)^T (I + dx D),   D: u_k += s_k x theta_k (block [s_k x])

  (``transfer_rate``), exact in dx. Every aerodynamic operator of the form T_f A T_f^T then has
  the derivative D^T X + X D (the steady aerodynamic stiffness K_a, the generalised transfer
  H(z) of the full-order coupled model), plus, where the reference lifts, the turning of the
  moved arm under the reference force F_k, G = -[F_k x][s_k x] on (theta_k, theta_k)
  (``reference_arm_rate``); the alpha loads f: D^T f. Nothing here is a difference of models.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from flexwing.errors import CaseError
from flexwing.model.parts import Aircraft, skew
from flexwing.structure.assembly import add_matrix, element_dofs
from flexwing.structure.element import element_mass, element_tangent

CS_STEP = 1e-30  # complex step: no subtraction, exact to round-off at any small h


def shared_nodes(aircraft: Aircraft, beams: tuple[int, ...]) -> set[int]:
    """Nodes of ``beams`` that a beam outside them also holds (the SFW wings' common root, for
    one wing): fixed; a node shared only among ``beams`` moves with them."""
    bn = aircraft.structure.beam_nodes
    names = list(bn)
    mine = {int(n) for b in beams for n in bn[names[b]]}
    others = {int(n) for k, ns in bn.items() if names.index(k) not in beams for n in ns}
    return mine & others


def axis_stations(aircraft: Aircraft, beams: tuple[int, ...]) -> list[tuple[int, NDArray]]:
    """(surface index, its moved stations) of every lifting surface with nodes on ``beams``; a
    station at a node shared with a beam outside them is not moved (the variable's definition)."""
    bn = aircraft.structure.beam_nodes
    names = list(bn)
    nodes = {int(n) for b in beams for n in bn[names[b]]} - shared_nodes(aircraft, beams)
    out = []
    for k, surf in enumerate(aircraft.surfaces):
        on = np.nonzero([int(n) in nodes for n in np.asarray(surf.nodes)])[0]
        if on.size:
            out.append((k, on))
    return out


def node_shift_rate(aircraft: Aircraft, beams: tuple[int, ...]) -> NDArray:
    """d(node position)/dx (N, 3): s_k = c_k d_k at every moved node, 0 elsewhere. The offsets
    (xi - ea) c d of lattice.section_offsets are affine in ea, so the difference over a finite
    change of ea (0.25 chord) is the exact rate."""
    from flexwing.aero.lattice import section_offsets

    pos = aircraft.structure.node_pos_A
    rate = np.zeros_like(pos)
    for k, on in axis_stations(aircraft, beams):
        surf = aircraft.surfaces[k]
        ea = np.array(surf.elastic_axis, dtype=float)
        step = np.where(ea < 0.5, 0.25, -0.25)
        moved = ea.copy()
        moved[on] += step[on]
        other = dataclasses.replace(surf, elastic_axis=moved)
        le = section_offsets(surf, pos)[:, 0] - section_offsets(other, pos)[:, 0]
        nodes, new = np.asarray(surf.nodes)[on], le[on] / step[on, None]
        seen = np.any(rate[nodes] != 0, axis=1)
        if not np.allclose(rate[nodes][seen], new[seen], rtol=1e-12, atol=1e-15):
            raise CaseError("--wrt", "elastic_axis", f"surfaces whose stations at a shared node "
                            f"move alike (node {int(nodes[seen][0])} of {surf.name})")  # fmt: skip
        rate[nodes] = new
    return rate


def mass_parts(Ms: NDArray) -> tuple[float, NDArray, NDArray]:
    """(m, xi, J_cg) of a 6x6 section mass [[m I, -m xi^], [m xi^, J - m xi^ xi^]]."""
    m = float(Ms[0, 0].real)
    if m <= 0:
        return m, np.zeros(3), Ms[3:, 3:]
    X = Ms[3:, :3] / m
    return m, np.array([X[2, 1], X[0, 2], X[1, 0]]), Ms[3:, 3:] + m * X @ X


def section_mass(m: float, xi: NDArray, J: NDArray) -> NDArray:
    """parts.sectional_mass for a complex offset: [[m I, -m xi^], [m xi^, J - m xi^ xi^]]."""
    X = skew(np.asarray(xi))
    return np.block([[m * np.eye(3), -m * X], [m * X, J - m * X @ X]])


def turned_frame(F: NDArray, d_A: NDArray) -> NDArray:
    """The triad F turned by the least rotation taking e1 onto d_A (Rodrigues, I + K + K^2 /
    (1 + c), K = [e1 x t], analytic in a complex d_A)."""
    t = d_A / np.sqrt(d_A @ d_A)
    e1 = F[:, 0]
    K = skew(np.cross(e1, t))
    return (np.eye(3) + K + K @ K / (1.0 + e1 @ t)) @ F


def moved_sections(aircraft: Aircraft, elements, shift: NDArray):
    """(node positions, frames, section masses) of the structure with its nodes moved by
    ``shift`` (N, 3; real or complex): the frames of ``elements`` turned with the line, each
    section's centre of mass kept in A across the section (its offset along the beam kept: the
    same line of mass), m and the inertia about the cg kept (sensitivity._moved_axis's model)."""
    st = aircraft.structure
    pos = st.node_pos_A + shift
    frames = st.frame_B.astype(shift.dtype)
    Ms = st.mass.astype(shift.dtype)
    for e in elements:
        n1, n2 = st.elements[e]
        frames[e] = turned_frame(st.frame_B[e], pos[n2] - pos[n1])
        m, xi, J = mass_parts(st.mass[e])
        if m > 0:
            cg_B = frames[e].T @ (st.frame_B[e] @ xi - 0.5 * (shift[n1] + shift[n2]))
            cg_B[0] = xi[0]  # along the beam: the same line of mass (its offset there kept)
            Ms[e] = section_mass(m, cg_B, J)
    return pos, frames, Ms


def axis_structure_rates(
    aircraft: Aircraft, elements: tuple[int, ...], rate: NDArray
) -> tuple[sp.csr_matrix, sp.csr_matrix]:
    """(dK/dx, dM/dx) (6N, 6N) about the undeformed structure: the imaginary parts of the
    element tangents and masses (and lumped-mass blocks) on the geometry moved by i h rate."""
    st = aircraft.structure
    h = CS_STEP
    shift = 1j * h * rate
    pos, frames, Ms = moved_sections(aircraft, elements, shift)
    e = np.asarray(elements, dtype=int)  # every element touching a moved node is the beam's
    n1, n2 = st.elements[e, 0], st.elements[e, 1]
    d = pos[n2] - pos[n1]
    L = np.sqrt(np.einsum("ei,ei->e", d, d))
    eye = np.broadcast_to(np.eye(3), (len(e), 3, 3))
    S = st.stiffness[e].astype(complex)
    Ke = element_tangent(pos[n1], pos[n2], eye, eye, frames[e], L, S).imag / h
    Me = element_mass(eye, eye, frames[e], L, Ms[e]).imag / h
    dofs = element_dofs(st)[e]
    dK = add_matrix(dofs, st.n_dof, Ke)
    dM = add_matrix(dofs, st.n_dof, Me)
    blocks = {}
    for lm in st.lumped_masses:
        k = int(lm.node)
        if np.any(rate[k]):  # the point mass stays in A: its offset from the node falls by shift
            off = np.asarray(lm.offset_A, float) - shift[k]
            b = section_mass(lm.mass, off, np.asarray(lm.inertia_A, float)).imag / h
            blocks[k] = blocks.get(k, 0.0) + b
    return dK.tocsr(), (dM + node_blocks(st.n_dof, blocks)).tocsr()


def node_blocks(n: int, blocks: dict[int, NDArray]) -> sp.csr_matrix:
    """The (n, n) sparse sum of 6x6 blocks on the nodes' own DOFs."""
    if not blocks:
        return sp.csr_matrix((n, n))
    rows, cols, vals = [], [], []
    for node, b in blocks.items():
        rr, cc = np.meshgrid(6 * node + np.arange(6), 6 * node + np.arange(6), indexing="ij")
        rows.append(rr.ravel())
        cols.append(cc.ravel())
        vals.append(np.asarray(b).ravel())
    data = (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols)))
    return sp.csr_matrix(data, shape=(n, n))


def transfer_rate(rate: NDArray) -> sp.csr_matrix:
    """D (6N, 6N): the lattice motion of q at x + dx is that of q + dx D q at x; block [s_k x]
    at (u_k, theta_k) (a rotation about the moved node translates the fixed chord by s x theta)."""
    n = 2 * rate.size  # 6N
    blocks = {}
    for k in np.nonzero(np.any(rate != 0, axis=1))[0]:
        b = np.zeros((6, 6))
        b[:3, 3:] = skew(rate[k])
        blocks[int(k)] = b
    return node_blocks(n, blocks)


def reference_arm_rate(rate: NDArray, loads: NDArray) -> sp.csr_matrix:
    """G (6N, 6N): d/dx of the arms' turning under reference nodal forces F_k (``loads`` 6N, the
    transferred reference loads): the moment arm at node k falls by dx s_k, so
    d((R (-s_k)) x F_k) / d theta = -[F_k x][s_k x] on (theta_k, theta_k)."""
    F = np.asarray(loads, float).reshape(-1, 6)[:, :3]
    blocks = {}
    for k in np.nonzero(np.any(rate != 0, axis=1))[0]:
        b = np.zeros((6, 6))
        b[3:, 3:] = -skew(F[k]) @ skew(rate[k])
        blocks[int(k)] = b
    return node_blocks(rate.size * 2, blocks)


def aero_stiffness_rate(
    K_a: NDArray, D: sp.csr_matrix, free: NDArray, G: sp.csr_matrix | None = None
) -> NDArray:
    """dK_a/dx (6N, n_free) = D^T K_a + K_a D_ff (+ G[:, free] where the reference lifts)."""
    out = np.asarray(D.T @ K_a) + np.asarray(K_a @ D[free][:, free].toarray())
    if G is not None:
        out = out + G[:, free].toarray()
    return out


def generalised_transfer_rate(
    model, aircraft: Aircraft, rate: NDArray, z: complex, wake_chords: float
) -> NDArray:
    """dH(z)/dx (n, n) of the coupled model's generalised aerodynamic transfer H = Z^T Hh(z) Z,
    Z = T_f^T Phi (bilinear in Z; the lattice and so Hh fixed), dZ = T_f^T D Phi. Full order
    (Phi selects the free DOFs, D Phi = Phi D_g): H D_g + D_g^T H, no new model. Frozen modes:
    the model on the basis [Phi, D Phi], dH its off-diagonal blocks (one model build)."""
    from flexwing.linear.assemble import coupled_model

    Phi, D = model.beam.Phi, transfer_rate(rate)
    arms = _reference_arms(model, aircraft, rate) if model.uvlm.loaded else None
    if not model.beam.modal:
        Dg = np.asarray(Phi.T @ (D @ Phi))
        H = model.aero_transfer(z)
        if arms is None:
            return H @ Dg + Dg.T @ H
        KtP, G = arms  # the arms' turning is linear in the arm, not bilinear in Z
        return (H - KtP) @ Dg + Dg.T @ (H - KtP) + G
    if arms is not None:
        raise CaseError("--wrt", "elastic_axis", "the full-order model (no --n-modes) for "
                        "flutter_speed about a lifting reference")  # fmt: skip
    n = Phi.shape[1]
    both = np.hstack([Phi, np.asarray(D @ Phi)])
    basis = dataclasses.replace(model.beam, Phi=both, names=[f"q{j}" for j in range(2 * n)])
    aug = coupled_model(aircraft, None, wake_chords, model.alpha, basis=basis)
    H = aug.aero_transfer(z)
    return H[:n, n:] + H[n:, :n]


def _reference_arms(model, aircraft: Aircraft, rate: NDArray) -> tuple[NDArray, NDArray]:
    """(Phi^T K_t Phi, Phi^T G Phi) of a lifting reference: the arms' turning under the lattice
    forces f0 (linear/assemble.transfer_stiffness, per unit rho V^2) and its rate, G of the
    nodal forces T_f f0 (``reference_arm_rate``)."""
    from flexwing.aero.mapping import aircraft_maps, transfer_matrix
    from flexwing.linear.assemble import transfer_stiffness

    state, f0, Phi = model.state, model.uvlm.f0, model.beam.Phi
    T_f = sp.hstack([transfer_matrix(m, state) for m in aircraft_maps(aircraft)], format="csr")
    G = reference_arm_rate(rate, T_f @ f0)
    Kt = transfer_stiffness(aircraft, state, f0)
    return np.asarray(Phi.T @ (Kt @ Phi)), np.asarray(Phi.T @ (G @ Phi))
