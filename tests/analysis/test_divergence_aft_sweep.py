"""An aft-swept wing does not diverge in the model's range: its only real roots of K_s - q K_a
(q ~1e7-1e10 Pa on the R&D wing, mesh-dependent) lie at speeds beyond Mach 1, outside the
incompressible aerodynamics, so divergence reports none (JSON null, in words) instead of "no
static solution ... the wing diverges" at q 4e9 Pa (was: ConvergenceError). A subsonic root is
never called "no divergence", however soft the wing is in bending: a static solve that fails
below it says divergence is not determined."""

import dataclasses
import json

import numpy as np
import pytest
from click.testing import CliRunner

from flexwing.analysis.divergence import (
    SPEED_OF_SOUND_MS,
    aero_stiffness,
    divergence,
    linear_divergence,
    supersonic_root,
)
from flexwing.cases import ricketts_doggett
from flexwing.cli import main
from flexwing.errors import ConvergenceError

MESH = {"n_elements": 6, "m_chordwise": 3, "n_span_per_element": 2}


@pytest.mark.parametrize("sweep, mesh", [(30.0, {}), (45.0, {}), (45.0, MESH)])
def test_aft_swept_wing_has_no_divergence_below_mach_1(sweep, mesh):
    r = divergence(ricketts_doggett(sweep, **mesh), alphas_deg=(0.25, 0.5))
    assert not np.isfinite(r.q_divergence_pa) and not r.points
    assert r.no_divergence.startswith("none below Mach 1")
    assert np.sqrt(2 * r.q_divergence_linear_pa / r.rho) > SPEED_OF_SOUND_MS
    d = json.loads(json.dumps(r.to_dict(), allow_nan=False))
    assert d["q_divergence_pa"] is None and d["speed_divergence_ms"] is None
    assert d["fit"]["r2_min"] is None and d["fit"]["alpha2_coefficient_pa_per_deg2"] is None


def test_forward_swept_wing_still_diverges():
    r = divergence(ricketts_doggett(-20, **MESH), alphas_deg=(0.25, 0.5))
    assert np.isfinite(r.q_divergence_pa) and not r.no_divergence
    assert r.ratio == pytest.approx(1.0, abs=0.01)


def test_a_wing_soft_in_bending_keeps_its_divergence():
    """EI2 and EI3 / 100 (a HALE-like wing): the torsional root stays subsonic (~7600 Pa at rho
    1), so no 'no divergence'; small incidences give the DI value (review of e33ad0f: the
    deflection rule it replaced called this wing non-diverging)."""
    wing = ricketts_doggett(0.0, **MESH)
    k = wing.structure.stiffness.copy()
    k[:, 4, 4] /= 100.0
    k[:, 5, 5] /= 100.0
    soft = dataclasses.replace(wing, structure=dataclasses.replace(wing.structure, stiffness=k))
    assert supersonic_root(linear_divergence(soft, aero_stiffness(soft)), 1.0) == ""
    r = divergence(soft, alphas_deg=(0.0025, 0.005, 0.01), q_fractions=(0.3, 0.45, 0.6))
    # measured DI / linear 0.9815 (7460 against 7600 Pa): q only up to 0.6 of the root, so the
    # Southwell projection reaches further than the stiff wing's 0.992 at the default grid
    assert np.isfinite(r.q_divergence_pa) and r.ratio == pytest.approx(0.9815, abs=2e-3)


def test_cli_says_no_divergence():
    args = ["divergence", "ricketts-doggett", "--set", "sweep_deg=45"]
    r = CliRunner().invoke(main, args)
    assert r.exit_code == 0, r.output
    assert "no divergence: none below Mach 1" in r.output and "diverges" not in r.output
    r = CliRunner().invoke(main, [*args, "--json"])
    assert r.exit_code == 0, r.output
    assert json.loads(r.output, parse_constant=lambda c: 1 / 0)["q_divergence_pa"] is None


def test_a_large_incidence_is_no_verdict():
    """The unswept wing (q_D 7600 Pa) at 10 and 45 deg has no static solution at 0.75 q_D: an
    error saying divergence is not determined, never "no divergence", and not the static
    solver's "the wing diverges" beside it."""
    wing = ricketts_doggett(0.0, **MESH)
    with pytest.raises(ConvergenceError, match="divergence is not determined") as err:
        divergence(wing, alphas_deg=(10.0, 45.0), q_fractions=(0.3, 0.75))
    assert "the wing diverges" not in str(err.value)
