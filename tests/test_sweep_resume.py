"""Sweep resume reuses a point only for the same computation; one sweep per folder; the local
cluster's dashboard on the loopback interface (issue 14, items 4 and 7, dashboard defect)."""

from __future__ import annotations

import fcntl
import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("xarray")
pytest.importorskip("h5netcdf")

from flexwing import cli  # noqa: E402
from flexwing.io.outdir import LOCK_NAME  # noqa: E402
from flexwing.sweep import run_sweep  # noqa: E402

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "ricketts_doggett.toml"
GRID = {"beams.0.n_elements": [4, 6]}  # the cheapest case file: two coarse beams, dense modes
INLINE = dict(scheduler="inline", options={"n_modes": 3})


def _case_file(tmp_path: Path) -> Path:
    case = tmp_path / "wing.toml"
    shutil.copy(EXAMPLE, case)
    return case


def _stiffen(case: Path) -> None:
    """Edit the file in place: four times the flapwise stiffness (EI2)."""
    text = case.read_text()
    assert "EI2 = 8.72380996916" in text
    case.write_text(text.replace("EI2 = 8.72380996916", "EI2 = 34.89523987664"))


def test_editing_the_case_file_recomputes_every_point_and_says_why(tmp_path):
    case, out = _case_file(tmp_path), tmp_path / "out"
    first = run_sweep(str(case), "modes", GRID, out, **INLINE)
    assert (first.n_computed, first.recomputed) == (2, {"new point": 2})
    _stiffen(case)
    second = run_sweep(str(case), "modes", GRID, out, **INLINE)
    # before the fix the key hashed the path: both old points were reused (n_computed 0)
    assert (second.n_reused, second.n_computed) == (0, 2)
    assert second.recomputed == {"case changed": 2}
    fresh = run_sweep(str(case), "modes", GRID, tmp_path / "fresh", **INLINE)
    np.testing.assert_array_equal(
        second.dataset["frequency_hz"].values, fresh.dataset["frequency_hz"].values
    )
    # flapwise bending frequencies scale with sqrt(EI2): the first one doubles, but for the
    # shear flexibility and rotary inertia of the beam, which enter at about 1e-4 here
    ratio = second.dataset["frequency_1_hz"].values / first.dataset["frequency_1_hz"].values
    np.testing.assert_allclose(ratio, 2.0, rtol=1e-3)
    again = run_sweep(str(case), "modes", GRID, out, **INLINE)
    assert (again.n_reused, again.n_computed, again.recomputed) == (2, 0, {})


def test_a_changed_set_option_or_version_is_computed_again(tmp_path, monkeypatch):
    import flexwing

    out = tmp_path / "out"
    args = ("ricketts-doggett", "modes", {"sweep_deg": [0, -15]}, out)
    run_sweep(*args, sets={"n_elements": 4}, **INLINE)
    # the default written out is the same case: reused
    assert run_sweep(*args, sets={"n_elements": 4, "m_chordwise": 8}, **INLINE).n_reused == 2
    r = run_sweep(*args, sets={"n_elements": 6}, **INLINE)
    assert r.recomputed == {"case changed": 2}
    r = run_sweep(*args, sets={"n_elements": 6}, scheduler="inline", options={"n_modes": 4})
    assert r.recomputed == {"options changed": 2}
    monkeypatch.setattr(flexwing, "__version__", "999.0")
    r = run_sweep(*args, sets={"n_elements": 6}, scheduler="inline", options={"n_modes": 4})
    assert r.recomputed == {"version changed": 2}
    bigger = run_sweep(
        "ricketts-doggett", "modes", {"sweep_deg": [0, -15, -30]}, out,
        sets={"n_elements": 6}, scheduler="inline", options={"n_modes": 4},
    )  # fmt: skip
    assert (bigger.n_reused, bigger.recomputed) == (2, {"new point": 1})


def test_cli_summary_counts_reused_and_recomputed_points(tmp_path, capsys):
    case, out = _case_file(tmp_path), tmp_path / "out"
    args = ["sweep", str(case), "--analysis", "modes", "--param", "beams.0.n_elements=4,6"]
    args += ["--option", "n_modes=3", "--scheduler", "inline", "--out", str(out)]
    with pytest.raises(SystemExit) as done:
        cli.main([*args, "--json"])
    assert done.value.code == 0
    _stiffen(case)
    capsys.readouterr()
    with pytest.raises(SystemExit) as done:
        cli.main([*args, "--json"])
    assert done.value.code == 0
    data = json.loads(capsys.readouterr().out)
    assert (data["n_reused"], data["n_computed"]) == (0, 2)
    assert data["recomputed"] == {"case changed": 2}
    stored = json.loads((out / "sweep.json").read_text())["last_run"]
    assert stored["recomputed"] == {"case changed": 2}
    with pytest.raises(SystemExit):
        cli.main([*args, "--set", "beams.0.root_section.GJ=20.0", "--no-progress"])
    text = capsys.readouterr().out
    assert "0 reused, 2 computed (case changed: 2)" in " ".join(text.split())


def _snapshot(folder: Path) -> dict[str, tuple[bytes, int]]:
    """Every file below ``folder`` but the lock file: its bytes and mtime."""
    skip = {LOCK_NAME}
    return {
        str(p.relative_to(folder)): (p.read_bytes(), p.stat().st_mtime_ns)
        for p in sorted(folder.rglob("*"))
        if p.is_file() and p.name not in skip
    }


def test_second_sweep_into_a_busy_folder_is_refused_and_touches_nothing(tmp_path, capsys):
    out = tmp_path / "out"
    args = ["sweep", "ricketts-doggett", "--analysis", "modes", "--param", "sweep_deg=0,-15"]
    args += ["--set", "n_elements=4", "--scheduler", "inline", "--out", str(out)]
    with pytest.raises(SystemExit) as done:
        cli.main([*args, "--json"])
    assert done.value.code == 0
    before = _snapshot(out)
    capsys.readouterr()
    # another process's sweep holds the folder's lock (flock conflicts between open files)
    with open(out / LOCK_NAME, "a+") as other:
        fcntl.flock(other.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        with pytest.raises(SystemExit) as done:
            cli.main([*args, "--param", "m_chordwise=4,6", "--json"])
        err = capsys.readouterr().err
        assert done.value.code == 2
        assert len(err.strip().splitlines()) == 1 and "--out" in err and "holds it" in err
        assert _snapshot(out) == before
    with pytest.raises(SystemExit) as done:  # free again: it resumes, all points reused
        cli.main([*args, "--json"])
    assert json.loads(capsys.readouterr().out)["n_reused"] == 2


def test_local_cluster_dashboard_listens_on_loopback_unless_asked(monkeypatch):
    import dask.distributed

    from flexwing import sweep

    seen = []
    monkeypatch.setattr(dask.distributed, "LocalCluster", lambda **kw: seen.append(kw))
    sweep._local_cluster(1)
    sweep._local_cluster(1, ":8787")
    assert seen[0]["dashboard_address"] == "127.0.0.1:0"  # was ":0", every interface
    assert seen[1]["dashboard_address"] == ":8787"


def test_cli_passes_the_dashboard_address_on(tmp_path, monkeypatch):
    from flexwing import sweep

    seen = []

    def fake_run_sweep(*args, **kwargs):
        seen.append(kwargs["dashboard_address"])
        raise sweep.SweepInterrupted(Path(os.devnull), 0, 1)

    monkeypatch.setattr(sweep, "run_sweep", fake_run_sweep)
    base = ["sweep", "sfw", "--analysis", "mass", "--param", "mass_span_fraction=0.1"]
    for extra, expected in (([], "127.0.0.1:0"), (["--dashboard-address", ":0"], ":0")):
        with pytest.raises(SystemExit) as done:
            cli.main([*base, "--out", str(tmp_path), *extra])
        assert done.value.code == 130
        assert seen[-1] == expected


def test_tree_digest_covers_every_python_file_and_only_those(tmp_path):
    from flexwing.sweep import source_digest, tree_digest

    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "a.py").write_text("x = 1\n")
    (pkg / "sub" / "b.py").write_text("y = 2\n")
    first = tree_digest(pkg)
    (pkg / "notes.txt").write_text("not code")
    (pkg / "sub" / "b.pyc").write_bytes(b"\0")
    assert tree_digest(pkg) == first
    (pkg / "sub" / "b.py").write_text("y = 3\n")
    assert tree_digest(pkg) != first
    (pkg / "sub" / "b.py").write_text("y = 2\n")
    (pkg / "sub" / "b.py").rename(pkg / "b.py")  # same bytes, another module
    assert tree_digest(pkg) != first
    assert source_digest() == source_digest() and len(source_digest()) == 16


def test_changed_code_of_the_same_version_is_computed_again(tmp_path, monkeypatch):
    from flexwing import sweep

    args = ("ricketts-doggett", "modes", {"sweep_deg": [0, -15]}, tmp_path / "out")
    kw = dict(sets={"n_elements": 4}, **INLINE)
    assert run_sweep(*args, **kw).recomputed == {"new point": 2}
    assert run_sweep(*args, **kw).n_reused == 2
    # an edit of flexwing's source keeps __version__ (0.1.0 during development): before the
    # source digest was part of the key both stale points were reused
    monkeypatch.setattr(sweep, "source_digest", lambda: "0123456789abcdef")
    r = run_sweep(*args, **kw)
    assert (r.n_reused, r.recomputed) == (0, {"code changed": 2})
    assert run_sweep(*args, **kw).n_reused == 2  # and these are reused by the same code


def test_rerun_resumes_and_says_so_overwrite_computes_every_point(tmp_path, capsys):
    out = tmp_path / "out"
    args = ["sweep", "ricketts-doggett", "--analysis", "modes", "--param", "sweep_deg=0,-15"]
    args += ["--set", "n_elements=4", "--scheduler", "inline", "--no-progress", "--out", str(out)]
    with pytest.raises(SystemExit) as done:
        cli.main(args)
    assert done.value.code == 0
    assert "resumed from" not in capsys.readouterr().out
    with pytest.raises(SystemExit) as done:  # a rerun into a finished sweep folder resumes
        cli.main(args)
    text = " ".join(capsys.readouterr().out.split())
    assert done.value.code == 0
    assert f"resumed from {out} (a finished sweep): 2 points reused" in text
    assert "2 points: 2 reused, 0 computed" in text
    stale = run_sweep("ricketts-doggett", "modes", {"sweep_deg": [-30]}, out,
                      sets={"n_elements": 4}, scheduler="inline")  # fmt: skip
    assert stale.resumed_from is None  # nothing of the folder reused
    before = {p.name: p.read_bytes() for p in (out / "points").glob("*.json")}
    assert len(before) == 3
    with pytest.raises(SystemExit) as done:
        cli.main([*args, "--overwrite", "--json"])
    data = json.loads(capsys.readouterr().out)
    assert done.value.code == 0
    assert (data["n_reused"], data["n_computed"]) == (0, 2)
    assert data["recomputed"] == {"overwrite": 2} and data["resumed_from"] is None
    after = {p.name: p.read_bytes() for p in (out / "points").glob("*.json")}
    assert set(after) < set(before)  # the old points written over, the -30 deg one moved aside
    [moved] = [p.name for p in out.glob("replaced-*/points/*.json")]
    assert moved in before and moved not in after
    assert all(after[k] != before[k] for k in after)  # written again (their finish time)
    for k in after:  # the same computation: the same result
        assert json.loads(after[k])["result"] == json.loads(before[k])["result"]
