"""Bad values of a sweep's options, swept values and sizes are refused before any point runs
and before any file is written: one line on stderr naming the flag, exit status 2 (issue 14,
items 3 and 6, for the sweep: they were failed points and exit status 1)."""

from __future__ import annotations

import pytest

pytest.importorskip("xarray")
pytest.importorskip("h5netcdf")

from flexwing import cli  # noqa: E402

RD = ["ricketts-doggett", "--set", "n_elements=4"]
FLUTTER = [*RD, "--analysis", "flutter", "--param", "sweep_deg=0"]
MODES = [*RD, "--analysis", "modes", "--param", "sweep_deg=0"]
DIVERGENCE = [*RD, "--analysis", "divergence", "--param", "sweep_deg=0"]

# (command after "sweep", the flag the one line names, a word of what was expected)
CASES = {
    "negative speeds": ([*FLUTTER, "--option", "speeds=-10:10:5"], "--option speeds", "0 <"),
    "decreasing speeds": ([*FLUTTER, "--option", "speeds=[60,50]"], "--option speeds", "increas"),
    "one speed": ([*FLUTTER, "--option", "speeds=60"], "--option speeds", "start:stop:step"),
    "speeds beyond the limit": (
        [*FLUTTER, "--option", "speeds=1:1e9:1"], "--option speeds", "--insist"),
    "negative density": ([*FLUTTER, "--option", "rho=-1"], "--option rho", "> 0"),
    "no wake": ([*FLUTTER, "--option", "wake_chords=0"], "--option wake_chords", "> 0"),
    "numerical damping": ([*FLUTTER, "--option", "alpha=0.9"], "--option alpha", "Newmark"),
    "fractional modes": ([*FLUTTER, "--option", "n_modes=2.5"], "--option n_modes", "integer"),
    "zero modes": ([*MODES, "--option", "n_modes=0"], "--option n_modes", ">= 1"),
    "modes as a word": ([*MODES, "--option", "n_modes=many"], "--option n_modes", "integer"),
    "unknown option": ([*FLUTTER, "--option", "speed=60"], "--option", "flutter options"),
    "swept bad density": (
        [*FLUTTER, "--param", "option.rho=1.0,-1"], "--param option.rho", "> 0"),
    "swept wake": (
        [*FLUTTER, "--param", "option.wake_chords=0,5"], "--param option.wake_chords", "> 0"),
    "divergence density": ([*DIVERGENCE, "--option", "rho=0"], "--option rho", "> 0"),
    "divergence method": ([*DIVERGENCE, "--option", "method=guess"], "--option method", "newton"),
    "divergence zero incidence": (
        [*DIVERGENCE, "--option", "alphas_deg=[0, 1]"], "--option alphas_deg", "!= 0"),
    "param without values": ([*RD, "--analysis", "modes", "--param", "sweep_deg="], "--param",
                             "at least one value"),
    "param word for a number": (
        [*RD, "--analysis", "modes", "--param", "sweep_deg=0,abc"], "--param sweep_deg",
        "a number"),
    "set fraction for an integer": (
        ["ricketts-doggett", "--analysis", "modes", "--param", "sweep_deg=0", "--set",
         "n_elements=4.5"], "--set n_elements", "an integer"),
    "structure beyond memory": (
        ["ricketts-doggett", "--analysis", "modes", "--param", "sweep_deg=0", "--set",
         "n_elements=10000000"], "--set n_elements", "--insist"),
    "lattice beyond memory": ([*FLUTTER, "--set", "m_chordwise=50000"],
                              "lattice panels ('wing' m_chordwise 50000", "--insist"),
    "too many points": (
        [*RD, "--analysis", "mass", "--param", "sweep_deg=-60:60:0.01"], "--param",
        "analysis points"),
}  # fmt: skip


@pytest.mark.parametrize("args, flag, expected", CASES.values(), ids=list(CASES))
def test_bad_sweep_input_is_refused_before_any_work(tmp_path, capsys, args, flag, expected):
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as done:
        cli.main(["sweep", *args, "--scheduler", "inline", "--no-progress", "--out", str(out)])
    err = capsys.readouterr().err
    assert done.value.code == 2, err  # was 1: a failed point
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"flexwing: error: {flag}"), err
    assert expected in lines[0]
    assert not out.exists()  # nothing written: not even the folder
    assert list(tmp_path.iterdir()) == []


def test_insist_lets_a_sweep_beyond_the_speed_limit_run(tmp_path, capsys):
    """--insist is passed on to the checks: 10001 speeds (one past limits.MAX_ANALYSIS_POINTS)
    are refused without it and pass with it; a bad value is still refused (before the work)."""
    base = ["sweep", *FLUTTER, "--scheduler", "inline", "--out", str(tmp_path / "out")]
    many = ["--option", "speeds=1:10001:1"]
    with pytest.raises(SystemExit) as done:
        cli.main([*base, *many])
    assert done.value.code == 2 and "--insist" in capsys.readouterr().err
    with pytest.raises(SystemExit) as done:
        cli.main([*base, *many, "--insist", "--option", "rho=-1"])
    err = capsys.readouterr().err
    assert done.value.code == 2 and err.startswith("flexwing: error: --option rho")
    assert not (tmp_path / "out").exists()


def test_an_option_without_a_value_is_not_shown_a_case_key(tmp_path, capsys):
    """--option n_modes (no '='): "key=value", not the --set example of a case-file key."""
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as done:
        cli.main(["sweep", *MODES, "--option", "n_modes", "--scheduler", "inline",
                  "--out", str(out)])  # fmt: skip
    err = capsys.readouterr().err
    assert done.value.code == 2 and err.startswith("flexwing: error: --option"), err
    assert "key=value" in err and "beams" not in err, err
    assert not out.exists()


ANALYSIS_FUNCTIONS = ("modes_analysis", "divergence_analysis", "mass_analysis",
                      "flutter_sweep_analysis", "trim_sweep_analysis")  # fmt: skip


@pytest.mark.parametrize("function", ANALYSIS_FUNCTIONS)
def test_a_direct_call_refuses_an_unknown_option_before_any_work(function):
    """The analysis functions called directly (not through run_sweep) refuse an option they do
    not take with the sweep's CaseError, naming the option, its value and the options taken;
    before any work: the aircraft (None here) is never touched (was: the option ignored, or a
    raw TypeError from divergence(**options))."""
    from flexwing import sweep
    from flexwing.errors import CaseError

    with pytest.raises(CaseError) as refused:
        getattr(sweep, function)(None, {"bogus": 3})
    name = function.removesuffix("_analysis").removesuffix("_sweep")
    taken = sweep.ANALYSES[name].options
    assert refused.value.field == "--option bogus" and refused.value.value == 3
    assert str(refused.value).startswith("--option bogus: got 3; expected")
    assert all(option in str(refused.value) for option in taken)
    assert "\n" not in str(refused.value)


@pytest.mark.parametrize("analysis", ["modes", "mass"])
def test_the_sweep_and_a_direct_call_give_the_same_line(tmp_path, capsys, analysis):
    """One message for an unknown option, whether the sweep refuses it or the function does."""
    from flexwing import sweep
    from flexwing.errors import CaseError

    with pytest.raises(CaseError) as refused:
        sweep.ANALYSES[analysis].function(None, {"bogus": 3})
    with pytest.raises(SystemExit) as done:
        cli.main(["sweep", *RD, "--analysis", analysis, "--param", "sweep_deg=0", "--option",
                  "bogus=3", "--scheduler", "inline", "--out", str(tmp_path / "out")])  # fmt: skip
    assert done.value.code == 2
    assert capsys.readouterr().err.strip() == f"flexwing: error: {refused.value}"


def test_an_unknown_swept_option_is_named_as_its_param(tmp_path, capsys):
    """--param option.bogus=1,2: the line names the flag that gave it, not --option."""
    with pytest.raises(SystemExit) as done:
        cli.main(["sweep", *MODES, "--param", "option.bogus=1,2", "--scheduler", "inline",
                  "--out", str(tmp_path / "out")])  # fmt: skip
    err = capsys.readouterr().err
    assert done.value.code == 2 and err.startswith("flexwing: error: --param option.bogus"), err
    assert "modes options among n_modes" in err
