"""Messages read right: a --set of the wrong kind names the kind in words ('an integer', was
'a int'), --alpha 95 on static names --alpha, its value and the range (was 'alpha_deg ...
expected a finite positive speed (m/s), |alpha| < 90 deg, rho > 0'), and --modes beyond the
mesh says on stderr how many modes it has (was cut to 120 without a word)."""

from __future__ import annotations

import pytest
from click.testing import CliRunner

from flexwing.cli import main


def _run(*args: str):
    return CliRunner().invoke(main, list(args))


@pytest.mark.parametrize(
    "setting, kind",
    [("n_elements=x", "an integer"), ("sweep_deg=abc", "a number"), ("mirror=3", "true or false")],
)
def test_a_wrong_kind_is_named_in_words(setting, kind):
    r = _run("modes", "ricketts-doggett", "--set", setting)
    assert r.exit_code == 2
    assert f"expected {kind} (default" in r.stderr


def test_static_alpha_beyond_90_names_the_flag():
    r = _run("static", "ricketts-doggett", "--speed", "20", "--alpha", "95")
    assert r.exit_code == 2
    assert "--alpha: got 95.0; expected an incidence (deg) with |alpha| < 90" in r.stderr
    assert "speed" not in r.stderr


def test_modes_beyond_the_mesh_are_noted():
    r = _run("modes", "ricketts-doggett", "--set", "n_elements=4", "--modes", "1000", "--json")
    assert r.exit_code == 0, r.stderr
    assert "--modes 1000: this mesh has 24 elastic modes" in r.stderr
    assert "note" not in _run("modes", "ricketts-doggett", "--modes", "3").stderr
