"""``flexwing control CASE --design lqg|lqg-ltr|output-feedback --speeds 20:80:1
[--design-speeds ...] [--sensors ...] [--actuators ...] --out DIR [--json]``: design a controller
on the free-flight linear model (control/design.py), analyse the closed loop over speed
(control/closed_loop.py) and write the controller (.npz, .mat), the margins table (margins.csv),
the closed- against open-loop V-g figure (vg.png) and control.json.

The linear model is the one about the undeformed aircraft (free_flight_stability's
``about="undeformed"``: short period and BFF, no phugoid), built once for every speed.
"""

from __future__ import annotations

import csv
from pathlib import Path

import click
import numpy as np

from flexwing import checks
from flexwing.cli.core import (
    case_command,
    case_outputs,
    case_rho,
    echo_written,
    load_case,
    n_modes_option,
    out_dir_option,
    overwrite_option,
    print_table,
    print_warnings,
    refuse_unused,
    report,
    reported_as_json,
    rho_option,
    wake_chords_option,
    word_table,
    write_summary,
)
from flexwing.errors import CaseError
from flexwing.io.outdir import claim_out_dir
from flexwing.written import note_written


def run_control(
    aircraft,
    design: str,
    speeds: np.ndarray,
    design_speeds: list[float],
    sensors: str | None,
    actuators: str | None,
    rho: float = 1.225,
    n_modes: int = 8,
    wake_chords: float = 4.0,
    out_dir: str | Path | None = None,
    n_freq: int = 200,
    rate_weight: float = 0.0,
    compensator_order: int = 0,
    mass_cases: tuple = (),
    max_iter: int | None = None,
    merit: str = "per-model",
    fade: dict[float, float] | None = None,
) -> dict:
    """Design, closed-loop analysis and open-loop reference as the JSON-ready dict (keys
    ``open_loop_bff_ms``, ``closed_loop_onset_ms``, ``margins``, ``controller_order``)."""
    from flexwing.analysis.free_flight import free_flight_stability
    from flexwing.control.closed_loop import closed_loop_stability
    from flexwing.control.design import design_controller, faded_schedule
    from flexwing.control.plant import parse_actuators, parse_sensors
    from flexwing.linear.assemble import coupled_model

    acts = parse_actuators(aircraft, actuators)
    sens = parse_sensors(sensors)
    if not aircraft.structure.is_free:
        raise CaseError("case", aircraft.name, "a free-flying aircraft (no clamped node)")
    model = coupled_model(aircraft, n_modes, wake_chords, 0.01, 2)
    weights = {"rate_weight": rate_weight} if rate_weight else {}
    if max_iter is not None:
        weights["max_iter"] = max_iter
    if design == "output-feedback" and compensator_order > 0:  # Eq. F4 (default) or F3
        weights["per_model"] = merit == "per-model"
    extra = {}
    if design == "output-feedback":  # the fixed-order design's multi-model set (fixed_order.py)
        cases = [(coupled_model(a, n_modes, wake_chords, 0.01, 2), a, f) for f, a in mass_cases]
        extra = {"compensator_order": compensator_order, "mass_cases": cases}
    ctrl, _ = design_controller(
        model, aircraft, design, design_speeds, acts, sens, rho, **extra, **weights
    )
    if fade:  # Eq. D4: the lowest point design at gain w below it
        ctrl = faded_schedule(ctrl, fade)
    if out_dir is not None:  # the design first: kept if the analysis below fails
        files = ctrl.save(Path(out_dir) / "controller")
    ol = free_flight_stability(aircraft, speeds, rho, n_modes, wake_chords, model=model)
    cl = closed_loop_stability(model, aircraft, ctrl, speeds, rho, n_freq=n_freq)
    out = {
        "case": aircraft.name,
        "design": design,
        "open_loop_bff_ms": ol.flutter_speed_ms,
        **cl.to_dict(),
        "open_loop_instabilities": [i.to_dict() for i in ol.instabilities],
        "controller": {
            "dt": ctrl.dt,
            "inputs": ctrl.input_names,
            "outputs": ctrl.output_names,
            "info": ctrl.info,
        },
    }
    if out_dir is not None:
        d = Path(out_dir)
        files.append(_write_margins(cl, d / "margins.csv"))
        files.append(plot_vg_closed(ol, cl, d / "vg.png", f"{aircraft.name}: {design}"))
        write_summary(out, files, d / "control.json")
    return out


def _write_margins(cl, path: Path) -> Path:
    """margins.csv: speed, loop, classical and disk margins, gust demand per m/s."""
    heads = [
        "speed_ms",
        "actuator",
        "gain_margin_db",
        "phase_margin_deg",
        "disk_gain_margin_db",
        "disk_phase_margin_deg",
        "peak_deflection_deg_per_ms",
        "peak_rate_deg_s_per_ms",
    ]
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(heads)
        for V, loops in zip(cl.speeds_ms, cl.margins, strict=True):
            for m in loops:
                w.writerow([f"{V:g}"] + [getattr(m, h) for h in heads[1:]])
    note_written(path)
    return path


def plot_vg_closed(ol, cl, path: Path, title: str) -> Path:
    """Damping ratio against speed: open loop (grey) and closed loop (colour), one figure."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from flexwing.linear.statespace import frequency_damping

    fig, ax = plt.subplots(figsize=(7, 4.5), constrained_layout=True)
    g_ol = frequency_damping(ol.eigenvalues)[1]
    for j in range(g_ol.shape[1]):
        ax.plot(ol.speeds_ms, g_ol[:, j], color="0.7", lw=1, label="open loop" if j == 0 else None)
    g_cl = frequency_damping(cl.eigenvalues)[1]
    f_cl = np.abs(cl.eigenvalues.imag) / (2 * np.pi)
    for j in range(g_cl.shape[1]):
        if np.nanmin(np.where(f_cl[:, j] < 25.0, np.abs(g_cl[:, j]), np.nan), initial=9) < 0.3:
            ax.plot(cl.speeds_ms, g_cl[:, j], lw=1.5, label=cl.branch_names[j][:30])
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_ylim(-0.3, 0.3)
    ax.set_xlabel("speed (m/s)")
    ax.set_ylabel("damping ratio")
    ax.set_title(f"{title}: V-g, open against closed loop")
    ax.legend(fontsize=7, loc="upper right")
    fig.savefig(path, dpi=110)
    note_written(path)
    plt.close(fig)
    return path


def print_control(out: dict) -> None:
    """The onsets, the controller and the margins table."""
    click.echo(
        f"{_onsets(out['open_loop_bff_ms'], out['closed_loop_onset_ms'])}; controller order "
        f"{out['controller_order']}"
    )
    for i in out["instabilities"]:
        click.echo(f"  closed loop: {_onset(i)} {i['frequency_hz']:.2f} Hz, {i['mechanism']}")
    rows = [(f"{m['speed_ms']:g}", _db(m["gain_db"]), _db(m["phase_deg"])) for m in out["margins"]]
    if rows:
        print_table(word_table("disk margins (worst loop)", ("V m/s", "gain dB", "phase deg"),
                               rows))  # fmt: skip
    echo_written(out.get("files", []), "  ")


def _onsets(open_loop_ms, closed_loop_ms) -> str:
    """The open-loop BFF and the closed loop's first instability in one line."""
    return (f"open-loop BFF: {_ms(open_loop_ms)}; closed-loop first instability: "
            f"{_ms(closed_loop_ms)}")  # fmt: skip


def _ms(v) -> str:
    return "none in range" if v is None else f"{v:.2f} m/s"


def _db(v) -> str:
    return "inf" if v is None or not np.isfinite(v) else f"{v:.1f}"


def _onset(i: dict) -> str:
    if i["speed_ms"] is not None:
        return f"{i['speed_ms']:.2f} m/s"
    lo, hi = i["onset_bracket_ms"]
    return f"<= {hi:g} m/s" if lo is None else f"{lo:g}-{hi:g} m/s"


def closed_loop_next_to_open(
    aircraft,
    controller_file: str,
    speeds: np.ndarray,
    rho: float,
    about: str | None,
    n_modes: int,
    wake_chords: float,
    out_dir: str | None,
    overwrite: bool,
    as_json: bool,
) -> None:
    """``flexwing flutter CASE --free --controller FILE``: the open- and closed-loop
    instabilities of one linear model (about the undeformed aircraft: the controller's plant),
    printed side by side or as JSON {"open_loop": ..., "closed_loop": ...}; with --out the
    V-g figure of both (vg_closed_loop.png) and flutter.json."""
    from flexwing.analysis.free_flight import free_flight_stability
    from flexwing.control.closed_loop import closed_loop_stability
    from flexwing.control.controller import load_controller
    from flexwing.linear.assemble import coupled_model

    if about == "trim":
        raise CaseError("--about", about, "'undeformed' with --controller (the controller's plant)")
    ctrl = load_controller(controller_file)
    with claim_out_dir(out_dir, "flutter", overwrite=overwrite, can_resume=False):
        model = coupled_model(aircraft, n_modes, wake_chords, 0.01, 2)
        ol = free_flight_stability(aircraft, speeds, rho, n_modes, wake_chords, model=model)
        print_warnings(ol.warnings)  # as without --controller: stderr, --json too
        cl = closed_loop_stability(model, aircraft, ctrl, speeds, rho, margins=False)
        out = {
            "case": aircraft.name,
            "controller": str(controller_file),
            "open_loop": ol.to_dict(),
            "closed_loop": cl.to_dict(),
        }
        if out_dir is not None:
            d = Path(out_dir)
            d.mkdir(parents=True, exist_ok=True)
            files = [plot_vg_closed(ol, cl, d / "vg_closed_loop.png", aircraft.name)]
            write_summary(out, files, d / "flutter.json")
    if reported_as_json(out, as_json):
        return
    rows = [
        (loop.replace("_", " "), _onset(i), f"{i['frequency_hz']:.2f}", i["mechanism"])
        for loop in ("open_loop", "closed_loop")
        for i in out[loop]["instabilities"]
    ]
    title = f"{aircraft.name}: free flight, open and closed loop ({ctrl.design})"
    print_table(word_table(title, ("loop", "onset", "Hz", "mechanism"), rows or [("-",) * 4]))
    click.echo(_onsets(ol.flutter_speed_ms, cl.onset_ms))
    echo_written(out.get("files", []), "  ")


def parse_design_speeds(text: str, flag: str = "--design-speeds") -> list[float]:
    """'40,50,60' -> speeds (m/s, > 0); also the mass fractions of --mass-cases."""
    try:
        v = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        v = []
    if not v or not all(np.isfinite(x) and x > 0 for x in v):
        what = "speeds > 0 (m/s)" if flag == "--design-speeds" else "numbers > 0"
        raise CaseError(flag, text, f"{what} separated by commas")
    return v


def parse_fade(text: str, design: str, design_speeds: list[float]) -> dict[float, float]:
    """'25=0.3,35=0.6' -> {V: w} (V below the lowest design speed, 0 <= w <= 1; lqg-ltr)."""
    if design != "lqg-ltr" or len(design_speeds) < 2:
        raise CaseError("--fade", text, "--design lqg-ltr with two or more --design-speeds")
    try:
        pairs = dict((float(a), float(b)) for a, b in (x.split("=") for x in text.split(",")))
    except ValueError:
        pairs = {}
    ok = all(
        np.isfinite(V) and 0 < V < min(design_speeds) and 0 <= w <= 1 for V, w in pairs.items()
    )
    if not pairs or not ok:
        raise CaseError(
            "--fade", text, f"V=W pairs, V below {min(design_speeds):g} m/s and 0 <= W <= 1"
        )
    return pairs


@case_command("control")
@click.option(
    "--design",
    type=click.Choice(["lqg", "lqg-ltr", "output-feedback"]),
    default="output-feedback",
    show_default=True,
    help="LQG (observer-based), LQG with loop transfer recovery (one design per design "
    "speed, scheduled on the speed) or output feedback (a scheduled fixed-order compensator, "
    "--order; 0: a static gain).",
)
@click.option("--speeds", default="25:80:5", show_default=True, help="Analysis speeds (m/s).")
@click.option(
    "--design-speeds",
    default="30,40,50,60,70",
    show_default=True,
    help="Design speeds (m/s): LQG at the highest, lqg-ltr one point each, output feedback "
    "over all.",
)
@click.option("--sensors", default=None, help="Sensors (default q,az_cg,az_0.9,az_left_0.9).")
@click.option(
    "--actuators",
    default=None,
    help="Actuators: control surfaces, '+' within one command, ',' between "
    "(default 'outboard': every outboard elevon, symmetric).",
)
@rho_option
@click.option(
    "--rate-weight",
    type=float,
    default=0.0,
    show_default=True,
    help="LQG and LQG-LTR: weight on the command change per step (Eq. D1, D3 of "
    "control/design.py).",
)
@click.option(
    "--order",
    "compensator_order",
    type=int,
    default=6,
    show_default=True,
    help="Output feedback: order of the scheduled dynamic compensator (even; Eq. F1 of "
    "control/fixed_order.py), 0 for the static gain.",
)
@click.option(
    "--mass-cases",
    default=None,
    metavar="F1,F2",
    help="Output feedback: also design on the case with mass_span_fraction=F (e.g. 0.2,0.3).",
)
@click.option("--max-iter", type=int, default=None, help="Output feedback: optimiser iterations.")
@click.option(
    "--merit",
    type=click.Choice(["per-model", "max"]),
    default="per-model",
    show_default=True,
    help="Output feedback (--order > 0): the mean of each model's soft max (Eq. F4 of "
    "control/fixed_order.py; a mass case that cannot be held does not take the gradient) or "
    "the soft max over all models (Eq. F3).",
)
@click.option(
    "--fade",
    default=None,
    metavar="V=W,...",
    help="lqg-ltr: below the lowest design speed, its point design at gain W at speed V "
    "(Eq. D4 of control/design.py), blended to the full design up to it; e.g. 25=0.3.",
)
@n_modes_option(8)
@wake_chords_option(4.0, "Wake length.")
@out_dir_option("Write the controller etc.")
@overwrite_option
@case_outputs()
def control(
    case,
    sets,
    design,
    speeds,
    design_speeds,
    sensors,
    actuators,
    rho,
    rate_weight,
    compensator_order,
    mass_cases,
    max_iter,
    merit,
    fade,
    n_modes,
    wake_chords,
    out_dir,
    overwrite,
    as_json,
    insist,
) -> None:
    """Active control of a free-flying aircraft: design, closed-loop stability and margins."""
    from flexwing.control.plant import parse_actuators, parse_sensors
    from flexwing.model.size import check_unsteady

    v = checks.parse_speeds(speeds, insist)
    dv = parse_design_speeds(design_speeds)
    checks.at_least("--n-modes", n_modes, 1, "a number of vibration modes")
    checks.positive("--rho", rho, "air density (kg/m3)")
    if not (np.isfinite(rate_weight) and rate_weight >= 0):
        raise CaseError("--rate-weight", rate_weight, "a weight >= 0 (0: none)")
    if rate_weight and design == "output-feedback":
        raise CaseError("--rate-weight", rate_weight, "0 with --design " + design)
    if compensator_order < 0 or compensator_order % 2:
        raise CaseError("--order", compensator_order, "an even order >= 0 (0: static gain)")
    checks.at_least("--max-iter", max_iter, 1, "a number of optimiser iterations")
    fracs = parse_design_speeds(mass_cases, "--mass-cases") if mass_cases else []
    if design != "output-feedback":  # lqg / lqg-ltr: no fixed order, no iterations, one model
        refuse_unused(("compensator_order", "merit", "max_iter", "mass_cases"),
                      "--design output-feedback")  # fmt: skip
    elif compensator_order == 0:  # the static gain's design takes no merit choice (run_control)
        refuse_unused(("merit",), "--order > 0 (a dynamic compensator)")
    fades = parse_fade(fade, design, dv) if fade else None
    aircraft = load_case(case, sets, insist)
    extra_cases = [
        (f"mass {f:g}", load_case(case, (*sets, f"mass_span_fraction={f}"), insist)) for f in fracs
    ]
    parse_actuators(aircraft, actuators)
    parse_sensors(sensors)
    check_unsteady(aircraft, wake_chords, insist=insist)
    with claim_out_dir(out_dir, "control", overwrite=overwrite, can_resume=False):
        out = run_control(
            aircraft,
            design,
            v,
            dv,
            sensors,
            actuators,
            case_rho(aircraft, rho),
            n_modes,
            wake_chords,
            out_dir,
            rate_weight=rate_weight,
            compensator_order=compensator_order,
            mass_cases=extra_cases,
            max_iter=max_iter,
            merit=merit,
            fade=fades,
        )
    report(out, as_json, print_control)
