"""An aft-swept wing does not diverge: its only real roots of K_s - q K_a (q ~1e8-1e10 Pa on
the R&D wing) lie where the linear static deflection at a sub-critical DI point is already
beyond the static solver's bound, so divergence reports none (JSON null, in words) instead of
"no static solution ... the wing diverges" at q 4e9 Pa (was: ConvergenceError)."""

import json

import numpy as np
import pytest
from click.testing import CliRunner

from flexwing.analysis.divergence import divergence
from flexwing.cases import ricketts_doggett
from flexwing.cli import main
from flexwing.errors import ConvergenceError

MESH = {"n_elements": 6, "m_chordwise": 3, "n_span_per_element": 2}


@pytest.mark.parametrize("sweep", [30.0, 45.0])
def test_aft_swept_wing_has_no_divergence(sweep):
    r = divergence(ricketts_doggett(sweep), alphas_deg=(0.25, 0.5))  # the case's own mesh
    assert not np.isfinite(r.q_divergence_pa) and not r.points
    assert "beyond the model's range" in r.no_divergence
    d = json.loads(json.dumps(r.to_dict(), allow_nan=False))
    assert d["q_divergence_pa"] is None and d["speed_divergence_ms"] is None
    assert d["fit"]["r2_min"] is None and d["fit"]["alpha2_coefficient_pa_per_deg2"] is None


def test_forward_swept_wing_still_diverges():
    r = divergence(ricketts_doggett(-20, **MESH), alphas_deg=(0.25, 0.5))
    assert np.isfinite(r.q_divergence_pa) and not r.no_divergence
    assert r.ratio == pytest.approx(1.0, abs=0.01)


def test_a_failed_subcritical_solve_is_not_called_divergence():
    """The coarse 45 deg wing's static solve fails at 0.3 of its linear root (1.9e8 Pa), its
    linear deflection 0.15 m within the bound: an error that says divergence is undetermined."""
    with pytest.raises(ConvergenceError, match="divergence is not determined"):
        divergence(ricketts_doggett(45, **MESH), alphas_deg=(0.25, 0.5))


def test_cli_says_no_divergence():
    args = ["divergence", "ricketts-doggett", "--set", "sweep_deg=45"]
    r = CliRunner().invoke(main, args)
    assert r.exit_code == 0, r.output
    assert "no divergence" in r.output and "diverges" not in r.output
    r = CliRunner().invoke(main, [*args, "--json"])
    assert r.exit_code == 0, r.output
    assert json.loads(r.output, parse_constant=lambda c: 1 / 0)["q_divergence_pa"] is None


def test_a_large_incidence_is_no_verdict():
    """The unswept wing (q_D 7600 Pa) at 10 deg and 0.3 q_D deflects 0.28 m linearly, beyond
    this mesh's bound (0.254 m), and has no static solution at 0.75 q_D: an error, never "no
    divergence" (the mildest point is judged at 0.25 deg at most, where it deflects mm)."""
    wing = ricketts_doggett(0.0, **MESH)
    with pytest.raises(ConvergenceError, match="divergence is not determined"):
        divergence(wing, alphas_deg=(10.0, 45.0), q_fractions=(0.3, 0.75))
