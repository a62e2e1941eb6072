"""sweep --overwrite deletes nothing: every point of the grid is computed again and written over
its own stored file; a Ctrl-C half-way keeps the earlier run's points (a plain rerun reuses
them); once it finishes, the earlier run's points of another grid are moved into
DIR/replaced-<UTC time>/ (io.outdir) and the NetCDF holds this run's grid only."""

from __future__ import annotations

import os
import signal
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("xarray")
pytest.importorskip("h5netcdf")

from flexwing.io.outdir import REPLACED_PREFIX, read_marker  # noqa: E402
from flexwing.sweep import Analysis, SweepInterrupted, load_sweep, run_sweep  # noqa: E402

CASE = "ricketts-doggett"
GRID = {"n_elements": [4, 5, 6, 7]}


class Note:
    """A file output (as a flutter point's state space): ``save(base)`` writes base.txt."""

    def __init__(self, text: str):
        self.text = text

    def save(self, base: Path) -> list[Path]:
        path = Path(f"{base}.txt")
        path.write_text(self.text)
        return [path]


class Toy:
    """The beam's node count of each point, and which run computed it (``run``); Ctrl-C in
    call ``stop_at``: raised in the point (it is lost) or a SIGINT (the point finishes)."""

    def __init__(self, run: int, stop_at: int | None = None, how: str = "raise"):
        self.run, self.stop_at, self.how, self.calls = run, stop_at, how, 0

    def __call__(self, aircraft, options, files=()):
        self.calls += 1
        if self.calls == self.stop_at and self.how == "raise":
            raise KeyboardInterrupt
        if self.calls == self.stop_at:
            os.kill(os.getpid(), signal.SIGINT)  # as Ctrl-C in the middle of the point
        n = aircraft.structure.n_nodes
        out = {"n_nodes": float(n), "run": float(self.run)}
        if "statespace" in files:
            out["statespace"] = Note(f"run {self.run}, {n} nodes")
        return out


def sweep(out: Path, toy: Toy, grid=GRID, **kw):
    analysis = Analysis("toy", toy, files=("statespace",))
    return run_sweep(CASE, analysis, grid, out, scheduler="inline", **kw)


def files(d: Path) -> dict[str, bytes]:
    """path -> bytes of every file under ``d`` but the hidden ones (the lock, the run marker)
    and the replaced-* folders."""
    named = {p.relative_to(d).as_posix(): p for p in d.rglob("*") if p.is_file()}
    return {n: p.read_bytes() for n, p in named.items() if not n.startswith((".", REPLACED_PREFIX))}


@pytest.fixture
def ctrl_c_raises():
    runner = signal.signal(signal.SIGINT, signal.default_int_handler)  # not ignored
    yield
    signal.signal(signal.SIGINT, runner)


@pytest.mark.parametrize(("how", "n_again"), [("raise", 2), ("sigint", 3)])
def test_an_interrupted_overwrite_keeps_the_earlier_points_and_a_rerun_reuses_them(
    how, n_again, tmp_path, ctrl_c_raises
):
    out = tmp_path / "out"
    first = sweep(out, Toy(1))
    before = files(out)
    keys = [r["key"] for r in first.records]
    with pytest.raises(SweepInterrupted) as stopped:
        sweep(out, Toy(2, stop_at=3, how=how), overwrite=True)
    after = files(out)
    # before the fix the points folder was deleted first: only the n_again points were left
    assert set(after) == set(before) and not list(out.glob(REPLACED_PREFIX + "*"))
    assert f"{n_again} of 4 points computed again are kept" in str(stopped.value)
    kept = keys[n_again:]  # the points the overwrite did not reach
    for key in keys:
        json_, note = f"points/{key}.json", f"points/{key}/statespace.txt"
        if key in kept:  # not reached: the earlier run's point, byte for byte
            assert (after[json_], after[note]) == (before[json_], before[note])
        else:
            assert after[json_] != before[json_] and after[note].startswith(b"run 2")
    for name in ("sweep.nc", "summary.csv", "sweep.json"):  # the earlier results, untouched
        assert after[name] == before[name]
    marker = read_marker(out)
    assert marker["status"] == "failed"
    assert {f"points/{k}.json" for k in kept} <= set(marker["replacing"]["files"])

    # a point's key is its fingerprint: a changed case reuses no point of either run ...
    changed = sweep(out, Toy(3), sets={"sweep_deg": -5.0})
    assert (changed.n_reused, changed.recomputed) == (0, {"case changed": 4})
    # ... and the same case reuses the points of both: each is that case's result
    resumed = sweep(out, Toy(4))
    assert (resumed.n_reused, resumed.n_computed) == (4, 0)
    assert resumed.resumed_from == str(out) and resumed.earlier_run == "finished"
    ds = load_sweep(out)
    np.testing.assert_array_equal(ds["run"].values, [2.0] * n_again + [1.0] * (4 - n_again))
    np.testing.assert_array_equal(ds["n_nodes"].values, first.dataset["n_nodes"].values)
    assert not list(out.glob(REPLACED_PREFIX + "*"))  # a resume moves nothing


def test_a_finished_overwrite_of_a_smaller_grid_moves_the_other_points_aside(tmp_path, capsys):
    out = tmp_path / "out"
    first = sweep(out, Toy(1))
    before = files(out)
    gone = [r["key"] for r in first.records[2:]]  # n_elements 6 and 7
    capsys.readouterr()
    second = sweep(out, Toy(2), grid={"n_elements": [4, 5]}, overwrite=True)
    assert (second.n_computed, second.recomputed) == (2, {"overwrite": 2})
    [folder] = sorted(out.glob(REPLACED_PREFIX + "*"))
    stale = [f"points/{k}.json" for k in gone] + [f"points/{k}/statespace.txt" for k in gone]
    assert files(folder) == {name: before[name] for name in stale}  # moved whole, not deleted
    assert all(not (out / name).exists() for name in stale)
    assert f"moved 4 files of the earlier 'sweep' run that this run did not write to {folder}/" in (
        capsys.readouterr().err
    )
    ds = load_sweep(out)  # this run's grid only
    assert ds["n_elements"].values.tolist() == [4, 5]
    np.testing.assert_array_equal(ds["run"].values, [2.0, 2.0])
    assert len((out / "summary.csv").read_text().splitlines()) == 3
    kept = sorted(n for n in files(out) if n.startswith("points/"))
    assert kept == sorted(
        f"points/{r['key']}{tail}" for r in second.records for tail in (".json", "/statespace.txt")
    )
    assert read_marker(out)["replaced"] == {"folder": folder.name + "/", "files": 4,
                                            "command": "sweep"}  # fmt: skip


def test_a_rerun_after_an_interrupted_overwrite_claims_the_points_it_reuses(
    tmp_path, capsys, ctrl_c_raises
):
    out = tmp_path / "out"
    first = sweep(out, Toy(1))
    keys = [r["key"] for r in first.records]
    with pytest.raises(SweepInterrupted):
        sweep(out, Toy(2, stop_at=3), overwrite=True)
    capsys.readouterr()
    resumed = sweep(out, Toy(3))
    assert (resumed.n_reused, resumed.n_computed) == (4, 0)
    # before the fix the 2 points the overwrite did not reach were the earlier run's
    assert "left for the next --overwrite" not in capsys.readouterr().err
    own = {f"points/{k}{tail}" for k in keys for tail in (".json", "/statespace.txt")}
    marker = read_marker(out)
    assert own <= set(marker["files"]) and not own & set(
        marker.get("replacing", {}).get("files", [])
    )

    before = files(out)
    sweep(out, Toy(4), grid={"n_elements": [4, 5]}, overwrite=True)
    [folder] = sorted(out.glob(REPLACED_PREFIX + "*"))
    gone = {f"points/{k}{tail}" for k in keys[2:] for tail in (".json", "/statespace.txt")}
    assert files(folder) == {name: before[name] for name in gone}
