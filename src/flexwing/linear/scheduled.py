"""A coupled linear model whose reference changes with speed: one CoupledModel per speed.

About a trimmed or statically deformed aircraft the equilibrium (shape, incidence, control
deflections, loads) depends on the flight speed, so the model of Eq. (9) is rebuilt at every
speed the analysis visits. All of them share one set of generalised coordinates (the beam basis
of the first), so that roots and eigenvectors can be followed from speed to speed; each model
keeps its own M, K (projected tangent at its equilibrium) and aerodynamics. Models are cached by
speed; the stability tools (analysis/stability.py, analysis/free_flight.py) use this object as
they use a CoupledModel.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from flexwing.linear.assemble import CoupledModel
from flexwing.linear.beam import LinearBeam
from flexwing.linear.statespace import DiscreteStateSpace


def array_bytes(obj, depth: int = 3) -> int:
    """Bytes of the numpy and sparse arrays a model holds (dataclass fields, ``depth`` deep)."""
    seen: set[int] = set()

    def walk(o, d: int) -> int:
        if id(o) in seen or d < 0:
            return 0
        seen.add(id(o))
        if isinstance(o, np.ndarray):
            return o.nbytes
        if sp.issparse(o):
            return sum(getattr(o, a).nbytes for a in ("data", "indices", "indptr") if hasattr(o, a))
        if isinstance(o, (list, tuple)):
            return sum(walk(x, d - 1) for x in o)
        if hasattr(o, "__dataclass_fields__"):
            return sum(walk(getattr(o, f, None), d - 1) for f in o.__dataclass_fields__)
        return 0

    return walk(obj, depth)


@dataclass
class ScheduledModel:
    """``build(V)`` returns the CoupledModel about the equilibrium at speed V (m/s); ``reference``
    is the model at the first speed (its beam is the shared basis), cached as the model at
    ``reference_speed`` when that is given. Keeps ``cache_size`` models."""

    build: Callable[[float], CoupledModel]
    reference: CoupledModel
    cache_size: int = 12
    _cache: OrderedDict = field(default_factory=OrderedDict, repr=False)
    references: dict = field(default_factory=dict, repr=False)  # V -> what build recorded
    reference_speed: float | None = None

    def __post_init__(self) -> None:
        if self.reference_speed is not None:  # build(reference_speed) is the reference itself
            self._cache[self._key(self.reference_speed)] = self.reference

    @staticmethod
    def _key(V: float) -> float:
        return round(float(V), 9)

    def at(self, V: float) -> CoupledModel:
        """The model about the equilibrium at speed V (built once, cached)."""
        key = self._key(V)
        if key in self._cache:
            self._cache.move_to_end(key)
            return self._cache[key]
        model = self.build(float(V))
        self._cache[key] = model
        while len(self._cache) > self.cache_size:
            self._cache.popitem(last=False)
        return model

    # the CoupledModel interface used by the stability analyses
    @property
    def beam(self) -> LinearBeam:
        return self.reference.beam

    @property
    def uvlm(self):
        return self.reference.uvlm

    @property
    def ds(self) -> float:
        return self.reference.ds

    @property
    def n(self) -> int:
        return self.reference.n

    @property
    def alpha(self) -> float:
        return self.reference.alpha

    def dt(self, V: float) -> float:
        """The time step of the model at V, ds(V) / V: a model about the equilibrium at V has its
        own wake panel length (the deformed lattice's), not the reference model's."""
        return self.at(V).ds / V

    def dynamic_matrices(self, zs: NDArray, V: float, rho: float) -> list[NDArray]:
        return self.at(V).dynamic_matrices(zs, V, rho)

    def dynamic_matrix(self, z: complex, V: float, rho: float) -> NDArray:
        return self.at(V).dynamic_matrix(z, V, rho)

    def state_space(self, V: float, rho: float = 1.0, **signals) -> DiscreteStateSpace:
        """The model about the equilibrium at V; ``signals``: controls / outputs as for
        CoupledModel.state_space."""
        return self.at(V).state_space(V, rho, **signals)
