"""``flexwing mass CASE``: rigid-body mass properties (mass, centre of gravity, inertia about
the CoG in body axes)."""

from __future__ import annotations

import click

from flexwing.cli.core import case_command, case_header, case_outputs, load_case, reported_as_json


@case_command()
@case_outputs()
def mass(case: str, sets: tuple[str, ...], as_json: bool, insist: bool) -> None:
    """Rigid-body mass properties: mass, centre of gravity, inertia about the CoG."""
    from flexwing.structure.mass import mass_properties

    aircraft = load_case(case, sets, insist)
    props = mass_properties(aircraft)
    data = {**case_header(aircraft), **props.to_dict()}
    if reported_as_json(data, as_json):
        return
    click.echo(f"{aircraft.description or aircraft.name}: rigid-body properties")
    click.echo(f"  mass                      {props.mass_kg:10.3f} kg")
    cg = props.cg_A
    click.echo(f"  CoG (frame A)             x {cg[0]:.4f}  y {cg[1]:.4f}  z {cg[2]:.4f} m")
    if props.cg_percent_root_chord is not None:
        click.echo(f"  CoG aft of the nose apex  {props.cg_percent_root_chord:10.2f} % root chord")
    click.echo("  inertia about the CoG, body axes (x fore, y starboard, z down):")
    click.echo(f"    I_roll  {data['I_roll_kgm2']:10.3f} kg m2")
    click.echo(f"    I_pitch {data['I_pitch_kgm2']:10.3f} kg m2")
    click.echo(f"    I_yaw   {data['I_yaw_kgm2']:10.3f} kg m2")
    click.echo(f"    I_xz    {data['I_xz_kgm2']:10.3f} kg m2")
