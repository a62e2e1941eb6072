"""``flexwing flutter CASE --speeds 60:140:2 [--rho R] [--alpha DEG] [--json] [--out DIR]``.

The click command ``flutter`` is registered by flexwing.cli with ``main.add_command(flutter)``;
``run_flutter`` is the plain function behind it (returns a JSON-ready dict).
"""

from __future__ import annotations

import json
from pathlib import Path

import click
import numpy as np

from flexwing.errors import CaseError


def parse_speeds(text: str) -> np.ndarray:
    """'60:140:2' (start:stop:step, stop included) or '60,80,100' -> speeds (m/s)."""
    try:
        if ":" in text:
            a, b, s = (float(x) for x in text.split(":"))
            if s <= 0 or b <= a:
                raise ValueError
            return np.arange(a, b + 0.5 * s, s)
        v = np.array([float(x) for x in text.replace(",", " ").split()])
    except ValueError as exc:
        raise CaseError("--speeds", text, "start:stop:step or a list of speeds (m/s)") from exc
    if v.size < 2 or np.any(np.diff(v) <= 0) or v[0] <= 0:
        raise CaseError("--speeds", text, "at least two ascending speeds > 0 (m/s)")
    return v


def run_flutter(
    aircraft,
    speeds: np.ndarray,
    rho: float = 1.0,
    alpha_deg: float = 0.0,
    n_modes: int | None = 20,
    wake_chords: float = 10.0,
    numerical_damping: float = 0.01,
    out_dir: str | Path | None = None,
    progress: bool = False,
) -> dict:
    """Flutter analysis as a dict; with ``out_dir`` also flutter.json, root_locus.png, vg.png,
    vf.png and the state-space model at the flutter speed (or the last speed), .npz and .mat."""
    from flexwing.analysis.flutter import flutter_analysis

    if alpha_deg != 0.0:
        raise CaseError(
            "--alpha",
            alpha_deg,
            "0 deg: the linear model is built about the unloaded reference (a loaded, deformed "
            "reference is not implemented yet)",
        )
    if not rho > 0:
        raise CaseError("--rho", rho, "an air density > 0 (kg/m3)")
    r = flutter_analysis(
        aircraft, speeds, rho, n_modes, wake_chords, numerical_damping, progress=progress
    )
    out = {"case": aircraft.name}
    out.update(r.to_dict())
    if out_dir is not None:
        out["files"] = _write(r, out, Path(out_dir))
    return out


def _write(result, out: dict, d: Path) -> list[str]:
    from flexwing.plot.flutter import plot_root_locus, plot_vf, plot_vg

    d.mkdir(parents=True, exist_ok=True)
    plot_root_locus(result, d / "root_locus.png")
    plot_vg(result, d / "vg.png")
    plot_vf(result, d / "vf.png")
    V = result.flutter_speed_ms or float(result.speeds_ms[-1])
    files = [d / "root_locus.png", d / "vg.png", d / "vf.png"]
    files += result.model.state_space(V, result.rho).save(d / "statespace")
    (d / "flutter.json").write_text(json.dumps(out, indent=2))
    files.append(d / "flutter.json")
    return [str(f) for f in files]


def instability_table(title: str, instabilities: list[dict], label: str, digits: int = 2):
    """A rich table of crossings: label column, speed, frequency, restabilisation, least
    damping and mechanism (shared by the clamped and the free-flight reports)."""
    from rich.table import Table

    t = Table(title=title)
    for col in (label, "V (m/s)", "f (Hz)", "restabilises (m/s)", "min damping", "mechanism"):
        t.add_column(col, justify="left" if col in (label, "mechanism") else "right")
    for i in instabilities:
        re = i["restabilises_ms"]
        t.add_row(
            i[label],
            f"{i['speed_ms']:.{digits}f}",
            f"{i['frequency_hz']:.2f}",
            "-" if re is None else f"{re:.{digits}f}",
            f"{100 * i['min_damping_ratio']:.2f} %",
            i["mechanism"],
        )
    return t


def print_flutter(out: dict) -> None:
    """The table of critical roots and the onset."""
    from rich.console import Console

    title = f"{out['case']}: flutter (rho = {out['rho']:g} kg/m3)"
    t = instability_table(title, out["instabilities"], "kind")
    Console().print(t)
    vf = out["flutter_speed_ms"]
    if vf is None:
        click.echo("  no flutter in the speed range")
    else:
        click.echo(
            f"  flutter onset {vf:.2f} m/s, {out['flutter_frequency_hz']:.2f} Hz "
            f"({out['flutter_mechanism']})"
        )
    click.echo(
        f"  divergence {out['divergence_speed_ms']:.2f} m/s (q_D {out['divergence_q_pa']:.1f} Pa)"
    )
    for f in out.get("files", []):
        click.echo(f"  wrote {f}")


@click.command("flutter")
@click.argument("case")
@click.option("--speeds", default="60:140:2", show_default=True, help="start:stop:step (m/s).")
@click.option(
    "--rho",
    type=float,
    default=None,
    help="Air density (kg/m3) [default: 1.0; 1.225 with --free].",
)
@click.option(
    "--alpha",
    "alpha_deg",
    type=float,
    default=0.0,
    show_default=True,
    help="Reference incidence (deg); only 0 (unloaded reference) is implemented.",
)
@click.option("--n-modes", type=int, default=20, show_default=True, help="Vibration modes kept.")
@click.option(
    "--wake-chords",
    type=float,
    default=10.0,
    show_default=True,
    help="Frozen wake length (chords).",
)
@click.option(
    "--numerical-damping",
    type=float,
    default=0.01,
    show_default=True,
    help="Newmark-beta numerical damping alpha.",
)
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE", help="Override a parameter.")
@click.option("--out", "out_dir", default=None, metavar="DIR", help="Write plots and the model.")
@click.option("--json", "as_json", is_flag=True, help="Print a JSON result on stdout.")
@click.option(
    "--free",
    is_flag=True,
    help="Free-flying aircraft: dense eigenvalues of the full model with the rigid-body modes "
    "(body-freedom flutter; analysis/free_flight.py). Cost ~ N^3 in the states: use a coarse "
    "mesh, e.g. --set n_elements=10 --set m_chordwise=4 for sfw; --n-modes counts elastic modes.",
)
def flutter(case, speeds, rho, alpha_deg, n_modes, wake_chords, numerical_damping, sets, out_dir,
            as_json, free) -> None:  # fmt: skip
    """Flutter and divergence from the coupled linear beam + UVLM model over a speed range."""
    from flexwing.cli import _emit_json, _friendly, _load

    @_friendly
    def go():
        v = parse_speeds(speeds)
        if free:
            from flexwing.analysis.free_flight import print_free_flight, run_free_flight

            r = 1.225 if rho is None else rho
            if not r > 0:
                raise CaseError("--rho", r, "an air density > 0 (kg/m3)")
            out = run_free_flight(
                _load(case, sets), v, r, n_modes, wake_chords, numerical_damping, out_dir,
                progress=not as_json,
            )  # fmt: skip
            _emit_json(out) if as_json else print_free_flight(out)
            return
        rho_c = 1.0 if rho is None else rho
        out = run_flutter(
            _load(case, sets), v, rho_c, alpha_deg, n_modes, wake_chords, numerical_damping,
            out_dir, progress=not as_json,
        )  # fmt: skip
        if as_json:
            _emit_json(out)
        else:
            print_flutter(out)

    go()
