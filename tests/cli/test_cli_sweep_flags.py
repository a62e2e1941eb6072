"""flexwing sweep: a negative --retries is refused before any work, and a --plot that names no
numeric output says so (no sweep.png was drawn, without a word)."""

from __future__ import annotations

import pytest
from click.testing import CliRunner

from flexwing.cli import main

pytest.importorskip("xarray")
BASE = ["sweep", "ricketts-doggett", "--analysis", "modes", "--param", "sweep_deg=0",
        "--set", "n_elements=4", "--scheduler", "inline", "--no-progress"]  # fmt: skip


def test_negative_retries_are_refused(tmp_path):
    r = CliRunner().invoke(main, [*BASE, "--retries", "-1", "--out", str(tmp_path / "s")])
    assert r.exit_code == 2 and "--retries: got -1" in r.output
    assert not (tmp_path / "s").exists()


def test_a_plot_of_no_output_is_named(tmp_path):
    out = tmp_path / "s"
    r = CliRunner().invoke(main, [*BASE, "--plot", "frequency_2_hz", "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert not (out / "sweep.png").exists()
    assert "warning: --plot frequency_2_hz: not a numeric output" in r.stderr
    assert "frequency_1_hz" in r.stderr


def test_help_names_sweep_json_and_every_refused_folder():
    text = " ".join(CliRunner().invoke(main, ["sweep", "--help"]).output.split())
    assert "DIR/sweep.json" in text and "holds another command's run" in text
