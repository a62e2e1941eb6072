"""Checkpoints of earlier formats (io.legacy): a version-1 checkpoint of a clamped run (the
inertial-frame driver, before the one moving-frame march) resumes exactly; one that cannot be
mapped (a free-flying run) is refused in one line naming the file, its version and what to do.

The version-1 files are synthetic: a run of today's code converted back to the old layout
(beam state (pos_A, psi, y, a), mean-axes beta and attitude quat, no version attribute, no
beta_dot / frame_pos_G records). The old layout of a clamped run is today's with the frame at
rest, so the resumed run is bit-identical to an uninterrupted one."""

import json

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from flexwing.cli import main
from flexwing.errors import CaseError
from flexwing.io.history import read_checkpoint
from flexwing.io.legacy import CHECKPOINT_VERSION

WING = ["ricketts-doggett", "--set", "n_elements=8", "--set", "m_chordwise=3"]
AERO = ["--speed", "30", "--alpha", "2", "--dt", "0.004", "--no-progress", "--json"]
CKPT = "history.h5.checkpoint.h5"


def to_version_1(path, beta=None) -> None:
    """Rewrite a checkpoint in the version-1 layout; ``beta`` a mean-axes velocity to store
    (a free-flying run's), default the clamped run's zero."""
    with h5py.File(path, "r+") as f:
        del f.attrs["version"]
        st = f["state"]
        st.move("eta_dot", "y")
        st.move("a_rel", "a")
        for name in ("beta", "chi", "pos_G", "beta_dot"):
            del st[name]
        st["beta"] = np.zeros(6) if beta is None else np.asarray(beta, float)
        st["quat"] = np.array([1.0, 0.0, 0.0, 0.0])
        for name in ("beta_dot", "frame_pos_G"):
            if name in f["history"]:
                del f["history"][name]
        if beta is not None:
            f["history"]["rigid_velocity"][-1] = beta


def _simulate(*args):
    r = CliRunner().invoke(main, ["simulate", *args])
    assert r.exit_code == 0, r.output
    return json.loads(r.output)


def test_a_clamped_aeroelastic_version_1_checkpoint_resumes_exactly(tmp_path):
    old, ref = tmp_path / "old", tmp_path / "ref"
    _simulate(*WING, *AERO, "--time", "0.016", "--checkpoint-every", "2", "--out", str(old))
    to_version_1(old / CKPT)
    resumed = _simulate(*WING, *AERO, "--time", "0.032", "--out", str(old), "--resume")
    whole = _simulate(*WING, *AERO, "--time", "0.032", "--out", str(ref))
    assert len(resumed["time_s"]) == 9
    # the version-1 state is today's with the frame at rest: the same numbers, bit for bit
    assert resumed["tip_displacement"] == whole["tip_displacement"]
    with h5py.File(old / CKPT) as f:  # the new checkpoint is today's format
        assert f.attrs["version"] == CHECKPOINT_VERSION and "eta_dot" in f["state"]


def test_a_structural_version_1_checkpoint_reads_as_a_frame_at_rest(tmp_path):
    """The structural records version 1 lacked (beta_dot, frame_pos_G) come back at rest."""
    d = tmp_path / "run"
    _simulate("examples/elbow_cantilever.toml", "--time", "0.2", "--dt", "0.05", "--json",
              "--no-progress", "--out", str(d))  # fmt: skip
    now = read_checkpoint(d / CKPT)
    to_version_1(d / CKPT)
    from flexwing.structure.body_frame import RECORDS

    old = read_checkpoint(d / CKPT, RECORDS)
    for name, a in now["arrays"].items():
        np.testing.assert_array_equal(old["arrays"][name], a, err_msg=name)
    for r_old, r_now in zip(old["rows"], now["rows"], strict=True):
        for name in RECORDS:
            np.testing.assert_array_equal(r_old[name], r_now[name], err_msg=name)


def test_a_free_flying_version_1_checkpoint_is_refused_in_one_line(tmp_path):
    d = tmp_path / "old"
    _simulate(*WING, *AERO, "--time", "0.008", "--out", str(d))
    to_version_1(d / CKPT, beta=[0.0, 0.0, 0.1, 0.0, 0.02, 0.0])  # the frame moved: free flight
    r = CliRunner().invoke(
        main, ["simulate", *WING, *AERO, "--time", "0.016", "--out", str(d), "--resume"]
    )
    assert r.exit_code == 2, r.output
    lines = r.output.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.output
    assert str(d / CKPT) in lines[0] and "format version 1" in lines[0]
    assert "without --resume" in lines[0] and "--overwrite" in lines[0]


def test_a_newer_version_is_refused(tmp_path):
    d = tmp_path / "run"
    _simulate(*WING, *AERO, "--time", "0.004", "--out", str(d))
    with h5py.File(d / CKPT, "r+") as f:
        f.attrs["version"] = CHECKPOINT_VERSION + 1
    with pytest.raises(CaseError, match=f"format version {CHECKPOINT_VERSION + 1}.*newer"):
        read_checkpoint(d / CKPT)
