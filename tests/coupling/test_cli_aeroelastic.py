"""Command functions of static aeroelasticity (flexwing.cli.divergence, flexwing.cli.static):
JSON keys of ``flexwing divergence`` and of ``flexwing static CASE --speed`` (a public
interface), --out files, one-line errors past divergence."""

import json

import click
import numpy as np
import pytest
from click.testing import CliRunner

from flexwing.cases import ricketts_doggett
from flexwing.cli.divergence import divergence
from flexwing.coupling.static import static_aeroelastic

COARSE = ("--set", "n_elements=4", "--set", "m_chordwise=2", "--set", "sweep_deg=-20")


@pytest.fixture(scope="module")
def group():
    @click.group()
    def main() -> None:
        """test group"""

    main.add_command(divergence)
    return main


def test_divergence_json_keys_and_out(group, tmp_path):
    r = CliRunner().invoke(
        group,
        [
            "divergence",
            "ricketts-doggett",
            *COARSE,
            "--alphas",
            "0.5",
            "--json",
            "--out",
            str(tmp_path),
        ],
    )
    assert r.exit_code == 0, r.output
    data = json.loads(r.output)
    assert data["q_divergence_pa"] > 0 and data["q_divergence_linear_pa"] > 0
    assert data["q_divergence_pa"] == pytest.approx(data["q_divergence_linear_pa"], rel=0.03)
    for name in (
        "divergence.json",
        "divergence_points.csv",
        "deformed_shape.csv",
        "divergence_fit.png",
    ):
        assert (tmp_path / name).stat().st_size > 0


def test_divergence_table(group):
    r = CliRunner().invoke(group, ["divergence", "ricketts-doggett", *COARSE, "--alphas", "0.5"])
    assert r.exit_code == 0, r.output
    assert "DI projection" in r.output and "linear" in r.output


def test_static_aeroelastic_dict():
    wing = ricketts_doggett(-15, n_elements=6, m_chordwise=3)
    out = static_aeroelastic(wing, 40.0, 1.0, 1.0).to_dict()  # the JSON of static --speed
    keys = {"tip_displacement_m", "tip_twist_deg", "CL", "root_force_N", "root_moment_Nm"}
    assert keys <= set(out) and out["converged"]
    assert np.isclose(out["q_pa"], 800.0)
    json.dumps(out)  # plain types only


def test_static_past_divergence_raises_the_clear_error():
    from flexwing.errors import ConvergenceError

    wing = ricketts_doggett(-15, n_elements=6, m_chordwise=3)
    with pytest.raises(ConvergenceError, match="the wing diverges"):
        static_aeroelastic(wing, 120.0, 1.0, 1.0)


def test_static_speed_method_option_selects_the_coupled_solver():
    from flexwing.cli import main

    def solve(*extra):
        args = ["static", "ricketts-doggett", *COARSE, "--speed", "20", "--alpha", "1", "--json"]
        r = CliRunner().invoke(main, [*args, *extra])
        assert r.exit_code == 0, r.output
        return json.loads(r.output)

    qn, fp = solve(), solve("--method", "fixed-point")
    # the command's default is the quasi-Newton solve (the Python function's is the fixed point)
    assert (fp["method"], qn["method"]) == ("fixed-point", "quasi-newton")
    # both to the default 1e-8 load tolerance
    np.testing.assert_allclose(qn["tip_displacement_m"], fp["tip_displacement_m"], rtol=1e-6)
    r = CliRunner().invoke(main, ["static", "ricketts-doggett", "--speed", "20", "--method", "x"])
    assert r.exit_code == 2 and "--method" in r.output
