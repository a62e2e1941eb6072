"""Flutter figures: the root locus of the structural branches (lambda plane, coloured by speed),
and the V-g and V-f diagrams with every instability marked."""

from __future__ import annotations

import os

import numpy as np
from matplotlib.figure import Figure

from flexwing.analysis.flutter import FlutterResult
from flexwing.plot.style import CMAP, label, new_figure, save, style


def _maybe_save(fig: Figure, path: str | os.PathLike | None) -> Figure:
    if path is not None:
        save(fig, path)
    return fig


def plot_root_locus(result: FlutterResult, path: str | os.PathLike | None = None) -> Figure:
    """Re lambda against Im lambda / 2 pi of every branch, points coloured by speed."""
    with style():
        fig = new_figure(6.0, 4.2)
        ax = fig.subplots()
        lam = result.eigenvalues
        V = np.broadcast_to(result.speeds_ms[:, None], lam.shape)
        for j in range(lam.shape[1]):
            ax.plot(lam[:, j].real, lam[:, j].imag / (2 * np.pi), color="0.75", lw=0.8, zorder=1)
        sc = ax.scatter(lam.real, lam.imag / (2 * np.pi), c=V, cmap=CMAP, s=8, zorder=2)
        fig.colorbar(sc, ax=ax, label=label("speed"))
        ax.axvline(0.0, color="k", lw=0.8)
        ax.set_xlabel("Re lambda (1/s)")
        ax.set_ylabel("Im lambda / 2 pi (Hz)")
        ax.set_title(f"root locus, rho = {result.rho:g} kg/m3")
    return _maybe_save(fig, path)


def plot_vg(result: FlutterResult, path: str | os.PathLike | None = None) -> Figure:
    """Damping ratio of every branch against speed, instabilities marked."""
    with style():
        fig = new_figure(6.0, 4.0)
        ax = fig.subplots()
        for j, name in enumerate(result.branch_names):
            ax.plot(result.speeds_ms, result.damping_ratios[:, j], label=name)
        for ins in result.instabilities:
            ax.axvline(ins.speed_ms, color="k", ls="--", lw=0.8)
            if ins.restabilises_ms is not None:
                ax.axvline(ins.restabilises_ms, color="0.5", ls=":", lw=0.8)
        ax.axhline(0.0, color="k", lw=0.8)
        g = result.damping_ratios
        hi = np.nanmax(np.abs(g[np.abs(g) < 0.99])) if np.any(np.abs(g) < 0.99) else 0.1
        ax.set_ylim(-min(hi, 0.15), min(hi, 0.15))
        ax.set_xlabel(label("speed"))
        ax.set_ylabel(label("damping"))
        ax.legend(ncol=2, fontsize=7)
    return _maybe_save(fig, path)


def plot_vf(result: FlutterResult, path: str | os.PathLike | None = None) -> Figure:
    """Frequency of every branch against speed, instabilities marked."""
    with style():
        fig = new_figure(6.0, 4.0)
        ax = fig.subplots()
        for j, name in enumerate(result.branch_names):
            ax.plot(result.speeds_ms, result.frequencies_hz[:, j], label=name)
        for ins in result.instabilities:
            ax.plot([ins.speed_ms], [ins.frequency_hz], "kx")
        ax.set_xlabel(label("speed"))
        ax.set_ylabel(label("frequency"))
        ax.legend(ncol=2, fontsize=7)
    return _maybe_save(fig, path)
