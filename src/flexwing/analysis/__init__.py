"""flexwing.analysis: stability and divergence analyses over the same model."""

from flexwing.analysis.divergence import (
    DivergenceResult,
    LinearDivergence,
    aero_stiffness,
    divergence,
    linear_divergence,
    southwell_fit,
)

__all__ = [
    "DivergenceResult",
    "LinearDivergence",
    "aero_stiffness",
    "divergence",
    "linear_divergence",
    "southwell_fit",
]
