"""``flexwing modes CASE [--modes N] [--free]``: natural frequencies and mode shapes about the
undeformed structure, with paper-style names (symmetric cases) and, for a free structure, the
rigid-body content of each elastic mode."""

from __future__ import annotations

import click

from flexwing import checks
from flexwing.cli.core import (
    case_command,
    case_header,
    case_outputs,
    emit_json,
    load_case,
    word_table,
    write_out,
)
from flexwing.errors import CaseError


@case_command()
@click.option("--modes", "n_modes", default=6, show_default=True, help="Number of elastic modes.")
@click.option(
    "--free", is_flag=True, help="Require a free-free (unsupported) structure: rigid modes first."
)
@case_outputs("modes")
def modes(
    case: str,
    sets: tuple[str, ...],
    n_modes: int,
    free: bool,
    as_json: bool,
    out: str | None,
    insist: bool,
) -> None:
    """Natural frequencies and mode shapes about the undeformed structure."""
    from flexwing.structure.modal import modal_analysis

    checks.at_least("--modes", n_modes, 1, "a number of elastic modes")
    aircraft = load_case(case, sets, insist)
    if free and not aircraft.structure.is_free:
        raise CaseError("--free", aircraft.structure.clamped_nodes, "a case with no clamped node")
    result = modal_analysis(aircraft.structure, n_modes=n_modes)
    n_elastic = len(result.elastic_frequencies_hz)
    if n_elastic < n_modes:  # the mesh has no more: say so (was cut without a word)
        click.echo(f"flexwing: note: --modes {n_modes}: this mesh has {n_elastic} elastic "
                   f"modes (its free DOFs), all {n_elastic} are given", err=True)  # fmt: skip
    names = _symmetric_names(aircraft, result)
    content = _rigid_content(aircraft, result)
    written = write_out(out, "modes", aircraft, result, {"n_modes": n_modes, "set": list(sets)})
    if as_json:
        from flexwing.analysis.modes import rigid_body_content_dicts

        data = {**case_header(aircraft), **result.to_dict()}
        if names is not None:
            data["names"] = names[result.n_rigid :]
        if content is not None:
            data["rigid_body_content_fd"] = rigid_body_content_dicts(content)
        data["files"] = [str(p) for p in written]
        emit_json(data)
        return
    from rich.console import Console

    console = Console()
    for table in mode_tables(aircraft.description or aircraft.name, result, names, content):
        console.print(table)
    if result.n_rigid:
        console.print(f"plus {result.n_rigid} rigid-body modes at 0 Hz")
    if content is not None:
        console.print(
            "x y z roll pitch yaw: rigid-body content, the motion of the body axes at node 0 "
            "(CoG translation m, rotation rad) per unit peak motion of the mode, "
            "flight-dynamics axes (x fore, y starboard, z down)"
        )
    for p in written:
        console.print(f"wrote {p}")


def _symmetric_names(aircraft, result) -> list[str] | None:
    """Paper-style mode names when the structure is symmetric about y = 0, else None."""
    from flexwing.analysis.modes import name_modes

    try:
        return name_modes(aircraft.structure, result)
    except CaseError:
        return None


def _rigid_content(aircraft, result):
    """Rigid-body content of the elastic modes of a free structure (FD axes), else None."""
    if not result.n_rigid:
        return None
    from flexwing.analysis.modes import rigid_body_content

    return rigid_body_content(aircraft.structure, result)


def mode_tables(title: str, result, names, content) -> list:
    """The modes table (mode, frequency, name, description) and, for a free structure, the
    rigid-body content in a second table: one table of ten columns does not fit 80 columns."""
    ks = range(result.n_rigid, len(result.frequencies_hz))
    tag = [names[k] for k in ks] if names is not None else None
    heads = ("mode", "f (Hz)", *(("name",) if tag else ()), "description")
    rows = [
        (str(k + 1), f"{result.frequencies_hz[k]:.3f}", *((tag[i],) if tag else ()),
         result.descriptions[k])
        for i, k in enumerate(ks)
    ]  # fmt: skip
    tables = [word_table(f"{title}: natural modes", heads, rows, left=("name", "description"))]
    if content is not None:
        from flexwing.analysis.modes import RIGID_FD_KEYS

        rows = [
            (str(k + 1), *((tag[i],) if tag else ()),
             *(f"{round(v, 3) + 0.0:+.3f}" for v in content[i]))
            for i, k in enumerate(ks)
        ]  # fmt: skip
        heads = ("mode", *(("name",) if tag else ()), *RIGID_FD_KEYS)
        tables.append(word_table("rigid-body content", heads, rows, left=("name",)))
    return tables
