"""The clamped flutter onset about the static aeroelastic equilibrium at an incidence
(``flexwing flutter --deformed --alpha``): the equilibrium's rate dq*/dp by the implicit function
theorem and dV_F/dp against central differences of re-solved analyses (equilibrium + onset).

R&D 0 deg wing, n_elements=6, m_chordwise=4, wake 5 chords, rho = 1, alpha 3 deg: the onset at
46.8820 m/s (50.29 Hz). docs/sensitivity.md "About a lifting reference" has the step study
(benchmarks/step_study_lifting.py): at h = 1e-4 the onset's differences agree to 1.6e-7 ...
2.7e-7 at 3 deg (1.8e-6 at 5 deg), dq*/dp's to 1.4e-8 (their h^2).
"""

import json

import numpy as np
import pytest
from click.testing import CliRunner

from flexwing.analysis.sensitivity import (
    apply_design,
    lifting_onset,
    lifting_onset_gradient,
    lifting_reference,
    parse_variables,
)
from flexwing.cases import get_case
from flexwing.cli import main

SMALL = {"n_elements": 6, "m_chordwise": 4}
ALPHA_DEG, WAKE, RHO = 3.0, 5.0, 1.0
V0, F0 = 46.882, 50.2917  # the onset of flutter_analysis(..., deformed=True) on 40:50:60
H = 1e-4  # the step study's best steps are 1e-4 ... 1e-5 (h^2 ~1e-8, scatter ~1e-11 / h)
RTOL = 1e-5  # the step study at h = 1e-4: <= 2.7e-7 here, 1.8e-6 at 5 deg (h^2 and the re-solved
# equilibria's 1e-11 over 2h); 1e-5 is 5 x the worst of them and 10 x below the bar 1e-4


@pytest.fixture(scope="module")
def onset():
    rd = get_case("ricketts-doggett", SMALL)
    return rd, lifting_onset(rd, RHO, V0, 2j * np.pi * F0, ALPHA_DEG, WAKE)


def _onset_at(rd, path: str, x: float):
    return lifting_onset(apply_design(rd, {path: x}), RHO, V0, 2j * np.pi * F0, ALPHA_DEG, WAKE)


def test_the_equilibrium_rate_is_the_re_solved_equilibria(onset):
    """dq*/dGJ = -J^-1 dQ_stif/dGJ against (q*(1 + h) - q*(1 - h)) / 2h, translations."""
    rd, on = onset
    path = "beams.0.stiffness.GJ"
    plus, minus = (apply_design(rd, {path: 1 + s * 1e-3}) for s in (1, -1))
    dq = on.reference.design_rate(plus, minus, 1e-3).reshape(-1, 6)[:, :3]
    states = [lifting_reference(apply_design(rd, {path: 1 + s * H}), on.speed_ms, ALPHA_DEG, RHO,
                                WAKE).state for s in (1, -1)]  # fmt: skip
    fd = (states[0].pos_A - states[1].pos_A) / (2 * H)
    assert np.abs(dq).max() > 1e-3  # the equilibrium does move with GJ
    assert np.abs(fd - dq).max() <= 1e-6 * np.abs(dq).max()  # h^2 = 1e-8 (step study 1.4e-8)


def test_lifting_onset_gradient_matches_re_solved_analyses(onset):
    """dV_F/dp and d(frequency)/dp along the onset against central differences of the
    re-solved equilibrium and onset at p +- h."""
    rd, on = onset
    assert abs(on.speed_ms - 46.882003598) < 1e-6
    paths = ["beams.0.stiffness.GJ", "beams.0.mass_per_length"]
    grads, dlams = lifting_onset_gradient(on, parse_variables(rd, paths))
    for path, g, dl in zip(paths, grads, dlams, strict=True):
        ons = [_onset_at(rd, path, 1 + s * H) for s in (1, -1)]
        fd = (ons[0].speed_ms - ons[1].speed_ms) / (2 * H)
        assert abs(fd / g - 1) <= RTOL, (path, g, fd)
        df = (ons[0].point.lam.imag - ons[1].point.lam.imag) / (2 * H)
        exact = (dl + on.dlam_dV * g).imag
        assert abs(df - exact) <= RTOL * abs(exact), (path, exact, df)


def test_cli_deformed_flags_refused_before_any_work():
    base = ["sensitivity", "ricketts-doggett", "--set", "n_elements=6", "--wrt",
            "beams.0.stiffness.GJ", "--speeds", "40:60:10"]  # fmt: skip
    for extra, flag in (
        (["--of", "divergence_q", "--deformed"], "--deformed"),
        (["--of", "flutter_speed", "--deformed", "--n-modes", "6"], "--n-modes"),
        (
            ["--of", "flutter_speed", "--alpha", "3", "--wrt", "beams.0.elastic_axis"],
            "elastic_axis",
        ),
        (["--of", "flutter_speed", "--deformed", "--wrt", "beams.0.elastic_axis"], "elastic_axis"),
        (["--of", "divergence_q", "--alpha", "3"], "--alpha"),  # it would be ignored
        (["--of", "frequency:1", "--alpha", "3"], "--alpha"),
    ):
        r = CliRunner().invoke(main, base + extra)
        assert r.exit_code == 2, r.output
        line = r.output.strip()
        assert "\n" not in line and flag in line, line


def test_cli_deformed_json():
    args = ["sensitivity", "ricketts-doggett", "--set", "n_elements=6", "--set", "m_chordwise=4",
            "--of", "flutter_speed", "--deformed", "--alpha", "3", "--speeds", "45:50:5",
            "--wake-chords", "5", "--rho", "1", "--wrt", "beams.0.stiffness.GJ",
            "--json"]  # fmt: skip
    r = CliRunner().invoke(main, args)
    assert r.exit_code == 0, r.output
    out = json.loads(r.output)
    assert abs(out["value"] - 46.882003598) < 1e-6
    assert out["linearised_about"] == "static equilibrium" and out["alpha_deg"] == 3.0
    assert abs(out["gradient"]["beams.0.stiffness.GJ"] - 74.50947) < 1e-3  # the step study's


def test_onset_about_the_undeformed_lifting_lattice():
    """``flexwing flutter --alpha 3`` without --deformed: the lifting undeformed lattice, whose
    loading terms do not depend on the structural variables, so Eq. (O) holds as it is; against
    central differences of the rebuilt model's onset (h = 1e-4: 1.9e-6, the clamped path's
    dT/dV round-off; docs/sensitivity.md)."""
    from flexwing.analysis import sensitivity as S

    rd = get_case("ricketts-doggett", SMALL)
    path = "beams.0.stiffness.GJ"
    r = S.flutter_sensitivity(rd, parse_variables(rd, [path]), [40.0, 50.0, 60.0], RHO, None,
                              WAKE, alpha_deg=ALPHA_DEG)  # fmt: skip
    flat = S.flutter_sensitivity(rd, parse_variables(rd, [path]), [40.0, 50.0, 60.0], RHO, None,
                                 WAKE)  # fmt: skip
    assert r.value - flat.value > 0.1  # the lifting lattice moves the onset (50.265 / 50.117)
    lam = 2j * np.pi * r.extra["frequency_hz"]
    models = [S.flutter_model(apply_design(rd, {path: 1 + s * H}), None, WAKE, 0.01, ALPHA_DEG)
              for s in (1, -1)]  # fmt: skip
    V = [S.solve_onset(m, RHO, r.value, lam).speed_ms for m in models]
    fd = (V[0] - V[1]) / (2 * H)
    assert abs(fd / r.gradient[path] - 1) <= RTOL, (r.gradient[path], fd)
