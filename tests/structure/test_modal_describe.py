"""modal_analysis(describe=False) (issue 19): the same modes without the strain-energy split
(a quarter of a trimmed model's build, whose mode matching never reads it)."""

from __future__ import annotations

import numpy as np

from flexwing.cases.sfw import sfw
from flexwing.structure.modal import modal_analysis


def test_modes_without_descriptions_are_the_described_modes():
    s = sfw(0.25, n_elements=8, m_chordwise=2).structure
    full, bare = modal_analysis(s, n_modes=4), modal_analysis(s, n_modes=4, describe=False)
    assert np.array_equal(full.shapes, bare.shapes)
    assert np.array_equal(full.frequencies_hz, bare.frequencies_hz)
    assert len(full.descriptions) == full.shapes.shape[1]
    assert bare.descriptions == [] and bare.kinds == [] and bare.energy_fractions == []
