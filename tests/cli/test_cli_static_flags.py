"""flexwing static (and simulate) refuse a flag the run would not read (ignored without a word):
--alpha, --rho, --method without --speed; --tip-force, --tip-moment, --follower, --load-steps
with it. Every command refuses such a flag in one shape (cli.core.refuse_unused)."""

from __future__ import annotations

from pathlib import Path

import pytest
from click.testing import CliRunner

from flexwing.cli import main

RD = ["static", "ricketts-doggett", "--set", "n_elements=4", "--set", "m_chordwise=2"]


@pytest.mark.parametrize("extra, flag", [
    (["--alpha", "2"], "--alpha"),
    (["--rho", "1.2"], "--rho"),
    (["--method", "newton"], "--method"),
    (["--speed", "30", "--tip-force", "0,0,1"], "--tip-force"),
    (["--speed", "30", "--tip-moment", "0,1,0"], "--tip-moment"),
    (["--speed", "30", "--follower"], "--follower"),
    (["--speed", "30", "--load-steps", "3"], "--load-steps"),
])  # fmt: skip
def test_a_flag_the_run_would_not_read_is_refused(extra, flag):
    r = CliRunner().invoke(main, [*RD, *extra])
    assert r.exit_code == 2, r.output
    assert r.stderr.startswith(f"flexwing: error: {flag}: got"), r.stderr


@pytest.mark.parametrize("extra", [
    ["--tip-force", "0,0,0.5", "--load-steps", "2", "--follower"],
    ["--speed", "30", "--alpha", "1", "--rho", "1.2", "--method", "newton"],
])  # fmt: skip
def test_the_flags_of_each_run_are_taken(extra):
    assert CliRunner().invoke(main, [*RD, *extra]).exit_code == 0


def test_a_structural_simulate_refuses_an_air_density():
    """simulate without --speed has no air: --rho was ignored without a word."""
    elbow = str(Path(__file__).resolve().parents[2] / "examples" / "elbow_cantilever.toml")
    r = CliRunner().invoke(main, ["simulate", elbow, "--time", "0.1", "--rho", "1.2"])
    assert r.exit_code == 2 and r.stderr.startswith("flexwing: error: --rho: got 1.2"), r.output


ELBOW = str(Path(__file__).resolve().parents[2] / "examples" / "elbow_cantilever.toml")
SMALL = ["--set", "n_elements=4", "--set", "m_chordwise=2"]
SFW = ["sfw", "--set", "n_elements=10", "--set", "m_chordwise=2"]
SIM = ["simulate", ELBOW, "--time", "0.1"]
SENS = ["sensitivity", "ricketts-doggett", *SMALL, "--wrt", "beams.0.stiffness.GJ"]


@pytest.mark.parametrize("args, flag, value", [
    (["simulate", ELBOW, "--time", "0.1", "--alpha", "2"], "--alpha", "2.0"),
    (["simulate", ELBOW, "--time", "0.1", "--gust", "1-cos:length=1,amplitude=1"], "--gust",
     "'1-cos:length=1,amplitude=1'"),
    (["simulate", "ricketts-doggett", *SMALL, "--speed", "30", "--time", "0.1",
      "--inertial-frame", "earth"], "--inertial-frame", "'earth'"),
    (["flutter", "ricketts-doggett", *SMALL, "--about", "trim"], "--about", "'trim'"),
    (["flutter", "sfw", "--free", "--deformed"], "--deformed", "True"),
    (["control", "sfw", "--design", "lqg", "--max-iter", "5"], "--max-iter", "5"),
    (["sensitivity", "ricketts-doggett", "--of", "divergence_q", "--alpha", "2"], "--alpha", "2.0"),
    # flutter --free flies at its trim's incidence; --controller's plant has its own damping
    (["flutter", *SFW, "--free", "--alpha", "2"], "--alpha", "2.0"),
    (["flutter", *SFW, "--free", "--controller", "no.npz", "--numerical-damping", "0.02"],
     "--numerical-damping", "0.02"),
    # control: lqg / lqg-ltr have no fixed order; the static gain (--order 0) no merit choice
    (["control", *SFW, "--design", "lqg", "--order", "4"], "--order", "4"),
    (["control", *SFW, "--design", "lqg-ltr", "--merit", "max"], "--merit", "'max'"),
    (["control", *SFW, "--order", "0", "--merit", "max"], "--merit", "'max'"),
    # simulate: no coupling or flight frame without --speed, no files without --out
    ([*SIM, "--initial", "undeformed"], "--initial", "'undeformed'"),
    ([*SIM, "--weak"], "--weak", "True"),
    ([*SIM, "--frame", "weightless"], "--frame", "'weightless'"),
    ([*SIM, "--vtk-every", "3"], "--vtk-every", "3"),
    ([*SIM, "--checkpoint-every", "5"], "--checkpoint-every", "5"),
    # sensitivity: each model flag only where --of reads it
    ([*SENS, "--of", "divergence_q", "--speeds", "40:60:10"], "--speeds", "'40:60:10'"),
    ([*SENS, "--of", "frequency:1", "--rho", "1"], "--rho", "1.0"),
    ([*SENS, "--of", "frequency:1", "--wake-chords", "5"], "--wake-chords", "5.0"),
    ([*SENS, "--of", "tip_displacement", "--speed", "30", "--n-modes", "4"], "--n-modes", "4"),
    ([*SENS, "--of", "flutter_speed", "--speeds", "40:60:10", "--speed", "30"], "--speed",
     "30.0"),
    ([*SENS, "--of", "divergence_q", "--method", "fd"], "--method", "'fd'"),
])  # fmt: skip
def test_every_command_refuses_an_unread_flag_in_one_shape(args, flag, value):
    r = CliRunner().invoke(main, args)
    assert r.exit_code == 2, r.output
    assert r.stderr.startswith(f"flexwing: error: {flag}: got {value}; expected "), r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
