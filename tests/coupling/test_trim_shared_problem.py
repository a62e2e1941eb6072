"""A study's trims share one trim problem (coupling.trim ``problem=``): the same trims as each
building its own, and a problem of another case is refused, not used."""

import dataclasses

import numpy as np
import pytest

from flexwing.cases.sfw import sfw
from flexwing.coupling.trim import start_aero_stiffness, trim_problem, trim_sweep
from flexwing.model.parts import LumpedMass


@pytest.fixture(scope="module")
def coarse_sfw():
    return sfw(n_elements=10, m_chordwise=4)


def test_trim_sweep_with_a_shared_problem_is_the_same_trim(coarse_sfw):
    ac = coarse_sfw
    start = trim_sweep(ac, [40.0], rigid_lift=False)[0]
    alone = trim_sweep(ac, [42.0, 44.0], start=start, rigid_lift=False)
    p = trim_problem(ac, None, 0)
    shared = trim_sweep(ac, [42.0, 44.0], start=start, rigid_lift=False, problem=p)
    again = trim_sweep(ac, [42.0, 44.0], start=start, rigid_lift=False, problem=p)
    for a, b, c in zip(alone, shared, again, strict=True):  # the same arithmetic: bitwise
        assert (a.alpha_deg, a.elevon_deg, a.thrust_N) == (b.alpha_deg, b.elevon_deg, b.thrust_N)
        assert (b.alpha_deg, b.elevon_deg, b.thrust_N) == (c.alpha_deg, c.elevon_deg, c.thrust_N)
        assert np.array_equal(a.equilibrium.state.pos_A, b.equilibrium.state.pos_A)


def test_a_problem_of_another_case_is_refused(coarse_sfw):
    """The shared problem could go stale: another aircraft (here heavier), another reference
    node or other elevons than it was built for must not be trimmed with it."""
    ac = coarse_sfw
    p = trim_problem(ac, None, 0)
    s = ac.structure
    extra = (LumpedMass(0, 5.0),)
    heavier = dataclasses.replace(
        ac, structure=dataclasses.replace(s, lumped_masses=tuple(s.lumped_masses) + extra)
    )
    assert trim_problem(heavier, None, 0).W > p.W
    with pytest.raises(ValueError, match="problem"):
        trim_sweep(heavier, [40.0], rigid_lift=False, problem=p)
    with pytest.raises(ValueError, match="problem"):
        trim_sweep(ac, [40.0], rigid_lift=False, reference_node=1, problem=p)
    names = [cs.name for sf in ac.surfaces for cs in sf.control_surfaces]
    other = tuple(n for n in names if n not in p.elevons)[:1] or tuple(names[:1])
    if other != p.elevons:
        with pytest.raises(ValueError, match="problem"):
            trim_sweep(ac, [40.0], elevons=other, rigid_lift=False, problem=p)
    with pytest.raises(ValueError, match="problem"):
        start_aero_stiffness(heavier, 40.0, columns=slice(0, 1), problem=p)
