"""Atomic text and JSON files: the old file or the whole new one, never a part, no leftovers."""

import json
import os
import stat

import pytest

from flexwing.io.atomic import atomic_write_json, atomic_write_text


def test_writes_the_whole_file_and_leaves_no_temporary(tmp_path):
    path = atomic_write_json(tmp_path / "sub" / "out.json", {"flutter_speed_ms": 106.5})
    assert json.loads(path.read_text()) == {"flutter_speed_ms": 106.5}
    assert sorted(p.name for p in path.parent.iterdir()) == ["out.json"]


def test_permissions_are_those_of_a_plain_write(tmp_path):
    plain = tmp_path / "plain.json"
    plain.write_text("{}")
    atomic = atomic_write_json(tmp_path / "atomic.json", {})
    assert (atomic.stat().st_mode & 0o777) == (plain.stat().st_mode & 0o777)


def test_a_failed_write_keeps_the_old_file(tmp_path, monkeypatch):
    path = atomic_write_text(tmp_path / "points.csv", "old\n")

    def fail(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", fail)
    with pytest.raises(OSError, match="disk full"):
        atomic_write_text(path, "new\n")
    assert path.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["points.csv"]


def test_atomic_path_removes_the_temporary_when_the_writer_fails(tmp_path):
    """atomic_path is what write_netcdf uses: a writer that raises leaves the old file."""
    from flexwing.io.atomic import atomic_path

    path = atomic_write_text(tmp_path / "sweep.nc", "old")
    with pytest.raises(RuntimeError), atomic_path(path) as tmp:
        tmp.write_text("half")
        raise RuntimeError("writer failed")
    assert path.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sweep.nc"]


def test_a_failed_fsync_of_the_file_is_raised_and_keeps_the_old_file(tmp_path, monkeypatch):
    """The new bytes that may not be on disk never replace the old file (as before the fsync
    moved into atomic_path); only the directory's fsync may fail quietly (Windows)."""
    path = atomic_write_text(tmp_path / "history.h5.checkpoint.h5", "old\n")
    real_fsync = os.fsync

    def fail_on_files(fd):
        if not stat.S_ISDIR(os.fstat(fd).st_mode):
            raise OSError(5, "Input/output error")
        real_fsync(fd)

    monkeypatch.setattr(os, "fsync", fail_on_files)
    with pytest.raises(OSError, match="Input/output error"):
        atomic_write_text(path, "new\n")
    assert path.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == [path.name]
