"""flexwing: aeroelasticity and flight dynamics of very flexible aircraft.

The Python API is the primary interface; the ``flexwing`` command is a thin layer over it::

    import flexwing
    wing = flexwing.cases.ricketts_doggett(sweep_deg=-15)
    modes = flexwing.modal(wing, n_modes=6)
"""

# ruff: noqa: E402 (flexwing's imports follow the thread defaults: those must precede numpy's)

from __future__ import annotations

import os
from collections.abc import MutableMapping

# Idle thread pools sleep instead of spinning (docs/performance.md, "Thread policy"): each
# default is set before numpy, scipy and numba load the libraries that read it, only where
# the user set neither it nor the variables named beside it (theirs win).
THREAD_WAIT_DEFAULTS = {
    # GNU libgomp (numba's omp layer, loaded at its first parallel call) and Intel OpenMP:
    # a worker spins ~10 ms after every parallel region by default, a core burnt
    "OMP_WAIT_POLICY": ("PASSIVE", ("GOMP_SPINCOUNT", "KMP_BLOCKTIME")),
    # OpenBLAS (numpy's and scipy's, read when each loads): a worker spins 2**28 cycles
    # (~0.1 s) after every threaded call by default; 2**4 cycles: it sleeps at once
    "OPENBLAS_THREAD_TIMEOUT": ("4", ()),
}


def set_thread_wait_defaults(environ: MutableMapping[str, str] = os.environ) -> dict[str, str]:
    """Set each of THREAD_WAIT_DEFAULTS in ``environ`` where neither it nor its alternatives
    are set; return what was set."""
    done = {}
    for name, (value, alternatives) in THREAD_WAIT_DEFAULTS.items():
        if name not in environ and not any(a in environ for a in alternatives):
            environ[name] = done[name] = value
    return done


set_thread_wait_defaults()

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
