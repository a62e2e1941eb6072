"""Loop transfers on a frequency grid and their disk margins (shared by the design and the
closed-loop analysis of control/)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


def design_frequencies(dt: float, n: int = 200) -> NDArray:
    """Frequency grid (rad/s) of the margins: 0.05 Hz to half the Nyquist frequency."""
    return np.logspace(np.log10(2 * np.pi * 0.05), np.log10(0.5 * np.pi / dt), n)


def frequency_responses(A: NDArray, B: NDArray, C: NDArray, zs: NDArray) -> NDArray:
    """C (z I - A)^-1 B (n_out, n_in, n_z) at every z: from one eigen-decomposition of A when
    its eigenvectors are well conditioned, else (a defective A: the Jordan blocks of the
    neutral rigid roots) by one solve per z."""
    w, V = np.linalg.eig(A)
    if np.linalg.cond(V) < 1e8:
        Bt = np.linalg.solve(V, B.astype(complex))  # (n, n_in)
        return np.einsum("on,ni,nz->oiz", C @ V, Bt, 1.0 / (zs[None, :] - w[:, None]))
    eye = np.eye(A.shape[0])
    return np.stack([C @ np.linalg.solve(z * eye - A, B) for z in zs], axis=-1)


def disk_margin(Lw: NDArray) -> tuple[float, float]:
    """Balanced (skew 0) disk gain (dB) and phase (deg) margins of a SISO loop from its
    frequency response, worst over the grid: the formulas of ``control.disk_margins``, which
    takes only a state-space or transfer-function loop (not a sampled response):
    alpha = 1 / |S - 1/2|, S = 1 / (1 + L), gain (1 + alpha/2) / (1 - alpha/2),
    phase arccos(2 / (gamma_min + gamma_max))."""
    alpha = float(np.min(1.0 / np.abs(1.0 / (1.0 + Lw) - 0.5)))
    if alpha >= 2.0:
        return float("inf"), 90.0
    g_max, g_min = (1 + alpha / 2) / (1 - alpha / 2), (1 - alpha / 2) / (1 + alpha / 2)
    return float(20 * np.log10(g_max)), float(np.degrees(np.arccos(2.0 / (g_min + g_max))))
