"""Checks that a vortex-lattice result lies inside what the lattice represents: linear
potential flow with the wake leaving the trailing edge, that is attached flow. Thin aerofoils
stall between 12 and 16 deg (Abbott & von Doenhoff 1959, ch. 7), so a station whose incidence
(free stream on the local chord line, twist, deformation and flap deflection included) exceeds
ATTACHED_FLOW_LIMIT_DEG = 15 deg is outside the model. The beam's check is structure.validity;
``aeroelastic_warnings`` gives both for a static aeroelastic equilibrium. Nothing is refused.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from flexwing.aero.gust import free_stream_A
from flexwing.structure.validity import beam_strain_warnings

ATTACHED_FLOW_LIMIT_DEG = 15.0  # VLM: attached flow, below the stall of thin aerofoils


def station_incidence_deg(grid, V_inf_A: ArrayLike) -> NDArray[np.float64]:
    """Incidence (deg) of the free stream on the chord line (leading to trailing edge) of each
    spanwise station of a lattice: atan2(-c.L, c.D) with D, L the drag and lift directions."""
    from flexwing.aero.forces import wind_axes

    D, _, L = wind_axes(V_inf_A)
    chord = grid.zeta_A[-1] - grid.zeta_A[0]  # (N+1, 3)
    return np.degrees(np.arctan2(-(chord @ L), chord @ D))


def incidence_warnings(
    grids: Sequence, V_inf_A: ArrayLike, limit_deg: float = ATTACHED_FLOW_LIMIT_DEG
) -> list[str]:
    """One warning per lifting surface with a station beyond the attached-flow limit."""
    out = []
    for grid in grids:
        inc = station_incidence_deg(grid, V_inf_A)
        j = int(np.argmax(np.abs(inc)))
        if not abs(inc[j]) <= limit_deg:
            out.append(
                f"incidence {inc[j]:.1f} deg at station {j} of surface {grid.name!r} exceeds "
                f"the attached-flow limit {limit_deg:g} deg of the vortex lattice (no stall, "
                "no separation): lift and loads there are not physical"
            )
    return out


def aeroelastic_warnings(aircraft, state, alpha_rad: float, deflections=None) -> list[str]:
    """Beam strains and station incidences of a static aeroelastic equilibrium."""
    from flexwing.aero.lattice import aircraft_grids

    grids = aircraft_grids(aircraft, state.pos_A, state.R, deflections=deflections)
    return beam_strain_warnings(aircraft.structure, state) + incidence_warnings(
        grids, free_stream_A(alpha_rad)
    )
