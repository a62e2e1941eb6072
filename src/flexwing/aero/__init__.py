"""Aerodynamics: vortex-ring lattices on the beam, steady VLM and the unsteady UVLM stepper.

Steady:   ``steady_rigid(grids, speed, alpha)``, ``rigid_steady_analysis(aircraft, V, alpha_deg)``.
Unsteady: ``UVLM(grids, flow, dt=None, options=UVLMOptions(...))`` with ``initial_state()`` and
          ``step(state, grids_at_k_plus_1, t)`` -> (state, AeroLoads).
Lattices: ``surface_grid(surface, node_pos0_A, pos_A, R, vel_A, omega_A)`` on the (deformed)
          beam, ``aircraft_grids(aircraft, ...)``, ``rectangular_wing(span, chord, m, n)``.
Flows:    ``free_stream``, ``sharp_edged_gust``, ``one_minus_cosine_gust``, ``UserGust``.
"""

from flexwing.aero.forces import AeroLoads, trefftz_drag, wind_axes
from flexwing.aero.gust import (
    UniformFlow,
    UserGust,
    free_stream,
    one_minus_cosine_gust,
    sharp_edged_gust,
)
from flexwing.aero.lattice import SurfaceGrid, aircraft_grids, rectangular_wing, surface_grid
from flexwing.aero.steady import SteadyResult, rigid_steady_analysis, steady_rigid
from flexwing.aero.unsteady import UVLM, UVLMOptions, UVLMState

__all__ = [
    "UVLM",
    "AeroLoads",
    "SteadyResult",
    "SurfaceGrid",
    "UVLMOptions",
    "UVLMState",
    "UniformFlow",
    "UserGust",
    "aircraft_grids",
    "free_stream",
    "one_minus_cosine_gust",
    "rectangular_wing",
    "rigid_steady_analysis",
    "sharp_edged_gust",
    "steady_rigid",
    "surface_grid",
    "trefftz_drag",
    "wind_axes",
]
