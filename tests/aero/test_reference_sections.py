"""The reference sections of a lattice (aero/lattice.py) are computed once per frozen surface,
reference nodes and deflections (issue 19: a trimmed study asked for them 7,000 times), and a
changed surface, node set or deflection gets its own."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from flexwing.aero import lattice
from flexwing.model.parts import ControlSurface, LiftingSurface


def _surface() -> LiftingSurface:
    n = 5
    flap = ControlSurface(name="flap", stations=(2, 4), hinge_chord=0.75)
    return LiftingSurface(name="wing", nodes=np.arange(n), chord=np.full(n, 1.0),
                          elastic_axis=np.full(n, 0.25), m_chordwise=4,
                          control_surfaces=(flap,))  # fmt: skip


def _nodes(span: float = 4.0):
    y = np.linspace(0.0, span, 5)
    return np.stack([np.zeros_like(y), y, np.zeros_like(y)], axis=1)


def test_the_same_surface_reuses_its_read_only_sections():
    s, p0 = _surface(), _nodes()
    a = lattice.section_offsets(s, p0)
    assert lattice.section_offsets(s, p0.copy()) is a  # equal nodes: the kept sections
    with pytest.raises(ValueError):
        a[0, 0, 0] = 1.0  # shared: read-only


def test_changed_surface_nodes_or_deflection_get_their_own_sections():
    s, p0 = _surface(), _nodes()
    a = lattice.section_offsets(s, p0)
    wider = dataclasses.replace(s, chord=np.full(5, 2.0))
    assert np.allclose(lattice.section_offsets(wider, p0), 2.0 * a)
    turned = lattice.section_offsets(s, p0, {"flap": 0.1})
    assert not np.allclose(turned, a)
    assert np.array_equal(turned, lattice._section_offsets(s, p0, {"flap": 0.1}))
    swept = p0 + np.outer(np.linspace(0.0, 2.0, 5), [1.0, 0.0, 0.0])  # the hinge axis turns
    fresh = lattice._section_offsets(s, swept, {"flap": 0.1})
    assert not np.allclose(fresh, turned)
    assert np.array_equal(lattice.section_offsets(s, swept, {"flap": 0.1}), fresh)
    g = lattice.surface_grid(s, p0)
    assert g.area == pytest.approx(4.0)  # the kept planform area: chord 1 x span 4
