"""Flutter of a clamped wing at incidence: about the lifting undeformed wing, and about the
static aeroelastic equilibrium at every speed (``deformed=True``).

Checks: at zero incidence the equilibrium is the undeformed wing, so the deformed path must
reproduce the single-model answer (exactly, up to the root tolerance); at 1 deg the lifting
reference moves the hump-mode onset of the Ricketts & Doggett wing by less than 0.5 % (a small
second-order effect), and the pre-deformed wing flutters earlier. Measured on this 8 x 4 mesh:
53.46 (0 deg), 53.47 (1 deg, undeformed), 52.95 m/s (1 deg, static equilibrium); on a 10 x 6
mesh 64.0 / 64.0 / 62.6 m/s, and the classical crossing 102.0 against 96.9 m/s deformed.
"""

from __future__ import annotations

import numpy as np

from flexwing.analysis.flutter import flutter_analysis
from flexwing.cases import ricketts_doggett

SPEEDS = np.arange(36.0, 73.0, 4.0)


def _onset(**kw):
    ac = ricketts_doggett(0.0, n_elements=8, m_chordwise=4)
    return flutter_analysis(ac, SPEEDS, 1.0, n_modes=6, wake_chords=4.0, **kw)


def test_deformed_path_at_zero_incidence_is_the_single_model():
    a, b = _onset(), _onset(deformed=True)
    assert a.flutter_speed_ms is not None
    assert abs(b.flutter_speed_ms - a.flutter_speed_ms) < 0.02
    assert abs(b.flutter_frequency_hz / a.flutter_frequency_hz - 1) < 1e-5


def test_incidence_moves_the_onset_a_little_and_predeformation_lowers_it():
    a, b, c = _onset(), _onset(alpha_deg=1.0), _onset(alpha_deg=1.0, deformed=True)
    assert b.parameters["alpha_deg"] == 1.0
    assert abs(b.flutter_speed_ms / a.flutter_speed_ms - 1) < 5e-3
    assert c.flutter_speed_ms < b.flutter_speed_ms
