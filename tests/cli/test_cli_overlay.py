"""flexwing flutter: every overlaid case is checked before any work, a parameter
both overlaid and fixed by --set is refused (the overlay silently won), and so is a free case
without --free."""

from __future__ import annotations

from click.testing import CliRunner

from flexwing.cli import main

BASE = ["flutter", "ricketts-doggett", "--speeds", "40:60:10", "--set", "n_elements=4",
        "--set", "m_chordwise=2", "--n-modes", "4", "--wake-chords", "2"]  # fmt: skip


def test_a_bad_overlaid_value_is_refused_before_any_work(tmp_path):
    out = tmp_path / "ov"
    r = CliRunner().invoke(main, [*BASE, "--overlay", "sweep_deg=0,-75", "--out", str(out)])
    assert r.exit_code == 2 and "sweep_deg: got -75" in r.output
    assert not out.exists()  # the 0-deg case ran and wrote its folder before


def test_an_overlaid_parameter_fixed_by_set_is_refused():
    r = CliRunner().invoke(main, [*BASE, "--set", "sweep_deg=-30", "--overlay", "sweep_deg=0,-15"])
    assert r.exit_code == 2 and "--overlay" in r.output and "--set sweep_deg" in r.output


def test_a_free_case_without_free_is_refused():
    """The clamped analysis of a case with no clamped node read its six rigid-body modes as
    'unresolved' branches and reported a flutter speed; it is refused, naming --free."""
    r = CliRunner().invoke(main, ["flutter", "sfw", "--speeds", "40:80:20"])
    assert r.exit_code == 2 and "no clamped node" in r.output and "--free" in r.output
