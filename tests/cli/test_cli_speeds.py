"""--speeds START:STOP:STEP: the grid never passes STOP, and one speed is refused as a list
of one is (a grid of one speed brackets nothing)."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner

from flexwing.checks import parse_speeds
from flexwing.cli import main
from flexwing.errors import CaseError


def test_a_grid_stops_at_its_stop():
    assert parse_speeds("60:140:30").tolist() == [60.0, 90.0, 120.0]  # was 60..150
    assert parse_speeds("60:140:2")[-1] == 140.0 and parse_speeds("60:140:2").size == 41
    np.testing.assert_array_equal(parse_speeds("0.1:0.5:0.1"), np.arange(0.1, 0.55, 0.1))


@pytest.mark.parametrize("text", ["60:62:5", "60:63:5", "80"])
def test_one_speed_is_refused_before_any_work(text):
    with pytest.raises(CaseError, match="at least two"):
        parse_speeds(text)
    r = CliRunner().invoke(main, ["flutter", "ricketts-doggett", "--speeds", text])
    assert r.exit_code == 2 and "--speeds" in r.output and "at least two" in r.output


def test_help_names_both_grid_forms_and_the_built_in_density():
    """--speeds takes a list too, and ricketts-doggett's default density is 1 kg/m3 (the help
    said: case file, else sea level 1.225)."""
    text = " ".join(CliRunner().invoke(main, ["flutter", "--help"]).output.split())
    assert "V1,V2,..." in text and "1.0 for ricketts-doggett" in text
