"""The trim continuation's cheaper steps (issue 19): the control columns of the tangent are
differenced once per sweep and carried to the next speed at its dynamic pressure, and each
speed starts from the secant through the last two trims; the trims are those of a fresh start
at every speed, to the trim tolerance."""

from __future__ import annotations

import importlib

import numpy as np

from flexwing.cases import sfw
from flexwing.coupling.trim import trim_sweep

# the module, not the package's trim (a function of the same name)
trim_module = importlib.import_module("flexwing.coupling.trim")
SPEEDS = [40.0, 44.0, 48.0, 52.0]


def test_control_columns_are_differenced_once_a_sweep(monkeypatch):
    ac = sfw(0.1, n_elements=10, m_chordwise=2)
    calls = []
    real = trim_module._control_columns
    monkeypatch.setattr(trim_module, "_control_columns", lambda *a: calls.append(1) or real(*a))
    swept = trim_sweep(ac, SPEEDS, 1.225)
    assert len(calls) == 1  # (one per speed before: two VLM solves each)
    alone = [trim_sweep(ac, [V], 1.225, start=swept[0])[0] for V in SPEEDS]
    for a, b in zip(swept, alone, strict=True):
        # both converged to Eq. (1) below 1e-6 of the weight: alpha to ~1e-5 degree
        assert a.converged and abs(a.alpha_deg - b.alpha_deg) < 1e-3
        assert abs(a.elevon_deg - b.elevon_deg) < 1e-3


def test_the_secant_predictor_saves_vlm_solves(monkeypatch):
    ac = sfw(0.1, n_elements=10, m_chordwise=2)
    speeds = [40.0, 42.0, 44.0, 46.0, 48.0, 50.0]
    n = [0]
    real = trim_module._Problem.residual

    def counting(self, *a, **k):
        n[0] += 1
        return real(self, *a, **k)

    monkeypatch.setattr(trim_module._Problem, "residual", counting)
    secant = trim_sweep(ac, speeds, 1.225)
    n_secant, n[0] = n[0], 0
    monkeypatch.setattr(
        trim_module,
        "_predicted",
        lambda p, state, x, change, V: (state, x, np.zeros(len(p.free) + 3)),
    )
    plain = trim_sweep(ac, speeds, 1.225)  # each speed from the last trim as it is
    assert n_secant < n[0]
    for a, b in zip(secant, plain, strict=True):
        assert abs(a.alpha_deg - b.alpha_deg) < 1e-3  # both to the trim tolerance
