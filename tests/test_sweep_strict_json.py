"""A sweep's point records are strict JSON: NaN and inf outputs are written as null (was the
bare token NaN, which json.loads takes and strict parsers refuse) and read back as NaN, so
sweep.nc and a resumed (reused) point hold the same values; old records with NaN still read."""

from __future__ import annotations

import json
import math

import numpy as np

from flexwing.io import load_result
from flexwing.sweep import Analysis, load_sweep, read_point, run_sweep


def _holes(aircraft, options):
    """Outputs with a NaN, an inf and an array holding a NaN."""
    sweep = float(aircraft.parameters["sweep_deg"])
    return {"flutter_speed_ms": math.nan, "q_pa": math.inf, "x": np.array([sweep, np.nan])}


def _strict(text: str) -> dict:
    def refuse(token: str) -> None:
        raise ValueError(f"not strict JSON: {token}")

    return json.loads(text, parse_constant=refuse)


def test_point_records_are_strict_json_and_round_trip(tmp_path):
    params = {"sweep_deg": [0.0, -15.0]}
    kw = {"scheduler": "inline", "sets": {"n_elements": 4}}
    first = run_sweep("ricketts-doggett", Analysis("holes", _holes), params, tmp_path, **kw)
    assert first.n_computed == 2
    paths = sorted((tmp_path / "points").glob("*.json"))
    assert len(paths) == 2
    for path in paths:
        result = _strict(path.read_text())["result"]
        assert result["flutter_speed_ms"] is None and result["q_pa"] is None
        assert result["x"][1] is None
        back = read_point(path)["result"]
        assert math.isnan(back["flutter_speed_ms"]) and math.isnan(back["x"][1])
        assert load_result(path)["result"]["x"][1] is None  # the file as it is
    ds = load_sweep(tmp_path)
    assert np.isnan(ds["flutter_speed_ms"].values).all()
    assert np.isnan(ds["q_pa"].values).all()  # inf is written as null: NaN, as on a resume
    assert ds["x"].sel(sweep_deg=-15.0).values[0] == -15.0
    again = run_sweep("ricketts-doggett", Analysis("holes", _holes), params, tmp_path, **kw)
    assert (again.n_computed, again.n_reused) == (0, 2)
    ds2 = load_sweep(tmp_path)
    for name in ("flutter_speed_ms", "q_pa", "x"):
        np.testing.assert_array_equal(ds2[name].values, ds[name].values)


def test_an_old_record_with_nan_still_reads(tmp_path):
    path = tmp_path / "old.json"
    old = {"format": _point_format(), "result": {"v": math.nan}}
    path.write_text(json.dumps(old))  # the bare NaN token, as records were written before
    assert math.isnan(read_point(path)["result"]["v"])


def _point_format() -> str:
    from flexwing.sweep import POINT_FORMAT

    return POINT_FORMAT
