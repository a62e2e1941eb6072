"""A worker's trimmed models come back with their large lattice arrays as files (issue 19:
8.4 MB pickled per SFW model): the same arrays, the pickle a fraction of the size, no file
left behind."""

from __future__ import annotations

import dataclasses
import os
import pickle

import numpy as np

from flexwing.analysis import trimmed
from flexwing.cases.sfw import sfw


def test_model_through_files_has_the_same_arrays_and_a_small_pickle(tmp_path, monkeypatch):
    monkeypatch.setattr(trimmed, "FILE_BYTES", 1 << 14)  # this small mesh's arrays as files
    ac = sfw(0.1, n_elements=10, m_chordwise=2)
    model = trimmed.trimmed_model(ac, [40.0], 1.225, 6, 2.0, controls=()).reference
    saved = trimmed._to_files(model, str(tmp_path))
    on_file = sum(a.nbytes for f in dataclasses.fields(model.uvlm)
                  if isinstance(a := getattr(model.uvlm, f.name), np.ndarray)
                  and a.nbytes >= trimmed.FILE_BYTES)  # fmt: skip
    assert on_file > 0 and len(pickle.dumps(saved)) < len(pickle.dumps(model)) - 0.99 * on_file
    back = trimmed._from_files(pickle.loads(pickle.dumps(saved)))
    assert os.listdir(tmp_path) == []
    for f in dataclasses.fields(model.uvlm):
        a, b = getattr(model.uvlm, f.name), getattr(back.uvlm, f.name)
        if isinstance(a, np.ndarray):
            assert np.array_equal(a, b), f.name
    ss_a, ss_b = model.state_space(40.0, 1.225), back.state_space(40.0, 1.225)
    assert np.array_equal(ss_a.A, ss_b.A) and np.array_equal(ss_a.C, ss_b.C)


def test_posted_trim_and_model_are_collected_once(tmp_path):
    ac = sfw(0.1, n_elements=10, m_chordwise=2)
    sched = trimmed.trimmed_model(ac, [40.0], 1.225, 6, 2.0, controls=())
    tr, model = next(iter(sched.references.values())), sched.reference
    assert trimmed._collect(str(tmp_path), 40.0) is None  # not written yet: wait for it
    trimmed._post(str(tmp_path), 40.0, tr, model)
    got_tr, got = trimmed._collect(str(tmp_path), 40.0)
    assert got_tr.alpha_deg == tr.alpha_deg
    assert np.array_equal(got.state_space(40.0, 1.225).A, model.state_space(40.0, 1.225).A)
    assert trimmed._collect(str(tmp_path), 40.0) is None and os.listdir(tmp_path) == []
