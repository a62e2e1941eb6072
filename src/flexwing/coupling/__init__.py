"""flexwing.coupling: beam <-> lattice transfer, static aeroelastic equilibrium, trim and the
dynamic aeroelastic simulation."""

from flexwing.aero.mapping import SurfaceMap, aircraft_maps, surface_map, transfer_loads
from flexwing.coupling.dynamic import AeroelasticHistory, simulate_aeroelastic
from flexwing.coupling.static import Flow, StaticAeroelasticResult, aero_loads, static_aeroelastic
from flexwing.coupling.trim import TrimResult, trim

__all__ = [
    "AeroelasticHistory",
    "Flow",
    "StaticAeroelasticResult",
    "SurfaceMap",
    "TrimResult",
    "aero_loads",
    "aircraft_maps",
    "simulate_aeroelastic",
    "static_aeroelastic",
    "surface_map",
    "transfer_loads",
    "trim",
]
