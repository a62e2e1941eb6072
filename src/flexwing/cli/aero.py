"""``flexwing aero CASE --speed V --alpha DEG``: steady vortex-lattice solution of the rigid
lifting surfaces (CL, CDi in the Trefftz plane, CM, spanwise lift)."""

from __future__ import annotations

import click

from flexwing.cli.core import (
    case_command,
    case_header,
    case_outputs,
    echo_wrapped,
    load_flow_case,
    reported_as_json,
    rho_option,
)


@case_command()
@click.option("--rigid", is_flag=True, default=True, help="Rigid (undeformed) lattice.")
@click.option("--speed", type=float, required=True, help="Free-stream speed (m/s).")
@click.option("--alpha", type=float, required=True, help="Angle of attack (deg).")
@click.option("--beta", type=float, default=0.0, show_default=True, help="Sideslip (deg).")
@rho_option
@case_outputs()
def aero(
    case: str,
    sets: tuple[str, ...],
    rigid: bool,
    speed: float,
    alpha: float,
    beta: float,
    rho: float | None,
    as_json: bool,
    insist: bool,
) -> None:
    """Steady vortex-lattice solution of the rigid lifting surfaces: CL, CDi, CM, lift."""
    from flexwing import checks
    from flexwing.aero import rigid_steady_analysis

    checks.flow("--speed", speed, rho)
    checks.finite("--alpha", alpha, "angle of attack (deg)")
    checks.finite("--beta", beta, "sideslip (deg)")
    aircraft, rho = load_flow_case(case, sets, insist, rho)
    result = rigid_steady_analysis(
        aircraft, speed_ms=speed, alpha_deg=alpha, rho=rho, beta_deg=beta
    )
    out = {**case_header(aircraft), "speed_ms": speed, "alpha_deg": alpha, "rho": rho}
    out.update(result.to_dict())
    if reported_as_json(out, as_json, result.warnings):
        return
    echo_wrapped(
        f"{aircraft.description or aircraft.name}: steady VLM, V = {speed:g} m/s, "
        f"alpha = {alpha:g} deg, rho = {rho:g} kg/m3"
    )
    click.echo(f"  CL  = {result.CL: .5f}")
    click.echo(f"  CDi = {result.CDi: .6f}  (Trefftz plane; span efficiency e = {result.e:.4f})")
    click.echo(f"  CM  = {result.CM: .5f}  (about the origin of frame A, nose up positive)")
    for name, y, lift in zip(
        result.surface_names, result.span_y, result.spanwise_lift, strict=True
    ):
        click.echo(f"  {name}: lift per span (N/m) at y (m)")
        for yy, ll in zip(y, lift, strict=True):
            click.echo(f"    {yy:9.4f}  {ll:12.5g}")
