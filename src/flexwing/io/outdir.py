"""An output folder claimed by one run before any work: checked, locked, never overwritten unasked.

``claim_out_dir(out, command, overwrite=..., resume=...)`` is entered before the computation:

- the path must be, or be creatable as, a writable directory (an existing file, ``/proc/x`` or a
  read-only place is refused at once, naming ``--out``);
- an exclusive lock (``fcntl.flock`` on ``DIR/.flexwing.lock``) is taken: a second run into the
  same folder is refused while the first holds it, and nothing of the first run is touched;
- a folder that already holds a run (its ``DIR/.flexwing-run.json`` marker, or result files of an
  older version) is refused unless ``overwrite`` (start again) or ``resume`` (continue it) is
  given, with the way out in the message;
- the marker records the command and its status: "running", then "finished" or "failed";
- a run that fails before writing anything leaves the place as it found it (a folder it created
  is removed again), so a typo is not a "run" that a later one must ``--overwrite``;
- an OSError while the folder is held (disk full, quota, a file removed under the run) ends in
  one line naming the file, saying the result was not saved (``OutputError``, exit status 2);
- a claim is re-entrant within one process: a function that claims its folder may be called
  by a command that already claimed it.

Every ``--out`` of flexwing is a folder (never a file): the claim covers everything written in
it, sub-folders included (``flutter --overlay`` writes each case in ``DIR/NAME_V``).
"""

from __future__ import annotations

import contextlib
import fcntl
import inspect
import json
import os
import time
from collections.abc import Callable, Iterator
from functools import wraps
from pathlib import Path

from flexwing.errors import CaseError, FlexwingError
from flexwing.io.atomic import atomic_write_json

LOCK_NAME = ".flexwing.lock"
MARKER_NAME = ".flexwing-run.json"
_OWN = {LOCK_NAME, MARKER_NAME}
_HELD: set[Path] = set()  # folders this process has claimed (a claim is re-entrant)
_LOCKS: set = set()  # the open lock files of the folders this process holds


def _close_locks_in_child() -> None:
    """A forked child (a process pool's worker) closes its copies of the held folders' lock
    files: closing, not unlocking (the parent's lock stays), so a worker outliving a killed
    parent does not keep the folder locked."""
    for fh in list(_LOCKS):
        fh.close()
    _LOCKS.clear()


os.register_at_fork(after_in_child=_close_locks_in_child)


class OutputError(FlexwingError, OSError):
    """A result could not be written into the claimed --out folder (disk full, ...)."""


def read_marker(out: str | Path) -> dict | None:
    """The run marker of folder ``out`` (None if there is none or it cannot be read)."""
    try:
        return json.loads((Path(out) / MARKER_NAME).read_text())
    except (OSError, ValueError):
        return None


def _prepare(d: Path) -> list[Path]:
    """The folder exists (created if needed) and is writable, or a CaseError naming --out;
    returns the folders created for it, deepest first."""
    if d.exists() and not d.is_dir():
        raise CaseError("--out", str(d), "a directory (this path is an existing file)")
    created = [p for p in (d, *d.parents) if not p.exists()]
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CaseError(
            "--out", str(d), f"a directory that can be created ({exc.strerror})"
        ) from None
    if not os.access(d, os.W_OK | os.X_OK):
        _remove_created(d, created)
        raise CaseError("--out", str(d), "a directory this user can write to")
    return created


def _results_in(d: Path) -> list[str]:
    """Names in folder ``d`` that a run wrote (not the lock, the marker or hidden files)."""
    return [p.name for p in d.iterdir() if p.name not in _OWN and not p.name.startswith(".")]


def _remove_created(d: Path, created: list[Path]) -> None:
    """Undo a claim that wrote nothing: its marker, and the folders it created if empty."""
    with contextlib.suppress(OSError):
        (d / MARKER_NAME).unlink(missing_ok=True)
        if created:
            (d / LOCK_NAME).unlink(missing_ok=True)
        for p in created:
            p.rmdir()


def _refuse_existing(
    d: Path, command: str, overwrite: bool, resume: bool, can_resume: bool | None
) -> None:
    """A folder holding a run is refused unless the user said what to do with it; the message
    says how to go on: --resume (a command that can), --overwrite, or another --out."""
    if overwrite or resume:
        return
    marker = read_marker(d)
    others = _results_in(d)
    if not others and (marker is None or marker.get("status") != "finished"):
        return
    status = (marker or {}).get("status", "unknown")
    status = "interrupted" if status == "running" else status  # we hold the lock: it is not
    what = (
        "files no flexwing run recorded"
        if marker is None
        else f"a {status} '{marker.get('command', '?')}' run"
    )
    stay = "its files of other names stay: delete the folder for a clean one"  # nothing deleted
    ways = {
        None: f"pass --overwrite to write over it ({stay}), --resume to continue it (where the "
        "command can), or choose another --out",
        True: f"pass --resume to continue it, --overwrite to start '{command}' again ({stay}), "
        "or choose another --out",
        False: f"pass --overwrite to write this '{command}' run over it ({stay}), or choose "
        "another (new or empty) --out",
    }
    raise CaseError("--out", str(d), f"an empty or new folder: it holds {what}; {ways[can_resume]}")


def _output_error(d: Path, exc: OSError) -> OutputError:
    """One line for a write that failed in the claimed folder: the file, the cause."""
    path = exc.filename or d
    cause = exc.strerror or str(exc)
    return OutputError(f"--out {d}: writing {path} failed ({cause}); the result was not saved")


@contextlib.contextmanager
def claim_out_dir(
    out: str | Path | None,
    command: str,
    *,
    overwrite: bool = False,
    resume: bool = False,
    can_resume: bool | None = None,
) -> Iterator[Path | None]:
    """Check, lock and mark the output folder ``out`` for one run of ``command`` (module
    docstring); yields the folder (None when ``out`` is None, and nothing is checked).
    ``can_resume``: whether the refusal of a finished run offers --resume (None: "where the
    command can")."""
    if out is None:
        yield None
        return
    d = Path(out)
    if d.is_dir() and d.resolve() in _HELD:
        yield d  # claimed by this process already (the outer claim marks and unlocks)
        return
    created = _prepare(d)
    try:
        fh = open(d / LOCK_NAME, "a+")  # noqa: SIM115 (held for the whole run)
    except OSError as exc:
        _remove_created(d, created)
        raise CaseError(
            "--out", str(d), f"a directory this user can write to ({exc.strerror})"
        ) from None
    key = d.resolve()
    _LOCKS.add(fh)
    try:
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = read_marker(d) or {}
            raise CaseError(
                "--out",
                str(d),
                "a folder no other run is writing to: a "
                f"'{holder.get('command', 'flexwing')}' run (pid {holder.get('pid', '?')}) "
                "holds it; wait for it to finish or choose another --out",
            ) from None
        _refuse_existing(d, command, overwrite, resume, can_resume)
        had_results = bool(_results_in(d))
        record = {"command": command, "status": "running", "pid": os.getpid(),
                  "started": time.strftime("%Y-%m-%dT%H:%M:%S%z")}  # fmt: skip
        try:
            atomic_write_json(d / MARKER_NAME, record)
        except OSError as exc:
            _remove_created(d, created)
            raise _output_error(d, exc) from None
        _HELD.add(key)
        try:
            yield d
        except BaseException as exc:
            _failed(d, record, exc, wrote=had_results or bool(_results_in(d)), created=created)
            if isinstance(exc, OSError) and not isinstance(exc, FlexwingError):
                raise _output_error(d, exc) from None
            raise
        finally:
            _HELD.discard(key)
        record.update(status="finished", finished=time.strftime("%Y-%m-%dT%H:%M:%S%z"))
        try:
            atomic_write_json(d / MARKER_NAME, record)
        except OSError as exc:
            raise _output_error(d, exc) from None
    finally:
        _LOCKS.discard(fh)
        fcntl.flock(fh.fileno(), fcntl.LOCK_UN)  # also for a forked child's copy of the fd
        fh.close()


def _failed(d: Path, record: dict, exc: BaseException, wrote: bool, created: list[Path]) -> None:
    """Mark a failed run; one that wrote nothing leaves the place as it was found."""
    if not wrote:
        _remove_created(d, created)
        return
    record.update(status="failed", error=f"{type(exc).__name__}: {exc}"[:500])
    with contextlib.suppress(OSError):
        atomic_write_json(d / MARKER_NAME, record)


def claims_out_dir(
    command: str, *, out: str = "out", can_resume: bool | None = None
) -> Callable[[Callable], Callable]:
    """Decorator: the function runs inside ``claim_out_dir`` of its argument ``out`` (its
    ``resume`` argument, if any, is passed on); it gains the keyword ``overwrite``."""

    def decorate(fn: Callable) -> Callable:
        signature = inspect.signature(fn)

        @wraps(fn)
        def run(*args, overwrite: bool = False, **kwargs):
            given = signature.bind_partial(*args, **kwargs).arguments
            with claim_out_dir(
                given.get(out), command, overwrite=overwrite,
                resume=bool(given.get("resume", False)), can_resume=can_resume,
            ):  # fmt: skip
                return fn(*args, **kwargs)

        return run

    return decorate
