"""A run resumed with another case is refused (``model.digest``): the checkpoint holds the
physics digest of the case it was written with, and ``--resume`` with a changed stiffness, mass,
lattice, load or control history ends in one line and exit status 2 before any step, leaving
the folder as it was (was: the run marched on from the old state with the new physics, its
history mixing two structures without a word). The unchanged case still resumes."""

from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from flexwing.cases.ricketts_doggett import ricketts_doggett
from flexwing.cli import main
from flexwing.model.digest import physics_digest, sampled

ELBOW = str(Path(__file__).parents[2] / "examples" / "elbow_cantilever.toml")
STRUCTURAL = ["simulate", ELBOW, "--checkpoint-every", "5", "--no-progress"]
AEROELASTIC = ["simulate", "ricketts-doggett", "--set", "n_elements=4", "--set", "m_chordwise=2",
               "--speed", "20", "--dt", "0.001", "--checkpoint-every", "5", "--vtk-every",
               "1000", "--no-progress"]  # fmt: skip
CHANGED = {  # a run, its two end times, a change of its case
    "structural stiffness": (STRUCTURAL, "0.2", "0.3", ["--set", "beams.0.root_section.EI2=2000"]),
    "aeroelastic sweep": (AEROELASTIC, "0.01", "0.02", ["--set", "sweep_deg=-15"]),  # same sizes
}


def _results(out: str) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in Path(out).iterdir()
            if p.is_file() and not p.name.startswith(".")}  # fmt: skip


def run(*args: str):
    return CliRunner().invoke(main, list(args), catch_exceptions=False)


@pytest.mark.parametrize("what", list(CHANGED))
def test_resume_with_a_changed_case_is_refused_and_the_same_case_resumes(what, tmp_path):
    base, t1, t2, change = CHANGED[what]
    out = str(tmp_path / "run")
    assert run(*base, "--time", t1, "--out", out).exit_code == 0
    before = _results(out)
    refused = run(*base, *change, "--time", t2, "--out", out, "--resume")
    assert refused.exit_code == 2, refused.output
    assert "resume: the case" in refused.output and "--overwrite" in refused.output
    assert _results(out) == before  # the folder's run record says "failed"; the rest as it was
    assert run(*base, "--time", t2, "--out", out, "--resume").exit_code == 0


def test_the_digest_sees_the_physics_and_not_the_names():
    a, b = ricketts_doggett(n_elements=4), ricketts_doggett(n_elements=4)
    assert physics_digest(a.structure, a.surfaces) == physics_digest(b.structure, b.surfaces)
    stiffer = a.structure.stiffness.copy()
    stiffer[0, 4, 4] *= 1.0 + 1e-12
    from dataclasses import replace

    assert physics_digest(replace(a.structure, stiffness=stiffer)) != physics_digest(a.structure)
    assert physics_digest(replace(a, name="other", description="x")) == physics_digest(a)
    assert physics_digest([1.0]) != physics_digest(["1.0"])


def test_a_time_function_is_known_by_its_values():
    dt = 0.01
    assert sampled(lambda t: np.sin(t), dt) == sampled(np.sin, dt)
    assert sampled(lambda t: t, dt) != sampled(lambda t: 2 * t, dt)
    assert sampled(None, dt) is None
