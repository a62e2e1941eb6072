"""``flexwing simulate CASE``: nonlinear time histories; structural (Newmark, Newton each
step), or with ``--speed V`` dynamic aeroelastic (beam + UVLM), a free-flying case in its
moving body frame (``run_free_flight``)."""

from __future__ import annotations

from collections.abc import Callable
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
    no_progress_option,
    refuse_unused,
    reported_as_json,
    rho_option,
)
from flexwing.errors import CaseError
from flexwing.io.outdir import claims_out_dir
from flexwing.model.parts import Aircraft


def _history(points: list) -> Callable[[float], float] | None:
    """Piecewise-linear load factor through [[t, factor], ...], constant outside."""
    if not points:
        return None
    t, f = np.asarray(points, dtype=float).T
    return lambda time: float(np.interp(time, t, f))


@case_command()
@click.option("--time", "t_end", type=float, default=None, help="Simulated time T (s).")
@click.option("--dt", type=float, default=None, help="Time step (s); aeroelastic: c / (M V).")
@click.option("--speed", type=float, default=None, help="Free stream V (m/s): aeroelastic run.")
@click.option("--alpha", type=float, default=None, help="Incidence (deg) of the free stream.")
@rho_option
@click.option(
    "--gust", default=None, metavar="TYPE:k=v,...", help="1-cos:length=L,amplitude=W[,x0=X]."
)
@click.option(
    "--frame",
    type=click.Choice(["body", "weightless", "inertial"]),
    default=None,
    help="Free flight: body frame A with gravity and a trim start (default), or weightless: "
    "the same march released undeformed at --alpha, no gravity, thrust or trim ('inertial' is "
    "its old name, still accepted).",
)
@click.option(
    "--inertial-frame",
    "inertial_frame",
    type=click.Choice(["trim", "earth"]),
    default="trim",
    show_default=True,
    help="Body frame: G translating with the trimmed velocity, or fixed to the earth.",
)
@click.option(
    "--control",
    "controls",
    multiple=True,
    metavar="NAME=T:DEG,...",
    help="Free flight: deflection increment (deg) of a control surface, piecewise linear in t.",
)
@click.option(
    "--controller",
    default=None,
    metavar="FILE",
    help="Free flight from trim: this controller (flexwing control's controller.npz) in the "
    "loop; sensors, commands and deflections go to history.h5 (/control) and control.png.",
)
@click.option("--damping", type=float, default=None, help="Newmark numerical damping (0.01).")
@click.option(
    "--initial",
    type=click.Choice(["static", "undeformed"]),
    default="static",
    show_default=True,
    help="Aeroelastic start: static equilibrium or undeformed.",
)
@click.option("--weak", is_flag=True, help="Weak (loosely) coupled, no sub-iterations.")
@click.option("--resume", is_flag=True, help="Continue from the checkpoint in --out.")
@click.option(
    "--checkpoint-every", type=int, default=100, show_default=True,
    help="Checkpoint (--out) every N steps, to resume from.",
)  # fmt: skip
@click.option(
    "--vtk-every", type=int, default=None, help="VTK frame every N steps and at the end (--out)."
)
@no_progress_option
@case_outputs("simulate", can_resume=True)
def simulate(
    case: str,
    sets: tuple[str, ...],
    t_end: float | None,
    dt: float | None,
    speed: float | None,
    alpha: float | None,
    rho: float | None,
    gust: str | None,
    frame: str | None,
    inertial_frame: str,
    controls: tuple[str, ...],
    controller: str | None,
    damping: float | None,
    initial: str,
    weak: bool,
    resume: bool,
    checkpoint_every: int,
    vtk_every: int | None,
    no_progress: bool,
    as_json: bool,
    out: str | None,
    insist: bool,
) -> None:
    """Nonlinear time history of the case's monitors: structural (Newmark, Newton each step),
    or, with --speed, dynamic aeroelastic (beam + UVLM, strongly coupled).

    Settings come from the case's [simulation] table (t_end, dt, alpha = Newmark damping,
    load_history) unless given here; outputs are the case's [[monitors]] (default: the last
    node, "tip"). --out DIR writes the HDF5 histories (streamed to DIR/history.h5, checkpointed
    every --checkpoint-every steps), PNG plots and (aeroelastic) a VTK series of structure,
    lattice and wake with a .pvd index; --resume continues an interrupted or failed run from
    DIR, and a finished run there is replaced only with --overwrite.

    A free-flying case with --speed flies in its moving body frame (--frame body, the
    default): from the trim at V (--initial static) or released undeformed at --alpha
    (--initial undeformed), with gravity, --control increments on the trim deflections and
    --gust frozen in the air; its JSON adds "beta", "euler_deg", "altitude_m", "trim".
    --frame weightless (old name: inertial) runs the same coupled march without gravity,
    thrust or trim, released undeformed at --alpha."""
    from flexwing.structure.body_frame import simulate_structure

    checks.positive("--time", t_end, "simulated time (s)")
    checks.positive("--dt", dt, "time step (s)")
    checks.flow("--speed", speed, rho)
    checks.finite("--alpha", alpha, "incidence (deg)")
    checks.newmark_damping("--damping", damping)
    checks.at_least("--vtk-every", vtk_every, 1, "steps between VTK frames")
    if speed is None:  # a structural run has no air, coupling or flight frame
        flow_flags = ("rho", "alpha", "gust", "initial", "weak", "frame")
        refuse_unused(flow_flags, "--speed V as well (an aeroelastic run)")
    if out is None:  # no files: no checkpoints, no VTK frames
        refuse_unused(("checkpoint_every", "vtk_every"), "--out DIR as well (written there)")
    aircraft = load_case(case, sets, insist, flow=speed is not None)
    rho = case_rho(aircraft, rho)
    sim = dict(aircraft.simulation)
    t_end = t_end if t_end is not None else sim.get("t_end")
    step = dt if dt is not None else sim.get("dt")
    damping = damping if damping is not None else sim.get("alpha", 0.01)
    if t_end is None:
        raise CaseError("--time", None, "a simulated time (s), or [simulation].t_end in the case")
    monitors = dict(aircraft.monitors) or {"tip": aircraft.structure.n_nodes - 1}
    names = {m: m if aircraft.monitors else f"{m}_displacement" for m in monitors}
    progress = not no_progress and not as_json
    written: list = []
    frame = "weightless" if frame == "inertial" else frame  # the old name of the same run
    free_flight = speed is not None and aircraft.structure.is_free and frame != "weightless"
    if frame == "body" and not aircraft.structure.is_free:
        raise CaseError("--frame", frame, "a free-flying case (this one is clamped)")
    if not free_flight:
        need = "a free-flying case with --speed (body frame)"
        refuse_unused(("controls", "controller", "inertial_frame"), need)
    _check_simulate_steps(t_end, dt, sim.get("dt"), speed, checkpoint_every, insist)
    if resume and not free_flight:
        _resumable(out)
    if free_flight:
        result, written = run_free_flight(
            aircraft, speed, t_end, dt=step, rho=rho, alpha_deg=alpha, initial=initial, gust=gust,
            controls=controls, damping=damping, weak=weak, inertial_frame=inertial_frame,
            monitors=monitors, out_dir=out, resume=resume, vtk_every=vtk_every,
            progress=progress, controller=controller, checkpoint_every=checkpoint_every,
        )  # fmt: skip
        data = result.to_dict(names)
    else:  # structural, or (--speed) clamped aeroelastic: the same files
        from flexwing.io.history import read_checkpoint

        d = Path(out) if out is not None else None
        series = None
        if d is not None:
            frame_dt = step
            if resume and speed is not None:
                frame_dt = read_checkpoint(d / "history.h5.checkpoint.h5")["parameters"]["dt_s"]
            if speed is not None:  # the UVLM default, c / (M V)
                frame_dt = _uvlm_step(aircraft, speed, frame_dt)
            series = vtk_series(d, aircraft.structure, frame_dt, t_end, vtk_every)
        march = dict(
            progress=progress,
            out_h5=d / "history.h5" if d is not None else None,
            checkpoint_every=checkpoint_every,
            resume=resume,
            on_step=series.write if series is not None else None,
        )
        if speed is None:
            result = simulate_structure(
                aircraft.structure, t_end, step,
                load_history=_history(sim.get("load_history", [])), alpha=damping,
                monitor_nodes=monitors, **march,
            )  # fmt: skip
        else:
            from flexwing.coupling.dynamic import parse_gust, simulate_aeroelastic

            result = simulate_aeroelastic(
                aircraft, speed, t_end, dt=step, alpha_deg=alpha if alpha is not None else 0.0,
                rho=rho, gust=parse_gust(gust) if gust else None,
                alpha_newmark=damping, coupling="weak" if weak else "strong", monitors=monitors,
                initial=initial, **march,
            )  # fmt: skip
        data = result.to_dict(names)
        if d is not None:
            saved = []
            if speed is None:
                from flexwing.io import save_result

                parameters = {"t_end": t_end, "dt": step}
                saved.append(save_result(d / "simulation.h5", result, aircraft, parameters))
            written += _run_files(d, result, names, series, saved)
    from flexwing.structure.validity import final_state_warnings

    data["warnings"] = final_state_warnings(aircraft.structure, result)
    if speed is not None:  # an aeroelastic run reports its air density, as every flow result
        data.setdefault("rho", rho)
    data["files"] = [str(p) for p in written]
    if reported_as_json(data, as_json, data["warnings"]):
        return
    click.echo(f"{aircraft.description or aircraft.name}: {result.message}")
    click.echo(end_time_line(t_end, np.asarray(result.time_s), float(result.dt)))
    if speed is not None:
        click.echo(f"  V = {speed:g} m/s, rho = {data['rho']:g} kg/m3")
    for key in names.values():
        z = np.asarray(data[key])[:, 2]
        k_max, k_min = int(np.argmax(z)), int(np.argmin(z))
        click.echo(
            f"  {key}: z max {z[k_max]: .5g} at t = {result.time_s[k_max]:.4g} s, "
            f"min {z[k_min]: .5g} at t = {result.time_s[k_min]:.4g} s"
        )
    if free_flight:
        tv = data["trim"]
        if tv:
            click.echo(
                f"  trim: alpha {tv['alpha_deg']:.4f} deg, elevons {tv['elevon_deg']:.4f} deg, "
                f"thrust {tv['thrust_N']:.4g} N"
            )
        h, th = result.altitude_m, result.pitch_deg
        click.echo(
            f"  altitude change {h[-1]: .5g} m (range {h.min():.5g} .. {h.max():.5g}), pitch "
            f"{th[-1]:.4f} deg (range {th.min():.4f} .. {th.max():.4f}), airspeed "
            f"{result.airspeed[-1]:.4f} m/s at t = {result.time_s[-1]:.4g} s"
        )
    echo_written(written)


def _run_files(d: Path, result, names: dict, series, saved=(), flight: bool = False) -> list:
    """The files of a run in --out DIR, in the order printed: history.h5 and its checkpoint,
    ``saved`` (simulation.h5), the history plots (with ``flight`` the flight states too) and
    the VTK series' .pvd with the run's own times."""
    from flexwing.io.history import plot_flight_states, plot_histories
    from flexwing.io.vtk import retime_pvd

    files = [d / "history.h5", d / "history.h5.checkpoint.h5", *saved]
    files += plot_histories(result, d, names)
    files += plot_flight_states(result, d) if flight else []
    return [*files, retime_pvd(series.close(), result.time_s)]


def end_time_line(t_end: float, time_s: np.ndarray, dt: float) -> str:
    """Where the run ended: on --time (a structural run shortens its last step to land on it:
    run.march.landing_times), or, an aeroelastic run whose dt does not divide it, at the first
    multiple of dt after it (whole steps: the UVLM sheds wake rows V dt long)."""
    last, n = float(time_s[-1]), len(time_s) - 1
    if abs(last - t_end) <= 1e-9 * max(t_end, 1.0):
        if abs(n * dt - last) <= 1e-9 * max(last, 1.0):
            return f"  ends at t = {last:.6g} s = --time ({n} steps of dt = {dt:.6g} s)"
        return (f"  ends at t = {last:.6g} s = --time ({n} steps of dt = {dt:.6g} s, the last "
                f"shortened to {last - float(time_s[-2]):.6g} s to land on it)")  # fmt: skip
    return (
        f"  ends at t = {last:.6g} s, not --time {t_end:g} s: {n} steps of dt = {dt:.6g} s, the "
        "first multiple of dt at or after it (the UVLM takes whole steps: its wake rows are "
        "V dt long; a --dt that divides the time ends on it)"
    )


def _check_simulate_steps(t_end, dt, case_dt, speed, checkpoint_every, insist) -> None:
    """A run's step count, estimated before the work, against limits.check_time_steps; a
    structural run needs its time step (the aeroelastic default is the UVLM's c / (M V))."""
    from flexwing.coupling.dynamic import step_count
    from flexwing.limits import check_time_steps

    checks.at_least("--checkpoint-every", checkpoint_every, 0, "a number of steps")
    step = dt if dt is not None else case_dt
    if step is None and speed is None:
        raise CaseError("--dt", None, "a time step (s), or [simulation].dt in the case")
    if step is not None:
        check_time_steps("--dt" if dt is not None else "[simulation].dt", step,
                         step_count(t_end, step), insist)  # fmt: skip


def _resumable(out: str | None) -> None:
    """--resume needs --out DIR holding the checkpoint of the run to continue."""
    if out is None:
        raise CaseError("--resume", True, "--out DIR, the directory of the run to continue")
    ckpt = Path(out) / "history.h5.checkpoint.h5"
    if not ckpt.exists():
        raise CaseError("--resume", str(ckpt), "the checkpoint of an earlier run (none there)")


def parse_control(text: str) -> tuple[str, list[tuple[float, float]]]:
    """'NAME=T:DEG,T:DEG,...' -> (NAME, [(t, deg), ...]), a piecewise-linear deflection
    increment (deg, trailing edge down) held constant outside the given times."""
    name, sep, rest = text.partition("=")
    pts = []
    for item in filter(None, (x.strip() for x in rest.split(","))):
        t, colon, d = item.partition(":")
        try:
            pts.append((float(t), float(d)))
        except ValueError:
            colon = ""
        if colon and not np.all(np.isfinite(pts[-1])):
            raise CaseError("--control", item, "finite T:DEG values (s, deg)")
        if not colon:
            raise CaseError("--control", text, "NAME=T:DEG,T:DEG,... (e.g. elevon=0:0,0.05:2)")
    if not sep or not name.strip() or not pts:
        raise CaseError("--control", text, "NAME=T:DEG,T:DEG,... (e.g. elevon=0:0,0.05:2)")
    ts = [p[0] for p in pts]
    if any(b <= a for a, b in zip(ts, ts[1:], strict=False)):
        raise CaseError("--control times", ts, "increasing times (s)")
    return name.strip(), pts


@claims_out_dir("simulate", out="out_dir", can_resume=True)
def run_free_flight(
    aircraft: Aircraft,
    speed: float,
    t_end: float,
    dt: float | None = None,
    rho: float = 1.225,
    alpha_deg: float | None = None,
    initial: str = "static",
    gust: str | None = None,
    controls: tuple[str, ...] = (),
    damping: float = 0.01,
    weak: bool = False,
    inertial_frame: str = "trim",
    monitors: dict[str, int] | None = None,
    out_dir: str | Path | None = None,
    resume: bool = False,
    vtk_every: int | None = None,
    progress: bool = True,
    controller: str | None = None,
    checkpoint_every: int = 100,
):
    """The free-flying aircraft in its moving body frame (coupling.body_frame_dynamic), from a
    trim (``initial='static'``: the free aircraft's static equilibrium) or an untrimmed release
    at ``alpha_deg`` (``initial='undeformed'``). ``controls`` 'NAME=T:DEG,...' increments on
    the trim deflections (NAME 'elevons': every elevon of the trim). With ``out_dir``:
    history.h5 (streamed), its checkpoint, PNG plots and a VTK series in the earth frame, in a
    folder claimed first (io.outdir: a finished run there needs ``resume`` or ``overwrite``).
    ``controller`` a controller file run in the loop from the trim (control/nonlinear.py),
    its histories in history.h5 under /control and control.png; a checkpoint every
    ``checkpoint_every`` steps (with ``out_dir``). Returns (result, written files)."""
    from flexwing.coupling.body_frame_dynamic import (
        earth_frame_view,
        simulate_free_flight_aeroelastic,
    )
    from flexwing.coupling.dynamic import parse_gust
    from flexwing.io.history import read_checkpoint

    if initial not in ("static", "undeformed"):
        raise CaseError("--initial", initial, "'static' (trim) or 'undeformed' (release)")
    if initial == "static" and alpha_deg is not None:
        raise CaseError("--alpha", alpha_deg, "no incidence with a trimmed start (the trim sets "
                        "it); or --initial undeformed for a release at --alpha")  # fmt: skip
    if resume and out_dir is None:
        raise CaseError("--resume", True, "--out DIR, the directory of the run to continue")
    parsed = [parse_control(text) for text in controls]
    surfaces = {cs.name for surf in aircraft.surfaces for cs in surf.control_surfaces}
    for name, _ in parsed:
        if name not in surfaces and not (name == "elevons" and initial == "static"):
            raise CaseError("--control", name, f"a control surface in {sorted(surfaces)}, or "
                            "'elevons' (the trim's elevons, with a trimmed start)")  # fmt: skip
    ctrl = _loop_controller(controller, controls, initial, resume)
    ctrl = ctrl.at(speed) if ctrl is not None else None  # a scheduled one at the run's speed
    gust_spec = parse_gust(gust) if gust else None
    d = Path(out_dir) if out_dir is not None else None
    h5 = d / "history.h5" if d is not None else None
    saved = read_checkpoint(Path(str(h5) + ".checkpoint.h5"), {}) if resume else None
    trim_result, trim_vals = None, None
    if saved is not None:
        trim_vals = saved["parameters"].get("trim")
        dt = saved["parameters"]["dt_s"] if dt is None else dt
    elif initial == "static":
        from flexwing.coupling.trim import trim

        trim_result = trim(aircraft, speed, rho)
        trim_vals = {"elevon_deg": trim_result.elevon_deg, "elevons": list(trim_result.elevons)}
    histories = {}
    for name, pts in parsed:
        t_pts, d_pts = np.array(pts).T
        targets = trim_vals["elevons"] if name == "elevons" and trim_vals else [name]
        for target in targets:
            trimmed = trim_vals and target in trim_vals["elevons"]
            base = trim_vals["elevon_deg"] if trimmed else 0.0

            def history(t, t_pts=t_pts, d_pts=d_pts, base=base):
                return float(np.radians(base + np.interp(t, t_pts, d_pts)))

            histories[target] = history
    kwargs = dict(
        dt=dt,
        speed=speed,
        rho=rho,
        alpha_deg=(alpha_deg or 0.0) if initial == "undeformed" else None,
        trim_result=trim_result,
        coupling="weak" if weak else "strong",
        control_history=histories or None,
        inertial_frame=inertial_frame,
        gust=gust_spec,
        alpha_newmark=damping,
        monitors=monitors,
        out_h5=h5,
        resume=resume,
        checkpoint_every=checkpoint_every,
        progress=progress,
        run_tag={"cli_controls": list(controls)},
    )
    series, loop = None, None
    step = _uvlm_step(aircraft, speed, dt) if ctrl is not None or d is not None else dt
    if ctrl is not None:
        from flexwing.control.nonlinear import closed_loop_hooks

        loop, kwargs["control_history"] = closed_loop_hooks(aircraft, ctrl, step, trim_result)
        if ctrl.rate_ratio(step) is None:  # said, not only in the history's controller_rate
            click.echo(f"note: the controller's step {ctrl.dt:.6g} s is not a whole number of "
                       f"the run's steps ({step:.6g} s): it runs re-sampled to the run's step "
                       "(Tustin), not at its own rate", err=True)  # fmt: skip
        kwargs["dt"], kwargs["on_step"] = step, loop.on_step
    if d is not None:
        d.mkdir(parents=True, exist_ok=True)
        series = vtk_series(d, aircraft.structure, step, t_end, vtk_every)
        frame_velocity_G = np.array([-speed, 0.0, 0.0]) if inertial_frame == "trim" else 0.0

        def write(k, t, st, uv):  # the aircraft flying through the air (earth frame)
            series.write(k, t, *earth_frame_view(st, uv, frame_velocity_G * t))
            if loop is not None:
                loop.on_step(k, t, st, uv)

        kwargs["on_step"] = write
    try:
        result = simulate_free_flight_aeroelastic(aircraft, t_end, **kwargs)
    finally:  # a failed run keeps the loop's histories up to the failure
        if loop is not None and h5 is not None and h5.exists():
            _write_loop(ctrl, loop, h5, d)
    written: list = [d / "control.png"] if loop is not None and d is not None else []
    if d is not None:
        written += _run_files(d, result, {m: m for m in result.monitors}, series, flight=True)
    return result, written


def _loop_controller(path: str | None, controls, initial: str, resume: bool):
    """The --controller file, read before any work; it flies from the trim, alone."""
    if path is None:
        return None
    from flexwing.control.controller import load_controller
    from flexwing.control.nonlinear import check_loop_sensors

    if controls:
        raise CaseError("--control", list(controls), "none with --controller (it sets them)")
    if initial != "static" or resume:
        why = "a fresh run from the trim (the loop's state is not checkpointed)"
        raise CaseError("--initial/--resume", (initial, resume), why)
    ctrl = load_controller(path)
    check_loop_sensors(ctrl)
    return ctrl


def _write_loop(ctrl, loop, h5: Path, d: Path) -> None:
    """The loop's sensors, commands and deflections into history.h5 (/control) and control.png."""
    from flexwing.control.nonlinear import loop_datasets
    from flexwing.io.history import plot_loop, write_group

    sets = loop_datasets(ctrl, loop.history.arrays())
    write_group(h5, "control", sets)
    plot_loop(sets, d)


def _uvlm_step(aircraft: Aircraft, speed: float, dt: float | None) -> float:
    """The run's step: ``dt``, else the UVLM default c / (M V)."""
    if dt is not None:
        return dt
    from flexwing.aero.gust import free_stream
    from flexwing.aero.lattice import aircraft_grids
    from flexwing.aero.unsteady import UVLM

    return UVLM(aircraft_grids(aircraft), free_stream(speed)).dt


def vtk_series(d: Path, structure, dt: float, t_end: float, every: int | None):
    """The ParaView series DIR/vtk of a run: a frame every ``every`` steps (default: about
    200 frames over the run)."""
    from flexwing.io.history import VTKSeries

    every = every or max(1, int(round(t_end / dt / 200)))
    return VTKSeries(d / "vtk", structure, dt, every)
