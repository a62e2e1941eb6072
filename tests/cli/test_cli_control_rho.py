"""flexwing control --rho: a density that is not a finite number > 0 is refused on one line
before any work (it ran the whole design with it)."""

from __future__ import annotations

import importlib

import pytest
from click.testing import CliRunner

from flexwing.cli import main


@pytest.mark.parametrize("rho", ["-1", "0", "nan"])
def test_control_refuses_a_bad_rho_before_any_work(rho, monkeypatch):
    def work(*a, **k):
        raise AssertionError("control: the design started before --rho was checked")

    monkeypatch.setattr(importlib.import_module("flexwing.cli.control"), "run_control", work)
    r = CliRunner().invoke(main, ["control", "sfw", "--rho", rho])
    assert r.exit_code == 2, (r.exit_code, r.output, r.exception)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("flexwing: error: --rho"), r.stderr
