"""``flexwing static CASE``: nonlinear static equilibrium under the case's loads and an optional
tip load; with ``--speed V``, the static aeroelastic equilibrium in the steady flow."""

from __future__ import annotations

import click
import numpy as np

from flexwing import checks
from flexwing.cli.core import (
    case_command,
    case_header,
    case_outputs,
    case_rho,
    echo_wrapped,
    echo_written,
    load_case,
    refuse_unused,
    report,
    reported_as_json,
    rho_option,
    write_out,
)
from flexwing.errors import CaseError


def _vector(text: str | None, name: str) -> np.ndarray | None:
    if text is None:
        return None
    parts = [p for p in text.replace(",", " ").split() if p]
    try:
        v = np.array([float(p) for p in parts])
    except ValueError:
        v = np.array([np.nan])
    if len(parts) != 3 or not np.all(np.isfinite(v)):
        raise CaseError(name, text, "three finite numbers X,Y,Z (frame A, SI)")
    return v


@case_command()
@click.option("--tip-force", default=None, metavar="FX,FY,FZ", help="Dead tip force (N), frame A.")
@click.option("--tip-moment", default=None, metavar="MX,MY,MZ", help="Dead tip moment (N m).")
@click.option("--follower", is_flag=True, help="Make the --tip-force/--tip-moment follower loads.")
@click.option("--load-steps", default=1, show_default=True, help="Initial number of load steps.")
@click.option(
    "--speed", type=float, default=None, help="Flow speed (m/s): static aeroelastic equilibrium."
)
@click.option("--alpha", type=float, default=0.0, show_default=True, help="Incidence (deg).")
@click.option(
    "--method",
    type=click.Choice(["fixed-point", "quasi-newton", "newton"]),
    default="quasi-newton",
    show_default=True,
    help="With --speed: the coupled solver (docs/static.md).",
)
@rho_option
@case_outputs("static")
def static(
    case: str,
    sets: tuple[str, ...],
    tip_force: str | None,
    tip_moment: str | None,
    follower: bool,
    load_steps: int,
    speed: float | None,
    alpha: float,
    method: str,
    rho: float | None,
    as_json: bool,
    out: str | None,
    insist: bool,
) -> None:
    """Nonlinear static equilibrium under the case's loads (and an optional tip load); with
    --speed, the static aeroelastic equilibrium in the steady flow."""
    from dataclasses import replace

    from flexwing.model.parts import NodalLoad
    from flexwing.structure.static import solve_static

    checks.at_least("--load-steps", load_steps, 1, "a number of load steps")
    if speed is None:
        refuse_unused(("alpha", "rho", "method"), "--speed as well (a flow)")
    else:
        refuse_unused(
            ("tip_force", "tip_moment", "follower", "load_steps"),
            "no --speed (the aeroelastic equilibrium has no tip load or load stepping)",
        )
    checks.finite("--alpha", alpha, "incidence (deg)")
    if abs(alpha) >= 90:  # named as the flag (the solver names alpha_deg)
        raise CaseError("--alpha", alpha, "an incidence (deg) with |alpha| < 90")
    checks.flow("--speed", speed, rho)
    F = _vector(tip_force, "--tip-force")
    M = _vector(tip_moment, "--tip-moment")
    aircraft = load_case(case, sets, insist, flow=speed is not None)
    rho = case_rho(aircraft, rho)
    if speed is not None:  # --out DIR: static_aeroelastic.h5, figure, beam, lattice, steady wake
        from flexwing.coupling.static import static_aeroelastic

        params = {"speed": speed, "alpha": alpha, "rho": rho, "set": list(sets), "method": method}
        result = static_aeroelastic(aircraft, speed, alpha, rho, method=method)
        written = write_out(out, "static_aeroelastic", aircraft, result, params)
        data = {**case_header(aircraft), **result.to_dict(), "files": [str(p) for p in written]}
        report(data, as_json, print_static_aeroelastic, result.warnings)
        return
    structure = aircraft.structure
    first_beam = next(iter(structure.beam_nodes.values()), None)
    tip = int(first_beam[-1]) if first_beam is not None else structure.n_nodes - 1
    if F is not None or M is not None:
        extra = NodalLoad(
            tip,
            np.zeros(3) if F is None else F,
            np.zeros(3) if M is None else M,
            follower=follower,
        )
        structure = replace(structure, loads=structure.loads + (extra,))
    result = solve_static(structure, n_load_steps=load_steps)
    params = {
        "tip_force": tip_force,
        "tip_moment": tip_moment,
        "follower": follower,
        "load_steps": load_steps,
        "set": list(sets),
    }
    written = write_out(out, "static", replace(aircraft, structure=structure), result, params)
    out = {
        **case_header(aircraft),
        "tip_node": tip,
        "tip_displacement_m": result.displacement_A[tip].tolist(),
        "tip_rotation_rad": result.rotation_crv[tip].tolist(),
        "tip_position_m": result.state.pos_A[tip].tolist(),
        "root_force_N": result.clamp_loads_A[:, :3].sum(0).tolist(),
        "root_moment_Nm": result.clamp_loads_A[:, 3:].sum(0).tolist(),
        "root_loads_B": result.root_loads_B.tolist(),
        "converged": result.converged,
        "load_steps": result.load_steps,
        "iterations": result.iterations,
        "warnings": result.warnings,
        "files": [str(p) for p in written],
    }
    if reported_as_json(out, as_json, result.warnings):
        return
    echo_wrapped(f"{aircraft.description or aircraft.name}: static equilibrium ({result.message})")
    u, r = out["tip_displacement_m"], out["tip_rotation_rad"]
    click.echo(f"  tip node {tip}: displacement (m)  x {u[0]: .6g}  y {u[1]: .6g}  z {u[2]: .6g}")
    click.echo(f"  tip rotation vector (rad)   x {r[0]: .6g}  y {r[1]: .6g}  z {r[2]: .6g}")
    echo_written(written)


def print_static_aeroelastic(out: dict) -> None:
    """The short table of ``flexwing static CASE --speed V``."""
    u = out["tip_displacement_m"]
    F, M = out["root_force_N"], out["root_moment_Nm"]
    echo_wrapped(
        f"{out['case']}: static aeroelastic equilibrium, V = {out['speed_ms']:g} m/s, "
        f"alpha = {out['alpha_deg']:g} deg, rho = {out['rho']:g} kg/m3, q = {out['q_pa']:.6g} Pa"
    )
    click.echo(f"  tip displacement (m)  x {u[0]: .6g}  y {u[1]: .6g}  z {u[2]: .6g}")
    click.echo(f"  tip twist (deg)       {out['tip_twist_deg']: .6g}")
    click.echo(f"  CL                    {out['CL']: .6g}  (rigid {out['CL_rigid']: .6g})")
    click.echo(f"  root force (N)        x {F[0]: .6g}  y {F[1]: .6g}  z {F[2]: .6g}")
    click.echo(f"  root moment (N m)     x {M[0]: .6g}  y {M[1]: .6g}  z {M[2]: .6g}")
    click.echo(f"  {out['message']}")
    echo_written(out["files"])
