"""One air density per case: every command defaults to the case's rho (case file ``rho``, the
built-in case's, else sea level 1.225 kg/m3) and reports it; --rho overrides it."""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

from flexwing.cli import main
from flexwing.model.casefile import load_case

TOML = "examples/ricketts_doggett.toml"
SMALL = ["--set", "beams.0.n_elements=4", "--set", "surfaces.0.m_chordwise=2"]


def _json(*args) -> dict:
    r = CliRunner().invoke(main, [*args, "--json"])
    assert r.exit_code == 0, r.output
    return json.loads(r.output[r.output.index("{") :])


@pytest.mark.parametrize(
    "command",
    [["aero", "--rigid", "--speed", "30", "--alpha", "2"],
     ["static", "--speed", "30", "--alpha", "1"],
     ["divergence", "--alphas", "0.5,1"],
     ["flutter", "--speeds", "20:40:10", "--n-modes", "4", "--wake-chords", "2"]],
    ids=["aero", "static", "divergence", "flutter"],
)  # fmt: skip
def test_every_command_uses_and_reports_the_case_rho(command):
    name, *rest = command
    assert _json(name, TOML, *SMALL, "--set", "rho=0.9", *rest)["rho"] == 0.9
    assert _json(name, TOML, *SMALL, "--set", "rho=0.9", *rest, "--rho", "0.5")["rho"] == 0.5


def test_the_defaults_of_the_cases():
    assert load_case(TOML).rho == 1.0  # Simpson & Palacios' Table 3 density
    assert load_case("examples/elbow_cantilever.toml").rho == 1.225  # none given: sea level
    built_in = _json("aero", "ricketts-doggett", "--set", "n_elements=4", "--set",
                     "m_chordwise=2", "--rigid", "--speed", "30", "--alpha", "2")  # fmt: skip
    assert built_in["rho"] == 1.0  # as flutter and divergence on the same case


def test_a_bad_case_rho_is_refused_naming_the_field():
    r = CliRunner().invoke(main, ["aero", TOML, "--set", "rho=-1", "--rigid", "--speed", "30",
                                  "--alpha", "2"])  # fmt: skip
    assert r.exit_code == 2 and "rho" in r.output


def test_trim_prints_the_density_with_its_unit(monkeypatch):
    """'trim at 25 m/s, rho = 1.225 kg/m3' (was 'rho = 1.225', no unit); the trim itself is
    replaced by a stand-in: the line is what is tested."""
    import importlib
    from types import SimpleNamespace

    import numpy as np

    module = importlib.import_module("flexwing.coupling.trim")  # the package exports trim()
    done = SimpleNamespace(alpha_deg=9.5, elevon_deg=-9.8, thrust_N=30.8, iterations=4,
                           equilibrium=SimpleNamespace(CL=0.54), residual=np.zeros(3),
                           warnings=[], to_dict=lambda: {})  # fmt: skip
    monkeypatch.setattr(module, "trim", lambda *a, **k: done)
    r = CliRunner().invoke(main, ["trim", "sfw", "--set", "n_elements=10", "--speed", "25"])
    assert r.exit_code == 0, r.output
    assert "trim at 25 m/s, rho = 1.225 kg/m3" in r.output, r.output


def test_an_aeroelastic_simulation_reports_the_case_rho():
    """simulate --speed says its density in the text and the JSON (it said neither)."""
    args = ["simulate", TOML, *SMALL, "--set", "rho=0.9", "--speed", "30", "--time", "0.004",
            "--no-progress"]  # fmt: skip
    assert _json(*args)["rho"] == 0.9
    r = CliRunner().invoke(main, args)
    assert r.exit_code == 0 and "V = 30 m/s, rho = 0.9 kg/m3" in r.output, r.output
