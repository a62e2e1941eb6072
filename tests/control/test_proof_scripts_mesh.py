"""The nonlinear proof and gust scripts on another lattice (issue 15, "Proven nonlinear" on
10 x 8): examples/sfw_bff_nonlinear_proof.py flies the mesh of ``--m-chordwise`` and its
analysis refuses a run of another mesh; examples/sfw_ltr_gust.py reports the rate the
controller ran at (the history's ``controller_rate``)."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import h5py
import numpy as np
import pytest

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def example(name: str):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_proof_flies_the_chosen_lattice_and_refuses_a_run_of_another():
    proof = example("sfw_bff_nonlinear_proof")
    ac, _ = proof.aircraft_and_model(m_chordwise=2)
    assert int(ac.surfaces[0].m_chordwise) == 2
    ac, _ = proof.aircraft_and_model()
    assert int(ac.surfaces[0].m_chordwise) == 4  # the design mesh stays the default
    proof.check_mesh({"m_chordwise": np.array(8)}, 8, "run.npz")
    proof.check_mesh({}, 4, "run.npz")  # a run written before the option: 10 x 4
    with pytest.raises(SystemExit, match="expected --m-chordwise 8"):
        proof.check_mesh({"m_chordwise": np.array(8)}, 4, "run.npz")
    with pytest.raises(SystemExit, match="expected --m-chordwise 4"):
        proof.check_mesh({}, 8, "run.npz")


def test_gust_script_reads_the_controller_rate_of_the_history(tmp_path):
    gust = example("sfw_ltr_gust")
    n, dt = 5, 0.0025
    params = {"dt_s": dt, "speed_ms": 45.0, "gust": None}
    with h5py.File(tmp_path / "history.h5", "w") as f:
        f.attrs["n_steps"] = n
        f.attrs["parameters"] = json.dumps(params)
        f["time_s"] = dt * np.arange(n)
        f["beta"] = np.zeros((n, 6))
        f["root_loads_B"] = np.zeros((n, 6))
        g = f.create_group("control")
        g["deflections"] = np.zeros((n, 1))
        g["commands"] = np.zeros((n, 1))
        g["commands"].attrs["controller_rate"] = "own"
        g["commands"].attrs["controller_dt_s"] = dt
    run = gust.read_run(tmp_path)
    assert run["controller_rate"] == "own" and run["controller_dt_s"] == dt
    row = gust.figures_of(run, None, 20.0, 100.0)
    assert row["controller_rate"] == "own" and row["controller_dt_s"] == dt
    del run["controller_rate"], run["controller_dt_s"]  # a history written before the attribute
    assert "controller_rate" not in gust.figures_of(run, None, 20.0, 100.0)
