"""``flexwing divergence CASE``: static divergence dynamic pressure by the DI projection of
nonlinear static aeroelastic solutions, and the linear eigenvalue of K_s - q K_a."""

from __future__ import annotations

import io
import sys
from pathlib import Path

import click
import numpy as np

from flexwing import checks
from flexwing.cli.core import (
    case_command,
    case_outputs,
    echo_wrapped,
    echo_written,
    load_flow_case,
    out_dir_option,
    overwrite_option,
    print_table,
    report,
    rho_option,
    word_table,
)
from flexwing.errors import CaseError
from flexwing.io.atomic import atomic_write_json, atomic_write_text
from flexwing.model.parts import Aircraft


@case_command("divergence")
@rho_option
@click.option(
    "--alphas",
    default="0.25,0.5,1.0",
    show_default=True,
    help="Incidences of the DI sweep (deg).",
)
@out_dir_option("Write results to DIR.")
@overwrite_option
@case_outputs("divergence", out=None, out_param="out_dir")
def divergence(
    case: str,
    sets: tuple[str, ...],
    rho: float | None,
    alphas: str,
    out_dir: str | None,
    as_json: bool,
    insist: bool,
) -> None:
    """Static divergence dynamic pressure: DI projection of nonlinear static solutions and
    the linear eigenvalue of K_s - q K_a."""
    try:
        a = tuple(float(x) for x in alphas.replace(",", " ").split())
    except ValueError:
        a = ()
    if not a or not all(np.isfinite(x) and x != 0 for x in a):
        raise CaseError("--alphas", alphas, "non-zero finite incidences (deg), e.g. 0.25,0.5,1")
    checks.positive("--rho", rho, "air density (kg/m3)")
    aircraft, rho = load_flow_case(case, sets, insist, rho)
    on_terminal = not as_json and sys.stderr.isatty()  # a line per static solve, as trim
    out = run_divergence(aircraft, alphas_deg=a, rho=rho, out_dir=out_dir, progress=on_terminal)
    report(out, as_json, print_divergence)


def run_divergence(
    aircraft: Aircraft,
    alphas_deg: tuple[float, ...] = (0.25, 0.5, 1.0),
    rho: float = 1.0,
    out_dir: str | Path | None = None,
    progress: bool = False,
) -> dict:
    """Divergence by the DI projection and the linear eigenvalue as a dict; with ``out_dir``
    also writes divergence.json, divergence_points.csv, deformed_shape.csv and divergence.vtu
    (the highest-q point of the largest incidence; the .vtu with the linear divergence mode and,
    with lifting surfaces, lattice.vtu) and divergence_fit.png."""
    from flexwing.analysis.divergence import divergence

    say = (lambda line: click.echo(f"  {line}", err=True)) if progress else None
    result = divergence(aircraft, alphas_deg=alphas_deg, rho=rho, progress=say)
    out = {"case": aircraft.name}
    out.update(result.to_dict())
    if out_dir is not None:
        out["files"] = _write_divergence(aircraft, result, out, Path(out_dir))
    return out


def _write_divergence(aircraft: Aircraft, result, out: dict, d: Path) -> list[str]:
    d.mkdir(parents=True, exist_ok=True)
    files = [atomic_write_json(d / "divergence.json", out)]
    if not result.points:  # no divergence: the summary only
        return [str(f) for f in files]
    from flexwing.plot.divergence import plot_divergence_fit

    rows = ["alpha_deg,q_pa,speed_ms,tip_deflection_m,tip_twist_deg,CL"]
    rows += [
        f"{p.alpha_deg},{p.q_pa},{p.speed_ms},{p.tip_deflection_m},{p.tip_twist_deg},{p.CL}"
        for p in result.points
    ]
    files.append(atomic_write_text(d / "divergence_points.csv", "\n".join(rows) + "\n"))
    state = result.states[_nearest_divergence(result)]
    shape = np.column_stack([state.pos_A, state.psi])
    buf = io.StringIO()
    np.savetxt(
        buf,
        shape,
        delimiter=",",
        header="x_m,y_m,z_m,psi_x,psi_y,psi_z (highest q of the largest alpha)",
    )
    files.append(atomic_write_text(d / "deformed_shape.csv", buf.getvalue()))
    files += _write_divergence_vtu(d, aircraft, state, result.mode)
    plot_divergence_fit(result, d / "divergence_fit.png", title=aircraft.description)
    files.append(d / "divergence_fit.png")
    return [str(f) for f in files]


def _nearest_divergence(result) -> int:
    """Index of the point nearest divergence: the highest q of the largest incidence, where
    the divergence mode dominates the static response (d = c q / (1 - q / q_D))."""
    p = result.points
    return max(range(len(p)), key=lambda k: (abs(p[k].alpha_deg), p[k].q_pa))


def _write_divergence_vtu(d: Path, aircraft: Aircraft, state, mode) -> list[Path]:
    """divergence.vtu: the beam in the static equilibrium nearest divergence (its displacement
    and rotation, m and rad) with the linear divergence mode (unit largest translation, signed
    along the static deflection) as point data; lattice.vtu: the surfaces on that state."""
    from flexwing.io.vtk import write_static_lattice, write_structure_vtu

    structure = aircraft.structure
    fields = {}
    if np.size(mode) == 6 * structure.n_nodes:
        phi = np.asarray(mode, float).reshape(structure.n_nodes, 6)
        if np.sum(phi[:, :3] * (state.pos_A - structure.node_pos_A)) < 0:
            phi = -phi  # an eigenvector's sign is arbitrary: warp the way the wing deflects
        fields = {"divergence_mode": phi[:, :3], "divergence_mode_rotation": phi[:, 3:]}
    files = [write_structure_vtu(d / "divergence.vtu", structure, state, **fields)]
    if aircraft.surfaces:
        files += write_static_lattice(d, aircraft, state)
    return files


def print_divergence(out: dict) -> None:
    """The short summary of ``flexwing divergence CASE``."""
    if out.get("no_divergence"):  # null q_D: say why, in words (as flutter's "no divergence")
        click.echo(f"{out['case']}: static divergence (rho = {out['rho']:g} kg/m3)")
        echo_wrapped(f"  no divergence: {out['no_divergence']}")
        echo_written(out.get("files", []), "  ")
        return
    fit, q_lin = out["fit"], out["q_divergence_linear_pa"]
    rows = [
        ("DI projection", f"{out['q_divergence_pa']:.1f}", f"{out['speed_divergence_ms']:.2f}",
         f"R2 >= {fit['r2_min']:.5f}, alphas {fit['alphas_deg']} deg"),
        ("linear (K_s - q K_a)", f"{q_lin:.1f}", f"{np.sqrt(2 * q_lin / out['rho']):.2f}", ""),
    ]  # fmt: skip
    title = f"{out['case']}: static divergence (rho = {out['rho']:g} kg/m3)"
    print_table(word_table(title, ("method", "q_D (Pa)", "V_D (m/s)", "fit"), rows,
                           left=("method", "fit")))  # fmt: skip
    click.echo(f"  DI / linear = {out['ratio_di_to_linear']:.4f}")
    if len({abs(a) for a in fit["alphas_deg"]}) < 2:  # no alpha^2 fit: its value, b = 0
        a = fit["alphas_deg"][0]
        echo_wrapped(f"  note: one incidence, so the DI q_D is its value at {a:g} deg, not taken "
                     "to alpha -> 0: give two or more --alphas for the limit")  # fmt: skip
    echo_written(out.get("files", []), "  ")
