"""flexwing flutter without a divergence: null in the JSON (it printed the non-JSON Infinity)
and words in the report (it printed 'divergence inf m/s'), also when --deformed leaves it
uncomputed; and a "no flutter" that could not read most branches says so."""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

from flexwing.cli import main

BASE = ["flutter", "ricketts-doggett", "--speeds", "40:80:20", "--set", "n_elements=4",
        "--set", "m_chordwise=2", "--n-modes", "4", "--wake-chords", "2"]  # fmt: skip


def _strict(text: str) -> dict:
    def refuse(constant):
        raise ValueError(f"{constant} is not JSON")

    return json.loads(text, parse_constant=refuse)


@pytest.mark.parametrize("extra, words", [
    (["--set", "sweep_deg=45"], "no divergence"),
    (["--alpha", "1", "--deformed"], "divergence not computed about the deformed states"),
])  # fmt: skip
def test_no_divergence_is_null_and_said(tmp_path, extra, words):
    out = tmp_path / "fl"
    r = CliRunner().invoke(main, [*BASE, *extra, "--json", "--out", str(out)])
    assert r.exit_code == 0, r.output
    for d in (_strict(r.stdout), _strict((out / "flutter.json").read_text())):
        assert d["divergence_speed_ms"] is None and d["divergence_q_pa"] is None
    text = CliRunner().invoke(main, [*BASE, *extra])
    assert text.exit_code == 0 and words in text.output and "inf" not in text.output


def test_no_flutter_names_the_branches_it_could_not_read():
    """A grid too slow to resolve most branches (dt = ds / V): 'no flutter' is qualified, as
    nothing was read on the branches never resolved."""
    r = CliRunner().invoke(main, [*BASE[:3], "1:3:1", *BASE[4:]])
    assert r.exit_code == 0, r.output
    text = " ".join(r.output.split())
    assert "no flutter in the speed range among the resolved branches (3 never resolved" in text
