"""Command implementations of static aeroelasticity: ``flexwing static CASE --speed V --alpha DEG``
and ``flexwing divergence CASE``. Plain functions return JSON-ready dicts; ``register(main)`` adds
the ``divergence`` command to the click group of flexwing.cli (the ``static`` command calls
``run_static_aeroelastic`` when ``--speed`` is given)."""

from __future__ import annotations

import json
from pathlib import Path

import click
import numpy as np

from flexwing.model.parts import Aircraft


def run_static_aeroelastic(
    aircraft: Aircraft,
    speed: float,
    alpha_deg: float,
    rho: float = 1.0,
    method: str = "fixed-point",
    gravity: bool = False,
) -> dict:
    """Static aeroelastic equilibrium as a dict: tip displacement and twist, CL, root loads."""
    from flexwing.coupling.static import static_aeroelastic

    r = static_aeroelastic(
        aircraft, speed, alpha_deg, rho, method=method, gravity_A=(0, 0, -9.81) if gravity else None
    )
    out = {"case": aircraft.name, "parameters": aircraft.parameters}
    out.update(r.to_dict())
    return out


def print_static_aeroelastic(out: dict) -> None:
    """The short table of ``flexwing static CASE --speed V``."""
    u = out["tip_displacement_m"]
    F, M = out["root_force_N"], out["root_moment_Nm"]
    click.echo(
        f"{out['case']}: static aeroelastic equilibrium, V = {out['speed_ms']:g} m/s, "
        f"alpha = {out['alpha_deg']:g} deg, rho = {out['rho']:g} kg/m3, q = {out['q_pa']:.6g} Pa"
    )
    click.echo(f"  tip displacement (m)  x {u[0]: .6g}  y {u[1]: .6g}  z {u[2]: .6g}")
    click.echo(f"  tip twist (deg)       {out['tip_twist_deg']: .6g}")
    click.echo(f"  CL                    {out['CL']: .6g}  (rigid {out['CL_rigid']: .6g})")
    click.echo(f"  root force (N)        x {F[0]: .6g}  y {F[1]: .6g}  z {F[2]: .6g}")
    click.echo(f"  root moment (N m)     x {M[0]: .6g}  y {M[1]: .6g}  z {M[2]: .6g}")
    click.echo(f"  {out['message']}")


def run_divergence(
    aircraft: Aircraft,
    alphas_deg: tuple[float, ...] = (0.25, 0.5, 1.0),
    rho: float = 1.0,
    out_dir: str | Path | None = None,
) -> dict:
    """Divergence by the DI projection and the linear eigenvalue as a dict; with ``out_dir``
    also writes divergence.json, divergence_points.csv, deformed_shape.csv (the highest-q point
    of the largest incidence) and divergence_fit.png."""
    from flexwing.analysis.divergence import divergence

    result = divergence(aircraft, alphas_deg=alphas_deg, rho=rho)
    out = {"case": aircraft.name}
    out.update(result.to_dict())
    if out_dir is not None:
        out["files"] = _write_divergence(aircraft, result, out, Path(out_dir))
    return out


def _write_divergence(aircraft: Aircraft, result, out: dict, d: Path) -> list[str]:
    from flexwing.plot.divergence import plot_divergence_fit

    d.mkdir(parents=True, exist_ok=True)
    files = []
    (d / "divergence.json").write_text(json.dumps(out, indent=2))
    files.append(d / "divergence.json")
    rows = ["alpha_deg,q_pa,speed_ms,tip_deflection_m,tip_twist_deg,CL"]
    rows += [
        f"{p.alpha_deg},{p.q_pa},{p.speed_ms},{p.tip_deflection_m},{p.tip_twist_deg},{p.CL}"
        for p in result.points
    ]
    (d / "divergence_points.csv").write_text("\n".join(rows) + "\n")
    files.append(d / "divergence_points.csv")
    state = result.states[-1]
    shape = np.column_stack([state.pos_A, state.psi])
    np.savetxt(
        d / "deformed_shape.csv",
        shape,
        delimiter=",",
        header="x_m,y_m,z_m,psi_x,psi_y,psi_z (highest q of the largest alpha)",
    )
    files.append(d / "deformed_shape.csv")
    files.append(
        _saved(plot_divergence_fit(result, title=aircraft.description), d / "divergence_fit.png")
    )
    return [str(f) for f in files]


def _saved(fig, path: Path) -> Path:
    fig.savefig(path, dpi=150, bbox_inches="tight")
    return path


def print_divergence(out: dict) -> None:
    """The short summary of ``flexwing divergence CASE``."""
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"{out['case']}: static divergence (rho = {out['rho']:g} kg/m3)")
    table.add_column("method")
    for col in ("q_D (Pa)", "V_D (m/s)"):
        table.add_column(col, justify="right")
    table.add_column("fit")
    fit = out["fit"]
    table.add_row(
        "DI projection",
        f"{out['q_divergence_pa']:.1f}",
        f"{out['speed_divergence_ms']:.2f}",
        f"R2 >= {fit['r2_min']:.5f}, alphas {fit['alphas_deg']} deg",
    )
    q_lin = out["q_divergence_linear_pa"]
    table.add_row(
        "linear (K_s - q K_a)", f"{q_lin:.1f}", f"{np.sqrt(2 * q_lin / out['rho']):.2f}", ""
    )
    Console().print(table)
    click.echo(f"  DI / linear = {out['ratio_di_to_linear']:.4f}")
    for f in out.get("files", []):
        click.echo(f"  wrote {f}")


def _divergence_command():
    from flexwing.cli import _emit_json, _friendly, _load, case_argument, json_option, set_option

    @click.command("divergence")
    @case_argument
    @set_option
    @click.option("--rho", type=float, default=1.0, show_default=True, help="Air density (kg/m3).")
    @click.option(
        "--alphas",
        default="0.25,0.5,1.0",
        show_default=True,
        help="Incidences of the DI sweep (deg).",
    )
    @click.option("--out", "out_dir", default=None, metavar="DIR", help="Write results to DIR.")
    @json_option
    @_friendly
    def divergence(
        case: str,
        sets: tuple[str, ...],
        rho: float,
        alphas: str,
        out_dir: str | None,
        as_json: bool,
    ) -> None:
        """Static divergence dynamic pressure: DI projection of nonlinear static solutions and
        the linear eigenvalue of K_s - q K_a."""
        try:
            a = tuple(float(x) for x in alphas.replace(",", " ").split())
        except ValueError as exc:
            raise click.BadParameter(
                f"{alphas!r}: expected numbers", param_hint="--alphas"
            ) from exc
        out = run_divergence(_load(case, sets), alphas_deg=a, rho=rho, out_dir=out_dir)
        if as_json:
            _emit_json(out)
        else:
            print_divergence(out)

    return divergence


def register(main: click.Group) -> None:
    """Add ``flexwing divergence`` to the command group ``main``."""
    main.add_command(_divergence_command())
