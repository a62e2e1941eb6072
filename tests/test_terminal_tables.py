"""The instability table fits an 80-column terminal and never cuts a number."""

from __future__ import annotations

import pytest
from rich.console import Console

from flexwing.cli.flutter import instability_table

RD = ["ricketts-doggett", "--set", "n_elements=4", "--set", "m_chordwise=2"]


def _instability(**kw):
    base = {
        "kind": "flutter", "speed_ms": 116.3251, "frequency_hz": 14.2987,
        "restabilises_ms": None, "unresolved_from_ms": 163.2511, "min_damping_ratio": -0.41,
        "mechanism": "2nd antisymmetric flapwise bending / 1st antisymmetric torsion",
        "onset": "crossing", "onset_bracket_ms": None,
    }  # fmt: skip
    return {**base, **kw}


def test_instability_table_fits_80_columns_with_whole_numbers():
    rows = [
        _instability(),
        _instability(
            speed_ms=None,
            onset="first_resolved",
            onset_bracket_ms=[60.0, 65.0],
            unresolved_from_ms=None,
            restabilises_ms=83.6712,
        ),  # fmt: skip
        _instability(
            kind="divergence",
            speed_ms=123.8123,
            frequency_hz=0.0,
            unresolved_from_ms=None,
            min_damping_ratio=-1.0,
        ),  # fmt: skip
    ]
    console = Console(width=80, record=True, color_system=None)
    console.print(instability_table("flutter (rho = 1 kg/m3)", rows, "kind"))
    text = console.export_text()
    assert max(len(line) for line in text.splitlines()) <= 80
    for number in ("116.33", "14.30", "163.25", "83.67", "123.81", "-41.00", "-100.00"):
        assert number in text, (number, text)
    assert "..." not in text and "…" not in text


def test_divergence_says_what_it_is_doing(capsys, monkeypatch):
    """On a terminal, a line per static solve on stderr (divergence ran 40 s without a word);
    none with --json or into a file or pipe (where stderr is the one-line error)."""
    import sys

    from flexwing.cli import main

    monkeypatch.setattr(sys.stderr, "isatty", lambda: True, raising=False)

    args = ["divergence", "ricketts-doggett", "--set", "n_elements=4", "--set", "m_chordwise=2",
            "--alphas", "0.5,1"]  # fmt: skip
    for extra, lines in (([], 8), (["--json"], 0)):
        try:
            main(args + extra)
        except SystemExit as exc:
            assert exc.code in (0, None)
        err = [ln for ln in capsys.readouterr().err.splitlines() if "static solve" in ln]
        assert len(err) == lines
        assert not lines or err[-1].strip().startswith("static solve 8 of 8: alpha 1 deg")


def test_modes_tables_fit_80_columns_with_whole_numbers():
    """The SFW's free-free modes with their rigid-body content (ten columns did not fit)."""
    from flexwing.analysis.modes import name_modes, rigid_body_content
    from flexwing.cases import get_case
    from flexwing.cli.modes import mode_tables
    from flexwing.structure.modal import modal_analysis

    ac = get_case("sfw", {"n_elements": 10})
    res = modal_analysis(ac.structure, n_modes=4)
    tables = mode_tables("sfw", res, name_modes(ac.structure, res),
                         rigid_body_content(ac.structure, res))  # fmt: skip
    console = Console(width=80, record=True, color_system=None)
    for t in tables:
        console.print(t)
    text = console.export_text()
    assert max(len(line) for line in text.splitlines()) <= 80
    assert "..." not in text and "…" not in text
    assert f"{res.frequencies_hz[res.n_rigid]:.3f}" in text and "pitch" in text


def test_simulate_says_where_it_ended_when_dt_does_not_divide_the_time():
    """--time 0.011 at dt = c / (M V) = 1.27 ms: 9 steps, ending at 0.01143 s, and the text
    says so (the last step is never shortened: run.march.step_count)."""
    from click.testing import CliRunner

    from flexwing.cli import main

    args = ["simulate", "ricketts-doggett", "--set", "n_elements=4", "--set", "m_chordwise=2",
            "--speed", "50", "--no-progress"]  # fmt: skip
    text = CliRunner().invoke(main, [*args, "--time", "0.011"]).output
    assert "ends at t = 0.01143 s, not --time 0.011 s: 9 steps of dt = 0.00127 s" in text, text
    on_time = CliRunner().invoke(main, [*args, "--time", "0.011", "--dt", "0.0011"]).output
    assert "ends at t = 0.011 s = --time (10 steps of dt = 0.0011 s)" in on_time, on_time


def test_an_unbracketed_onset_line_puts_the_unit_after_the_speed(capsys):
    """'(unstable at the first speed 60.00 m/s (onset below))'; was '... 60.00 (onset below)
    m/s', the unit after the words."""
    from flexwing.cli.flutter import print_onset

    first = _instability(speed_ms=None, onset="first_speed", onset_bracket_ms=[None, 60.0])
    out = {"flutter_speed_ms": None, "instabilities": [first]}
    print_onset(out, "flutter onset", "no flutter", 2)
    line = " ".join(capsys.readouterr().out.split())  # the sentence, folded at 80 columns
    assert "(unstable at the first speed 60.00 m/s (onset below)): 14.30 Hz" in line, line


def test_the_free_flight_table_names_a_branch_as_the_figures_do(capsys):
    """The table's mode column is the branch's name, the vg.png legend's ('phugoid'), the
    coordinates taking part stay in the mechanism column (was: 'rigid heave' in the table,
    'phugoid' in the figure)."""
    from flexwing.cli.flutter import print_free_flight

    ins = _instability(
        mode="rigid heave",
        branch_name="phugoid",
        frequency_hz=0.1,
        mechanism="rigid heave / rigid fore-aft",
        unresolved_from_ms=None,
    )
    out = {"case": "sfw", "rho": 1.225, "instabilities": [ins], "flutter_speed_ms": None,
           "parameters": {"linearised_about": "trim"}}  # fmt: skip
    print_free_flight(out)
    text = capsys.readouterr().out
    row = next(line for line in text.splitlines() if "116.3" in line)
    assert row.split("│")[1].strip() == "phugoid" and "rigid heave /" in row, text


def test_a_real_root_below_the_oscillatory_onset_is_reported_as_the_first_instability(capsys):
    """A rigid real root born unstable inside the grid (the SFW with its masses at 32 % span:
    60-65 m/s) before the first oscillatory onset (82.3 m/s) was only a table row; the onset
    line read as the first instability. Now a WARNING says so, and the JSON carries
    first_instability_ms; roots unstable from the first speed keep their own WARNING."""
    from flexwing.cli.flutter import first_instability, print_free_flight

    bff = _instability(speed_ms=82.3, frequency_hz=13.2, mechanism="1asT / rigid roll", mode="1asT")
    real = _instability(mode="rigid heave", branch_name="rigid heave (real)", speed_ms=None,
                        kind="flight dynamics", onset="first_resolved", frequency_hz=0.0,
                        onset_bracket_ms=[60.0, 65.0], mechanism="rigid heave")  # fmt: skip
    slow = _instability(speed_ms=None, kind="flight dynamics", onset="first_speed", mode="r",
                        onset_bracket_ms=[None, 30.0], mechanism="rigid lateral")  # fmt: skip
    out = {"case": "sfw", "rho": 1.225, "instabilities": [slow, real, bff],
           "flutter_speed_ms": 82.3, "flutter_frequency_hz": 13.2,
           "flutter_mechanism": "1asT / rigid roll", "root_locus": {"speeds_ms": [30.0, 35.0]},
           "parameters": {"linearised_about": "trim"}}  # fmt: skip
    print_free_flight(out)
    words = " ".join(capsys.readouterr().out.split())
    assert "first onset 82.3 m/s" in words
    warning = (
        "WARNING: the first instability is a real root (below the first oscillatory onset "
        "82.3 m/s): flight dynamics, rigid heave (real) (rigid heave), unstable where first "
        "resolved, 60.0-65.0 m/s"
    )
    assert warning in words, words
    assert first_instability([real, bff])[0] == 65.0 and first_instability([slow, bff])[0] == 30
    assert first_instability([]) is None
    out["instabilities"] = [slow, bff]  # only the first-speed WARNING, no second one
    print_free_flight(out)
    assert "first instability is a real root" not in capsys.readouterr().out


def _fits_80(text: str) -> None:
    assert text.strip() and max(len(line) for line in text.splitlines()) <= 80, text


def test_the_flutter_warnings_fold_at_80_columns(capsys):
    """The WARNING of a grid that starts unstable was one 155-column line, the note on
    unresolved branches longer; both fold between words, continuations indented."""
    from flexwing.cli.flutter import print_onset, print_onset_notes

    first = _instability(speed_ms=None, onset="first_speed", onset_bracket_ms=[None, 60.0])
    out = {"flutter_speed_ms": None, "instabilities": [first],
           "root_locus": {"speeds_ms": [60.0, 70.0]},
           "unresolved_branches": [{"name": f"mode {k}", "speeds_ms": [120.0, 140.0],
                                    "never_resolved": False} for k in range(6)]}  # fmt: skip
    print_onset(out, "flutter onset", "no flutter", 2)
    print_onset_notes(out)
    text = capsys.readouterr().out
    _fits_80(text)
    assert all(line.startswith("      ") for line in text.splitlines() if line[2] == " ")
    words = " ".join(text.split())
    assert "WARNING: already unstable at the first speed 60.00 m/s: flutter (2nd" in words
    assert "mode 5 (120-140)" in words and "start --speeds lower" in words


@pytest.mark.parametrize("args, phrase, key", [
    (["aero", *RD, "--rigid", "--speed", "30", "--alpha", "2"], "steady VLM, V = 30 m/s", "CL"),
    (["static", *RD, "--speed", "30", "--alpha", "1"], "rho = 1 kg/m3, q = 450 Pa", "CL"),
    (["static", *RD], "clamped root: static equilibrium (converged", "tip_displacement_m"),
    (["flutter", *RD, "--n-modes", "4", "--wake-chords", "5", "--speeds", "60:140:20"],
     "WARNING: already unstable at the first speed 60.00 m/s: flutter (", "instabilities"),
], ids=["aero", "static --speed", "static", "flutter"])  # fmt: skip
def test_the_header_lines_fit_80_columns_and_json_is_unchanged(args, phrase, key):
    """The headers were 102 to 130 columns ('Ricketts & Doggett flat-plate wing, ...: steady
    VLM, V = 30 m/s, ...'), flutter's WARNING 155 (this grid starts unstable); folded between
    words in the text, the JSON one document as it was."""
    import json

    from click.testing import CliRunner

    from flexwing.cli import main

    text = CliRunner().invoke(main, args)
    assert text.exit_code == 0, text.output
    _fits_80(text.output)
    assert phrase in " ".join(text.output.split())
    assert not any(line.endswith(" =") for line in text.output.splitlines())  # 'V = 30 m/s' whole
    assert key in json.loads(CliRunner().invoke(main, [*args, "--json"]).output)
