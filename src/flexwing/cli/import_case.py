"""``flexwing import sharpy|nastran SOURCE --out case.toml``: write a case file from a SHARPy
case or a Nastran beam-stick deck (docs/import.md)."""

from __future__ import annotations

from pathlib import Path

import click

from flexwing.cli.core import friendly, json_option, reported_as_json
from flexwing.errors import CaseError

out_option = click.option(
    "--out", "out", required=True, type=click.Path(dir_okay=False), help="case file to write"
)
overwrite_option = click.option("--overwrite", is_flag=True, help="replace an existing --out")


def _write(imported, out: str, overwrite: bool, as_json: bool) -> None:
    from flexwing.io.case_writer import write_case

    path = Path(out)
    if path.exists() and not overwrite:
        raise CaseError("--out", str(path), "a file that does not exist yet (or --overwrite)")
    imported.aircraft()  # the document builds: bad input is refused before the file is written
    write_case(imported, path)
    data = {"source": imported.source, "out": str(path), "notes": list(imported.notes)}
    if imported.flight is not None:
        data["flight"] = vars(imported.flight)
    if reported_as_json(data, as_json):
        return
    click.echo(f"wrote {path} from {imported.source}")
    for note in imported.notes:
        click.echo(f"  note: {note}")
    if imported.flight is not None:
        f = imported.flight
        click.echo(
            f"  flight condition: {f.speed_ms:g} m/s, rho {f.rho:g} kg/m3, "
            f"alpha {f.alpha_deg:g} deg, gravity {f.gravity:g} m/s2"
        )


@click.group("import")
def import_case() -> None:
    """Write a flexwing case file from a SHARPy case or a Nastran deck."""


@import_case.command("sharpy")
@click.argument("source")
@out_option
@click.option(
    "--refine",
    default=2,
    show_default=True,
    type=int,
    help="two-noded elements per half of a three-noded SHARPy element",
)
@overwrite_option
@json_option
@friendly
def sharpy(source: str, out: str, refine: int, overwrite: bool, as_json: bool) -> None:
    """SOURCE: a folder holding <case>.fem.h5 and <case>.aero.h5, or the case prefix."""
    from flexwing.io.sharpy import import_case as read

    _write(read(source, refine=refine), out, overwrite, as_json)


@import_case.command("nastran")
@click.argument("deck")
@out_option
@click.option("--refine", default=4, show_default=True, type=int, help="elements per bar")
@click.option(
    "--partial-spc",
    type=click.Choice(["free", "clamp"]),
    default="free",
    show_default=True,
    help="a grid constrained in only some components",
)
@overwrite_option
@json_option
@friendly
def nastran(
    deck: str, out: str, refine: int, partial_spc: str, overwrite: bool, as_json: bool
) -> None:
    """DECK: a bulk-data file (with its INCLUDE files) read by pyNastran."""
    from flexwing.io.nastran import import_deck

    _write(import_deck(deck, refine=refine, partial_spc=partial_spc), out, overwrite, as_json)
