"""Files of a long time-marching run (structural or coupled, run.march): histories streamed
to HDF5, atomic checkpoints, figures, VTK.

History file (``HistoryWriter``)::

    /                attrs: format = "flexwing-aeroelastic-history", parameters (JSON),
                            n_steps (rows written and flushed so far)
    /<record>        (T, ...) resizable datasets, one per entry of the run's records
    /monitors/<name> (T, 3) nodal displacements

Rows are appended as the run goes and flushed every few steps, so an interrupted run (even a
killed process) leaves a file that h5py reads with the steps done up to the last flush.

Checkpoint file (``write_checkpoint``): the marching state as named arrays under /state, the
histories so far (same layout as the history file) under /history, parameters and diagnostics as
attributes; written under a temporary name, fsync'ed and moved onto the target (os.replace), so
the checkpoint on disk is always a complete one.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import h5py
import numpy as np
from numpy.typing import NDArray

from flexwing.errors import CaseError
from flexwing.io.atomic import atomic_path
from flexwing.io.legacy import CHECKPOINT_VERSION, checkpoint_version, upgrade_checkpoint
from flexwing.written import note_read, note_written

FORMAT = "flexwing-aeroelastic-history"
CHECKPOINT_FORMAT = "flexwing-aeroelastic-checkpoint"


def _columns(rows: Sequence[dict], records: Mapping[str, tuple], monitors) -> dict[str, NDArray]:
    cols = {k: np.asarray([r[k] for r in rows], dtype=float).reshape(len(rows), *shape)
            for k, shape in records.items()}  # fmt: skip
    for name in monitors:
        cols[f"monitors/{name}"] = np.asarray([r["monitors"][name] for r in rows], float).reshape(
            len(rows), 3
        )
    return cols


def _rows(group: h5py.Group, records: Sequence[str], n: int | None = None) -> list[dict]:
    n = len(group["time_s"]) if n is None else n
    cols = {k: group[k][:n] for k in records}
    mons = {name: ds[:n] for name, ds in group["monitors"].items()} if "monitors" in group else {}
    ints = ("subiterations", "newton_iterations")
    return [
        {
            **{
                k: (int(v[i]) if k in ints else (float(v[i]) if v.ndim == 1 else v[i]))
                for k, v in cols.items()
            },
            "monitors": {name: v[i] for name, v in mons.items()},
        }  # fmt: skip
        for i in range(n)
    ]


class HistoryWriter:
    """Append-as-you-go HDF5 histories (module docstring); starts with ``rows`` already done."""

    def __init__(
        self,
        path: str | os.PathLike,
        records: Mapping[str, tuple],
        monitors: Sequence[str],
        parameters: dict,
        rows: Sequence[dict] = (),
    ):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.records = dict(records)
        self.monitors = list(monitors)
        self.f = h5py.File(self.path, "w")
        note_written(self.path)
        self.f.attrs["format"] = FORMAT
        self.f.attrs["parameters"] = json.dumps(parameters)
        cols = _columns(rows, self.records, self.monitors)
        self.ds: dict[str, h5py.Dataset] = {}
        for name, a in cols.items():
            self.ds[name] = self.f.create_dataset(
                name, data=a, maxshape=(None, *a.shape[1:]), chunks=(256, *a.shape[1:])
            )
        self.n = len(rows)
        self.flush()

    def append(self, row: dict) -> None:
        """Add one step's row."""
        cols = _columns([row], self.records, self.monitors)
        for name, a in cols.items():
            ds = self.ds[name]
            ds.resize(self.n + 1, axis=0)
            ds[self.n] = a[0]
        self.n += 1

    def flush(self) -> None:
        self.f.attrs["n_steps"] = self.n
        self.f.flush()

    def close(self) -> None:
        if self.f.id.valid:
            self.flush()
            self.f.close()


def read_history(path: str | os.PathLike) -> dict[str, NDArray]:
    """Datasets of a history file (complete or interrupted) as arrays; monitors as
    ``monitors/<name>``; parameters under "parameters"."""
    out: dict = {}
    with h5py.File(path, "r") as f:
        if f.attrs.get("format") != FORMAT:
            raise CaseError("history file", str(path), f"a {FORMAT} file")
        f.visititems(lambda name, obj: out.__setitem__(name, obj[()]) if isinstance(
            obj, h5py.Dataset) else None)  # fmt: skip
        out["parameters"] = json.loads(f.attrs["parameters"])
    return out


def write_group(
    path: str | os.PathLike, group: str, datasets: Mapping[str, tuple[NDArray, dict]]
) -> None:
    """Add (or replace) /<group>/<name> datasets of a history file, each with its attributes
    (units, column names; lists stored as JSON)."""
    note_written(path)
    with h5py.File(path, "a") as f:
        if group in f:
            del f[group]
        g = f.create_group(group)
        for name, (data, attrs) in datasets.items():
            ds = g.create_dataset(name, data=np.asarray(data, float))
            for k, v in attrs.items():
                ds.attrs[k] = json.dumps(v) if isinstance(v, list) else v


def plot_loop(datasets: Mapping[str, tuple[NDArray, dict]], directory) -> list[Path]:
    """PNG figure of a closed-loop run (``write_group``'s datasets): control.png."""
    return _save_figures({"control": loop_figure(datasets)}, directory)


def loop_figure(datasets: Mapping[str, tuple[NDArray, dict]]):
    """The controller in the run: each sensor (its units), and per actuator the command and the
    servo deflection (deg, about the trim)."""
    plt = _pyplot()
    t = datasets["time_s"][0]
    y, ya = datasets["sensors"]
    fig, axs = plt.subplots(y.shape[1] + 1, 1, figsize=(8, 2.2 * (y.shape[1] + 1)),
                            sharex=True, layout="constrained")  # fmt: skip
    units = ya["units"] if isinstance(ya["units"], list) else [ya["units"]] * y.shape[1]
    for ax, col, name, unit in zip(axs, y.T, ya["names"], units, strict=False):
        ax.plot(t, col)
        ax.set_ylabel(f"{name} ({unit})")
    c, ca = datasets["commands"]
    d = datasets["deflections"][0]
    for j, name in enumerate(ca["names"]):
        axs[-1].plot(t, np.degrees(c[:, j]), "--", label=f"command {name}")
        axs[-1].plot(t, np.degrees(d[:, j]), label=f"deflection {name}")
    axs[-1].set_ylabel("deg about trim")
    axs[-1].set_xlabel("t (s)")
    axs[-1].legend(fontsize="small")
    fig.suptitle("Controller in the loop: sensors, commands and servo deflections")
    return fig


def write_checkpoint(
    path: str | os.PathLike,
    arrays: Mapping[str, NDArray],
    rows: Sequence[dict],
    parameters: dict,
    failed_step: int | None = None,
    residuals: Sequence[float] = (),
    records: Mapping[str, tuple] | None = None,
) -> Path:
    """Write the checkpoint atomically (module docstring); returns its path. ``records`` the
    history layout (default: the keys of the rows but "monitors", scalar or vector)."""
    if records is None:
        records = {k: np.shape(v) for k, v in (rows[0] if rows else {}).items() if k != "monitors"}
    target = Path(path)
    monitors = list(rows[0]["monitors"]) if rows else []
    with atomic_path(target) as tmp:  # a plain file's permissions, not mkstemp's 0600
        with h5py.File(tmp, "w") as f:
            f.attrs["format"] = CHECKPOINT_FORMAT
            f.attrs["version"] = CHECKPOINT_VERSION
            f.attrs["parameters"] = json.dumps(parameters)
            f.attrs["step"] = int(arrays["k"])
            if failed_step is not None:
                f.attrs["failed_step"] = int(failed_step)
            f.create_dataset("residual_history", data=np.asarray(residuals, float))
            st = f.create_group("state")
            for name, a in arrays.items():
                st.create_dataset(name, data=np.asarray(a))
            h = f.create_group("history")
            for name, a in _columns(rows, records, monitors).items():
                h.create_dataset(name, data=a)
            f.attrs["complete"] = True
    return target


def read_checkpoint(path: str | os.PathLike, records: Mapping[str, tuple] | None = None) -> dict:
    """{"arrays", "rows", "parameters", "step", "failed_step", "residual_history"}; ``records``
    the history layout (default: every record the file holds). A checkpoint of an earlier
    format version is mapped onto today's, or refused in one line (io.legacy)."""
    note_read(path)
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise CaseError("checkpoint", str(path), f"a readable checkpoint file ({exc})") from None
    with f:
        if f.attrs.get("format") != CHECKPOINT_FORMAT or not f.attrs.get("complete", False):
            raise CaseError("checkpoint", str(path), "a complete flexwing checkpoint file")
        version = checkpoint_version(f.attrs, f["state"])
        names = _record_names(f["history"], records)
        if version != CHECKPOINT_VERSION:  # records added since are filled in by the upgrade
            names = [k for k in names if k in f["history"]]
        arrays, rows = upgrade_checkpoint(
            path, version, {name: ds[()] for name, ds in f["state"].items()},
            _rows(f["history"], names),
        )  # fmt: skip
        return {
            "arrays": arrays,
            "rows": rows,
            "parameters": json.loads(f.attrs["parameters"]),
            "step": int(f.attrs["step"]),
            "failed_step": int(f.attrs["failed_step"]) if "failed_step" in f.attrs else None,
            "residual_history": f["residual_history"][()].tolist(),
        }


def _record_names(group: h5py.Group, records: Mapping[str, tuple] | None) -> list[str]:
    """The history records to read: ``records``, else every dataset of the group."""
    if records is not None:
        return list(records)
    return [k for k, v in group.items() if isinstance(v, h5py.Dataset)]


def check_parameters(saved: dict, now: dict) -> None:
    """A resumed run must have the checkpoint's physics and step (a key the checkpoint lacks,
    written by an older flexwing, is not compared); a changed named parameter is reported by
    its name, the case's digest (``model``) only when none is."""
    for key, value in sorted(now.items(), key=lambda kv: kv[0] == "model"):
        if key in saved and saved[key] != value:
            if key == "model":
                raise CaseError("resume: the case", f"physics digest {value}",
                                f"the checkpoint's {saved[key]} (its structure, surfaces, loads "
                                "or control histories changed since: --overwrite to start "
                                "again)")  # fmt: skip
            raise CaseError(f"resume: {key}", value, f"the checkpoint's value {saved[key]!r}")


# ---------------------------------------------------------------------------------------------
# figures and ParaView series


def plot_histories(history, directory: str | os.PathLike, names: Mapping[str, str] | None = None):
    """PNG figures of the monitored displacements and (an aeroelastic run) CL and root loads
    against time: displacements.png, loads.png."""
    return _save_figures(history_figures(history, names), directory)


def history_figures(history, names: Mapping[str, str] | None = None) -> dict:
    """The figures of ``plot_histories`` by file stem: "displacements" (the monitors, structural
    or aeroelastic run) and "loads" (CL and root loads, a run with aerodynamics)."""
    plt = _pyplot()
    names = dict(names or {})
    t = history.time_s
    monitors = getattr(history, "monitors", None) or history.displacements
    figs = {}
    fig, ax = plt.subplots(figsize=(7, 4))
    for m, u in monitors.items():
        ax.plot(t, u[:, 2], label=f"{names.get(m, m)} z")
    ax.set(xlabel="t (s)", ylabel="displacement (m)", title="Monitored displacements")
    ax.legend()
    ax.grid(alpha=0.3)
    plain_numbers([ax])
    figs["displacements"] = fig
    if getattr(history, "CL", None) is None:
        return figs
    fig, axs = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    axs[0].plot(t, history.CL)
    axs[0].set(ylabel="CL (-)")
    labels = {2: "shear N3 (N)", 3: "torsion M1 (N m)", 4: "bending M2 (N m)"}
    for j, lab in labels.items():
        axs[1].plot(t, history.root_loads_B[:, j], label=lab)
    axs[1].set(xlabel="t (s)", ylabel="root element loads, frame B (N, N m)")
    axs[1].legend()
    for a in axs:
        a.grid(alpha=0.3)
    plain_numbers(axs)
    figs["loads"] = fig
    return figs


def _pyplot():
    """matplotlib.pyplot on the Agg backend (files only: headless, in threads)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save_figures(figs: Mapping, directory: str | os.PathLike) -> list[Path]:
    """Save each figure as DIRECTORY/<stem>.png (120 dpi) and close it."""
    import matplotlib.pyplot as plt

    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    files = []
    for stem, fig in figs.items():
        files.append(out / f"{stem}.png")
        fig.savefig(files[-1], dpi=120, bbox_inches="tight")
        note_written(files[-1])
        plt.close(fig)
    return files


def plain_numbers(axes) -> None:
    """Tick labels as plain numbers on every axis: no offset or factor notation (an airspeed
    of 30.00001 m/s reads as such, not as 1e-5 + 3.0e1)."""
    from matplotlib.ticker import ScalarFormatter

    for ax in axes:
        for axis in (ax.xaxis, ax.yaxis):
            fmt = ScalarFormatter(useOffset=False)
            fmt.set_scientific(False)
            axis.set_major_formatter(fmt)


def flight_reference(result) -> tuple[str, NDArray, float]:
    """The state the free-flight plots are drawn against: the trim (a trimmed start) or the
    release (an untrimmed one), both the state at t = 0: (name, Euler angles (deg), airspeed)."""
    name = "trim" if result.trim_values else "release"
    return name, np.asarray(result.euler_deg[0], float), float(result.airspeed[0])


def plot_flight_states(result, directory: str | os.PathLike) -> list[Path]:
    """PNG figure of a free flight (``flight_states_figure``): flight_states.png."""
    return _save_figures({"flight_states": flight_states_figure(result)}, directory)


def flight_states_figure(result):
    """A free flight as deviations from trim (or from the release state): altitude, Euler
    angles, airspeed and body rates, the reference values in the title."""
    plt = _pyplot()
    t = result.time_s
    ref, euler0, speed0 = flight_reference(result)
    fig, axs = plt.subplots(2, 2, figsize=(10, 6), sharex=True, layout="constrained")
    fig.suptitle(f"Deviation from {ref}: pitch_{ref} = {euler0[1]:.4f} deg, "
                 f"airspeed_{ref} = {speed0:.4f} m/s")  # fmt: skip
    axs[0, 0].plot(t, result.altitude_m)
    axs[0, 0].set(ylabel=f"altitude - altitude_{ref} (m)")
    for j, lab in enumerate(("roll", "pitch", "yaw")):
        axs[0, 1].plot(t, result.euler_deg[:, j] - euler0[j], label=f"{lab} - {lab}_{ref}")
    axs[0, 1].set(ylabel=f"Euler angles - {ref} (deg)")
    axs[0, 1].legend()
    axs[1, 0].plot(t, result.airspeed - speed0)
    axs[1, 0].set(xlabel="t (s)", ylabel=f"airspeed - airspeed_{ref} (m/s)")
    for j, lab in enumerate(("p", "q", "r")):
        axs[1, 1].plot(t, np.degrees(result.beta[:, 3 + j]), label=lab)
    axs[1, 1].set(xlabel="t (s)", ylabel=f"body rates in A (deg/s; {ref}: 0)")
    axs[1, 1].legend()
    for a in axs.ravel():
        a.grid(alpha=0.3)
    plain_numbers(axs.ravel())
    return fig


class VTKSeries:
    """Structure, lattice and wake per written step (.vtu via meshio; a structural run, no
    UVLM state, the structure only) and a .pvd index whose parts 0, 1, 2 are the structure,
    the lattices and the wakes. The index lists the frames this series wrote; a resumed run
    (its first step offered is not 0) continues the earlier index's frames before that step."""

    KINDS = ("structure", "lattice", "wake")

    def __init__(self, directory: str | os.PathLike, structure, dt: float, every: int = 1):
        self.dir = Path(directory)
        self.dir.mkdir(parents=True, exist_ok=True)
        self.structure = structure
        self.dt = float(dt)
        self.every = max(1, int(every))
        self._pending = None  # the last step offered and not written: the final state at close
        self._first: int | None = None  # the first step offered: > 0 on a resumed run
        self._frames: list[int] = []  # the steps this series wrote

    def write(self, k: int, t: float, state, uv) -> None:
        """Write step k (every ``every``-th step) of the beam ``state`` and UVLM state ``uv``;
        the last step offered is written by :meth:`close` whatever its index."""
        if self._first is None:
            self._first = k
        self._pending = None if k % self.every == 0 else (k, t, state, uv)
        if self._pending is None:
            self._frame(k, state, uv)
            self._frames.append(k)

    def _frame(self, k: int, state, uv) -> None:
        """The .vtu files of step k (the lattices and the wakes: io.vtk.write_lattice_vtu)."""
        from flexwing.io.vtk import write_lattice_vtu, write_structure_vtu

        write_structure_vtu(self.dir / f"structure_{k:06d}.vtu", self.structure, state)
        if uv is None:
            return
        offsets = np.cumsum([0] + [g.n_rings for g in uv.grids])
        gammas = [uv.gamma[offsets[j] : offsets[j + 1]] for j in range(len(uv.grids))]
        write_lattice_vtu(self.dir / f"lattice_{k:06d}.vtu", [g.zeta_A for g in uv.grids],
                          gamma=gammas)  # fmt: skip
        write_lattice_vtu(self.dir / f"wake_{k:06d}.vtu", [w.zeta_A for w in uv.wakes],
                          gamma=[w.gamma for w in uv.wakes])  # fmt: skip

    def close(self, name: str = "simulation.pvd") -> Path:
        """Write the final state's frame (when its step is not a multiple of ``every``) and
        the .pvd index of this series' frames, after the earlier ones of a resumed run."""
        from flexwing.io.vtk import write_pvd

        if self._pending is not None:
            k, _, state, uv = self._pending
            self._frame(k, state, uv)
            self._frames.append(k)
            self._pending = None
        own = [
            (k * self.dt, f.name, part)
            for part, kind in enumerate(self.KINDS)
            for k in self._frames
            if (f := self.dir / f"{kind}_{k:06d}.vtu").is_file()
        ]
        earlier = self._earlier_frames(self.dir / name) if self._first else []
        return write_pvd(self.dir / name, sorted(earlier + own, key=lambda e: (e[2], e[0])))

    def _earlier_frames(self, pvd: Path) -> list[tuple[float, str, int]]:
        """The frames before this resumed run's first step: the earlier index's (or, an
        interrupted run having written none, the directory's), registered as this run's."""
        if pvd.is_file():
            import xml.etree.ElementTree as ET

            listed = [
                (float(d.get("timestep", "nan")), d.get("file", ""), int(d.get("part", "0")))
                for d in ET.parse(pvd).getroot().iter("DataSet")
            ]
        else:
            listed = [
                (_frame_step(f.name) * self.dt, f.name, part)
                for part, kind in enumerate(self.KINDS)
                for f in sorted(self.dir.glob(f"{kind}_[0-9]*.vtu"))
            ]
        kept = [
            e for e in listed if _frame_step(e[1]) < self._first and (self.dir / e[1]).is_file()
        ]
        for _, file, _ in kept:
            note_written(self.dir / file)
        return kept


def _frame_step(name: str) -> int:
    """The step k of a frame file ``<kind>_<k>.vtu`` (-1 for another name)."""
    tail = Path(name).stem.rsplit("_", 1)[-1]
    return int(tail) if tail.isdigit() else -1
