"""The sparse load transfer T_f (aero/mapping.py ``transfer_matrix``) and the coupling
matrices Z = T_s Phi, Phi^T T_f (linear/assemble.py) against the column-by-column construction
from ``transfer_loads`` of unit lattice forces and ``grid_velocities`` of every column of Phi
(the construction they replace), to 1e-12 of the largest entry: on the Ricketts & Doggett wing
and on the SFW deformed (rotated sections) with its elevons deflected."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
import scipy.sparse as sp

from flexwing.aero.mapping import (
    aircraft_maps,
    grid_velocities,
    transfer_loads,
    transfer_matrix,
)
from flexwing.cases import get_case, ricketts_doggett
from flexwing.linear.assemble import coupling_matrices
from flexwing.linear.beam import linear_beam
from flexwing.structure.assembly import reference_state

RTOL = 1e-12


def _reference_coupling(aircraft, state, Phi, deflections=None):
    """(T_f, Z, Phi^T T_f) one unit force and one column of Phi at a time (the old build)."""
    maps = aircraft_maps(aircraft, deflections)
    Z = np.concatenate(
        [
            np.stack([grid_velocities(m, state, Phi[:, j]).ravel() for j in range(Phi.shape[1])], 1)
            for m in maps
        ]
    )
    cols = []
    for m in maps:
        npts = m.shape[0] * m.shape[1]
        unit = np.zeros((npts, 3))
        block = np.empty((Phi.shape[0], 3 * npts))
        for c in range(3 * npts):
            unit.flat[c] = 1.0
            block[:, c] = transfer_loads(m, state, unit.reshape(*m.shape, 3))
            unit.flat[c] = 0.0
        cols.append(block)
    T_f = np.concatenate(cols, axis=1)
    return T_f, Z, Phi.T @ T_f


def _close(a, b) -> bool:
    return np.abs(a - b).max() <= RTOL * np.abs(b).max()


def _rd():
    ac = ricketts_doggett(-15.0, n_elements=6, m_chordwise=4)
    st = reference_state(ac.structure)
    return ac, st, None


def _sfw_deflected():
    ac = get_case("sfw", {"n_elements": 10, "m_chordwise": 4})
    st0 = reference_state(ac.structure)
    dq = 0.05 * np.random.default_rng(3).normal(size=ac.structure.n_dof)
    names = [c.name for s in ac.surfaces for c in s.control_surfaces]
    return ac, st0.updated(dq), {n: 0.05 * (i + 1) for i, n in enumerate(names)}


@pytest.mark.parametrize("case", [_rd, _sfw_deflected], ids=["rd", "sfw-deformed-deflected"])
def test_coupling_matrices_match_column_by_column(case):
    ac, st, defl = case()
    assert defl is None or np.abs(st.R - np.eye(3)).max() > 0.01  # rotated sections
    Phi = linear_beam(ac.structure, n_modes=8).Phi  # any basis: the maps are at ``st``
    T_ref, Z_ref, TfPhi_ref = _reference_coupling(ac, st, Phi, defl)
    maps = aircraft_maps(ac, defl)
    T_f = sp.hstack([transfer_matrix(m, st) for m in maps]).toarray()
    assert _close(T_f, T_ref)
    uv = SimpleNamespace(n_points=sum(m.shape[0] * m.shape[1] for m in maps))
    Z, TfPhi = coupling_matrices(ac, st, Phi, uv, defl)
    assert _close(Z, Z_ref)
    assert _close(TfPhi, TfPhi_ref)
    assert _close(T_f.T @ Phi, Z_ref)  # T_s = T_f^T to round-off (work conjugate)
