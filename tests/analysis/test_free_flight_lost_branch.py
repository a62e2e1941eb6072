"""A branch the free-flight tracker cannot follow between two grid speeds is not dropped without
a word (analysis/free_flight.py ``_lost_branches``, ``_RigidSweep.events``): the interval is
followed by subdivision, and a crossing found there is reported; else it is listed in
``lost_branches`` and warned about ("refine --speeds")."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from flexwing.analysis.free_flight import free_flight_stability, lost_branch_warning
from flexwing.model.casefile import load_case

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "sfw_maxmin_masses.toml"
MASS_A, MASS_B = 16.08248273336226, 3.9175172666377405  # kg at 30 and 40 % span (each entry)
INERTIA_A, INERTIA_B = "2.0103103416702823", "0.48968965832971756"


def _sfw_masses_at(share_inboard: float, path: Path):
    """The max-min SFW with each 20 kg mass pair split ``share_inboard`` : 1 - share between
    the 30 % and 40 % span nodes (0.81: the pair's centre at 31.9 % span), pitch inertia
    0.125 kg m2 per kg as in the file."""
    a, b = 20.0 * share_inboard, 20.0 * (1.0 - share_inboard)
    text = EXAMPLE.read_text().replace(repr(MASS_A), repr(a)).replace(repr(MASS_B), repr(b))
    text = text.replace(INERTIA_A, repr(0.125 * a)).replace(INERTIA_B, repr(0.125 * b))
    path.write_text(text)
    return load_case(path)


def test_bff_crossing_between_5_ms_steps_is_found_by_subdivision(tmp_path):
    """SFW, masses at 31.9 % span: on 55:65:5 the short-period (BFF) pair is stable at 60 m/s
    and has crossed Re s = 0 and met the phugoid by 65 m/s (real roots there). The old tracker
    dropped the crossing (flutter_speed_ms None); subdivided, it is found where 0.5 m/s steps
    find it (62.6 m/s, 0.6 Hz). Tolerance 0.2 m/s: the crossing's bracket is tol_ms = 0.1 and
    the mesh is the same."""
    ac = _sfw_masses_at(0.81, tmp_path / "sfw.toml")
    r = free_flight_stability(ac, np.arange(55.0, 65.5, 5.0), n_modes=8, wake_chords=5.0)
    assert r.flutter_speed_ms is not None and abs(r.flutter_speed_ms - 62.62) < 0.2
    assert r.flutter_mechanism is not None
    lost = [g for g in r.lost_branches if g["name"] == "short period"]
    assert lost == [{"from_ms": 60.0, "to_ms": 65.0, "crossing_ms": r.flutter_speed_ms,
                     "name": "short period"}]  # fmt: skip
    assert "refine --speeds" in lost_branch_warning(lost[0])
    assert r.to_dict()["lost_branches"] == r.lost_branches


def test_cli_warns_of_a_branch_it_could_not_follow_and_lists_it_in_the_json():
    """The max-min SFW file on 55:65:5: the short-period pair, stable at 60 m/s, meets the
    phugoid before 65 m/s without crossing (its Re s peaks near -0.04 /s at 63 m/s on 0.5 m/s
    steps), so subdivision does not follow it through the meeting: stderr names the branch, the
    interval and "refine --speeds", and the JSON lists it (no crossing)."""
    from click.testing import CliRunner

    from flexwing.cli import main

    args = ["flutter", str(EXAMPLE), "--free", "--speeds", "55:65:5", "--n-modes", "8",
            "--wake-chords", "5", "--json"]  # fmt: skip
    res = CliRunner().invoke(main, args)
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    lost = {"from_ms": 60.0, "to_ms": 65.0, "crossing_ms": None, "name": "short period"}
    assert lost in out["lost_branches"]
    assert "warning: branch 'short period' (stable at 60 m/s) not followed from 60 to 65 m/s" \
        in res.stderr and "refine --speeds" in res.stderr  # fmt: skip
