"""Divergence figures: the DI fit (deflection against q with d = c q / (1 - q/q_D), and the
Southwell line d/q against d), and q_D against sweep.

Built on matplotlib's object API with the Agg canvas (no pyplot), so they work headless.
"""

from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure

from flexwing.analysis.divergence import DivergenceResult
from flexwing.plot.style import new_figure, saved


def _figure(width: float, height: float, ncols: int = 1) -> tuple[Figure, list]:
    fig = new_figure(width, height)
    return fig, list(np.atleast_1d(fig.subplots(1, ncols)))


def plot_divergence_fit(
    result: DivergenceResult, path: str | os.PathLike | None = None, title: str | None = None
) -> Figure:
    """Left: tip deflection against q, the nonlinear points and d = c q / (1 - q/q_D) of each
    incidence's Southwell fit; right: d/q against d with the fitted lines (Eq. 2)."""
    fig, (ax1, ax2) = _figure(8.0, 3.4, 2)
    q_all = np.array([p.q_pa for p in result.points])
    d_all = np.array([p.tip_deflection_m for p in result.points])
    a_all = np.array([p.alpha_deg for p in result.points])
    for k, (a, fit) in enumerate(zip(result.alphas_deg, result.fits, strict=True)):
        colour = f"C{k}"
        m = a_all == a
        qq = np.linspace(0.0, 0.97 * fit.q_divergence_pa, 200)
        ax1.plot(q_all[m] / 1e3, d_all[m] * 1e3, "o", color=colour, label=f"alpha = {a:g} deg")
        ax1.plot(qq / 1e3, fit.intercept * qq / (1 - qq / fit.q_divergence_pa) * 1e3, color=colour)
        dd = np.linspace(0.0, 1.1 * d_all[m].max(), 50)
        ax2.plot(d_all[m] * 1e3, d_all[m] / q_all[m] * 1e6, "o", color=colour)
        ax2.plot(
            dd * 1e3,
            (fit.intercept + dd / fit.q_divergence_pa) * 1e6,
            color=colour,
            label=f"q_D = {fit.q_divergence_pa:.0f} Pa (R2 {fit.r2:.5f})",
        )
    for ax in (ax1,):
        ax.axvline(result.q_divergence_pa / 1e3, color="k", ls="--", lw=1, label="q_D (DI)")
        ax.axvline(
            result.q_divergence_linear_pa / 1e3, color="0.5", ls=":", lw=1.5, label="q_D (linear)"
        )
    top = np.nanmax(d_all) * 1e3 * 2.5
    ax1.set_ylim(0, top)
    ax1.set_xlabel("dynamic pressure q (kPa)")
    ax1.set_ylabel("tip deflection d (mm)")
    ax2.set_xlabel("tip deflection d (mm)")
    ax2.set_ylabel("d / q (mm / kPa)")
    ax1.legend(fontsize=7)
    ax2.legend(fontsize=7)
    ax2.set_title("Southwell: d/q = c + d/q_D", fontsize=9)
    if title:
        fig.suptitle(title, fontsize=9)
    return saved(fig, path, dpi=150, bbox_inches="tight")


def plot_divergence_sweep(
    sweeps_deg: Sequence[float],
    q_di_pa: Sequence[float],
    q_linear_pa: Sequence[float] | None = None,
    path: str | os.PathLike | None = None,
) -> Figure:
    """q_D (kPa) against sweep (deg): DI projection and linear eigenvalue."""
    fig, (ax,) = _figure(4.2, 3.2)
    ax.plot(sweeps_deg, np.asarray(q_di_pa) / 1e3, "o-", label="DI projection (nonlinear)")
    if q_linear_pa is not None:
        ax.plot(sweeps_deg, np.asarray(q_linear_pa) / 1e3, "s--", mfc="none", label="linear")
    ax.set_xlabel("sweep angle (deg, negative forward)")
    ax.set_ylabel("divergence dynamic pressure q_D (kPa)")
    ax.set_ylim(bottom=0)
    ax.legend(fontsize=7)
    return saved(fig, path, dpi=150, bbox_inches="tight")
