"""Flutter analysis: divergence against the static linear q_D, crossing refinement, tracking
continuity, result and CLI plumbing (small meshes)."""

from __future__ import annotations

import json

import click
import numpy as np
import pytest
from click.testing import CliRunner

from flexwing.analysis.divergence import linear_divergence
from flexwing.analysis.flutter import divergence_mode, flutter_analysis
from flexwing.analysis.stability import continue_root, damping, mac
from flexwing.cases import ricketts_doggett
from flexwing.checks import parse_speeds
from flexwing.cli.flutter import flutter
from flexwing.linear.assemble import coupled_model

SMALL = {"n_elements": 10, "m_chordwise": 4}


@pytest.fixture(scope="module")
def small_result():
    ac = ricketts_doggett(0.0, **SMALL)
    return flutter_analysis(ac, np.arange(50.0, 131.0, 5.0), n_modes=8, wake_chords=6.0)


@pytest.mark.parametrize("sweep", [0.0, -20.0])
def test_divergence_matches_static_linear_qD(sweep):
    """Issue 5: divergence of this model (real root through z = 1) within 1 % of
    analysis/divergence.py's q_D (K_s - q K_a singular, steady VLM). Measured at 20 x 8:
    7665 vs 7625 Pa (+0.5 %) at 0 deg, 1754 vs 1746 Pa (+0.5 %) at -20 deg with a 10-chord wake;
    the difference is the finite frozen wake (30 chords: +0.07 %)."""
    ac = ricketts_doggett(sweep, **SMALL)
    q_static = linear_divergence(ac).q_divergence_pa
    _, q_d, _ = divergence_mode(coupled_model(ac, n_modes=20, wake_chords=10.0), 1.0)
    assert abs(q_d / q_static - 1) < 0.01, (q_d, q_static)


def test_crossings_refined_to_zero_damping(small_result):
    r = small_result
    model = r.model
    assert r.instabilities, "expected crossings in 50-130 m/s"
    for ins in (i for i in r.instabilities if i.kind == "flutter"):
        j = ins.branch
        i0 = int(np.searchsorted(r.speeds_ms, ins.speed_ms)) - 1
        V0 = r.speeds_ms[i0]
        p0 = continue_root(model, 1.0, V0, _point(r, i0, j), ins.speed_ms)
        assert abs(damping(np.array([p0.lam]))[0]) < 1e-4
        assert abs(abs(p0.lam.imag) / (2 * np.pi) - ins.frequency_hz) < 1e-2 * ins.frequency_hz


def _point(r, i, j):
    from flexwing.analysis.stability import track_branches

    _, hist = track_branches(r.model, r.speeds_ms[: i + 1], r.rho)
    return hist[-1][j]


def test_branches_are_continuous(small_result):
    from flexwing.analysis.stability import track_branches

    _, hist = track_branches(small_result.model, small_result.speeds_ms, 1.0)
    for a, b in zip(hist[:-1], hist[1:], strict=True):
        for pa, pb in zip(a, b, strict=True):
            assert pb.converged
            assert mac(pa.v, pb.v) > 0.5


def test_result_to_dict_is_json(small_result):
    d = json.loads(json.dumps(small_result.to_dict()))
    for key in ("flutter_speed_ms", "flutter_frequency_hz", "instabilities", "root_locus"):
        assert key in d
    for ins in d["instabilities"]:
        assert set(ins) >= {
            "speed_ms",
            "frequency_hz",
            "restabilises_ms",
            "min_damping_ratio",
            "mechanism",
        }
    assert len(d["root_locus"]["speeds_ms"]) == len(small_result.speeds_ms)


def _group():
    @click.group()
    def main():
        pass

    main.add_command(flutter)
    return main


def test_cli_flutter_json_and_out(tmp_path):
    args = ["flutter", "ricketts-doggett", "--speeds", "60:120:10", "--set", "n_elements=8",
            "--set", "m_chordwise=4", "--n-modes", "6", "--wake-chords", "4"]  # fmt: skip
    r = CliRunner().invoke(_group(), args + ["--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.output)
    assert "flutter_speed_ms" in d and "flutter_frequency_hz" in d and "instabilities" in d
    r = CliRunner().invoke(_group(), args + ["--out", str(tmp_path)])
    assert r.exit_code == 0, r.output
    for f in ("root_locus.png", "vg.png", "vf.png", "statespace.npz", "statespace.mat"):
        assert (tmp_path / f).exists()


def test_cli_flutter_bad_input():
    r = CliRunner().invoke(_group(), ["flutter", "ricketts-doggett", "--speeds", "100:60:2"])
    assert r.exit_code == 2 and "speeds" in r.output
    r = CliRunner().invoke(_group(), ["flutter", "ricketts-doggett", "--alpha", "45"])
    assert r.exit_code == 2 and "alpha" in r.output  # beyond +-30 deg
    r = CliRunner().invoke(_group(), ["flutter", "ricketts-doggett", "--rho", "-1"])
    assert r.exit_code == 2 and "rho" in r.output


def test_parse_speeds():
    assert np.allclose(parse_speeds("60:140:2")[[0, -1]], [60, 140])
    assert len(parse_speeds("60:140:2")) == 41


def test_a_spread_root_still_names_its_largest_part():
    """A root whose kinetic energy is spread so that no coordinate holds the 10 % threshold
    (a full-order model of many elements) is named by its largest coordinate, not left blank
    (the converged-mesh tailoring printed "(51.84 Hz, )")."""
    from types import SimpleNamespace

    from flexwing.analysis.flutter import _mechanism

    beam = SimpleNamespace(descriptions=None, names=[f"n{k}_uz" for k in range(20)])
    share = np.full(20, 0.05)
    share[7] = 0.06
    name, parts = _mechanism(SimpleNamespace(beam=beam), None, share=share / share.sum())
    assert name == "n7_uz" and len(parts) == 20
