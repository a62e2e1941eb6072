"""The ParaView index DIR/vtk/simulation.pvd lists the frames of this run's history only: an
--overwrite with another --vtk-every indexes none of the earlier run's frames (it moves them
into replaced-*/: ParaView found them missing), a --resume the earlier frames up to its resume
step and its own, none beyond the resume step from a longer earlier run."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

from click.testing import CliRunner

from flexwing.cli import main
from flexwing.io.history import VTKSeries
from flexwing.io.vtk import write_pvd

ELBOW = str(Path(__file__).parents[2] / "examples" / "elbow_cantilever.toml")
RUN = ["simulate", ELBOW, "--time", "0.5", "--no-progress"]  # 10 steps of 0.05 s


def _indexed(pvd: Path) -> list[str]:
    return [d.get("file") for d in ET.parse(pvd).getroot().iter("DataSet")]


def _simulate(out: Path, *args: str) -> None:
    result = CliRunner().invoke(main, [*RUN, "--out", str(out), *args])
    assert result.exit_code == 0, result.output


def test_an_overwrite_indexes_its_own_frames_only_and_each_is_there(tmp_path):
    out = tmp_path / "run"
    _simulate(out, "--vtk-every", "2")
    _simulate(out, "--vtk-every", "5", "--overwrite")
    pvd = out / "vtk" / "simulation.pvd"
    assert _indexed(pvd) == [f"structure_{k:06d}.vtu" for k in (0, 5, 10)]
    assert all((pvd.parent / name).is_file() for name in _indexed(pvd))


def test_a_resume_indexes_the_earlier_frames_up_to_its_step_and_its_own(tmp_path):
    out = tmp_path / "run"
    _simulate(out, "--vtk-every", "2")
    result = CliRunner().invoke(
        main, [*RUN[:3], "1.0", *RUN[4:], "--out", str(out), "--vtk-every", "5", "--resume"]
    )
    assert result.exit_code == 0, result.output
    pvd = out / "vtk" / "simulation.pvd"
    assert _indexed(pvd) == [f"structure_{k:06d}.vtu" for k in (0, 2, 4, 6, 8, 10, 15, 20)]
    assert all((pvd.parent / name).is_file() for name in _indexed(pvd))


class Beam:
    """A stand-in structure: the series' frames are written by ``_frame`` (recorded here)."""


def test_a_resume_before_the_end_of_a_longer_earlier_run_drops_its_later_frames(tmp_path):
    d = tmp_path / "vtk"
    d.mkdir()
    earlier = [(0.1 * k, f"structure_{k:06d}.vtu", 0) for k in range(0, 11, 2)]
    for _, name, _ in earlier:
        (d / name).write_text("earlier")
    write_pvd(d / "simulation.pvd", earlier)
    series = VTKSeries(d, Beam(), 0.1, every=3)
    series._frame = lambda k, state, uv: (d / f"structure_{k:06d}.vtu").write_text("new")
    for k in range(5, 8):  # resumed from the checkpoint of step 4
        series.write(k, 0.1 * k, None, None)
    assert _indexed(series.close()) == [f"structure_{k:06d}.vtu" for k in (0, 2, 4, 6, 7)]
