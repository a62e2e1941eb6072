"""Modal identification of sampled responses (for comparing time histories with eigenvalues)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


def matrix_pencil(
    y: NDArray, dt: float, order: int, amplitudes: bool = False
) -> NDArray | tuple[NDArray, NDArray]:
    """Continuous poles lambda_i (1/s) of a sampled free response y_k = sum_i a_i exp(lambda_i
    k dt), by the SVD-truncated matrix pencil of Hua & Sarkar (1990) on the Hankel matrix of y
    with pencil parameter len(y) // 2, keeping ``order`` singular vectors; with ``amplitudes``
    also the complex amplitudes a_i (least squares on the Vandermonde matrix of the poles)."""
    y = np.asarray(y)
    if y.ndim != 1 or len(y) < 2 * order + 2:
        raise ValueError(f"y: expected a 1-D record of at least {2 * order + 2} samples")
    L = len(y) // 2
    H = np.lib.stride_tricks.sliding_window_view(y, L + 1)
    Vs = np.linalg.svd(H, full_matrices=False)[2][:order].conj().T
    z = np.linalg.eigvals(np.linalg.pinv(Vs[:-1]) @ Vs[1:])
    poles = np.log(z.astype(complex)) / dt
    if not amplitudes:
        return poles
    vander = np.vander(z, len(y), increasing=True).T
    return poles, np.linalg.lstsq(vander, y.astype(complex), rcond=None)[0]


def dominant_oscillation(
    t: NDArray, y: NDArray, t_from: float, order: int, f_min_hz: float
) -> tuple[complex, float, NDArray, NDArray]:
    """(pole, |amplitude|) of the largest oscillatory term (frequency above ``f_min_hz``) of the
    ``matrix_pencil`` fit of y(t) from ``t_from`` (the mean removed), with all the poles and
    amplitudes; sampled at ~50 Hz (a smaller Hankel matrix), every sample for a short record."""
    keep = np.asarray(t) >= t_from
    yk = np.asarray(y)[keep] - np.asarray(y)[keep].mean()
    dt = float(t[1] - t[0])
    stride = max(1, min(int(round(0.02 / dt)), len(yk) // (4 * order)))
    poles, amps = matrix_pencil(yk[::stride], dt * stride, order, amplitudes=True)
    osc = poles.imag > 2 * np.pi * f_min_hz
    if not osc.any():
        raise ValueError(f"y: no oscillatory term above {f_min_hz} Hz in the fit")
    i = int(np.argmax(np.where(osc, np.abs(amps), -1.0)))
    return complex(poles[i]), float(abs(amps[i])), poles, amps
