"""flexwing.coupling: beam <-> lattice transfer and the static aeroelastic equilibrium."""

from flexwing.coupling.mapping import SurfaceMap, aircraft_maps, surface_map, transfer_loads
from flexwing.coupling.static import Flow, StaticAeroelasticResult, aero_loads, static_aeroelastic

__all__ = [
    "Flow",
    "StaticAeroelasticResult",
    "SurfaceMap",
    "aero_loads",
    "aircraft_maps",
    "static_aeroelastic",
    "surface_map",
    "transfer_loads",
]
