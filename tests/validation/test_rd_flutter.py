"""Ricketts & Doggett flutter at rho = 1.0 kg/m3 (docs/references.md A1, Table 3 of the paper).

Converged model: 40 beam elements, 16 chordwise x 40 spanwise rings (mirrored at the wall),
frozen wake 10 chords, 20 vibration modes, Newmark alpha = 0.01, second-order Gamma_dot.
Convergence of the 0 deg classical flutter (measured, ``test_rd_flutter_convergence``), from
109.21 m/s / 28.73 Hz: 16 -> 24 chordwise rings 109.65 / 28.41 (+0.4 % / -1.1 %); 40 -> 60
elements 109.57 / 28.63 (+0.3 % / -0.3 %); 10 -> 20 chord wake 109.41 / 28.70 (+0.2 % / -0.1 %);
20 -> 30 modes 109.21 / 28.73 (0.0 %). Coarser: 20 elements x 8 rings 106.5 m/s / 30.2 Hz.

Isolated half wing (no wall image, ``mirror=False``, same mesh), measured: 0 deg hump 72.1 m/s /
47.0 Hz, classical 108.1 m/s / 31.2 Hz (frequency +9 %: misses Table 3, xfail below); -7.5 deg
71.0 m/s / 46.7 Hz; -20 deg 80.0 m/s / 43.8 Hz. The mirrored (wall) model meets Table 3.

Table 3 (tolerance 5 % on speed and frequency):
  0 deg    109.5 m/s, 28.6 Hz, 1st bending / 1st torsion
  -7.5 deg  71.0 m/s, 46.5 Hz, 2nd bending / 1st torsion
  -20 deg   78.0 m/s, 42.3 Hz, 2nd bending / 1st torsion, divergence first

At 0 deg this model finds first a weak torsion-dominated hump mode (2nd bending / 1st torsion,
~72 m/s, ~47 Hz, least damping ~ -0.3 %, restabilising ~85 m/s), as the independent computation
of benchmarks A1 does (68-71 m/s, 47 Hz, -0.6 %, 86 m/s); Table 3's 109.5 m/s / 28.6 Hz is the
second crossing, the classical 1st bending / 1st torsion flutter: its frequency (28.6 Hz) is that
branch's, far from the hump's 47 Hz. At -7.5 and -20 deg the reported flutter is the first
oscillatory crossing, on the same torsion-dominated branch.
"""

from __future__ import annotations

import numpy as np
import pytest

from flexwing.analysis.flutter import flutter_analysis
from flexwing.cases import ricketts_doggett

MESH = {"n_elements": 40, "m_chordwise": 16}
SPEEDS = np.arange(40.0, 142.0, 2.0)


def _run(sweep, mirror=True, **kw):
    mesh = {**MESH, **{k: kw.pop(k) for k in list(kw) if k in MESH}}
    ac = ricketts_doggett(sweep, mirror=mirror, **mesh)
    return flutter_analysis(ac, SPEEDS, rho=1.0, n_modes=kw.pop("n_modes", 20), **kw)


@pytest.fixture(scope="module")
def results():
    return {s: _run(s) for s in (0.0, -7.5, -20.0)}


def _classical(r):
    """The 1st bending / 1st torsion crossing (below 40 Hz)."""
    return [i for i in r.instabilities if i.kind == "flutter" and i.frequency_hz < 40.0][0]


def test_rd_0deg_classical_flutter_is_table3(results):
    r = results[0.0]
    c = _classical(r)
    assert abs(c.speed_ms / 109.5 - 1) < 0.05, c.speed_ms
    assert abs(c.frequency_hz / 28.6 - 1) < 0.05, c.frequency_hz
    assert "1st flapwise bending" in c.mechanism and "1st torsion" in c.mechanism
    assert c.restabilises_ms is None


def test_rd_0deg_hump_mode_reported_first(results):
    """benchmarks A1: weak torsion hump mode 68-71 m/s, 47 Hz, -0.6 %, restabilises ~86 m/s."""
    r = results[0.0]
    hump = [i for i in r.instabilities if i.kind == "flutter"][0]
    assert hump.speed_ms < _classical(r).speed_ms
    assert r.flutter_speed_ms == hump.speed_ms  # the onset is the first crossing
    assert 65.0 < hump.speed_ms < 76.0 and abs(hump.frequency_hz / 47.0 - 1) < 0.05
    assert hump.restabilises_ms is not None and 80.0 < hump.restabilises_ms < 90.0
    assert -0.01 < hump.min_damping_ratio < 0.0
    assert "1st torsion" in hump.mechanism


@pytest.mark.parametrize("sweep, V_ref, f_ref", [(-7.5, 71.0, 46.5), (-20.0, 78.0, 42.3)])
def test_rd_forward_swept_flutter_is_table3(results, sweep, V_ref, f_ref):
    r = results[sweep]
    assert abs(r.flutter_speed_ms / V_ref - 1) < 0.05, r.flutter_speed_ms
    assert abs(r.flutter_frequency_hz / f_ref - 1) < 0.05, r.flutter_frequency_hz
    assert "1st torsion" in r.flutter_mechanism and "2nd flapwise bending" in r.flutter_mechanism


def test_rd_minus20_divergence_first(results):
    r = results[-20.0]
    assert r.divergence_speed_ms < r.flutter_speed_ms
    assert r.instabilities[0].kind == "divergence"


@pytest.mark.slow
def test_rd_flutter_convergence(results):
    """Mesh, wake-length and mode convergence of the 0 deg classical flutter: each refinement
    moves the speed by < 1 % and the frequency by < 1.5 % from the chosen model (the module's
    0 deg run, not a second one)."""
    base = _classical(results[0.0])
    for kw in ({"m_chordwise": 24}, {"n_elements": 60}, {"wake_chords": 20.0}, {"n_modes": 30}):
        c = _classical(_run(0.0, **dict(kw)))
        assert abs(c.speed_ms / base.speed_ms - 1) < 0.01, (kw, c.speed_ms, base.speed_ms)
        assert abs(c.frequency_hz / base.frequency_hz - 1) < 0.015, (kw, c.frequency_hz)


@pytest.mark.slow
@pytest.mark.xfail(
    reason="isolated half wing (no wall image): 0 deg classical flutter 108.1 m/s but 31.2 Hz, "
    "+9 % on Table 3's 28.6 Hz (measured); the mirrored model meets Table 3",
    strict=True,
)
def test_rd_0deg_isolated_half_wing_table3():
    c = _classical(_run(0.0, mirror=False))
    assert abs(c.speed_ms / 109.5 - 1) < 0.05
    assert abs(c.frequency_hz / 28.6 - 1) < 0.05, c.frequency_hz


@pytest.mark.slow
@pytest.mark.parametrize("sweep, V_ref, f_ref", [(-7.5, 71.0, 46.5), (-20.0, 78.0, 42.3)])
def test_rd_forward_swept_isolated_half_wing_table3(sweep, V_ref, f_ref):
    r = _run(sweep, mirror=False)
    assert abs(r.flutter_speed_ms / V_ref - 1) < 0.05, r.flutter_speed_ms
    assert abs(r.flutter_frequency_hz / f_ref - 1) < 0.05, r.flutter_frequency_hz
