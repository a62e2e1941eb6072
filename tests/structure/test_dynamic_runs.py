"""Structural time histories as files (structure.body_frame.simulate_structure with ``out_h5``):
streamed history, atomic checkpoints, an exact resume, and a failed step that keeps the history
up to the last good step; the same mechanism as the aeroelastic runs (coupling.dynamic.march)."""

import numpy as np
import pytest
from tests.structure.test_dynamic import small_cantilever

from flexwing.errors import CaseError, ConvergenceError
from flexwing.io.history import read_checkpoint, read_history
from flexwing.structure.body_frame import RECORDS, simulate_structure

DT = 0.01


def _run(s, n_steps, out_h5, **kw):
    return simulate_structure(
        s, n_steps * DT, DT, load_history=lambda t: min(t / 0.05, 1.0), progress=False,
        out_h5=out_h5, checkpoint_every=3, **kw,
    )  # fmt: skip


def test_resume_reproduces_an_uninterrupted_run_exactly(tmp_path):
    """8 steps in one go against 4 steps, then resume to 8: the same histories bit for bit
    (the checkpoint holds q, y, a exactly), in memory and in the history files."""
    s = small_cantilever()
    a = _run(s, 8, tmp_path / "a.h5")
    _run(s, 4, tmp_path / "b.h5")
    b = _run(s, 8, tmp_path / "b.h5", resume=True)
    assert np.array_equal(a.time_s, b.time_s)
    assert np.array_equal(a.displacements["tip"], b.displacements["tip"])
    assert np.array_equal(a.final_state.psi, b.final_state.psi)
    assert a.iterations == b.iterations
    ha, hb = read_history(tmp_path / "a.h5"), read_history(tmp_path / "b.h5")
    for key in [*RECORDS, "monitors/tip"]:
        assert np.array_equal(ha[key], hb[key]), key
    with pytest.raises(CaseError, match="dt_s"):  # other physics on resume is refused
        simulate_structure(s, 0.1, DT / 2, progress=False, out_h5=tmp_path / "b.h5", resume=True)


def test_failed_step_keeps_the_history_up_to_the_last_good_step(tmp_path):
    s = small_cantilever()
    with pytest.raises(ConvergenceError, match="step 4 .* is in") as err:
        simulate_structure(
            s, 0.1, DT, load_history=lambda t: 0.0 if t < 0.035 else 1e7, progress=False,
            max_iterations=2, max_halvings=1, out_h5=tmp_path / "h.h5",
        )  # fmt: skip
    assert err.value.diagnostics["step"] == 4
    assert len(err.value.residual_history) >= 2
    h = read_history(tmp_path / "h.h5")
    assert np.allclose(h["time_s"], [0.0, 0.01, 0.02, 0.03])  # steps 0..3, the good ones
    ckpt = read_checkpoint(tmp_path / "h.h5.checkpoint.h5", records=RECORDS)
    assert ckpt["step"] == 3 and ckpt["failed_step"] == 4
