"""Results outside the model's validity carry warnings (issue 14, item 5); normal ones none."""

import json

import numpy as np
import pytest

from flexwing.cli import main
from flexwing.structure.validity import STRAIN_LIMIT, beam_strain_warnings, fibre_strains


def _run(capsys, args):
    with pytest.raises(SystemExit) as exc:
        main(args, standalone_mode=True)
    assert exc.value.code in (0, None)
    out = capsys.readouterr()
    return json.loads(out.out), out.err


def test_huge_follower_tip_force_on_the_rd_wing_warns_of_the_strain(capsys):
    args = ["static", "ricketts-doggett", "--tip-force", "0,1e9,0", "--follower", "--json"]
    data, err = _run(capsys, args)
    assert data["converged"]
    assert any("axial strain" in w for w in data["warnings"])
    assert "warning: beam axial strain" in err


def test_aero_at_90_deg_incidence_warns_of_the_attached_flow_limit(capsys):
    data, err = _run(
        capsys, ["aero", "ricketts-doggett", "--speed", "30", "--alpha", "90", "--json"]
    )
    assert len(data["warnings"]) == 1 and "attached-flow limit" in data["warnings"][0]
    assert err.count("flexwing: warning:") == 1


def test_normal_static_and_aero_cases_have_no_warnings(capsys):
    data, err = _run(capsys, ["static", "ricketts-doggett", "--tip-force", "0,0,1", "--json"])
    assert data["warnings"] == [] and err == ""
    data, err = _run(
        capsys, ["aero", "ricketts-doggett", "--speed", "30", "--alpha", "5", "--json"]
    )
    assert data["warnings"] == [] and err == ""


def test_fibre_strain_of_a_bent_rectangle_is_curvature_times_half_depth():
    """A solid rectangle b x h: EA = E b h, EI2 = E b h^3 / 12, so c3 = sqrt(3 EI2 / EA) = h / 2;
    a tip moment M bends it to kappa2 = M / EI2, fibre strain M h / (2 EI2)."""
    from flexwing.model import (
        NodalLoad,
        beam_from_table,
        build_structure,
        sectional_mass,
        sectional_stiffness,
    )
    from flexwing.structure.static import solve_static

    E, G, b, h = 70e9, 27e9, 0.1, 0.01
    A, I2, I3 = b * h, b * h**3 / 12, h * b**3 / 12
    S = sectional_stiffness(E * A, G * A, G * A, G * b * h**3 / 3, E * I2, E * I3)
    beam = beam_from_table(
        "b", (0, 0, 0), (1, 0, 0), 4, S, sectional_mass(1.0), e2_hint_A=(0, 1, 0)
    )
    M = 0.03 * 2 * E * I2 / h  # 3 % fibre strain, beyond the limit
    s = build_structure([beam], clamped_nodes=[0], loads=[NodalLoad(4, moment_A=[0, -M, 0])])
    r = solve_static(s, n_load_steps=4)
    np.testing.assert_allclose(fibre_strains(s, r.state)["bending strain kappa c"], 0.03, rtol=1e-6)
    assert any("bending strain" in w for w in r.warnings)
    assert beam_strain_warnings(s, r.state, limit=0.031) == []
    assert STRAIN_LIMIT == 0.02


def test_static_aeroelastic_checks_the_effective_incidence_with_the_elastic_twist():
    """At alpha = 14.8 deg the rigid wing is inside the 15 deg limit; at 20 m/s the wing twists
    nose up by about 0.5 deg at the tip (measured), which takes the tip station beyond it."""
    from flexwing.aero import rigid_steady_analysis
    from flexwing.cases import ricketts_doggett
    from flexwing.coupling.static import static_aeroelastic

    wing = ricketts_doggett()
    assert rigid_steady_analysis(wing, 20.0, 14.8).warnings == []
    r = static_aeroelastic(wing, 20.0, 14.8, 1.225)
    assert np.degrees(r.tip_twist_rad) > 0.2
    assert len(r.warnings) == 1 and "attached-flow limit" in r.warnings[0]
    assert r.to_dict()["warnings"] == r.warnings
    assert static_aeroelastic(wing, 20.0, 2.0, 1.225).warnings == []


def test_a_normal_trim_carries_an_empty_warnings_list():
    from flexwing.cases import sfw
    from flexwing.coupling.trim import trim

    assert trim(sfw(n_elements=10, m_chordwise=4), 25.0).to_dict()["warnings"] == []


def test_a_simulation_warns_of_the_strain_of_its_last_state():
    """The elbow cantilever (docs/references.md B4) stays small-strain (0.17 % bending strain at
    0.5 s, measured); with its load scaled by 30 it bends to 8 % strain, beyond the model."""
    from dataclasses import replace
    from pathlib import Path

    from flexwing.cases import get_case
    from flexwing.structure.body_frame import simulate_structure
    from flexwing.structure.validity import final_state_warnings

    toml = Path(__file__).resolve().parents[2] / "examples" / "elbow_cantilever.toml"
    elbow = get_case(str(toml)).structure
    run = simulate_structure(elbow, 0.5, 0.05, alpha=0.0, progress=False)
    assert final_state_warnings(elbow, run) == []
    big = tuple(replace(ld, force_A=30 * np.asarray(ld.force_A)) for ld in elbow.loads)
    hit = replace(elbow, loads=big)
    run = simulate_structure(hit, 0.5, 0.05, alpha=0.0, progress=False)
    assert any("at the end of the run" in w for w in final_state_warnings(hit, run))
