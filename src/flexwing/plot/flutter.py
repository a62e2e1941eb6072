"""Flutter figures: the root locus of the structural branches (lambda plane, coloured by speed),
and the V-g and V-f diagrams with every instability marked."""

from __future__ import annotations

import os
import textwrap
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from numpy.typing import NDArray

from flexwing.analysis.flutter import FlutterResult
from flexwing.plot.labels import Label, place_labels
from flexwing.plot.style import CMAP, label, new_figure, saved, style

LINESTYLES = ("-", "--", "-.", ":")
DAMPING_CLIP = 0.15  # |zeta| drawn at most: a structural branch lives in a few per cent
UNSTABLE_LW, STABLE_LW = 2.6, 1.1


def branch_colours(n: int) -> list[tuple[float, ...]]:
    """``n`` distinct colours: tab10 up to 10 branches, tab20 (dark shades first) up to 20,
    evenly spaced in turbo beyond."""
    import matplotlib as mpl

    if n <= 10:
        return [mpl.colormaps["tab10"](k) for k in range(n)]
    if n <= 20:
        order = list(range(0, 20, 2)) + list(range(1, 20, 2))
        return [mpl.colormaps["tab20"](order[k]) for k in range(n)]
    return [mpl.colormaps["turbo"](x) for x in np.linspace(0.05, 0.95, n)]


def branch_style(j: int, n: int, unstable: bool) -> dict:
    """Line keywords of branch ``j`` of ``n``: its own colour and dash, heavier when it goes
    unstable."""
    return {
        "color": branch_colours(n)[j],
        "ls": LINESTYLES[(j // 10) % len(LINESTYLES)],
        "lw": UNSTABLE_LW if unstable else STABLE_LW,
        "zorder": 3 if unstable else 2,
    }


def _unstable_branches(result) -> set[int]:
    return {i.branch for i in result.instabilities if i.branch >= 0}


def _branch_lines(ax, result, values: NDArray) -> None:
    """One line per branch over speed (NaN where the branch is not resolved: a gap)."""
    n = len(result.branch_names)
    bad = _unstable_branches(result)
    for j, name in enumerate(result.branch_names):
        tag = f"{name} (goes unstable)" if j in bad else name
        ax.plot(result.speeds_ms, values[:, j], label=tag, **branch_style(j, n, j in bad))


def onset_text(ins) -> str:
    """'flutter 67.98 m/s, 47.4 Hz' / 'divergence 123.8 m/s' / 'unstable below 60 m/s'
    (an onset the grid does not bracket), then the restabilisation and the mechanism; a
    free-flight crossing names its branch ('flight dynamics (phugoid) below 20 m/s ...')."""
    if ins.speed_ms is not None:
        where = f"{ins.speed_ms:.1f} m/s"
    elif ins.onset == "first_speed":
        where = f"below {ins.sort_speed:g} m/s (unstable at the first speed)"
    else:
        lo = ins.onset_bracket_ms[0] if ins.onset_bracket_ms else None
        where = f"{lo:g}-{ins.sort_speed:g} m/s (first resolved)" if lo else "not bracketed"
    name = getattr(ins, "branch_name", "")  # free flight: the branch's name, as in the legend
    head = f"{ins.kind} ({name}) {where}" if name else f"{ins.kind} {where}"
    if ins.kind != "divergence":
        head += f", {ins.frequency_hz:.1f} Hz"
    if ins.restabilises_ms is not None:
        head += f", restabilises {ins.restabilises_ms:.1f} m/s"
    mech = ins.mechanism.split(": ", 1)[-1].split(" (")[0]
    return head + "\n" + textwrap.fill(mech, 44, max_lines=2, placeholder="...")


def _colour_of(result, ins) -> tuple | str:
    n = len(result.branch_names)
    return branch_colours(n)[ins.branch] if 0 <= ins.branch < n else "k"


def mark_crossings(ax, result, y_of) -> list[Label]:
    """Every instability: a filled marker at its onset (open and on a dotted line at the bound
    of its bracket when the grid does not bracket it), an open marker where it restabilises;
    returns its label (speed, frequency, mechanism) for :func:`place_labels`, to be placed once
    the figure is complete."""
    labels = []
    for ins in sorted(result.instabilities, key=lambda i: i.sort_speed):
        c = _colour_of(result, ins)
        bracketed = ins.speed_ms is not None
        v, y = ins.sort_speed, y_of(ins)
        ax.axvline(v, color=c, ls="--" if bracketed else ":", lw=0.8, zorder=1)
        ax.plot([v], [y], "o", ms=7, mfc=c if bracketed else "white", mec="k", mew=1.0,
                zorder=5, gid="crossing")  # fmt: skip
        if ins.restabilises_ms is not None:
            ax.plot([ins.restabilises_ms], [y], "o", ms=6, mfc="white", mec=c, mew=1.5,
                    zorder=5, gid="restabilisation")  # fmt: skip
        labels.append(Label(onset_text(ins), (v, y), c))
    return labels


def _legend_outside(ax) -> None:
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=6.5, frameon=False,
              title="branches", title_fontsize=7)  # fmt: skip


def _crossing_frequency(result, ins) -> float:
    return 0.0 if ins.kind == "divergence" else ins.frequency_hz


def plot_vg(
    result: FlutterResult, path: str | os.PathLike | None = None, title: str | None = None
) -> Figure:
    """Damping ratio of every branch against speed (V-g): a colour and dash per branch, the
    branches that go unstable heavier, every crossing marked and labelled, the damping axis
    clipped to +-DAMPING_CLIP (stated on the figure), the legend outside the axes."""
    g = result.damping_ratios
    finite = np.abs(g[np.isfinite(g) & (np.abs(g) < 0.99)])
    hi = min(DAMPING_CLIP, 1.15 * finite.max()) if finite.size else DAMPING_CLIP
    n_out = int(np.sum(np.nanmax(np.abs(np.where(np.isfinite(g), g, 0.0)), axis=0) > hi))
    note = (f"damping axis clipped to +-{hi:.3g} ({n_out} branch(es) leave it; a divergence is "
            "zeta = -1); zeta > 0 stable")  # fmt: skip
    return _against_speed(result, g, "damping", (-hi, hi), note, lambda ins: 0.0,
                          title or f"V-g, rho = {result.rho:g} kg/m3", path)  # fmt: skip


def plot_vf(
    result: FlutterResult, path: str | os.PathLike | None = None, title: str | None = None
) -> Figure:
    """Frequency of every branch against speed (V-f), styled as the V-g, crossings marked at
    their onset frequency."""
    top = _band_hz(result)
    note = (f"frequency axis 0-{top:.3g} Hz (the branches that matter); gaps: not resolved by "
            "the time step")  # fmt: skip
    return _against_speed(result, result.frequencies_hz, "frequency", (0.0, top), note,
                          lambda ins: _crossing_frequency(result, ins),
                          title or f"V-f, rho = {result.rho:g} kg/m3", path)  # fmt: skip


def _against_speed(result, values, quantity, ylim, note, y_of, title, path) -> Figure:
    """The V-g or V-f figure: ``values`` (n_speeds, n_branches) of every branch against speed
    within ``ylim`` (``note`` under the axes says how), every crossing marked at ``y_of``."""
    with style():
        fig = new_figure(8.0, 4.6)
        ax = fig.subplots()
        _branch_lines(ax, result, values)
        if quantity == "damping":
            ax.axhline(0.0, color="k", lw=0.8)
        ax.set_ylim(*ylim)
        ax.set_xlim(result.speeds_ms[0], result.speeds_ms[-1])
        ax.text(0.0, -0.13, note, transform=ax.transAxes, fontsize=6.5, va="top", gid="clip-note")
        labels = mark_crossings(ax, result, y_of)
        ax.set_xlabel(label("speed"))
        ax.set_ylabel(label(quantity))
        ax.set_title(title, loc="left")
        _legend_outside(ax)
        place_labels(ax, labels)
    return saved(fig, path)


def _band_hz(result, n_lowest: int = 3) -> float:
    """Top of the frequency band that matters: 1.3 x the highest frequency reached by a
    branch that goes unstable or by the ``n_lowest`` lowest tracked structural branches."""
    f = result.frequencies_hz
    order = np.argsort(np.nanmin(np.where(np.isfinite(f), f, np.inf), axis=0))
    keep = set(order[:n_lowest].tolist()) | _unstable_branches(result)
    sel = f[:, sorted(keep)]
    top = np.nanmax(sel) if np.isfinite(sel).any() else 1.0
    return float(1.3 * max(top, max((i.frequency_hz for i in result.instabilities), default=0)))


def _locus(ax, result, norm) -> Any:
    lam = result.eigenvalues
    V = np.broadcast_to(result.speeds_ms[:, None], lam.shape)
    for j in range(lam.shape[1]):
        ax.plot(lam[:, j].real, lam[:, j].imag / (2 * np.pi), color="0.75", lw=0.8, zorder=1)
    sc = ax.scatter(lam.real, lam.imag / (2 * np.pi), c=V, cmap=CMAP, norm=norm, s=9, zorder=2)
    ax.axvline(0.0, color="k", lw=0.8)
    return sc


def _mark_locus_crossings(ax, result) -> list[Label]:
    """A star on the imaginary axis per instability; returns the labels to place (lowest
    frequency first, so that their leader lines do not cross)."""
    labels = []
    for ins in sorted(result.instabilities, key=lambda i: _crossing_frequency(result, i)):
        f = _crossing_frequency(result, ins)
        c = _colour_of(result, ins)
        bracketed = ins.speed_ms is not None
        ax.plot([0.0], [f], "*", ms=13, mfc=c if bracketed else "white",
                mec="k", mew=0.9, zorder=5, gid="crossing")  # fmt: skip
        labels.append(Label(onset_text(ins).split("\n")[0].split(", restab")[0], (0.0, f), c))
    return labels


def plot_root_locus(
    result: FlutterResult,
    path: str | os.PathLike | None = None,
    f_max_hz: float | None = None,
    title: str | None = None,
) -> Figure:
    """Re lambda against Im lambda / 2 pi of every tracked structural branch, coloured by
    speed, every crossing a star on the imaginary axis: the left panel over the band that
    matters (``f_max_hz``, else from the branches that go unstable and the lowest ones), the
    right panel over the full range with the band outlined."""
    import matplotlib as mpl
    from matplotlib.patches import Rectangle

    with style():
        fig = new_figure(8.4, 4.4)
        ax, full = fig.subplots(1, 2, width_ratios=[2.3, 1.0])
        norm = mpl.colors.Normalize(result.speeds_ms.min(), result.speeds_ms.max())
        sc = _locus(ax, result, norm)
        _locus(full, result, norm)
        top = f_max_hz if f_max_hz is not None else _band_hz(result)
        lam = result.eigenvalues
        re, f = lam.real, np.abs(lam.imag) / (2 * np.pi)
        band = np.isfinite(re) & (f <= top)
        lo, hi = (min(re[band].min(), 0.0), max(re[band].max(), 0.0)) if band.any() else (-1, 1)
        pad = 0.06 * (hi - lo + 1.0)
        ax.set_xlim(lo - pad, hi + pad)
        ax.set_ylim(-0.02 * top, top)
        full.add_patch(Rectangle((lo - pad, 0.0), hi - lo + 2 * pad, top, fill=False, ec="r",
                                 lw=0.9, zorder=6))  # fmt: skip
        labels = _mark_locus_crossings(ax, result)
        fig.colorbar(sc, ax=[ax, full], label=label("speed"))
        for a in (ax, full):
            a.set_xlabel("Re lambda (1/s)")
        ax.set_ylabel("Im lambda / 2 pi (Hz)")
        ax.set_title(title or f"root locus, rho = {result.rho:g} kg/m3, 0-{top:.3g} Hz",
                     loc="left")  # fmt: skip
        full.set_title("full range (red: left panel)", loc="left")
        place_labels(ax, labels, near=True)
    return saved(fig, path)


OVERLAY_CMAPS = ("Greys", "Reds", "Greens", "Blues", "Purples", "Oranges")  # Figure 8's colours
OVERLAY_MARKERS = ("o", "s", "^", "D", "v", "P")


def _branches(out: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Speeds (n_speeds,), Re and Im / 2 pi (n_branches, n_speeds) from a flutter JSON dict
    (None, a branch absent at a speed, becomes NaN)."""
    rl = out["root_locus"]
    re = np.array(rl["real"], dtype=float).reshape(-1, len(rl["speeds_ms"]))
    im = np.array(rl["imag"], dtype=float).reshape(re.shape)
    return np.asarray(rl["speeds_ms"], dtype=float), re, im / (2 * np.pi)


def _overlay_case(ax, k: int, name: str, out: dict, vlim: tuple[float, float]) -> None:
    """One case of the overlay: its branches in its own colour map, its crossings marked."""
    import matplotlib as mpl

    V, re, f = _branches(out)
    cmap = mpl.colormaps[OVERLAY_CMAPS[k % len(OVERLAY_CMAPS)]]
    norm = mpl.colors.Normalize(vlim[0] - 0.4 * (vlim[1] - vlim[0]), vlim[1])  # no white end
    marker = OVERLAY_MARKERS[k % len(OVERLAY_MARKERS)]
    for j in range(re.shape[0]):
        ax.plot(re[j], f[j], color=cmap(0.75), lw=0.6, alpha=0.5, zorder=1)
    Vb = np.broadcast_to(V, re.shape)
    ax.scatter(re, f, c=cmap(norm(Vb)).reshape(-1, 4), s=9, marker=marker, zorder=2, lw=0)
    vf = out.get("flutter_speed_ms")
    tag = f"{name}: onset {vf:.1f} m/s" if vf is not None else f"{name}: no onset"
    if vf is None and out.get("unstable_at_first_speed"):
        tag = f"{name}: unstable at the first speed {V[0]:.1f} m/s"
    ax.scatter([], [], color=cmap(0.8), marker=marker, s=25, label=tag)
    for ins in out.get("instabilities", []):
        first = vf is not None and (ins["speed_ms"], ins["frequency_hz"]) == (
            vf,
            out.get("flutter_frequency_hz"),
        )
        ax.scatter(
            [0.0], [ins["frequency_hz"]], s=110 if first else 45, marker="*" if first else marker,
            facecolor=cmap(0.9) if first else "none", edgecolor=cmap(1.0), lw=1.2, zorder=4,
        )  # fmt: skip
        if first:
            ax.annotate(
                f"{ins['speed_ms']:.0f} m/s", (0.0, ins["frequency_hz"]),
                xytext=(6, 4) if k % 2 == 0 else (-8, 4), ha="left" if k % 2 == 0 else "right",
                textcoords="offset points", fontsize=7, color=cmap(1.0),
            )  # fmt: skip


def plot_root_locus_overlay(
    cases: list[tuple[str, dict]],
    path: str | os.PathLike | None = None,
    f_max_hz: float | None = None,
    title: str | None = None,
) -> Figure:
    """Root loci of several cases in one figure (the paper's Figure 8): Re lambda against
    Im lambda / 2 pi, each case in its own colour map (darker = faster) and marker, its first
    oscillatory crossing (the BFF onset of the SFW) a star on the imaginary axis, the other
    crossings open markers. ``cases``: (label, flutter JSON dict with "root_locus")."""
    if not cases:
        raise ValueError("plot_root_locus_overlay needs at least one case")
    speeds = np.concatenate([_branches(out)[0] for _, out in cases])
    vlim = (float(speeds.min()), float(speeds.max()))
    with style():
        fig = new_figure(6.4, 4.6)
        ax = fig.subplots()
        for k, (name, out) in enumerate(cases):
            _overlay_case(ax, k, name, out, vlim)
        ax.axvline(0.0, color="k", lw=0.8)
        if f_max_hz is not None:
            _zoom(ax, cases, f_max_hz)
        ax.set_xlabel("Re lambda (1/s)")
        ax.set_ylabel("Im lambda / 2 pi (Hz)")
        ax.legend(loc="upper left", title=f"speeds {vlim[0]:g}-{vlim[1]:g} m/s, darker = faster")
        ax.set_title(title or "root loci")
    return saved(fig, path)


def _zoom(ax, cases: list[tuple[str, dict]], f_max_hz: float) -> None:
    """Frequencies 0..f_max and the real parts of the roots in that band."""
    re = np.concatenate([_branches(out)[1].ravel() for _, out in cases])
    f = np.concatenate([_branches(out)[2].ravel() for _, out in cases])
    keep = np.isfinite(re) & np.isfinite(f) & (np.abs(f) <= f_max_hz)
    if keep.any():
        lo, hi = min(re[keep].min(), 0.0), max(re[keep].max(), 0.0)
        pad = 0.05 * (hi - lo + 1.0)
        ax.set_xlim(lo - pad, hi + pad)
    ax.set_ylim(0.0, f_max_hz)
