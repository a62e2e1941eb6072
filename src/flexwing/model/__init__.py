"""Case model: the Aircraft and its parts, builders from property tables, validation."""

from flexwing.model.parts import (
    Aircraft,
    Beam,
    ControlSurface,
    LiftingSurface,
    LumpedMass,
    NodalLoad,
    Structure,
    beam_from_table,
    build_structure,
    element_frames,
    sectional_mass,
    sectional_stiffness,
    skew,
)

__all__ = [
    "Aircraft",
    "Beam",
    "ControlSurface",
    "LiftingSurface",
    "LumpedMass",
    "NodalLoad",
    "Structure",
    "beam_from_table",
    "build_structure",
    "element_frames",
    "sectional_mass",
    "sectional_stiffness",
    "skew",
]
