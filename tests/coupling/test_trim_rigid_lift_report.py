"""A trim without the rigid lattice's CL (trim_sweep rigid_lift=False: the trimmed stability
study's) reports that CL as not computed, never as a NaN in its JSON summary."""

from __future__ import annotations

import json

from flexwing.cases.sfw import sfw
from flexwing.coupling.trim import trim_sweep


def test_an_equilibrium_without_the_rigid_lift_writes_strict_json():
    tr = trim_sweep(sfw(0.2, n_elements=5, m_chordwise=2), [30.0], 1.225, rigid_lift=False)[0]
    d = tr.equilibrium.to_dict()
    assert d["CL_rigid"] is None
    json.dumps(d, allow_nan=False)  # a strict JSON reader rejects NaN
