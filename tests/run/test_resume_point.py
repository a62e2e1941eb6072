"""The set-up the structural and the coupled runs share (run/march.py ``resume_point``)."""

from __future__ import annotations

import pytest

from flexwing.coupling import dynamic
from flexwing.errors import CaseError
from flexwing.run import march
from flexwing.structure import body_frame
from flexwing.structure.body_frame import RECORDS


def test_one_resume_point_for_the_structural_and_the_coupled_runs():
    assert body_frame.resume_point is march.resume_point is dynamic.resume_point


def test_a_fresh_run_gets_its_default_checkpoint_and_keeps_its_step(tmp_path):
    out = tmp_path / "history.h5"
    ckpt, saved, dt = march.resume_point(out, None, False, RECORDS, 0.01)
    assert (ckpt, saved, dt) == (tmp_path / "history.h5.checkpoint.h5", None, 0.01)


def test_a_resume_without_a_checkpoint_is_refused_before_any_work(tmp_path):
    with pytest.raises(CaseError, match="resume"):
        march.resume_point(tmp_path / "history.h5", None, True, RECORDS, None)
