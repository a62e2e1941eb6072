"""Result values as strict JSON, which has no NaN or infinity: the one spelling of "not a
number" as null, for every result's JSON (analysis, the sweep's points, the command line)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np


def finite_or_null(value: Any) -> Any:
    """``value`` with every NaN or infinite float (in nested dicts and lists too) as None."""
    if isinstance(value, float | np.floating):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: finite_or_null(v) for k, v in value.items()}
    if isinstance(value, list):
        return [finite_or_null(v) for v in value]
    return value
