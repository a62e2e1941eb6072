"""Rigid-body mass properties of a model: total mass, centre of gravity, inertia about the CoG.

Computed from the finite-element mass matrix itself, projected on the six rigid-body motions
Phi (translations and rotations about the origin of A): Phi^T M Phi = [[m I, -m c^], [m c^, J_O]],
so m, the centre of mass c and the inertia J_O about the origin are exactly those the dynamics
sees; J_cg = J_O + m c^ c^ (parallel axes).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from flexwing.model.parts import Aircraft, Structure, skew
from flexwing.structure.assembly import BeamState, mass_matrix, reference_state
from flexwing.structure.modal import rigid_body_modes

# frame A (x aft, y starboard, z up) -> flight-dynamics body axes (x fore, y starboard, z down)
C_FD_A = np.diag([-1.0, 1.0, -1.0])


@dataclass
class MassProperties:
    """Mass (kg), centre of gravity (m, frame A) and inertia tensor about it (kg m2, frame A)."""

    mass_kg: float
    cg_A: NDArray[np.float64]
    inertia_cg_A: NDArray[np.float64]
    cg_percent_root_chord: float | None = None  # aft of the nose apex, when a surface is given

    @property
    def inertia_cg_FD(self) -> NDArray[np.float64]:
        """Inertia about the CoG in flight-dynamics axes (x fore, y starboard, z down)."""
        return C_FD_A @ self.inertia_cg_A @ C_FD_A.T

    def to_dict(self) -> dict:
        J = self.inertia_cg_FD
        return {
            "mass_kg": self.mass_kg,
            "cg_A_m": self.cg_A.tolist(),
            "cg_percent_root_chord": self.cg_percent_root_chord,
            "I_roll_kgm2": float(J[0, 0]),
            "I_pitch_kgm2": float(J[1, 1]),
            "I_yaw_kgm2": float(J[2, 2]),
            "I_xz_kgm2": float(J[0, 2]),
            "inertia_cg_FD_kgm2": J.tolist(),
        }


def nose_apex_and_root_chord(aircraft: Aircraft) -> tuple[float, float]:
    """x of the most forward leading-edge point of the root stations (m) and the root chord."""
    best_x, chord = np.inf, 0.0
    pos = aircraft.structure.node_pos_A
    for s in aircraft.surfaces:
        node = int(np.asarray(s.nodes)[0])
        c = float(np.asarray(s.chord)[0])
        ea = float(np.asarray(s.elastic_axis)[0])
        d = np.array([1.0, 0.0, 0.0]) if s.chord_dir_A is None else np.asarray(s.chord_dir_A)
        d = np.atleast_2d(d)[0] / np.linalg.norm(np.atleast_2d(d)[0])
        x_le = pos[node, 0] - ea * c * d[0]
        if x_le < best_x:
            best_x, chord = x_le, c
    return best_x, chord


def mass_properties(model: Aircraft | Structure, state: BeamState | None = None) -> MassProperties:
    """Mass, CoG and inertia about the CoG of a model at a state (default: undeformed)."""
    structure = model.structure if isinstance(model, Aircraft) else model
    state = reference_state(structure) if state is None else state
    M = mass_matrix(structure, state)
    Phi = rigid_body_modes(structure, state)
    Mrr = Phi.T @ (M @ Phi)
    m = float(Mrr[0, 0])
    c = np.array([Mrr[5, 1], Mrr[3, 2], Mrr[4, 0]]) / m  # m c^ block in Mrr[3:, :3]
    J_O = 0.5 * (Mrr[3:, 3:] + Mrr[3:, 3:].T)
    C = skew(c)
    J_cg = J_O + m * C @ C
    pct = None
    if isinstance(model, Aircraft) and model.surfaces:
        apex, chord = nose_apex_and_root_chord(model)
        pct = 100.0 * (c[0] - apex) / chord
    return MassProperties(m, c, J_cg, pct)
