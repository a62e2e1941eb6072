"""``flexwing flutter CASE --free``: every warning of the analysis (FreeFlightResult.warnings)
reaches stderr, once each, with --json too, and the JSON carries them under "warnings"."""

from __future__ import annotations

import json

import pytest

from flexwing import cli

# a coarse SFW (120 elastic modes) asked for more elastic modes than it has: the analysis keeps
# all 120 and warns (structure.validity.mode_count_warnings); no branch is lost on 60:64:2
SMALL_SFW = ["flutter", "sfw", "--free", "--set", "n_elements=10", "--set", "m_chordwise=2",
             "--n-modes", "200", "--wake-chords", "4", "--speeds", "60:64:2"]  # fmt: skip
MODE_COUNT = "n_modes: asked for 200 elastic modes, the mesh has 120: all 120 are kept"


@pytest.mark.parametrize("as_json", [True, False], ids=["json", "table"])
def test_free_flight_cli_prints_every_analysis_warning_once(capsys, as_json):
    with pytest.raises(SystemExit) as done:
        cli.main(SMALL_SFW + (["--json"] if as_json else []))
    out, err = capsys.readouterr()
    assert done.value.code == 0, err
    lines = [ln for ln in err.splitlines() if ln.startswith("flexwing: warning: ")]
    assert lines.count(f"flexwing: warning: {MODE_COUNT}") == 1, err  # was 0: not printed
    if as_json:
        data = json.loads(out)
        assert data["warnings"] == [MODE_COUNT] and data["lost_branches"] == []
        assert len(lines) == len(data["warnings"])  # each printed once, none besides


def test_free_flight_cli_with_a_controller_prints_the_open_loop_warnings(tmp_path, capsys):
    """``--controller FILE``: the open loop's warnings too (a constant pitch-rate feedback)."""
    import numpy as np

    from flexwing.cases.sfw import sfw
    from flexwing.control.controller import Controller
    from flexwing.control.plant import parse_actuators

    acts = parse_actuators(sfw(0.1, n_elements=10, m_chordwise=2), None)
    info = {"actuators": [a.to_dict() for a in acts], "sensor_units": ["rad/s"]}
    k = Controller(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.full((1, 1), -0.1),
                   0.01, ["q"], ["c_outboard"], "output-feedback", info)  # fmt: skip
    k.save(tmp_path / "k")
    with pytest.raises(SystemExit) as done:
        cli.main(SMALL_SFW[:-1] + ["60:62:2", "--controller", str(tmp_path / "k.npz"), "--json"])
    out, err = capsys.readouterr()
    assert done.value.code == 0, err
    assert err.count(f"flexwing: warning: {MODE_COUNT}") == 1, err  # was 0: not printed
    assert json.loads(out)["open_loop"]["warnings"] == [MODE_COUNT]


CLAMPED_RD = ["flutter", "ricketts-doggett", "--set", "n_elements=4", "--set", "m_chordwise=2",
              "--n-modes", "500", "--wake-chords", "4", "--speeds", "20,30", "--json"]  # fmt: skip


def test_clamped_flutter_cli_prints_the_analysis_warnings(capsys):
    """``flexwing flutter CASE`` (clamped): FlutterResult.warnings reach stderr too (they were
    only in the JSON)."""
    with pytest.raises(SystemExit) as done:
        cli.main(CLAMPED_RD)
    out, err = capsys.readouterr()
    assert done.value.code == 0, err
    data = json.loads(out)
    assert data["warnings"], "the case should ask for more modes than the mesh has"
    for w in data["warnings"]:
        assert err.count(f"flexwing: warning: {w}") == 1, err
