"""``flexwing flutter CASE --speeds 60:140:2 [--rho R] [--alpha DEG] [--json] [--out DIR]``.

The click command ``flutter`` is gathered into the group by flexwing.cli;
``run_flutter`` is the plain function behind it (returns a JSON-ready dict). ``--overlay
name=v1,v2,...`` runs the analysis once per value of a case parameter (``run_overlay``) and
draws their root loci in one figure (the paper's Figure 8).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from pathlib import Path

import click
import numpy as np

from flexwing.analysis.crossings import first_instability
from flexwing.checks import check_flutter_flags, parse_speeds
from flexwing.cli.core import (
    case_command,
    case_outputs,
    case_rho,
    echo_wrapped,
    echo_written,
    load_case,
    n_modes_option,
    out_dir_option,
    overwrite_option,
    print_table,
    print_warnings,
    refuse_unused,
    reported_as_json,
    rho_option,
    wake_chords_option,
    word_table,
    write_summary,
)
from flexwing.errors import CaseError
from flexwing.io.atomic import atomic_write_json
from flexwing.io.outdir import claim_out_dir
from flexwing.model.json_values import finite_or_null

FREE_F_MAX_HZ = 25.0  # frequency range (Hz) of the free-flight root-locus figures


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
    deformed: bool = False,
) -> dict:
    """Flutter analysis as a dict; with ``out_dir`` also flutter.json, root_locus.png, vg.png,
    vf.png and the state-space model at the flutter speed (or the last speed), .npz and .mat.
    ``alpha_deg``: the wing at incidence (a lifting reference); ``deformed``: about the static
    aeroelastic equilibrium at every speed."""
    from flexwing.analysis.flutter import flutter_analysis

    check_flutter_flags(rho, alpha_deg, None, None, None)
    r = flutter_analysis(
        aircraft, speeds, rho, n_modes, wake_chords, numerical_damping, progress=progress,
        alpha_deg=alpha_deg, deformed=deformed,
    )  # fmt: skip
    return _reported(aircraft, r, out_dir, "flutter", statespace=True)


def _reported(aircraft, result, out_dir, what: str, f_max_hz=None, statespace=False) -> dict:
    """A clamped or free-flight stability result as a JSON-ready dict, its warnings (lost
    branches among them) on stderr, --json too; with ``out_dir`` in DIR root_locus.png, vg.png,
    vf.png, with ``statespace`` the model at the flutter speed (or the last speed), and
    flutter.json, the files under "files"."""
    from flexwing.plot.flutter import plot_root_locus, plot_vf, plot_vg

    print_warnings(result.warnings)
    out = {"case": aircraft.name, **result.to_dict()}
    for key in out.keys() & {"divergence_speed_ms", "divergence_q_pa"}:  # inf: null, as free flight
        out[key] = finite_or_null(out[key])
    if out_dir is None:
        return out
    d = Path(out_dir)
    d.mkdir(parents=True, exist_ok=True)
    what = f"{aircraft.name}: {what}, rho = {result.rho:g} kg/m3"
    plot_root_locus(result, d / "root_locus.png", f_max_hz, title=f"{what}, root locus")
    plot_vg(result, d / "vg.png", title=f"{what}, V-g")
    plot_vf(result, d / "vf.png", title=f"{what}, V-f")
    files = [d / "root_locus.png", d / "vg.png", d / "vf.png"]
    if statespace:
        V = result.flutter_speed_ms or float(result.speeds_ms[-1])
        files += result.model.state_space(V, result.rho).save(d / "statespace")
    write_summary(out, files, d / "flutter.json")
    return out


def run_free_flight_stability(
    aircraft,
    speeds: np.ndarray,
    rho: float = 1.225,
    n_modes: int = 16,
    wake_chords: float = 10.0,
    alpha: float = 0.01,
    out_dir: str | None = None,
    progress: bool = False,
    f_max_hz: float = 25.0,
    about: str | None = None,
) -> dict:
    """``flexwing flutter CASE --free``: the JSON-ready dict; with ``out_dir`` also
    flutter.json, root_locus.png (the analogue of the paper's Figures 7-8), vg.png and vf.png."""
    from flexwing.analysis.free_flight import free_flight_stability

    r = free_flight_stability(
        aircraft, speeds, rho, n_modes, wake_chords, alpha, progress, about=about
    )
    return _reported(aircraft, r, out_dir, "free flight", f_max_hz)


def parse_overlay(text: str) -> tuple[str, list[str]]:
    """'mass_span_fraction=0.1,0.2,0.3' -> ('mass_span_fraction', ['0.1', '0.2', '0.3'])."""
    name, _, values = text.partition("=")
    vals = [v.strip() for v in values.split(",") if v.strip()]
    if not name.strip() or len(vals) < 2:
        raise CaseError("--overlay", text, "name=v1,v2[,...]: a case parameter and two values")
    return name.strip(), vals


def _value(text: str) -> float | str:
    try:
        return float(text)
    except ValueError:
        return text


def run_overlay(
    run_case: Callable[[tuple[str, ...], Path | None], dict],
    overlay: str,
    out_dir: str | Path | None = None,
    f_max_hz: float | None = None,
) -> dict:
    """Run ``run_case(extra_sets, case_dir)`` for every value of ``overlay`` (name=v1,v2,...):
    the first case's keys at the top level, every case under "cases", and with ``out_dir`` the
    per-case outputs in DIR/name_value/ and root_locus_overlay.png in DIR."""
    from flexwing.plot.flutter import plot_root_locus_overlay

    name, values = parse_overlay(overlay)
    root = None if out_dir is None else Path(out_dir)
    cases = []
    for v in values:
        sub = None if root is None else root / f"{name}_{v}"
        cases.append({"overlay": {name: _value(v)}, **run_case((f"{name}={v}",), sub)})
    out = {k: val for k, val in cases[0].items() if k != "overlay"}
    out.update(overlay={"parameter": name, "values": [_value(v) for v in values]}, cases=cases)
    if root is not None:
        fig_path = root / "root_locus_overlay.png"
        labels = [f"{name} = {v}" for v in values]
        title = f"{out['case']}: root loci, rho = {out['rho']:g} kg/m3"
        plot_root_locus_overlay(list(zip(labels, cases, strict=True)), fig_path, f_max_hz, title)
        out["files"] = [str(fig_path)] + [f for c in cases for f in c.get("files", [])]
        atomic_write_json(root / "flutter.json", out)
        out["files"].append(str(root / "flutter.json"))
    return out


def onset_words(i: dict, digits: int = 2, unit: str = "") -> str:
    """The onset speed of one instability in words: the bisected speed, or what the grid says
    when it does not bracket the onset (analysis/crossings.py); ``unit`` (' m/s') follows
    each number (none in a table column that states it)."""
    b = i.get("onset_bracket_ms")
    if i.get("onset") == "first_speed":
        return f"unstable at the first speed {b[1]:.{digits}f}{unit} (onset below)"
    if i.get("onset") == "first_resolved":
        return f"unstable where first resolved, {b[0]:.{digits}f}-{b[1]:.{digits}f}{unit}"
    return f"{i['speed_ms']:.{digits}f}{unit}"


def print_first_instability(out: dict, digits: int) -> None:
    """A line when an instability that is not oscillatory sets in, inside the grid, before the
    first oscillatory onset (a real root is no flutter, but the aircraft is unstable there all
    the same)."""
    # the first-speed ones have their own WARNING (print_onset_notes)
    later = [i for i in out["instabilities"] if i.get("onset") != "first_speed"]
    first = first_instability([i for i in later if i["kind"] != "flutter"])
    vf = out["flutter_speed_ms"]
    if first is None or (vf is not None and first[0] >= vf):
        return
    i = first[1]
    name = i.get("branch_name") or i.get("mode") or ""
    where = ("no oscillatory instability in the range" if vf is None
             else f"below the first oscillatory onset {vf:.{digits}f} m/s")  # fmt: skip
    echo_wrapped(
        f"  WARNING: the first instability is a real root ({where}): {i['kind']}, {name} "
        f"({i['mechanism']}), {onset_words(i, digits, ' m/s')}"
    )


def instability_table(title: str, instabilities: list[dict], label: str, digits: int = 2):
    """A rich table of crossings: label column, speed, frequency, restabilisation, least
    damping and mechanism (shared by the clamped and the free-flight reports)."""
    rows = []
    for i in instabilities:
        re = i["restabilises_ms"]
        lost = i.get("unresolved_from_ms")
        rows.append((
            i[label],
            onset_words(i, digits),
            f"{i['frequency_hz']:.2f}",
            f"unresolved from {lost:.{digits}f}" if lost is not None
            else "-" if re is None else f"{re:.{digits}f}",
            f"{100 * i['min_damping_ratio']:.2f} %",
            i["mechanism"],
        ))  # fmt: skip
    heads = (label, "V (m/s)", "f (Hz)", "restab. (m/s)", "min damping", "mechanism")  # 80 cols
    return word_table(title, heads, rows, left=(label, "mechanism"))


def print_onset(out: dict, what: str, none_text: str, digits: int) -> None:
    """The first oscillatory onset in one line, or that the grid does not bracket it."""
    vf = out["flutter_speed_ms"]
    first = next((i for i in out["instabilities"] if i["kind"] == "flutter"), None)
    if first is not None and vf is None:
        echo_wrapped(
            f"  {what} not bracketed by the grid ({onset_words(first, digits, ' m/s')}): "
            f"{first['frequency_hz']:.2f} Hz ({first['mechanism']})"
        )
    elif vf is None:
        never = [b for b in out.get("unresolved_branches", []) if b.get("never_resolved")]
        if never:  # nothing was read on those: not "no flutter"
            none_text += (f" among the resolved branches ({len(never)} never resolved on this "
                          "grid: see the note)")  # fmt: skip
        echo_wrapped(f"  {none_text}")
    else:
        echo_wrapped(
            f"  {what} {vf:.{digits}f} m/s, {out['flutter_frequency_hz']:.2f} Hz "
            f"({out['flutter_mechanism']})"
        )


def print_onset_notes(out: dict, digits: int = 2) -> None:
    """The warnings that go with an instability table: a grid that starts unstable, and the
    branches the discrete model does not resolve at some speeds (never dropped in silence)."""
    first = [i for i in out["instabilities"] if i.get("onset") == "first_speed"]
    if first:
        v0 = out["root_locus"]["speeds_ms"][0]
        names = ", ".join(f"{i['kind']} ({i['mechanism']})" for i in first)
        echo_wrapped(
            f"  WARNING: already unstable at the first speed {v0:.{digits}f} m/s: {names}; "
            "the onset lies below the grid: start --speeds lower"
        )
    parts = []
    for u in out.get("unresolved_branches", []):
        v = u["speeds_ms"]
        where = (
            "on the whole grid"
            if u["never_resolved"]
            else f"{v[0]:g}" + ("" if len(v) == 1 else f"-{v[-1]:g}")
        )
        parts.append(f"{u['name']} ({where})")
    if parts:
        echo_wrapped(
            "  note: branches not resolved by the time step at some speeds (m/s), their frequency "
            "above a quarter of the sampling rate V / ds, so no instability is read there: "
            + ", ".join(parts)
        )


def divergence_words(out: dict) -> str:
    """The divergence line of a clamped result: V_D and q_D, or why there is none."""
    V_D, q_D = out["divergence_speed_ms"], out["divergence_q_pa"]
    if V_D is not None and np.isfinite(V_D):
        return f"  divergence {V_D:.2f} m/s (q_D {q_D:.1f} Pa)"
    if out.get("parameters", {}).get("linearised_about") == "static equilibrium":
        return "  divergence not computed about the deformed states (--deformed)"
    return "  no divergence (K q = rho V^2 H(1) q has no real root at any speed)"


def exact_divergence_row(i: dict, V_D: float | None) -> dict:
    """A tracked divergence labelled by the exact root (K - rho V^2 H(1) singular, within
    0.1 % of V_D: analysis.flutter) shows V_D, the number of the divergence line below it,
    not its bisected crossing (123.81 against 123.82 m/s, the bisection's 0.01 m/s)."""
    V = i.get("speed_ms")
    if i["kind"] != "divergence" or V is None or V_D is None or not np.isfinite(V_D):
        return i
    return {**i, "speed_ms": V_D} if abs(V / V_D - 1) < 1e-3 else i


def print_flutter(out: dict) -> None:
    """The table of critical roots and the onset."""
    title = f"{out['case']}: flutter (rho = {out['rho']:g} kg/m3)"
    rows = [exact_divergence_row(i, out["divergence_speed_ms"]) for i in out["instabilities"]]
    print_table(instability_table(title, rows, "kind"))
    print_onset(out, "flutter onset", "no flutter in the speed range", 2)
    click.echo(divergence_words(out))
    print_onset_notes(out)
    echo_written(out.get("files", []), "  ")


def print_free_flight(out: dict) -> None:
    """The table of instabilities of the free-flying aircraft and the first onset."""
    title = f"{out['case']}: free-flight stability (rho = {out['rho']:g} kg/m3)"
    rows = [{**i, "mode": i.get("branch_name") or i["mode"]} for i in out["instabilities"]]
    print_table(instability_table(title, rows, "mode", digits=1))  # the branch's name (vg.png)
    print_onset(out, "first onset", "no oscillatory instability in the speed range", 1)
    print_first_instability(out, 1)
    phugoid = out.get("parameters", {}).get("linearised_about") == "trim"
    echo_wrapped(
        "  zero-frequency rigid roots (z = 1) ignored"
        + ("" if phugoid else "; no phugoid in this linear model (about the undeformed aircraft)")
    )
    print_onset_notes(out, 1)
    echo_written(out.get("files", []), "  ")


@case_command("flutter")
@click.option(
    "--speeds",
    default="60:140:2",
    show_default=True,
    help="start:stop:step (stop included) or V1,V2,... (m/s).",
)
@rho_option
@click.option(
    "--alpha",
    "alpha_deg",
    type=float,
    default=0.0,
    show_default=True,
    help="Incidence of a clamped wing (deg): linearised about the lifting lattice.",
)
@click.option(
    "--deformed",
    is_flag=True,
    help="Clamped wing: linearise about the static aeroelastic equilibrium at every speed.",
)
@click.option(
    "--about",
    type=click.Choice(["trim", "undeformed"]),
    default=None,
    help="With --free: linearise about the trim at every speed (default for a free aircraft), "
    "or about the undeformed, unloaded aircraft (no phugoid).",
)
@n_modes_option(20)
@wake_chords_option(10.0, "Frozen wake length (chords).")
@click.option(
    "--numerical-damping",
    type=float,
    default=0.01,
    show_default=True,
    help="Newmark-beta numerical damping alpha.",
)
@out_dir_option("Write plots and the model.")
@overwrite_option
@click.option(
    "--overlay",
    default=None,
    metavar="NAME=V1,V2,...",
    help="Run once per value of a case parameter and overlay the root loci in one figure "
    '(root_locus_overlay.png in --out DIR, each case in DIR/NAME_V); JSON: "cases".',
)
@click.option(
    "--free",
    is_flag=True,
    help="Free-flying aircraft: roots of the full model with the rigid-body modes "
    "(body-freedom flutter; analysis/free_flight.py), a dense eigensolve (~ N^3 in the states) "
    "where the rigid roots may change: use a coarse mesh, e.g. --set n_elements=10 --set "
    "m_chordwise=4 for sfw; --n-modes counts elastic modes.",
)
@click.option(
    "--controller",
    "controller_file",
    default=None,
    metavar="FILE",
    help="With --free: also the closed loop with this controller (flexwing control's "
    "controller.npz), its instabilities next to the open-loop ones (cli/control.py).",
)
@case_outputs()
def flutter(case, speeds, rho, alpha_deg, deformed, about, n_modes, wake_chords,
            numerical_damping, sets, out_dir, overwrite, as_json, overlay,
            free, controller_file, insist) -> None:  # fmt: skip
    """Flutter and divergence from the coupled linear beam + UVLM model over a speed range."""

    @functools.cache  # each case loaded once: checked before any work, then analysed
    def load(extra: tuple[str, ...]):
        """The case, refused if --free does not fit it or its model is beyond memory."""
        from flexwing.model.size import check_unsteady

        aircraft = load_case(case, sets + extra, insist)
        if free and not aircraft.structure.is_free:
            raise CaseError("--free", f"{aircraft.name} (clamped at nodes "
                            f"{list(aircraft.structure.clamped_nodes)})",
                            "a free-flying case with no clamped node; drop --free")  # fmt: skip
        check_unsteady(aircraft, wake_chords, insist=insist)
        return aircraft

    check_flutter_flags(rho, alpha_deg, n_modes, wake_chords, numerical_damping)
    if free:  # the free aircraft flies at its trim's incidence (or about the undeformed lattice)
        refuse_unused(("deformed", "alpha_deg"), "a clamped analysis (without --free)")
    else:
        refuse_unused(("about",), "--free as well (a free-flying analysis)")
    v = parse_speeds(speeds, insist)
    ac = load(())  # the case, before the output folder is claimed
    if overlay is not None:  # every overlaid case too, before any work
        name, values = parse_overlay(overlay)
        if any(s.partition("=")[0].strip() == name for s in sets):
            raise CaseError("--overlay", overlay, f"a parameter not also fixed by --set {name}=")
        for value in values:
            load((f"{name}={value}",))
    if controller_file is not None:
        from flexwing.cli.control import closed_loop_next_to_open

        if not free or overlay is not None:
            refuse_unused(("controller_file",), "--free, without --overlay")
        refuse_unused(("numerical_damping",), "no --controller (its plant's damping is 0.01)")
        closed_loop_next_to_open(ac, controller_file, v, case_rho(ac, rho), about, n_modes,
                                 wake_chords, out_dir, overwrite, as_json)  # fmt: skip
        return
    if not free and ac.structure.is_free:  # the clamped model read its rigid modes as branches
        raise CaseError("CASE", f"{ac.name} (no clamped node)", "a clamped case for the clamped "
                        "analysis, or --free (a free-flying aircraft about its trim)")  # fmt: skip
    show = print_free_flight if free else print_flutter

    def one(extra: tuple[str, ...], d) -> dict:
        ac = load(extra)
        if free:
            return run_free_flight_stability(
                ac, v, case_rho(ac, rho), n_modes, wake_chords, numerical_damping,
                d, progress=not as_json, about=about,
            )  # fmt: skip
        return run_flutter(
            ac, v, case_rho(ac, rho), alpha_deg, n_modes, wake_chords,
            numerical_damping, d, progress=not as_json, deformed=deformed,
        )  # fmt: skip

    with claim_out_dir(out_dir, "flutter", overwrite=overwrite, can_resume=False):
        if overlay is None:
            out = one((), out_dir)
        else:
            out = run_overlay(one, overlay, out_dir, FREE_F_MAX_HZ if free else None)
    if reported_as_json(out, as_json):
        return
    if "cases" not in out:
        show(out)
        return
    for c in out["cases"]:
        echo_wrapped(", ".join(f"{k} = {val}" for k, val in c["overlay"].items()))
        show({k: val for k, val in c.items() if k != "files"})
    echo_written(out.get("files", []), "  ")
