"""examples/tailor_rd_thickness.py: the group ratios (--groups) and their gradient."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "examples" / "tailor_rd_thickness.py"


@pytest.fixture(scope="module")
def tailor():
    spec = importlib.util.spec_from_file_location("tailor_rd_thickness", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_groups_are_contiguous_runs_of_the_span_root_first(tailor):
    group = tailor.contiguous_groups(20, 6)
    assert group.tolist() == sorted(group.tolist()) and set(group.tolist()) == set(range(6))
    assert np.ptp(np.bincount(group)) <= 1  # np.array_split: sizes differ by at most one
    assert tailor.contiguous_groups(6, 6).tolist() == list(range(6))  # one ratio per element


def test_group_gradient_is_the_sum_over_its_elements(tailor):
    c = np.arange(1.0, 8.0)
    f = tailor.Grouped(lambda tau: (float(c @ tau**2), 2 * c * tau), tailor.contiguous_groups(7, 3))
    x = np.array([0.9, 1.1, 1.2])
    value, g = f(x)
    tau = x[[0, 0, 0, 1, 1, 2, 2]]
    assert value == pytest.approx(c @ tau**2)
    np.testing.assert_allclose(g, [2 * x[0] * 6, 2 * x[1] * 9, 2 * x[2] * 13])


def test_grouped_onset_gradient_is_the_central_difference(tailor):
    """Two groups of the 6 x 4 test mesh: dV_F/dx against a central difference of the
    Newton-solved onsets (solved to 1e-12; step 1e-4, so the O(h^2) error is ~1e-8)."""
    from flexwing.cases import get_case

    base = get_case("ricketts-doggett", {"n_elements": 6, "m_chordwise": 4})
    onset = tailor.Grouped(tailor.Onset(base, base.rho, 5.0), tailor.contiguous_groups(6, 2))
    x, h = np.array([1.05, 0.95]), 1e-4
    _, g = onset(x)
    fd = [(onset(x + h * e)[0] - onset(x - h * e)[0]) / (2 * h) for e in np.eye(2)]
    np.testing.assert_allclose(g, fd, rtol=1e-5)
