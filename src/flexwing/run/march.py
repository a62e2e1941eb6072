"""The march of a time-stepping run: step, record, stream, checkpoint, resume, progress.

A run is a marching state ``m`` (with ``.k``, ``.state`` and ``.uv``), a ``step(m)`` that
advances it by one step and a ``record`` of one history row per step. ``march`` streams the
rows to HDF5 (``io.history.HistoryWriter``), writes atomic checkpoints every few steps and at
the end, and on a failed step (``StepFailed``) saves the last good state before raising. The
structural runs (``structure.body_frame``) and the coupled aeroelastic runs
(``coupling.dynamic``) are both marches of this kind.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from flexwing.errors import CaseError
from flexwing.progress import progress_bar


class StepFailed(Exception):
    """A step failed: why, and the residual history (sub-iterations, Newton)."""

    def __init__(self, why: str, history: list[float]):
        super().__init__(why)
        self.why = why
        self.history = history


def step_count(t_end: float, dt: float) -> int:
    """Steps of dt to reach t_end: round(t_end / dt) when that lands on t_end, else the next."""
    n = int(round(t_end / dt))
    if n < 1 or abs(n * dt - t_end) > 1e-9 * max(t_end, 1.0):
        n = max(1, int(np.ceil(t_end / dt - 1e-9)))
    return n


def landing_times(t_end: float, dt: float) -> tuple[int, Callable[[int], float]]:
    """(n, t_k) of a run that lands on t_end: steps of dt, the last shortened to t_end - (n - 1)
    dt when dt does not divide t_end (t_k = k dt for k < n, t_n = t_end; n = step_count). For
    the structural Newmark step, whose size is a parameter of each step."""
    n = step_count(t_end, dt)
    t_last = n * dt if abs(n * dt - t_end) <= 1e-9 * max(t_end, 1.0) else float(t_end)
    return n, lambda k: t_last if k == n else k * dt


def checkpoint_file(
    out_h5: str | Path | None, checkpoint_path: str | Path | None, resume: bool
) -> Path | None:
    """The checkpoint of a run: ``checkpoint_path``, else ``<out_h5>.checkpoint.h5``; a resume
    needs it to exist."""
    ckpt = Path(checkpoint_path) if checkpoint_path is not None else None
    if ckpt is None and out_h5 is not None:
        ckpt = Path(str(out_h5) + ".checkpoint.h5")
    if resume and (ckpt is None or not ckpt.exists()):
        raise CaseError("resume", str(ckpt), "an existing checkpoint file (run without resume)")
    return ckpt


def resume_point(out_h5, checkpoint_path, resume: bool, records: Mapping[str, tuple], dt):
    """The run's checkpoint file, what it holds when resuming (else None) and the step (``dt``,
    default the checkpoint's): the set-up of the structural and the coupled runs."""
    from flexwing.io import history as hio

    ckpt = checkpoint_file(out_h5, checkpoint_path, resume)
    saved = hio.read_checkpoint(ckpt, records) if resume else None
    if dt is None and saved is not None:
        dt = saved["parameters"]["dt_s"]
    return ckpt, saved, dt


@dataclass(frozen=True)
class MarchFiles:
    """Where and how often a march writes: the streamed history (``out_h5``), its checkpoint
    (``checkpoint``), their record layout and run parameters."""

    out_h5: Path | str | None
    checkpoint: Path | None
    records: Mapping[str, tuple]
    parameters: dict
    checkpoint_every: int = 100
    flush_every: int = 10


def time_bar(show: bool, total: float, start: float, label: str = "aeroelastic"):
    """The bar of a march on stderr in simulated time with ETA (``show``), or nothing."""
    return progress_bar(show, label, total, "{task.description}", "bar",
                        "t = {task.completed:.4f} / {task.total:.4f} s", "ETA", "remaining",
                        done=start)  # fmt: skip


def march(m, n_steps: int, dt: float, step, record, arrays, rows: list, monitors, files,
          failure, on_step=None, progress: bool = False, label: str = "aeroelastic"):  # fmt: skip
    """March ``m`` (with .k, .state, .uv) to step ``n_steps``: ``step(m) -> (new, loads, sub,
    res, newton)``, ``record(m, loads, sub, res, newton)`` one history row (appended to
    ``rows``), ``arrays(m)`` the checkpoint state. Rows stream to the history file, checkpoints
    are written atomically every ``files.checkpoint_every`` steps and at the end; a failed step
    (``StepFailed``) saves the last good state and raises ``failure(m, fail, where)``. Ctrl-C
    stops the march between two steps, with a checkpoint of the last one (``interrupt``); in
    the last step the run ends whole (history and final checkpoint), then KeyboardInterrupt
    (as a sweep keeps its last point and raises: the stop is reported, the work kept); in a
    sweep's point (an enclosing ``sigint_flag``) it returns, and the sweep stops after it.
    Dense work runs on one BLAS thread (small solves: faster, and far faster shared)."""
    from flexwing.interrupt import sigint_flag
    from flexwing.io import history as hio
    from flexwing.threads import blas_threads

    f = files
    writer = None
    if f.out_h5 is not None:
        writer = hio.HistoryWriter(f.out_h5, f.records, monitors, f.parameters, rows)

    def checkpoint(m, **failed):
        return hio.write_checkpoint(
            f.checkpoint, arrays(m), rows, f.parameters, records=f.records, **failed
        )

    bar = time_bar(progress, n_steps * dt, m.k * dt, label)
    with blas_threads(1), sigint_flag() as stop, bar as advance:
        try:
            while m.k < n_steps:
                if stop.is_set():  # Ctrl-C: stop between steps, the state kept whole
                    if f.checkpoint is not None:
                        checkpoint(m)
                    raise KeyboardInterrupt(f"interrupted after step {m.k}")
                try:
                    new, loads, sub, res, newton = step(m)
                except StepFailed as fail:
                    where = None
                    if f.checkpoint is not None:
                        where = checkpoint(m, failed_step=m.k + 1, residuals=fail.history)
                    if writer is not None:
                        writer.flush()
                    raise failure(m, fail, where) from None
                m = new
                row = record(m, loads, sub, res, newton)
                rows.append(row)
                if writer is not None:
                    writer.append(row)
                    if m.k % f.flush_every == 0:
                        writer.flush()
                if f.checkpoint is not None and f.checkpoint_every > 0:
                    if m.k % f.checkpoint_every == 0:
                        checkpoint(m)
                if on_step is not None:
                    on_step(m.k, row.get("time_s", m.k * dt), m.state, m.uv)
                advance(completed=m.k * dt)
            if f.checkpoint is not None:
                checkpoint(m)
        finally:
            if writer is not None:
                writer.close()
        if stop.is_set() and not stop.outer:  # Ctrl-C in the last step: whole, yet stopped
            raise KeyboardInterrupt(f"interrupted in the last step, {m.k}: {_kept(f)}")
    return m


def _kept(f: MarchFiles) -> str:
    """What a march stopped in its last step leaves: its files, complete, or nothing."""
    if f.checkpoint is None:
        return "nothing is kept (no history or checkpoint file)"
    files = "the history and the checkpoint are" if f.out_h5 is not None else "the checkpoint is"
    return f"{files} complete (resume writes the rest)"
