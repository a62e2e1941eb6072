"""The one progress bar (flexwing/progress.py): the sweep's, the trackers' and the march's
visible text, and nothing at all without a bar (``--no-progress``)."""

from __future__ import annotations

import pytest

from flexwing.analysis.stability import speed_progress
from flexwing.progress import progress_bar
from flexwing.run.march import time_bar


@pytest.fixture
def wide(monkeypatch):
    monkeypatch.setenv("COLUMNS", "120")  # one line per bar, whatever the terminal


def test_no_bar_draws_nothing_and_takes_every_update(capsys):
    with progress_bar(False, "off", 3) as update:
        assert update() is None and update(completed=2.0, failed=1) is None
    assert capsys.readouterr() == ("", "")


def test_the_sweep_bar_counts_points_and_failures(wide, capsys):
    columns = ("[bold]{task.description}", "bar", "m/n", "elapsed", "remaining",
               "{task.fields[failed]} failed")  # fmt: skip
    with progress_bar(True, "sweep modes of sfw", 5, *columns, done=2, failed=0) as advance:
        advance(failed=0)
        advance(failed=1)
    err = capsys.readouterr().err
    assert err.startswith("sweep modes of sfw ") and " 4/5 " in err and err.endswith(" 1 failed\n")


def test_the_march_bar_reads_simulated_time(wide, capsys):
    with time_bar(True, 1.0, 0.25, "structure") as advance:
        advance(completed=0.5)
    err = capsys.readouterr().err
    assert err.startswith("structure ") and "t = 0.5000 / 1.0000 s ETA" in err


def test_the_tracker_bar_leaves_nothing_behind(wide, capsys):
    with speed_progress(True, "flutter: speeds", 3) as tick:
        tick()
        tick()
    assert capsys.readouterr().err.strip() == ""  # transient: gone once the search ends
