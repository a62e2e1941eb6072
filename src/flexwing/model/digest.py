"""A run's physics as one digest: what a resumed run must share with its checkpoint.

A checkpoint written by one case and resumed with another (a stiffness changed by ``--set``, a
different load) would march on from the old state with the new physics, and its history would
mix two structures without a word. The digest covers the case's structure and surfaces (every
array by dtype, shape and bytes, every number by its ``repr``) and the run's time functions (a
load or control history by its values at the first SAMPLES steps: a function has no content to
hash); names, descriptions and the case's build parameters are left out."""

from __future__ import annotations

import dataclasses
import hashlib
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

SAMPLES = 256  # steps at which a time function is evaluated for the digest
SKIPPED = frozenset({"name", "description", "parameters"})  # fields that are not physics


def physics_digest(*parts: Any) -> str:
    """A hex digest (16 characters) of ``parts``: dataclasses field by field (but SKIPPED),
    arrays, numbers, strings, mappings and sequences; anything else by its type's name."""
    h = hashlib.sha256()
    for part in parts:
        _feed(h, part)
    return h.hexdigest()[:16]


def sampled(f: Callable[[float], Any] | None, dt: float) -> list | None:
    """A time function's values f(k dt), k < SAMPLES (None for no function)."""
    if f is None:
        return None
    return [np.asarray(f(k * float(dt)), float).tolist() for k in range(SAMPLES)]


def _feed(h, x: Any) -> None:
    """Add ``x`` to hash ``h``, each kind tagged (so [1, 2] and (1, 2) and "12" differ)."""
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        h.update(f"<{type(x).__qualname__}".encode())
        for f in dataclasses.fields(x):
            if f.name not in SKIPPED:
                h.update(f.name.encode())
                _feed(h, getattr(x, f.name))
        h.update(b">")
    elif isinstance(x, np.ndarray):
        a = np.ascontiguousarray(x)
        h.update(f"a{a.dtype.str}{a.shape}".encode())
        h.update(a.tobytes())
    elif x is None or isinstance(x, (bool, int, float, complex, str, np.generic)):
        h.update(f"{type(x).__name__}:{x!r};".encode())
    elif isinstance(x, Mapping):
        h.update(b"{")
        for k in sorted(x, key=str):
            h.update(f"{k!s}=".encode())
            _feed(h, x[k])
        h.update(b"}")
    elif isinstance(x, (list, tuple)):
        h.update(b"[")
        for item in x:
            _feed(h, item)
        h.update(b"]")
    else:  # a function or another object: no content to hash (the callers sample functions)
        h.update(f"?{type(x).__qualname__};".encode())
