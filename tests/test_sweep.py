"""Parametric sweeps on Dask: same numbers as single runs, worker death, resume, failed points.

One LocalCluster of two worker processes is shared by the module (through its scheduler
address, the "existing cluster" path); the CLI test starts its own local cluster.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("dask.distributed")
pytest.importorskip("xarray")
pytest.importorskip("h5netcdf")

import cloudpickle  # noqa: E402
from click.testing import CliRunner  # noqa: E402
from dask.distributed import LocalCluster  # noqa: E402

from flexwing.cases import get_case  # noqa: E402
from flexwing.cli.sweep import sweep as sweep_command  # noqa: E402
from flexwing.errors import CaseError  # noqa: E402
from flexwing.structure.mass import mass_properties  # noqa: E402
from flexwing.structure.modal import modal_analysis  # noqa: E402
from flexwing.sweep import (  # noqa: E402
    Analysis,
    load_sweep,
    modes_analysis,
    parse_params,
    point_path,
    read_point,
    run_sweep,
)

# the test's own analyses are shipped to the workers by value (the test module is not
# importable there)
cloudpickle.register_pickle_by_value(sys.modules[__name__])

RD_SMALL = {"n_elements": 8}
SWEEPS = [0, -15, -30]


@pytest.fixture(scope="module")
def scheduler():
    cluster = LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0"
    )
    try:
        yield cluster.scheduler_address
    finally:
        cluster.close()


def _counting_modes(aircraft, options):
    """modes, appending one line per computation to options['counter']."""
    with open(options["counter"], "a") as fh:
        fh.write(f"{aircraft.parameters['sweep_deg']}\n")
    return modes_analysis(aircraft, {})


def _dying_modes(aircraft, options):
    """modes, but the worker process dies on its first attempt at sweep_deg = -15."""
    marker = Path(options["marker"])
    if aircraft.parameters["sweep_deg"] == -15 and not marker.exists():
        marker.write_text(str(os.getpid()))
        os._exit(1)
    with open(options["counter"], "a") as fh:
        fh.write(f"{aircraft.parameters['sweep_deg']} {os.getpid()}\n")
    return modes_analysis(aircraft, {})


def test_modes_sweep_equals_single_runs(tmp_path, scheduler):
    r = run_sweep(
        "ricketts-doggett",
        "modes",
        {"sweep_deg": SWEEPS},
        tmp_path,
        sets=RD_SMALL,
        scheduler=scheduler,
    )
    assert (r.n_points, r.n_computed, r.n_failed) == (3, 3, 0)
    ds = load_sweep(tmp_path)
    assert list(ds["sweep_deg"].values) == SWEEPS
    for s in SWEEPS:
        wing = get_case("ricketts-doggett", {**RD_SMALL, "sweep_deg": s})
        f = modal_analysis(wing.structure, n_modes=6).elastic_frequencies_hz
        np.testing.assert_allclose(ds["frequency_hz"].sel(sweep_deg=s).values, f, rtol=1e-12)
        assert ds["frequency_1_hz"].sel(sweep_deg=s).item() == pytest.approx(f[0], rel=1e-12)
    # forward sweep lowers the first (bending) frequency of this wing
    assert np.all(np.diff(ds["frequency_1_hz"].values) < 0)
    for name in ("sweep.nc", "summary.csv", "sweep.json"):
        assert (tmp_path / name).stat().st_size > 0
    assert (tmp_path / "sweep.png").stat().st_size > 10_000
    lines = (tmp_path / "summary.csv").read_text().splitlines()
    assert lines[0].startswith("sweep_deg,status,frequency_1_hz") and len(lines) == 4


def test_sfw_mass_sweep_equals_single_runs(tmp_path, scheduler):
    fractions = [0.1, 0.2, 0.3]
    r = run_sweep("sfw", "mass", {"mass_span_fraction": fractions}, tmp_path, scheduler=scheduler)
    assert r.n_failed == 0
    ds = r.dataset
    for x in fractions:
        p = mass_properties(get_case("sfw", {"mass_span_fraction": x})).to_dict()
        row = ds.sel(mass_span_fraction=x)
        assert row["mass_kg"].item() == pytest.approx(p["mass_kg"], rel=1e-12)
        assert row["I_roll_kgm2"].item() == pytest.approx(p["I_roll_kgm2"], rel=1e-12)
        assert row["cg_x_A_m"].item() == pytest.approx(p["cg_A_m"][0], rel=1e-12)
    # the lumped masses move outboard: the roll inertia grows, the mass does not change
    assert np.all(np.diff(ds["I_roll_kgm2"].values) > 0)
    assert np.ptp(ds["mass_kg"].values) < 1e-9 * ds["mass_kg"].values[0]


def test_killed_worker_is_retried_and_no_point_is_lost(tmp_path, scheduler):
    marker, counter = tmp_path / "died", tmp_path / "counter"
    analysis = Analysis("dying-modes", _dying_modes, {"frequency_hz": ("mode",)})
    opts = {"marker": str(marker), "counter": str(counter)}
    out = tmp_path / "out"
    r = run_sweep(
        "ricketts-doggett",
        analysis,
        {"sweep_deg": SWEEPS},
        out,
        sets=RD_SMALL,
        options=opts,
        scheduler=scheduler,
    )
    assert marker.exists(), "the worker did not die: the test tested nothing"
    assert r.n_failed == 0 and all(rec["status"] == "done" for rec in r.records)
    died_pid = int(marker.read_text())
    runs = [line.split() for line in counter.read_text().splitlines()]
    assert sorted(float(s) for s, _ in runs) == sorted(SWEEPS)  # each point exactly once
    rec = next(rec for rec in r.records if rec["parameters"]["sweep_deg"] == -15)
    assert not rec["worker"].endswith(f":{died_pid}")
    ref = modes_analysis(get_case("ricketts-doggett", {**RD_SMALL, "sweep_deg": -15}), {})
    assert rec["result"]["frequency_1_hz"] == pytest.approx(ref["frequency_1_hz"], rel=1e-12)


def test_rerun_of_interrupted_sweep_computes_only_missing_points(tmp_path, scheduler):
    counter = tmp_path / "counter"
    analysis = Analysis("counting-modes", _counting_modes, {"frequency_hz": ("mode",)})
    kwargs = dict(
        sets=RD_SMALL, options={"counter": str(counter)}, scheduler=scheduler, progress=False
    )
    out = tmp_path / "out"
    first = run_sweep("ricketts-doggett", analysis, {"sweep_deg": SWEEPS}, out, **kwargs)
    assert first.n_computed == 3 and len(counter.read_text().splitlines()) == 3
    # interrupt: one point never finished, another was being written (a stray temp file and a
    # truncated record do not count as done)
    keys = [rec["key"] for rec in first.records]
    point_path(out, keys[1]).unlink()
    truncated = point_path(out, keys[2])
    truncated.write_text(truncated.read_text()[:40])
    (out / "points" / f".{keys[0]}.json.x.tmp").write_text("{")
    kept = point_path(out, keys[0]).stat().st_mtime_ns
    counter.write_text("")
    second = run_sweep("ricketts-doggett", analysis, {"sweep_deg": SWEEPS}, out, **kwargs)
    assert (second.n_computed, second.n_reused) == (2, 1)
    assert sorted(float(x) for x in counter.read_text().split()) == [-30.0, -15.0]
    assert point_path(out, keys[0]).stat().st_mtime_ns == kept
    np.testing.assert_array_equal(
        second.dataset["frequency_hz"].values, first.dataset["frequency_hz"].values
    )
    counter.write_text("")
    third = run_sweep("ricketts-doggett", analysis, {"sweep_deg": SWEEPS}, out, **kwargs)
    assert third.n_computed == 0 and counter.read_text() == ""
    # a larger grid reuses the points it shares with the old one
    bigger = run_sweep("ricketts-doggett", analysis, {"sweep_deg": [*SWEEPS, -45]}, out, **kwargs)
    assert (bigger.n_computed, bigger.n_reused) == (1, 3)


def test_failing_point_is_recorded_and_the_others_complete(tmp_path, scheduler):
    r = run_sweep(
        "ricketts-doggett",
        "modes",
        {"sweep_deg": [0, -75, -30]},
        tmp_path,
        sets=RD_SMALL,
        scheduler=scheduler,
    )
    assert r.n_failed == 1 and r.n_computed == 3
    bad = r.records[1]
    assert bad["status"] == "failed" and "sweep_deg" in bad["error"]
    assert "[-60, 60]" in bad["error"] and "CaseError" in bad["traceback"]
    assert [rec["status"] for rec in r.records] == ["done", "failed", "done"]
    ds = load_sweep(tmp_path)
    assert np.isnan(ds["frequency_1_hz"].sel(sweep_deg=-75).item())
    assert ds["status"].sel(sweep_deg=-75).item() == "failed"
    assert "[-60, 60]" in ds["error"].sel(sweep_deg=-75).item()
    assert read_point(point_path(tmp_path, bad["key"]))["status"] == "failed"
    assert "failed" in (tmp_path / "summary.csv").read_text()


def test_two_parameter_grid_inline(tmp_path):
    params = parse_params(["sweep_deg=0,-30", "n_elements=4:8:4"])
    assert params == {"sweep_deg": [0, -30], "n_elements": [4, 8]}
    assert parse_params(["rho=0.5:1.0:0.25"])["rho"] == [0.5, 0.75, 1.0]
    r = run_sweep(
        "ricketts-doggett", "modes", params, tmp_path, scheduler="inline", options={"n_modes": 3}
    )
    ds = r.dataset
    assert ds["frequency_hz"].dims == ("sweep_deg", "n_elements", "mode")
    assert ds["frequency_hz"].shape == (2, 2, 3)
    wing = get_case("ricketts-doggett", {"sweep_deg": -30, "n_elements": 4})
    f = modal_analysis(wing.structure, n_modes=3)
    assert ds["frequency_1_hz"].sel(sweep_deg=-30, n_elements=4).item() == pytest.approx(
        f.elastic_frequencies_hz[0], rel=1e-12
    )


def test_bad_commands_fail_before_any_work(tmp_path):
    with pytest.raises(CaseError, match="one of"):
        run_sweep("ricketts-doggett", "nope", {"sweep_deg": [0]}, tmp_path, scheduler="inline")
    with pytest.raises(CaseError, match="ricketts-doggett parameter"):
        run_sweep("ricketts-doggett", "modes", {"sweeep": [0]}, tmp_path, scheduler="inline")
    r = CliRunner().invoke(
        sweep_command,
        ["ricketts-doggett", "--analysis", "modes", "--param", "x", "--out", str(tmp_path)],
    )
    assert r.exit_code == 2 and "name=v1,v2" in r.output


def test_cli_local_cluster(tmp_path):
    args = ["sfw", "--analysis", "mass", "--param", "mass_span_fraction=0.1,0.2"]
    args += ["--workers", "2", "--out", str(tmp_path), "--json"]
    r = CliRunner().invoke(sweep_command, args)
    assert r.exit_code == 0, r.output
    data = json.loads(r.output)
    assert data["n_points"] == 2 and data["n_failed"] == 0
    again = json.loads(CliRunner().invoke(sweep_command, args).output)
    assert again["n_computed"] == 0 and again["n_reused"] == 2


def test_swept_analysis_option_and_ragged_outputs(tmp_path):
    """option.NAME sweeps an analysis option; array outputs of different lengths are padded."""
    params = {"sweep_deg": [0, -30], "option.n_modes": [2, 3]}
    r = run_sweep("ricketts-doggett", "modes", params, tmp_path, sets=RD_SMALL, scheduler="inline")
    f = load_sweep(tmp_path)["frequency_hz"]
    assert f.dims == ("sweep_deg", "option.n_modes", "mode") and f.shape == (2, 2, 3)
    assert np.isnan(f.values[:, 0, 2]).all() and np.isfinite(f.values[:, 1, :]).all()
    wing = get_case("ricketts-doggett", {**RD_SMALL, "sweep_deg": -30})
    ref = modal_analysis(wing.structure, n_modes=3).elastic_frequencies_hz
    np.testing.assert_allclose(f.sel({"sweep_deg": -30, "option.n_modes": 3}), ref, rtol=1e-12)
    assert r.records[0]["parameters"] == {"sweep_deg": 0, "option.n_modes": 2}
    with pytest.raises(CaseError, match="not also swept"):
        run_sweep(
            "ricketts-doggett", "modes", params, tmp_path, options={"n_modes": 4},
            scheduler="inline",
        )  # fmt: skip


def test_registry_has_the_analyses_and_trim_needs_a_speed(tmp_path):
    from flexwing.sweep import ANALYSES

    assert {"modes", "divergence", "mass"} <= set(ANALYSES)
    if "trim" in ANALYSES:  # refused before any point runs (it was a failed point)
        with pytest.raises(CaseError, match="--option speed"):
            run_sweep("sfw", "trim", {"mass_span_fraction": [0.1]}, tmp_path, scheduler="inline")
        assert not tmp_path.joinpath("points").exists()


FLUTTER_SMALL = {"n_elements": 6, "m_chordwise": 3}  # the torsion hump crosses near 31 m/s
FLUTTER_OPTIONS = {"speeds": "20:140:10", "n_modes": 4, "wake_chords": 3}


def test_flutter_sweep_stores_each_points_state_space(tmp_path):
    from flexwing.linear.statespace import load_npz

    scipy_io = pytest.importorskip("scipy.io")
    args = ("ricketts-doggett", "flutter", {"sweep_deg": [0, -15]}, tmp_path)
    kw = dict(sets=FLUTTER_SMALL, options=FLUTTER_OPTIONS, scheduler="inline")
    r = run_sweep(*args, **kw)
    assert r.n_failed == 0
    ds = load_sweep(tmp_path)
    for rec in r.records:
        res = rec["result"]
        key = rec["key"]
        assert res["statespace_npz"] == f"points/{key}/statespace.npz"
        assert res["statespace_mat"] == f"points/{key}/statespace.mat"
        assert rec["files"]["statespace"] == [res["statespace_npz"], res["statespace_mat"]]
        assert read_point(point_path(tmp_path, key))["files"] == rec["files"]
        sel = ds.sel(sweep_deg=rec["parameters"]["sweep_deg"])
        assert sel["statespace_npz"].item() == res["statespace_npz"]
        # the model at the flutter speed: its least stable eigenvalue is on the unit circle
        ss = load_npz(tmp_path / res["statespace_npz"])
        assert res["statespace_speed_ms"] == pytest.approx(res["flutter_speed_ms"])
        assert ss.n_states == res["statespace_n_states"] == len(ss.state_names)
        assert ss.dt > 0 and ss.output_names[-1] == "Fz_aero"
        assert np.abs(ss.eigenvalues()).max() == pytest.approx(1.0, abs=1e-4)
        mat = scipy_io.loadmat(tmp_path / res["statespace_mat"])
        np.testing.assert_array_equal(mat["A"], ss.A)
        assert mat["dt"].item() == pytest.approx(ss.dt)
    csv_text = (tmp_path / "summary.csv").read_text()
    assert "statespace_npz" in csv_text.splitlines()[0]
    assert r.records[0]["result"]["statespace_npz"] in csv_text
    again = run_sweep(*args, **kw)  # resume: nothing computed, files kept
    assert (again.n_computed, again.n_reused) == (0, 2)


def test_state_space_switched_off_and_asked_for_later(tmp_path):
    args = ("ricketts-doggett", "flutter", {"sweep_deg": [0]}, tmp_path)
    options = {**FLUTTER_OPTIONS, "speeds": "10:30:5"}  # below the hump: no flutter
    kw = dict(sets=FLUTTER_SMALL, options=options, scheduler="inline")
    off = run_sweep(*args, **kw, save_statespace=False)
    assert "statespace_npz" not in off.records[0]["result"]
    assert not (tmp_path / "points" / off.records[0]["key"]).exists()
    assert run_sweep(*args, **kw, save_statespace=False).n_computed == 0
    on = run_sweep(*args, **kw)  # the point has no state space: computed again
    res = on.records[0]["result"]
    assert on.n_computed == 1 and (tmp_path / res["statespace_npz"]).exists()
    assert np.isnan(res["flutter_speed_ms"]) and res["statespace_speed_ms"] == 30.0  # last speed
    with pytest.raises(CaseError, match="save-statespace"):
        run_sweep(
            "ricketts-doggett", "modes", {"sweep_deg": [0]}, tmp_path / "m",
            scheduler="inline", save_statespace=True,
        )  # fmt: skip


def test_cli_flutter_sweep_on_a_local_cluster_writes_state_spaces(tmp_path):
    args = ["ricketts-doggett", "--analysis", "flutter", "--param", "sweep_deg=0,-15"]
    for k, v in FLUTTER_SMALL.items():
        args += ["--set", f"{k}={v}"]
    for k, v in FLUTTER_OPTIONS.items():
        args += ["--option", f"{k}={v}"]
    args += ["--workers", "2", "--out", str(tmp_path), "--json"]
    r = CliRunner().invoke(sweep_command, args)
    assert r.exit_code == 0, r.output
    assert len(list((tmp_path / "points").glob("*/statespace.npz"))) == 2
    assert len(list((tmp_path / "points").glob("*/statespace.mat"))) == 2
    r = CliRunner().invoke(sweep_command, [*args, "--no-save-statespace"])
    assert json.loads(r.output)["n_computed"] == 0  # done points with files are reused


def test_flutter_sweep_grid_starting_unstable_says_so(tmp_path, capsys, monkeypatch):
    """Onset 54.5 m/s on this mesh (issue 14 item 1): a grid 60:80:10 starts unstable. Its
    flutter_speed_ms is NaN, which must not read as "no flutter": the table says so in words
    and summary.csv carries unstable_at_first_speed."""
    import csv

    from flexwing import cli

    monkeypatch.setenv("COLUMNS", "200")  # the table on one line per point
    args = ["sweep", "ricketts-doggett", "--analysis", "flutter", "--param", "option.rho=1.0"]
    args += ["--set", "n_elements=10", "--set", "m_chordwise=4", "--option", "n_modes=8"]
    args += ["--option", "wake_chords=5", "--no-save-statespace", "--scheduler", "inline"]
    args += ["--no-progress"]
    rows = {}
    for first in (60, 40):
        out = tmp_path / f"from{first}"
        with pytest.raises(SystemExit) as done:
            cli.main([*args, "--option", f"speeds={first}:80:10", "--out", str(out)])
        assert done.value.code == 0
        rows[first] = (capsys.readouterr().out, next(csv.DictReader(open(out / "summary.csv"))))
    text, row = rows[60]
    assert "unstable at first speed (< 60 m/s)" in text  # was "nan"
    assert row["unstable_at_first_speed"] == "1" and row["flutter_speed_ms"] == "nan"
    text, row = rows[40]  # the same wing from below the onset: flutter found, in the grid
    assert "unstable at first speed" not in text
    assert row["unstable_at_first_speed"] == "0"
    assert 40 < float(row["flutter_speed_ms"]) < 60  # 54.5 m/s
