"""``flexwing simulate --frame``: ``weightless`` names the free case's run without gravity,
thrust or trim; ``inertial``, its old name, stays accepted (flags are a public interface)."""

import json

from click.testing import CliRunner

from flexwing.cli import main

FREE = ["simulate", "sfw", "--set", "n_elements=10", "--set", "m_chordwise=3", "--speed", "30",
        "--dt", "0.01", "--time", "0.01", "--alpha", "2", "--json", "--no-progress"]  # fmt: skip


def _run(*args):
    r = CliRunner().invoke(main, [*FREE, *args])
    assert r.exit_code == 0, r.output
    return json.loads(r.output)


def test_weightless_and_its_old_name_inertial_are_the_same_run():
    new, old = _run("--frame", "weightless"), _run("--frame", "inertial")
    assert new.pop("message") != "" and old.pop("message") != ""  # holds the wall time
    assert new == old
    assert "trim" not in new and "euler_deg" not in new  # not the free-flight (body) run


def test_help_names_both_spellings():
    r = CliRunner().invoke(main, ["simulate", "--help"])
    assert "weightless" in r.output and "inertial" in r.output and "old name" in r.output
