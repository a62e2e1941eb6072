"""A trim whose Newton iterations diverge stops within a few iterations with its residual
history (issue 14, item 6: ``flexwing trim sfw --speed 400`` ran 600 s without a word).

The static equilibria are replaced by a response whose z reaction is W arctan(k (alpha - 1 deg)):
Newton's method on arctan diverges from k |alpha0 - 1| > 1.39 while the iterates stay within the
incidence limits, so only a divergence test stops it (was: 20 iterations of 4 equilibria each,
then "did not converge"; with the real SFW at 400 m/s, 80 equilibria of 10-40 s)."""

import sys
from types import SimpleNamespace

import numpy as np
import pytest
from click.testing import CliRunner

from flexwing.cases import sfw
from flexwing.cli import main
from flexwing.errors import ConvergenceError
from flexwing.structure.mass import mass_properties

TRIM = sys.modules["flexwing.coupling.trim"]  # flexwing.coupling.trim is also the function
K = 0.75  # 1/deg: k |alpha0 - 1| = 1.5 from alpha0 = 3 deg, past Newton's 1.39


@pytest.fixture(scope="module")
def aircraft():
    return sfw(n_elements=10, m_chordwise=2)


def fake_equilibria(aircraft, monkeypatch, z_reaction):
    """Replace the static aeroelastic solve of trim by ``z_reaction(alpha_deg) / W`` for the
    z force, -T for the x force and the elevon (deg) times W c for the moment (a diagonal
    problem); the relaxed fixed point always fails. Returns the list of calls (method)."""
    W = mass_properties(aircraft).mass_kg * TRIM.G
    chord = float(np.asarray(aircraft.surfaces[0].chord)[0])
    calls = []

    def static_aeroelastic(held, speed, alpha_deg, rho, method="fixed-point", **kw):
        calls.append(method)
        if method != "newton":
            raise ConvergenceError("no static aeroelastic equilibrium: the wing diverges")
        delta_deg = np.degrees(next(iter(kw["deflections"].values())))
        force = np.array([kw["extra_loads_A"][0], 0.0, W * z_reaction(alpha_deg)])
        moment = np.array([0.0, W * chord * delta_deg, 0.0])
        return SimpleNamespace(root_force_A=force, root_moment_A=moment)

    monkeypatch.setattr(TRIM, "static_aeroelastic", static_aeroelastic)
    return calls


def test_diverging_newton_stops_with_its_residual_history(aircraft, monkeypatch):
    calls = fake_equilibria(aircraft, monkeypatch, lambda a: np.arctan(K * (a - 1.0)))
    lines = []
    with pytest.raises(ConvergenceError, match="diverges: a residual growing") as err:
        TRIM.trim(aircraft, 400.0, progress=lines.append)
    history = err.value.residual_history
    assert len(history) <= 4 and history[-1] > history[-2] > history[-3]
    assert len(calls) <= 4 * len(history) + 1  # was 81 (20 iterations)
    assert calls.count("fixed-point") == 1  # no fixed point at this speed: not tried again
    assert len(lines) == len(history) and "iteration 1" in lines[0]


def test_a_non_finite_residual_stops_at_once(aircraft, monkeypatch):
    """Was: NaN steps reported as "no trim within the elevon limits (Newton asked for nan)"."""
    fake_equilibria(aircraft, monkeypatch, lambda a: np.nan)
    with pytest.raises(ConvergenceError, match="non-finite residual after 1 Newton"):
        TRIM.trim(aircraft, 400.0)


def test_cli_trim_that_diverges_ends_in_one_line_exit_2(monkeypatch, aircraft):
    fake_equilibria(aircraft, monkeypatch, lambda a: np.arctan(K * (a - 1.0)))
    args = ["trim", "sfw", "--set", "n_elements=10", "--set", "m_chordwise=2", "--speed", "400"]
    r = CliRunner().invoke(main, args)
    assert r.exit_code == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("flexwing: error: trim at 400 m/s diverges")
    assert "last residuals" in lines[0]
