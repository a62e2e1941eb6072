"""A value that TOML reads as a time or a date is taken as text: --option speeds=20:40:10 is a
speed grid (it became datetime.time(20, 40, 10) and the sweep ended in a TypeError
traceback)."""

from __future__ import annotations

import pytest
from click.testing import CliRunner

from flexwing.cli import main
from flexwing.model.casefile import parse_value


def test_time_and_date_literals_stay_text():
    assert parse_value("20:40:10") == "20:40:10"
    assert parse_value("1979-05-27") == "1979-05-27"
    assert parse_value("1979-05-27T07:32:00") == "1979-05-27T07:32:00"
    assert parse_value("40") == 40 and parse_value("[0, 0.5]") == [0, 0.5]


def test_a_sweep_grid_that_reads_as_a_time_runs(tmp_path):
    pytest.importorskip("xarray")
    args = ["sweep", "ricketts-doggett", "--analysis", "flutter", "--param", "sweep_deg=0",
            "--set", "n_elements=4", "--set", "m_chordwise=2", "--option", "n_modes=4",
            "--option", "wake_chords=2", "--option", "speeds=20:40:10", "--no-save-statespace",
            "--scheduler", "inline", "--no-progress", "--out", str(tmp_path / "s")]  # fmt: skip
    r = CliRunner().invoke(main, args)
    assert r.exit_code == 0, (r.output, r.exception)
