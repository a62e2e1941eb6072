"""``flexwing sensitivity CASE --of OUTPUT --wrt PATH ...``: an output's value and its gradient
with respect to design variables named by the case's field paths (analysis/sensitivity.py,
docs/sensitivity.md)."""

from __future__ import annotations

import click

from flexwing.cli.core import (
    case_command,
    case_outputs,
    case_rho,
    load_case,
    print_table,
    refuse_unused,
    report,
    rho_option,
    wake_chords_option,
    word_table,
)


@case_command("sensitivity")
@click.option(
    "--of",
    "of",
    required=True,
    metavar="OUTPUT",
    help="flutter_speed, divergence_q, frequency:N (N-th elastic mode), tip_displacement, or "
    "for a free-flying case bff_speed and onset:N (N-th oscillatory free-flight onset about "
    "the trim; onset:1 = bff_speed).",
)
@click.option(
    "--wrt",
    "wrt",
    multiple=True,
    metavar="PATH",
    help="A design variable, e.g. beams.0.stiffness.GJ, beams.0.stiffness.EI2[*], "
    "beams.*.mass_per_length, beams.0.elastic_axis (chord fraction), lumped_masses.0.mass, "
    "mass_span_fraction (repeatable).",
)
@click.option(
    "--speeds",
    default=None,
    help="Speed grid of flutter_speed, bff_speed, onset:N (m/s), e.g. 40:200:10.",
)
@click.option("--speed", type=float, default=None, help="Speed of tip_displacement (m/s).")
@click.option(
    "--alpha", "alpha_deg", type=float, default=None,
    help="Incidence (deg) of tip_displacement [default: 1], or of flutter_speed's reference "
    "[default: 0]: the undeformed lifting lattice, or with --deformed the static equilibrium.",
)  # fmt: skip
@click.option(
    "--deformed", is_flag=True,
    help="flutter_speed of a clamped wing about its static aeroelastic equilibrium at --alpha "
    "(as flexwing flutter --deformed; full order), the equilibrium's own sensitivity included.",
)  # fmt: skip
@rho_option
@click.option(
    "--n-modes", type=int, default=None,
    help="Modal model for flutter_speed (the modes' change per --modes) [default: full "
    "order]; modes of bff_speed / onset:N (rebuilt at every trim) [default: 16].",
)  # fmt: skip
@click.option(
    "--modes", type=click.Choice(["exact", "frozen"]), default="exact", show_default=True,
    help="flutter_speed with --n-modes: exact the modes' change included (the derivative of "
    "the rebuilt modal model), frozen the modes held at the design point.",
)  # fmt: skip
@wake_chords_option(10.0, "Wake length (chords).")
@click.option(
    "--method", type=click.Choice(["fd", "ift", "exact"]), default="exact", show_default=True,
    help="bff_speed / onset:N dA/dp: exact (the default) the fixed-trim structure and its "
    "modes' change exact, the trim's rate by the implicit function theorem and its part by "
    "the model about the moved trim, every model's modes polished: right per element at "
    "about fd's cost; fd differences of the re-trimmed model (its re-trims stop after one "
    "Newton step: up to 3.8e-3 off on a small per-element entry); ift the trim's rate by "
    "the implicit function theorem, models about the moved trim, modes unpolished "
    "(docs/sensitivity.md).",
)  # fmt: skip
@case_outputs()
def sensitivity(
    case: str,
    sets: tuple[str, ...],
    of: str,
    wrt: tuple[str, ...],
    speeds: str | None,
    speed: float | None,
    alpha_deg: float | None,
    deformed: bool,
    rho: float | None,
    n_modes: int | None,
    wake_chords: float,
    modes: str,
    method: str,
    as_json: bool,
    insist: bool,
) -> None:
    """Value and gradient of OUTPUT with respect to design variables (exact derivatives)."""
    from flexwing import checks
    from flexwing.analysis.sensitivity import parse_variables, sensitivity
    from flexwing.errors import CaseError

    if of not in ("flutter_speed", "divergence_q", "tip_displacement", "bff_speed") and not (
        of.split(":", 1)[0] in ("frequency", "onset") and of.split(":", 1)[-1].isdigit()
    ):
        raise CaseError("--of", of, "flutter_speed, divergence_q, frequency:N, tip_displacement, "
                        "bff_speed or onset:N")  # fmt: skip
    checks.positive("--rho", rho, "air density (kg/m3)")
    checks.positive("--speed", speed, "speed (m/s)")
    checks.within("--alpha", alpha_deg, -30.0, 30.0, "an incidence (deg)")
    check_reference(of, deformed)
    refuse_unread(of)
    checks.at_least("--n-modes", n_modes, 1, "a number of vibration modes")
    checks.positive("--wake-chords", wake_chords, "wake length (chords)")
    grid = checks.parse_speeds(speeds, insist) if speeds is not None else None
    if (of in ("flutter_speed", "bff_speed") or of.startswith("onset:")) and grid is None:
        raise CaseError("--speeds", None, f"a speed grid for {of}, e.g. 40:200:10")
    if of == "tip_displacement" and speed is None:
        raise CaseError("--speed", None, "a speed (m/s) for tip_displacement")
    aircraft = load_case(case, sets, insist)
    parse_variables(aircraft, wrt)  # a bad path is refused before any analysis
    result = sensitivity(
        aircraft, of, wrt, speeds_ms=grid, rho=case_rho(aircraft, rho), speed_ms=speed,
        alpha_deg=alpha_deg, n_modes=n_modes, wake_chords=wake_chords, free_method=method,
        deformed=deformed, modes=modes,
    )  # fmt: skip
    report({"case": aircraft.name, **result.to_dict()}, as_json, print_sensitivity)


def check_reference(of: str, deformed: bool) -> None:
    """--deformed is flutter_speed's, full order (flutter_speed's --alpha alone: the undeformed
    lifting lattice, as flexwing flutter --alpha); --alpha only where the output reads it
    (flutter_speed, tip_displacement), never ignored in silence."""
    if of not in ("flutter_speed", "tip_displacement"):
        refuse_unused(("alpha_deg",), f"--of flutter_speed or tip_displacement (--of {of} is "
                      "about the undeformed, non-lifting reference or the trim)")  # fmt: skip
    if of != "flutter_speed":
        refuse_unused(("deformed",), f"--of flutter_speed (got --of {of})")
    if deformed:
        refuse_unused(("n_modes",), "none with --deformed (full order only)")


def refuse_unread(of: str) -> None:
    """The model's flags only where --of reads them (analysis.sensitivity.sensitivity): the
    speed grid, modes and wake of the onsets, the one speed of tip_displacement, the air of
    those with a flow, the free onsets' --method."""
    onset = of in ("flutter_speed", "bff_speed") or of.startswith("onset:")
    if not onset:
        refuse_unused(("speeds", "n_modes", "wake_chords"),
                      f"--of flutter_speed, bff_speed or onset:N (got --of {of})")  # fmt: skip
    if of != "tip_displacement":
        refuse_unused(("speed",), f"--of tip_displacement (got --of {of})")
    if of == "divergence_q" or of.startswith("frequency:"):
        refuse_unused(("rho",), f"an output with a flow speed (--of {of} has no air density)")
    if not (of == "bff_speed" or of.startswith("onset:")):
        refuse_unused(("method",), f"--of bff_speed or onset:N (got --of {of})")


def print_sensitivity(out: dict) -> None:
    """The value and a table of the gradient."""
    click.echo(f"{out['case']}: {out['of']} = {out['value']:.8g} {out['unit']}")
    rows = [(path, f"{g:.6g}", out["gradient_units"][path]) for path, g in out["gradient"].items()]
    print_table(word_table("gradient", ("variable", "derivative", "unit"), rows,
                           left=("variable", "unit")))  # fmt: skip
    for note in out["notes"]:
        click.echo(f"  note: {note}")
