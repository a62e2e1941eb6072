"""``flexwing trim CASE --speed V``: trim in steady level flight (angle of attack, elevon
deflection and thrust that balance forces and pitching moment on the deformed aircraft)."""

from __future__ import annotations

import sys

import click
import numpy as np

from flexwing.cli.core import (
    case_command,
    case_header,
    case_outputs,
    load_flow_case,
    reported_as_json,
    rho_option,
)


@case_command()
@click.option("--speed", type=float, required=True, help="Flight speed (m/s).")
@rho_option
@click.option(
    "--elevon", "elevons", multiple=True, help="Control surface used as elevon (default: outboard)."
)
@case_outputs()
def trim(
    case: str,
    sets: tuple[str, ...],
    speed: float,
    rho: float | None,
    elevons: tuple[str, ...],
    as_json: bool,
    insist: bool,
) -> None:
    """Trim in steady level flight: angle of attack, elevon deflection and thrust that balance
    forces and pitching moment on the deformed aircraft."""
    from flexwing import checks
    from flexwing.coupling.trim import trim as trim_aircraft

    checks.flow("--speed", speed, rho)
    aircraft, rho = load_flow_case(case, sets, insist, rho)
    on_terminal = not as_json and sys.stderr.isatty()  # a line per Newton iteration
    result = trim_aircraft(aircraft, speed, rho, elevons=elevons or None, progress=on_terminal)
    data = {**case_header(aircraft), **result.to_dict()}
    if reported_as_json(data, as_json, result.warnings):
        return
    what = aircraft.description or aircraft.name
    click.echo(f"{what}: trim at {speed:g} m/s, rho = {rho:g} kg/m3")
    click.echo(f"  angle of attack  {result.alpha_deg:9.4f} deg")
    click.echo(f"  elevon           {result.elevon_deg:9.4f} deg (trailing edge down positive)")
    click.echo(f"  thrust           {result.thrust_N:9.4f} N")
    click.echo(f"  CL               {result.equilibrium.CL:9.5f}")
    worst = float(np.abs(result.residual).max())
    click.echo(f"  residual         {worst:9.2e} of the weight ({result.iterations} iterations)")
