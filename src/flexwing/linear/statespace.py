"""A labelled discrete-time state-space model x(k+1) = A x(k) + B u(k), y(k) = C x(k) + D u(k)
(Eq. 9), convertible to python-control and savable to .npz / .mat."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from flexwing.written import note_read, note_written


def continuous_eigenvalues(z: NDArray, dt: float) -> NDArray:
    """lambda = ln(z) / dt, the continuous-time equivalent of discrete eigenvalues (0 -> -inf)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.log(np.asarray(z, dtype=complex)) / dt


def frequency_damping(lam: NDArray) -> tuple[NDArray, NDArray]:
    """Frequency (Hz) |Im lambda| / 2 pi and damping ratio -Re lambda / |lambda| (0 at lambda =
    0; NaN where lambda is NaN, an absent or unresolved root)."""
    lam = np.asarray(lam, dtype=complex)
    mag = np.abs(lam)
    with np.errstate(divide="ignore", invalid="ignore"):
        zeta = np.where(mag > 0, -lam.real / np.where(mag > 0, mag, 1.0), 0.0)
        zeta = np.where(np.isnan(mag), np.nan, zeta)
    return np.abs(lam.imag) / (2 * np.pi), zeta


@dataclass
class DiscreteStateSpace:
    """x(k+1) = A x(k) + B u(k), y(k) = C x(k) + D u(k), sampling time ``dt`` (s), with names of
    every state, input and output (python-control conventions)."""

    A: NDArray
    B: NDArray
    C: NDArray
    D: NDArray
    dt: float
    state_names: list[str] = field(default_factory=list)
    input_names: list[str] = field(default_factory=list)
    output_names: list[str] = field(default_factory=list)
    info: dict = field(default_factory=dict)

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    def eigenvalues(self) -> NDArray:
        """Discrete eigenvalues z of A (dense LAPACK)."""
        return np.linalg.eigvals(self.A)

    def continuous_eigenvalues(self) -> NDArray:
        """lambda = ln(z) / dt of every eigenvalue of A."""
        return continuous_eigenvalues(self.eigenvalues(), self.dt)

    def to_control(self):
        """The same model as a named ``control.StateSpace`` with sampling time dt."""
        import control

        return control.StateSpace(
            self.A,
            self.B,
            self.C,
            self.D,
            self.dt,
            states=list(self.state_names),
            inputs=list(self.input_names),
            outputs=list(self.output_names),
        )

    def to_dict(self) -> dict:
        return {
            "n_states": self.n_states,
            "n_inputs": self.B.shape[1],
            "n_outputs": self.C.shape[0],
            "dt": self.dt,
            "inputs": list(self.input_names),
            "outputs": list(self.output_names),
            "info": dict(self.info),
        }

    def save(self, path: str | Path) -> list[Path]:
        """Write ``path``.npz and ``path``.mat (scipy.io.savemat) with A, B, C, D, dt and names."""
        data = {
            "A": self.A,
            "B": self.B,
            "C": self.C,
            "D": self.D,
            "dt": np.array(self.dt),
            "state_names": np.array(self.state_names, dtype=object),
            "input_names": np.array(self.input_names, dtype=object),
            "output_names": np.array(self.output_names, dtype=object),
        }
        return save_npz_mat(path, data)


def save_npz_mat(path: str | Path, data: dict[str, NDArray]) -> list[Path]:
    """Write ``data`` to ``path``.npz (object arrays as strings, no pickle) and ``path``.mat
    (object arrays as cell arrays), both compressed (a state space is mostly zeros: 45 MB ->
    a few MB for the 20 x 8 wing)."""
    import scipy.io

    base = Path(path)
    base = base.with_suffix("") if base.suffix in (".npz", ".mat") else base
    base.parent.mkdir(parents=True, exist_ok=True)
    npz, mat = base.with_suffix(".npz"), base.with_suffix(".mat")
    arrays = {k: (v.astype(str) if v.dtype == object else v) for k, v in data.items()}
    np.savez_compressed(npz, **arrays)
    scipy.io.savemat(mat, data, do_compression=True)
    note_written(npz)
    note_written(mat)
    return [npz, mat]


def load_npz(path: str | Path) -> DiscreteStateSpace:
    """Read a model written by :meth:`DiscreteStateSpace.save`."""
    note_read(path)
    d = np.load(Path(path))
    return DiscreteStateSpace(
        d["A"], d["B"], d["C"], d["D"], float(d["dt"]),
        d["state_names"].tolist(), d["input_names"].tolist(), d["output_names"].tolist(),
    )  # fmt: skip
