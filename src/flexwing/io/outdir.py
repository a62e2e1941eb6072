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
  it lists the folder's entries the run found and did not take over (``kept``: the user's
  files) and, at the end, the entries the run wrote (``files``: names in DIR, a folder as
  ``vtk/``), found as the entries beside ``kept`` (whatever wrote them: h5py, matplotlib, VTK);
- ``overwrite`` replaces exactly the earlier run's entries: those its record lists (a record
  of a run that ended without its list: every entry but its ``kept``). They are moved aside
  (a rename into the hidden ``DIR/.flexwing-replaced``, so a symlink is moved, never followed)
  when the claim is taken, put back if the new run fails before writing anything, and
  deleted once it has written. A file no record lists (the user's, or a record of an older
  flexwing without the list) is never deleted: it is kept and named in the notice on stderr.
  A sweep's ``--overwrite`` keeps its own logic (sweep.py: its stored points);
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
import shutil
import sys
import time
from collections.abc import Callable, Iterator
from functools import wraps
from pathlib import Path

from flexwing.errors import CaseError, FlexwingError
from flexwing.io.atomic import atomic_write_json

LOCK_NAME = ".flexwing.lock"
MARKER_NAME = ".flexwing-run.json"
REPLACED_NAME = ".flexwing-replaced"  # the earlier run's entries, moved aside by --overwrite
_OWN = {LOCK_NAME, MARKER_NAME, REPLACED_NAME}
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


def _entries(d: Path) -> dict[str, str]:
    """The run-visible entries of folder ``d``: name -> record entry (a folder as ``name/``)."""
    return {n: f"{n}/" if (d / n).is_dir() and not (d / n).is_symlink() else n
            for n in sorted(_results_in(d))}  # fmt: skip


def _name(entry: object) -> str | None:
    """The name in DIR of a record's entry; None for anything but a plain visible name (a
    path with a separator, ``..``, a hidden name): a record never reaches outside DIR."""
    if not isinstance(entry, str):
        return None
    name = entry[:-1] if entry.endswith("/") else entry
    ok = name and name == os.path.basename(name) and "\\" not in name and name[0] != "."
    return name if ok else None


def _names(entries: object) -> set[str]:
    """The plain names of a record's list of entries (module docstring)."""
    return {n for n in map(_name, entries if isinstance(entries, list) else []) if n}


def _earlier_run(d: Path, marker: dict | None) -> tuple[list[str], list[str], str]:
    """The entries of ``d`` the recorded run wrote, the entries it did not (kept), and why
    they are kept: its ``files``, else (a run that ended without its list) all but its
    ``kept``; none with no record, or an older flexwing's record without either list."""
    present = _entries(d)
    if marker is not None and isinstance(marker.get("files"), list):
        ran = _names(marker["files"])
    elif marker is not None and isinstance(marker.get("kept"), list):
        ran = set(present) - _names(marker["kept"])
    else:
        why = "no flexwing run recorded them" if marker is None else (
            "the record of an older flexwing does not list its files")  # fmt: skip
        return [], list(present.values()), why
    earlier = [e for n, e in present.items() if n in ran]
    return earlier, [e for n, e in present.items() if n not in ran], "flexwing did not write them"


def _some(entries: list[str], at_most: int = 8) -> str:
    """``a, b, c`` (the first ``at_most``, then how many more)."""
    more = len(entries) - at_most
    return ", ".join(entries[:at_most]) + (f" and {more} more" if more > 0 else "")


def _count(entries: list[str]) -> str:
    """``1 entry is`` / ``3 entries are``."""
    return "1 entry is" if len(entries) == 1 else f"{len(entries)} entries are"


def _notice(d: Path, text: str) -> None:
    """One line on stderr about the folder (what --overwrite removes, keeps, puts back)."""
    print(f"flexwing: --out {d}: {text}", file=sys.stderr)


def _move_aside(d: Path, marker: dict, earlier: list[str], record: dict) -> None:
    """Rename the earlier run's entries into the hidden folder REPLACED_NAME (a rename moves a
    symlink itself, never what it points to), its record copied there before the new
    ``record`` takes its place: at each step the folder's records say what is where."""
    aside = d / REPLACED_NAME
    aside.mkdir()
    atomic_write_json(aside / MARKER_NAME, marker)
    atomic_write_json(d / MARKER_NAME, record)
    for entry in earlier:
        os.rename(d / _name(entry), aside / _name(entry))


def _put_back(d: Path) -> None:
    """Undo ``_move_aside``: the entries the new run did not write again, then the record."""
    aside = d / REPLACED_NAME
    for p in aside.iterdir():
        if p.name != MARKER_NAME and not os.path.lexists(d / p.name):
            os.rename(p, d / p.name)
    if (aside / MARKER_NAME).exists():
        os.replace(aside / MARKER_NAME, d / MARKER_NAME)
    _drop_aside(d)


def _drop_aside(d: Path) -> None:
    """Delete the moved-aside earlier run (shutil.rmtree unlinks symlinks, never follows)."""
    aside = d / REPLACED_NAME
    with contextlib.suppress(FileNotFoundError):
        if aside.is_symlink() or not aside.is_dir():
            aside.unlink()
        else:
            shutil.rmtree(aside)


def _wrote(d: Path, record: dict) -> bool:
    """Whether the run recorded in ``record`` wrote an entry of ``d``: one beside its
    ``kept``, but not one of the entries it was moving aside that is still to move."""
    aside = d / REPLACED_NAME
    pending = {n for n in _names(record.get("replaced")) if not os.path.lexists(aside / n)}
    return bool(set(_entries(d)) - _names(record.get("kept")) - pending)


def _recover(d: Path) -> None:
    """After a run killed while it replaced an earlier one (REPLACED_NAME is still there):
    the earlier run is put back if the killed run wrote nothing, else deleted."""
    if not os.path.lexists(d / REPLACED_NAME):
        return
    if _wrote(d, read_marker(d) or {}) or not (d / REPLACED_NAME / MARKER_NAME).exists():
        _drop_aside(d)
    else:
        _put_back(d)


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
        f"files no flexwing run recorded ({_some(sorted(others), 4)}), which flexwing never deletes"
        if marker is None
        else f"a {status} '{marker.get('command', '?')}' run"
    )
    beside = (f"pass --overwrite to write this '{command}' run beside them, or choose another "
              "(new or empty) --out")  # fmt: skip
    ways = {
        None: "pass --overwrite to replace it, --resume to continue it (where the command "
        "can), or choose another --out",
        True: f"pass --resume to continue it, --overwrite to start '{command}' again, or "
        "choose another --out",
        False: f"pass --overwrite to replace it with this '{command}' run, or choose "
        "another (new or empty) --out",
    }
    way = beside if marker is None else ways[can_resume]
    raise CaseError("--out", str(d), f"an empty or new folder: it holds {what}; {way}")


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
        _recover(d)
        _refuse_existing(d, command, overwrite, resume, can_resume)
        earlier_marker = read_marker(d)
        earlier, kept, why = _earlier_run(d, earlier_marker)
        replaces = overwrite and not resume and command != "sweep"  # sweep.py: its points
        record = {"command": command, "status": "running", "pid": os.getpid(),
                  "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "kept": kept,
                  "replaced": earlier if replaces else []}  # fmt: skip
        try:
            if replaces and earlier:
                _move_aside(d, earlier_marker, earlier, record)
            else:
                atomic_write_json(d / MARKER_NAME, record)
        except OSError as exc:
            with contextlib.suppress(OSError):
                if os.path.lexists(d / REPLACED_NAME):
                    _put_back(d)
                elif earlier_marker is None:  # (an earlier record stays: the write is atomic)
                    _remove_created(d, created)
            raise _output_error(d, exc) from None
        if replaces and (earlier or kept):
            _replacing_notice(d, earlier_marker, earlier, kept, why)
        _HELD.add(key)
        try:
            yield d
        except BaseException as exc:
            _failed(d, record, exc, created=created)
            if isinstance(exc, OSError) and not isinstance(exc, FlexwingError):
                raise _output_error(d, exc) from None
            raise
        finally:
            _HELD.discard(key)
        _drop_aside(d)
        record.update(status="finished", finished=time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                      files=_written(d, record))  # fmt: skip
        try:
            atomic_write_json(d / MARKER_NAME, record)
        except OSError as exc:
            raise _output_error(d, exc) from None
    finally:
        _LOCKS.discard(fh)
        fcntl.flock(fh.fileno(), fcntl.LOCK_UN)  # also for a forked child's copy of the fd
        fh.close()


def _replacing_notice(
    d: Path, marker: dict | None, earlier: list[str], kept: list[str], why: str
) -> None:
    """Say what --overwrite removes (the earlier run's entries) and keeps (the others)."""
    parts = []
    if earlier:
        status = marker.get("status", "?")
        status = "interrupted" if status == "running" else status
        parts.append(f"this run replaces the {status} '{marker.get('command', '?')}' run: "
                     f"its {_count(earlier)} removed ({_some(earlier)})")  # fmt: skip
    if kept:
        parts.append(f"{_count(kept)} kept, as {why} ({_some(kept)})")
    _notice(d, "; ".join(parts))


def _written(d: Path, record: dict) -> list[str]:
    """The entries of ``d`` the run wrote: all beside those it found and kept."""
    kept = _names(record.get("kept"))
    return [e for n, e in _entries(d).items() if n not in kept]


def _failed(d: Path, record: dict, exc: BaseException, created: list[Path]) -> None:
    """Mark a failed run with what it wrote; one that wrote nothing leaves the place as it was
    found (an earlier run it was replacing is put back)."""
    if not _wrote(d, record):
        if os.path.lexists(d / REPLACED_NAME):
            with contextlib.suppress(OSError):
                _put_back(d)
            _notice(d, "this run wrote nothing: the earlier run is put back")
        else:
            _remove_created(d, created)
        return
    _drop_aside(d)
    record.update(status="failed", error=f"{type(exc).__name__}: {exc}"[:500],
                  files=_written(d, record))  # fmt: skip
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
