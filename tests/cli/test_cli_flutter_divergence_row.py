"""The flutter table's divergence row and the divergence line below it give one number: a
tracked divergence labelled by the exact root shows V_D (was 123.81 m/s bisected in the row
against 123.82 m/s exact in the line, for `flutter ricketts-doggett --speeds 60:130:5`)."""

from __future__ import annotations

import re

from click.testing import CliRunner

from flexwing.cli import main
from flexwing.cli.flutter import exact_divergence_row


def test_row_takes_the_exact_speed_only_for_its_own_root():
    row = {"kind": "divergence", "speed_ms": 123.8135}
    assert exact_divergence_row(row, 123.8168)["speed_ms"] == 123.8168
    assert exact_divergence_row(row, 200.0)["speed_ms"] == 123.8135  # another real root
    assert exact_divergence_row(row, None) is row
    flutter = {"kind": "flutter", "speed_ms": 123.8135}
    assert exact_divergence_row(flutter, 123.8168) is flutter


def test_table_and_line_agree():
    r = CliRunner().invoke(main, ["flutter", "ricketts-doggett", "--speeds", "60:130:5"])
    assert r.exit_code == 0, r.output
    row = re.search(r"│ divergence │\s+([\d.]+) │", r.output).group(1)
    line = re.search(r"  divergence ([\d.]+) m/s", r.output).group(1)
    assert row == line == "123.82"
