"""flexwing: aeroelasticity and flight dynamics of very flexible aircraft.

The Python API is the primary interface; the ``flexwing`` command is a thin layer over it::

    import flexwing
    wing = flexwing.cases.ricketts_doggett(sweep_deg=-15)
    modes = flexwing.modal(wing, n_modes=6)
"""

from __future__ import annotations

from flexwing import cases
from flexwing.cases import get_case
from flexwing.errors import CaseError, ConvergenceError, FlexwingError
from flexwing.model.parts import Aircraft, Structure
from flexwing.structure.modal import ModalResult, modal_analysis
from flexwing.structure.static import StaticResult, solve_static

__version__ = "0.1.0"


def _structure(model: Aircraft | Structure) -> Structure:
    return model.structure if isinstance(model, Aircraft) else model


def modal(model: Aircraft | Structure, n_modes: int = 10, state=None) -> ModalResult:
    """Natural modes of an aircraft or structure (see ``structure.modal.modal_analysis``)."""
    return modal_analysis(_structure(model), state=state, n_modes=n_modes)


def static(model: Aircraft | Structure, **options) -> StaticResult:
    """Nonlinear static equilibrium under the case's loads (see ``structure.static``)."""
    return solve_static(_structure(model), **options)


__all__ = [
    "Aircraft",
    "CaseError",
    "ConvergenceError",
    "FlexwingError",
    "ModalResult",
    "StaticResult",
    "Structure",
    "cases",
    "get_case",
    "modal",
    "static",
]
