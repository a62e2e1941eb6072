"""cli/core.py: the one place the commands print their results (issue 17): JSON or text, the
warnings on stderr, the wrote-lines; and the shared options keep each command's flags."""

from __future__ import annotations

import json

import click
from click.testing import CliRunner

from flexwing.cli import main
from flexwing.cli.core import echo_written, report


@click.command()
@click.option("--json", "as_json", is_flag=True)
def _reporter(as_json: bool) -> None:
    report({"case": "x", "files": ["a.h5"]}, as_json, lambda out: echo_written(out["files"], "  "),
           warnings=["beyond the model"])  # fmt: skip


def test_report_prints_json_or_text_and_the_warnings_on_stderr():
    for args, stdout in (([], "  wrote a.h5\n"), (["--json"], None)):
        r = CliRunner().invoke(_reporter, args)
        assert r.exit_code == 0 and r.stderr == "flexwing: warning: beyond the model\n"
        if stdout is None:
            assert json.loads(r.stdout) == {"case": "x", "files": ["a.h5"]}
        else:
            assert r.stdout == stdout


def test_the_shared_options_keep_each_commands_flags_and_defaults():
    """--n-modes, --wake-chords and --out of flutter, control and sensitivity come from core
    with each command's own default (a public interface)."""
    defaults = {
        "flutter": {"n_modes": 20, "wake_chords": 10.0, "out_dir": None},
        "control": {"n_modes": 8, "wake_chords": 4.0, "out_dir": None},
        "sensitivity": {"n_modes": None, "wake_chords": 10.0},
        "divergence": {"out_dir": None},
        "simulate": {"no_progress": "flag"},
        "sweep": {"no_progress": "flag"},
    }
    flags = {"n_modes": "--n-modes", "wake_chords": "--wake-chords", "out_dir": "--out",
             "no_progress": "--no-progress"}  # fmt: skip
    for command, expected in defaults.items():
        params = {p.name: p for p in main.commands[command].params}
        for name, default in expected.items():
            assert params[name].opts == [flags[name]], (command, name)
            if default == "flag":
                assert params[name].is_flag, (command, name)
            else:
                assert params[name].default == default, (command, name)


def test_clamped_flutter_json_lists_its_files(tmp_path):
    """flutter.json of a clamped ``flutter --out`` has the "files" key of docs/results.md, the
    same list as --json prints (it had none; the free-flight one had)."""
    out = tmp_path / "fl"
    args = ["flutter", "ricketts-doggett", "--speeds", "40:72:16", "--set", "n_elements=4",
            "--set", "m_chordwise=2", "--n-modes", "4", "--wake-chords", "2", "--json",
            "--out", str(out)]  # fmt: skip
    r = CliRunner().invoke(main, args)
    assert r.exit_code == 0, r.output
    stored = json.loads((out / "flutter.json").read_text())
    names = sorted(f.rsplit("/", 1)[-1] for f in stored["files"])
    assert names == ["flutter.json", "root_locus.png", "statespace.mat", "statespace.npz",
                     "vf.png", "vg.png"]  # fmt: skip
    assert stored["files"] == json.loads(r.stdout)["files"]
