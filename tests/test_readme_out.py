"""README's "--out DIR writes" paragraph is true when tried: every file it names for a command
is written by that command (the structural simulate's figure and ParaView series included,
which the README said it did not write)."""

from __future__ import annotations

from pathlib import Path

import pytest
from click.testing import CliRunner

from flexwing.cli import main

ROOT = Path(__file__).resolve().parents[1]
ELBOW = str(ROOT / "examples" / "elbow_cantilever.toml")
RD = ["ricketts-doggett", "--set", "n_elements=4", "--set", "m_chordwise=2"]
RUNS = {  # command line, the files README names for it
    "modes": (["modes", ELBOW], ["modes.h5", "modes.png", "modes_vtk"]),
    "static": (["static", *RD, "--speed", "30", "--alpha", "1"],
               ["static_aeroelastic.h5", "static.png", "static.vtu", "lattice.vtu", "wake.vtu"]),
    "divergence": (["divergence", *RD, "--alphas", "0.5,1"],
                   ["divergence.json", "divergence_fit.png", "divergence.vtu", "lattice.vtu"]),
    "structural simulate": (["simulate", ELBOW, "--time", "0.1", "--no-progress"],
                            ["history.h5", "simulation.h5", "displacements.png", "vtk"]),
}  # fmt: skip
POINT_DATA = {"divergence": ("divergence.vtu", "divergence_mode")}  # what the README says it holds


def _out_paragraph() -> str:
    text = " ".join((ROOT / "README.md").read_text().split())
    start = text.index("`--out DIR` writes:")
    return text[start : text.index("docs/results.md lists", start)]


@pytest.mark.parametrize("name", list(RUNS))
def test_every_file_the_readme_names_is_written(name, tmp_path):
    args, files = RUNS[name]
    paragraph = _out_paragraph()
    command = name.split()[-1]
    part = paragraph[paragraph.index(f"for {'a structural ' if ' ' in name else ''}`{command}`") :]
    out = tmp_path / "out"
    r = CliRunner().invoke(main, [*args, "--out", str(out)])
    assert r.exit_code == 0, r.output
    for f in files:
        assert f"`{f}" in part.split("; for ")[0], (f, part[:200])  # README names it
        assert (out / f).exists(), f  # and the command writes it
    if name in POINT_DATA:
        import meshio

        f, field = POINT_DATA[name]
        mode = meshio.read(out / f).point_data[field]
        assert abs(mode).max() == pytest.approx(1.0)  # the divergence mode, unit largest
