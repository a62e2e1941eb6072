"""linear_beam's ``mass`` (the caller's mass matrix at the state) is the M of the projection on
all free DOFs, as of the projection on a ``basis``: not a keyword taken and left unread."""

from __future__ import annotations

import numpy as np

from flexwing.cases import get_case
from flexwing.linear.beam import linear_beam
from flexwing.structure.assembly import mass_matrix, reference_state


def test_the_given_mass_is_the_projected_mass_on_every_path():
    s = get_case("ricketts-doggett", {"n_elements": 4, "m_chordwise": 2}).structure
    state = reference_state(s)
    doubled = 2.0 * mass_matrix(s, state)
    full, full2 = (linear_beam(s, state, None, mass=m) for m in (None, doubled))
    np.testing.assert_array_equal(full2.M, 2.0 * full.M)  # scaling by 2 is exact
    basis = linear_beam(s, state, 4)
    on_basis = linear_beam(s, state, basis=basis, mass=doubled)
    np.testing.assert_allclose(on_basis.M, 2.0 * np.eye(4), atol=1e-12)  # unit modal masses
