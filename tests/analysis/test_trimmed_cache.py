"""A trimmed study keeps the model of every speed it visits (analysis/trimmed.py): its sweeps
pass the speed grid more than once, and with 12 models kept the SFW study rebuilt 119 of 191."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from flexwing.analysis import trimmed
from flexwing.linear.scheduled import array_bytes


@dataclass
class _Model:
    a: np.ndarray
    s: sp.csr_matrix
    inner: object = None


def test_cache_holds_every_speed_within_the_memory_budget(monkeypatch):
    m = _Model(np.zeros(1000), sp.identity(10, format="csr"), _Model(np.zeros(10), None))
    assert array_bytes(m) == 8000 + 80 + 10 * 8 + 10 * 4 + 11 * 4  # arrays, nested, CSR parts
    assert trimmed._cache_size(m, 60) == 60 + 24
    monkeypatch.setattr(trimmed, "MODEL_CACHE_BYTES", 30 * array_bytes(m))
    assert trimmed._cache_size(m, 60) == 30  # capped by memory
    monkeypatch.setattr(trimmed, "MODEL_CACHE_BYTES", 1.0)
    assert trimmed._cache_size(m, 60) == 12  # never below the old default
