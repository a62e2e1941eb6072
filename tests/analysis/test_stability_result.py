"""The clamped and the free-flight results share one base (analysis/crossings.py
``StabilityResult``): their JSON keys, in the order they had as two copies, and the progress
ticks of the shared tracker (analysis/stability.py ``speed_progress``)."""

from __future__ import annotations

import numpy as np

from flexwing.analysis.crossings import Crossing, StabilityResult
from flexwing.analysis.flutter import FlutterResult, Instability
from flexwing.analysis.free_flight import FreeFlightResult, FreeInstability
from flexwing.analysis.stability import speed_progress

SHARED_HEAD = ["flutter_speed_ms", "flutter_frequency_hz", "flutter_mechanism",
               "divergence_speed_ms", "divergence_q_pa", "flutter_onset_bracket_ms",
               "unstable_at_first_speed", "warnings", "unresolved_branches",
               "instabilities"]  # fmt: skip
LOCUS = ["speeds_ms", "branches", "real", "imag", "frequency_hz", "damping_ratio"]


def _locus() -> tuple[np.ndarray, np.ndarray]:
    V = np.array([10.0, 20.0, 30.0])
    lam = np.array([[-1 + 10j, np.nan], [0.5 + 11j, -2 + 30j], [1 + 12j, -1 + 31j]])
    return V, lam


def _crossing(cls: type[Crossing], **extra) -> Crossing:
    return cls(0, 15.0, 1.8, None, -0.05, 30.0, "mode 1", {"mode 1": 1.0}, **extra)


def test_clamped_result_json_keys_in_their_order():
    V, lam = _locus()
    r = FlutterResult(V, 1.0, lam, ["mode 1", "mode 2"], [_crossing(Instability)], 15.0, 1.8,
                      "mode 1", 110.0, 6050.0, resolved=np.isfinite(lam))  # fmt: skip
    d = r.to_dict()
    assert list(d) == SHARED_HEAD + ["rho", "root_locus", "parameters", "timings_s"]
    assert list(d["root_locus"]) == LOCUS + ["resolved"]
    assert d["root_locus"]["real"][1] == [None, -2.0, -1.0]  # NaN: None, per branch
    assert d["root_locus"]["resolved"][1] == [False, True, True]
    assert (d["divergence_speed_ms"], d["divergence_q_pa"]) == (110.0, 6050.0)
    assert isinstance(r, StabilityResult) and r.unstable_at_first_speed is False


def test_free_flight_result_json_keys_in_their_order():
    V, lam = _locus()
    inst = [_crossing(FreeInstability, branch_name="1sfb", mode="1sfb")]
    r = FreeFlightResult(V, 1.225, lam, ["1sfb", "short period"], inst, 15.0, 1.8, "1sfb",
                         np.array([9, 9, 9]), lost_branches=[{"name": "1sfb"}])  # fmt: skip
    d = r.to_dict()
    assert list(d) == SHARED_HEAD + [
        "first_instability_ms", "first_instability", "rho", "free_flight", "n_neutral_roots",
        "root_locus", "lost_branches", "parameters", "timings_s",
    ]  # fmt: skip
    assert list(d["root_locus"]) == LOCUS
    assert d["divergence_speed_ms"] is None and d["free_flight"] is True
    assert d["first_instability_ms"] == 15.0 and d["first_instability"]["branch_name"] == "1sfb"
    assert d["n_neutral_roots"] == [9, 9, 9] and d["lost_branches"] == [{"name": "1sfb"}]


def test_speed_progress_ticks_with_and_without_a_bar():
    for show in (False, True):
        with speed_progress(show, "test: speeds", 3) as tick:
            for _ in range(3):
                assert tick() is None
