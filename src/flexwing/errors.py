"""Errors that flexwing raises on purpose: bad input and solvers that do not converge."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any


class FlexwingError(Exception):
    """Base class of every error flexwing raises on purpose."""


class CaseError(FlexwingError, ValueError):
    """A case description is malformed: names the field, the value found and what was expected."""

    def __init__(self, field: str, value: Any, expected: str):
        self.field = field
        self.value = value
        self.expected = expected
        shown = repr(value)
        if len(shown) > 120:
            shown = shown[:117] + "..."
        super().__init__(f"{field}: got {shown}; expected {expected}")


class ConvergenceError(FlexwingError, RuntimeError):
    """An iterative solver stopped without meeting its tolerance; carries its residual history."""

    def __init__(self, message: str, residual_history: Sequence[float] = (), **diagnostics: Any):
        self.residual_history = list(residual_history)
        self.diagnostics = diagnostics
        tail = ", ".join(f"{r:.3e}" for r in self.residual_history[-8:])
        text = message
        if self.residual_history:
            text += f" (last residuals: {tail})"
        super().__init__(text)
