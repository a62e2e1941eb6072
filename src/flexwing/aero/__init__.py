"""Aerodynamics: vortex-ring lattices on the beam, steady VLM and the unsteady UVLM stepper."""

from flexwing.aero.lattice import SurfaceGrid, aircraft_grids, rectangular_wing, surface_grid
from flexwing.aero.steady import SteadyResult, rigid_steady_analysis, steady_rigid

__all__ = [
    "SteadyResult",
    "SurfaceGrid",
    "aircraft_grids",
    "rectangular_wing",
    "rigid_steady_analysis",
    "steady_rigid",
    "surface_grid",
]
