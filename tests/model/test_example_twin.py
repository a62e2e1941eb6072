"""examples/ricketts_doggett.toml is the twin of the built-in Ricketts & Doggett case."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from flexwing.model.casefile import load_case

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "ricketts_doggett.toml"

try:
    from flexwing.cases.ricketts_doggett import ricketts_doggett
except ImportError:  # the built-in case is not there yet
    ricketts_doggett = None


def assert_close(actual, desired, rtol=1e-12):
    actual, desired = np.asarray(actual, dtype=float), np.asarray(desired, dtype=float)
    assert actual.shape == desired.shape
    scale = max(float(np.abs(desired).max()), 1e-300)
    np.testing.assert_allclose(actual, desired, rtol=rtol, atol=rtol * scale)


def test_example_loads():
    ac = load_case(EXAMPLE)
    assert ac.structure.n_nodes == 21 and ac.structure.clamped_nodes == (0,)
    assert len(ac.surfaces) == 1 and ac.surfaces[0].mirror


@pytest.mark.skipif(ricketts_doggett is None, reason="flexwing.cases.ricketts_doggett missing")
def test_example_matches_the_builtin_case():
    toml = load_case(EXAMPLE)
    builtin = ricketts_doggett(sweep_deg=0.0, n_elements=20)
    a, b = toml.structure, builtin.structure
    assert_close(a.node_pos_A, b.node_pos_A)
    np.testing.assert_array_equal(a.elements, b.elements)
    assert_close(a.stiffness, b.stiffness)
    # the diagonal terms one by one: the largest (EA) would hide GJ and EI2 in a global scale
    for i in range(6):
        assert_close(a.stiffness[:, i, i], b.stiffness[:, i, i])
        assert_close(a.mass[:, i, i], b.mass[:, i, i])
    assert_close(a.mass, b.mass)
    assert_close(a.frame_B, b.frame_B)
    assert a.clamped_nodes == b.clamped_nodes
    assert a.lumped_masses == b.lumped_masses == ()
    (sa,), (sb,) = toml.surfaces, builtin.surfaces
    np.testing.assert_array_equal(sa.nodes, sb.nodes)
    assert_close(sa.chord, sb.chord)
    assert_close(sa.elastic_axis, sb.elastic_axis)
    assert_close(sa.chord_dir_A, sb.chord_dir_A)
    assert (sa.m_chordwise, sa.n_span_per_element, sa.mirror, sa.chordwise_spacing) == (
        sb.m_chordwise,
        sb.n_span_per_element,
        sb.mirror,
        sb.chordwise_spacing,
    )
