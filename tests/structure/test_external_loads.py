"""One external-load evaluation (structure/static.py ``external_loads``) for the static solution
and the moving-frame step (structure/body_frame.py ``_Problem.external``)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import scipy.sparse as sp
from tests.structure.test_dynamic import small_cantilever

from flexwing.structure.assembly import free_dofs, nodal_loads, reference_state
from flexwing.structure.body_frame import make_frame_problem
from flexwing.structure.static import external_loads


class _Loads:
    """A time load model (f, K) with a ``forces`` of its own (no tangent)."""

    def __init__(self, n: int):
        self.f = np.linspace(0.0, 1.0, n)
        self.K = sp.identity(n, format="csr")
        self.forces_calls = 0

    def __call__(self, t, state):
        return t * self.f, self.K

    def forces(self, t, state):
        self.forces_calls += 1
        return t * self.f


def test_static_and_frame_loads_are_one_evaluation():
    s = small_cantilever()
    st = reference_state(s)
    f0, K0 = nodal_loads(s, st)
    loads = _Loads(s.n_dof)
    prob = make_frame_problem(s, free_dofs(s), 0.0, loads, load_history=lambda t: 0.25 * t)
    f, K = prob.external(2.0, st)  # the case's loads times 0.25 t = 0.5, plus the model's
    fs, Ks = external_loads(s, st, lambda eta: loads(2.0, eta), scale=0.5)
    assert np.array_equal(f, 0.5 * f0 + 2.0 * loads.f) and np.array_equal(fs, f)
    assert np.array_equal(K.toarray(), (0.5 * K0 + loads.K).toarray())
    assert np.array_equal(Ks.toarray(), K.toarray())
    f, K = prob.external(2.0, st, tangent=False)  # the model's forces alone, no tangent
    assert loads.forces_calls == 1 and np.array_equal(f, 0.5 * f0 + 2.0 * loads.f)


def test_no_loads_give_a_zero_tangent_or_none():
    s = replace(small_cantilever(), loads=())
    st = reference_state(s)
    f, K = external_loads(s, st)
    assert not f.any() and K.shape == (s.n_dof, s.n_dof) and K.nnz == 0
    assert external_loads(s, st, tangent=False)[1] is None
