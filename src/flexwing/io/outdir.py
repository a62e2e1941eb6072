"""An output folder claimed by one run before any work: checked, locked, never overwritten unasked.

``claim_out_dir(out, command, overwrite=..., resume=...)`` is entered before the computation:

- the path must be, or be creatable as, a writable directory (an existing file, ``/proc/x`` or a
  read-only place is refused at once, naming ``--out``);
- an exclusive lock (``fcntl.flock`` on ``DIR/.flexwing.lock``) is taken: a second run into the
  same folder is refused while the first holds it, and nothing of the first run is touched;
- a folder that already holds a run (its ``DIR/.flexwing-run.json`` marker, or result files of an
  older version) is refused unless ``overwrite`` (start again) or ``resume`` (continue it) is
  given, with the way out in the message; a refused claim touches nothing;
- the marker records the command and its status: "running", then "finished" or "failed", and
  the files the run wrote (``files``: paths relative to DIR, sub-folders included);
- a run that fails before writing anything leaves the place as it found it (a folder it created
  is removed again, an earlier run's record is left as it was), so a typo is not a "run" that a
  later one must ``--overwrite``;
- an OSError while the folder is held (disk full, quota, a file removed under the run) ends in
  one line naming the file, saying the result was not saved (``OutputError``, exit status 2);
- a claim is re-entrant within one process: a function that claims its folder may be called
  by a command that already claimed it.

Every ``--out`` of flexwing is a folder (never a file): the claim covers everything written in
it, sub-folders included (``flutter --overlay`` writes each case in ``DIR/NAME_V``).

Nothing is ever deleted. The files a run wrote are those flexwing's writers registered
(``flexwing.written.note_written``, called by flexwing's own writers: ``io.atomic``'s, the VTK
series, ``plot.style.save``, ``save_npz_mat``, the history's HDF5 and figures, control's csv)
inside DIR while the claim was held, and that exist at its end; each is recorded with its ``(size,
mtime_ns, inode)`` (``stats``). A file in a sub-folder that holds its own claim is that claim's,
not this one's. A registration outside a held folder does nothing. A file no writer registered is
no run's: never moved (the safe way for a writer that forgets to fail); those changed during the
run in DIR or in a folder the run wrote into (one listing of each at the end: the tree is never
walked, so ``--out ~`` does not read HOME's sub-folders) are recorded apart (``unlisted``) and
named by the next ``--overwrite``. Only when a run given ``overwrite`` *finishes*, the files the
earlier run listed that this one did not write again, and that still match their recorded stats,
are moved (``os.replace``) into ``DIR/replaced-<UTC time>/``, under their relative paths, and one
line on stderr says how many went where; the marker records the folder (``replaced``). A run that
fails or is interrupted moves nothing: the earlier run's files stay, and its list is kept in the
marker (``replacing``, with their stats and the command of the run that wrote them) for the next
``--overwrite``. Never moved, and named in one line: a file edited or replaced since the earlier
run wrote it (its stats differ: it is the user's now), a file this process read as an input
(``written.note_read``: a case, a controller, a checkpoint, even when read before the claim), a file
under a sub-folder that holds its own run marker (a nested claim, or a folder another run holds:
left to that folder's run). Never moved either: a file no run listed (the user's own, in DIR or in
a run's sub-folder; a run of a flexwing before the list), a path through a symbolic link, anything
in a ``__pycache__`` folder (the bytecode and numba caches when DIR holds a source tree or a venv),
anything that is not a regular file, DIR itself. A record without stats (an earlier flexwing's)
moves its listed files unchecked. Entries in DIR that this run did not write and cannot place (an
earlier record without a list, a killed run's: the entries directly in DIR, a folder by its name;
or an earlier run's ``unlisted``) are named in one line on stderr as not part of this run. A run
that ``resume``s continues the earlier one: its files stay the run's, and it moves nothing.
"""

from __future__ import annotations

import contextlib
import fcntl
import inspect
import json
import os
import stat
import sys
import time
from collections.abc import Callable, Iterable, Iterator
from functools import wraps
from pathlib import Path

from flexwing.errors import CaseError, FlexwingError
from flexwing.io.atomic import atomic_write_json, atomic_write_text
from flexwing.written import READ, REAL_FOLDERS, WATCHES, Watch, real_path

__all__ = ["claim_out_dir", "claims_out_dir", "read_marker"]

LOCK_NAME = ".flexwing.lock"
MARKER_NAME = ".flexwing-run.json"
REPLACED_PREFIX = "replaced-"  # DIR/replaced-<UTC time>/: an earlier run's files, moved aside
CACHE_FOLDER = "__pycache__"  # Python's and numba's caches (a venv or source tree in DIR): no run's
_OWN = {LOCK_NAME, MARKER_NAME}
_HELD: set[Path] = set()  # folders this process has claimed (a claim is re-entrant)
_LOCKS: set = set()  # the open lock files of the folders this process holds
_NAMED = 5  # files named in a line on stderr (then "and N more")

Stats = tuple[int, int, int]  # (size, mtime_ns, inode) of a listed file, as the run left it


def _close_locks_in_child() -> None:
    """A forked child (a process pool's worker) closes its copies of the held folders' lock
    files: closing, not unlocking (the parent's lock stays), so a worker outliving a killed
    parent does not keep the folder locked; it watches no folder (its writes are not noted)."""
    for fh in list(_LOCKS):
        fh.close()
    _LOCKS.clear()
    WATCHES.clear()


os.register_at_fork(after_in_child=_close_locks_in_child)


class OutputError(FlexwingError, OSError):
    """A result could not be written into the claimed --out folder (disk full, ...)."""


def read_marker(out: str | Path) -> dict | None:
    """The run marker of folder ``out`` (None if there is none or it cannot be read)."""
    try:
        marker = json.loads((Path(out) / MARKER_NAME).read_text())
    except (OSError, ValueError):
        return None
    return marker if isinstance(marker, dict) else None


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


def _replaced_folder(p: Path) -> bool:
    return p.name.startswith(REPLACED_PREFIX) and p.is_dir()


def _results_in(d: Path) -> list[str]:
    """Names in folder ``d`` that a run wrote (not the lock, the marker, hidden files or the
    folders of replaced runs)."""
    return [
        p.name
        for p in d.iterdir()
        if p.name not in _OWN and not p.name.startswith(".") and not _replaced_folder(p)
    ]


def _stats(path: Path) -> Stats | None:
    """(size, mtime_ns, inode) of a regular file (not through a final link), else None."""
    try:
        st = os.lstat(path)
    except (OSError, ValueError):
        return None
    return (st.st_size, st.st_mtime_ns, st.st_ino) if stat.S_ISREG(st.st_mode) else None


def _recorded(names: Iterable[str], stats) -> dict[str, Stats | None]:
    """name -> its recorded stats (None: a record without them, written before they were)."""
    stats = stats if isinstance(stats, dict) else {}
    out: dict[str, Stats | None] = {}
    for name in names:
        st = stats.get(name)
        ok = isinstance(st, list) and len(st) == 3 and all(isinstance(x, int) for x in st)
        out[name] = tuple(st) if ok else None
    return out


def _origins(names: Iterable[str], replacing: dict, default: str) -> dict[str, str]:
    """name -> the command of the run that wrote it, from a ``replacing`` record (its
    ``commands`` when the files are of several runs, else its ``command``)."""
    commands = replacing.get("commands") if isinstance(replacing.get("commands"), dict) else {}
    command = replacing.get("command") if isinstance(replacing.get("command"), str) else default
    return {n: c if isinstance(c := commands.get(n), str) else command for n in names}


def _in_nested_run(d: Path, rel: str) -> bool:
    """``rel`` lies in a sub-folder of ``d`` that holds its own run marker (a nested claim)."""
    path = d
    for part in rel.split("/")[:-1]:
        path = path / part
        if os.path.lexists(path / MARKER_NAME):
            return True
    return False


def _recent_in(folder: Path, since_ns: int) -> Iterator[str]:
    """Names of the regular, non-hidden files directly in ``folder`` changed at or after
    ``since_ns`` (one listing of one folder, never a walk)."""
    with contextlib.suppress(OSError), os.scandir(folder) as entries:
        for e in entries:
            with contextlib.suppress(OSError):
                if not e.name.startswith(".") and e.is_file(follow_symlinks=False):
                    if e.stat(follow_symlinks=False).st_mtime_ns >= since_ns:
                        yield e.name


def _top_entries(d: Path) -> set[str]:
    """The entries directly in ``d`` that may be a run's: files as ``name``, folders as
    ``name/`` (hidden names, links, __pycache__ and replaced-* folders left out)."""
    found = set()
    with contextlib.suppress(OSError), os.scandir(d) as entries:
        for e in entries:
            with contextlib.suppress(OSError):
                if e.name.startswith(".") or e.name == CACHE_FOLDER:
                    continue
                if e.is_dir(follow_symlinks=False):
                    if not e.name.startswith(REPLACED_PREFIX):
                        found.add(e.name + "/")
                elif e.is_file(follow_symlinks=False):
                    found.add(e.name)
    return found


def _relative(d: Path, names: Iterable) -> set[str]:
    """The names (paths relative to ``d``, from a marker or a watch) that are safe: relative,
    no '..', no hidden part, not in a __pycache__ or replaced-* folder, a regular file reached
    through real folders only (a symbolic link is never followed)."""
    root = os.path.realpath(d)
    safe = set()
    for name in names:
        if not isinstance(name, str):
            continue
        rel = os.path.relpath(name, root) if os.path.isabs(name) else name
        parts = rel.replace(os.sep, "/").split("/")
        if any(p in ("", ".", "..", CACHE_FOLDER) or p.startswith(".") for p in parts) or (
            len(parts) > 1 and parts[0].startswith(REPLACED_PREFIX)
        ):
            continue
        path, ok = d, True
        for part in parts[:-1]:
            path = path / part
            ok = ok and _lstat_is(path, stat.S_ISDIR)
        if ok and _lstat_is(path / parts[-1], stat.S_ISREG):
            safe.add("/".join(parts))
    return safe


def _lstat_is(path: Path, kind: Callable[[int], bool]) -> bool:
    try:
        return kind(os.lstat(path).st_mode)
    except (OSError, ValueError):  # ValueError: a NUL in a name (a damaged record)
        return False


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
    moved = (  # what --overwrite does to the files it does not write (module docstring)
        "they stay beside it: flexwing never moves files no run recorded"
        if marker is None
        else "once it finishes, the earlier run's files it did not write are moved into "
        f"{REPLACED_PREFIX}<UTC time>/ there; nothing is deleted"
    )
    ways = {
        None: f"pass --overwrite to write over it ({moved}), --resume to continue it (where the "
        "command can), or choose another --out",
        True: f"pass --resume to continue it, --overwrite to start '{command}' again ({moved}), "
        "or choose another --out",
        False: f"pass --overwrite to write this '{command}' run over it ({moved}), or choose "
        "another (new or empty) --out",
    }
    raise CaseError("--out", str(d), f"an empty or new folder: it holds {what}; {ways[can_resume]}")


def _output_error(d: Path, exc: OSError) -> OutputError:
    """One line for a write that failed in the claimed folder: the file, the cause."""
    path = exc.filename or d
    cause = exc.strerror or str(exc)
    return OutputError(f"--out {d}: writing {path} failed ({cause}); the result was not saved")


def _say(d: Path, text: str) -> None:
    """One line on stderr about the folder."""
    print(f"flexwing: --out {d}: {text}", file=sys.stderr)


def _names(files: Iterable[str]) -> str:
    files = sorted(files)
    more = f" and {len(files) - _NAMED} more" if len(files) > _NAMED else ""
    return ", ".join(files[:_NAMED]) + more


def _count(n: int) -> str:
    return f"{n} file{'s' * (n != 1)}"


def _entries(names: set[str]) -> str:
    """'N files', 'N folders' or both (a folder's name ends in '/')."""
    folders = sum(n.endswith("/") for n in names)
    parts = [_count(len(names) - folders)] if len(names) > folders else []
    if folders:
        parts.append(f"{folders} folder{'s' * (folders != 1)}")
    return ", ".join(parts)


class _Run:
    """One run in a held folder: the earlier run's marker, the files it inherits (``resume``)
    or is to replace (``pending``: name -> the stats the earlier run recorded), and what this
    process's writers registered in it (the watch)."""

    def __init__(self, d: Path, command: str, overwrite: bool, resume: bool):
        self.d, self.overwrite = d, overwrite
        self.earlier = read_marker(d)
        with contextlib.suppress(OSError, ValueError):
            self.earlier_text = None  # the earlier record as found (restored by a run that
            self.earlier_text = (d / MARKER_NAME).read_text()  # fails having written nothing)
        earlier = self.earlier or {}
        listed = earlier.get("files") if isinstance(earlier.get("files"), list) else None
        self.complete = listed is not None and earlier.get("status") in ("finished", "failed")
        self.of = earlier.get("command", "?")
        replacing = earlier.get("replacing")
        replacing = replacing if isinstance(replacing, dict) else {}
        pending = replacing.get("files") if isinstance(replacing.get("files"), list) else []
        self.pending = _recorded(_relative(d, pending), replacing.get("stats"))
        self.origin = _origins(self.pending, replacing, self.of)  # name -> the run that wrote it
        listed_names = _relative(d, listed or [])  # lstat of every folder on the way: once
        self.inherited = listed_names if resume else set()
        if overwrite:
            self.pending |= _recorded(listed_names, earlier.get("stats"))
            self.origin |= dict.fromkeys(listed_names, self.of)
        for name in self.inherited:
            self.pending.pop(name, None)
        self.watch = Watch(os.path.realpath(d))
        self.since_ns = 0  # the marker's own mtime once written (the file system's clock)
        self.record = {"command": command, "status": "running", "pid": os.getpid(),
                       "started": time.strftime("%Y-%m-%dT%H:%M:%S%z")}  # fmt: skip
        if self.inherited:
            self.record["files"] = sorted(self.inherited)
        self._replacing(set(self.pending))

    def _replacing(self, files: set[str]) -> None:
        """Record the earlier run's files still to be replaced (for the next --overwrite), with
        the stats they had when it listed them."""
        self.record.pop("replacing", None)
        if files:
            stats = {n: list(self.pending[n]) for n in sorted(files) if self.pending[n]}
            commands = {n: self.origin.get(n, self.of) for n in sorted(files)}
            self.record["replacing"] = {"command": ", ".join(sorted(set(commands.values()))),
                                        "files": sorted(files), "stats": stats}  # fmt: skip
            if len(set(commands.values())) > 1:  # files of several earlier runs
                self.record["replacing"]["commands"] = commands

    def _runs(self, files: Iterable[str]) -> str:
        """'earlier 'X' run' or 'earlier 'X' and 'Y' runs': the runs that wrote ``files``."""
        names = sorted({self.origin.get(n, self.of) for n in files}) or [self.of]
        quoted = " and ".join(f"'{c}'" for c in names)
        return f"earlier {quoted} run{'s' * (len(names) > 1)}"

    def start_watching(self) -> None:
        REAL_FOLDERS.clear()  # resolved again for each claim (a folder may have become a link)
        with contextlib.suppress(OSError):
            self.since_ns = os.stat(self.d / MARKER_NAME).st_mtime_ns
        WATCHES.append(self.watch)

    def stop_watching(self) -> None:
        REAL_FOLDERS.clear()
        with contextlib.suppress(ValueError):
            WATCHES.remove(self.watch)

    def _outcome(self) -> set[str]:
        """The run's files (registered by its writers, or inherited), recorded with their stats,
        and apart ('unlisted') the files changed during the run that no writer registered, in
        DIR and the folders the run wrote into (one listing each: the tree is never walked)."""
        stats = {}
        for name in _relative(self.d, self.watch.written) | self.inherited:
            st = _stats(self.d / name)
            if st is not None:
                stats[name] = st
        self.record["files"] = sorted(stats)
        self.record["stats"] = {n: list(st) for n, st in sorted(stats.items())}
        folders = {n.rpartition("/")[0] for n in stats} | {""}
        recent = {
            f"{folder}/{name}" if folder else name
            for folder in folders
            for name in _recent_in(self.d / folder, self.since_ns)
        }
        unlisted = {
            n for n in recent - set(stats) if n not in self.pending or not self._as_recorded(n)
        }
        self.record.pop("unlisted", None)
        if unlisted:
            self.record["unlisted"] = sorted(unlisted)
        return set(stats)

    def _as_recorded(self, name: str) -> bool:
        """The earlier run's file ``name`` is as it listed it (or it recorded no stats)."""
        return self.pending[name] is None or _stats(self.d / name) == self.pending[name]

    def failed(self, exc: BaseException) -> None:
        """The marker of a run that failed: its files so far; the earlier run's, untouched. A
        run that wrote nothing leaves the earlier record as it was (or none, if there was none)."""
        files = self._outcome()
        if not files - self.inherited and "unlisted" not in self.record:
            with contextlib.suppress(OSError):
                if self.earlier_text is None:
                    (self.d / MARKER_NAME).unlink(missing_ok=True)
                else:
                    atomic_write_text(self.d / MARKER_NAME, self.earlier_text)
            return
        self._replacing(set(self.pending) - files)
        self.record.update(status="failed", error=f"{type(exc).__name__}: {exc}"[:500])
        with contextlib.suppress(OSError):
            atomic_write_json(self.d / MARKER_NAME, self.record)

    def finished(self) -> None:
        """The marker of a finished run; given --overwrite, the earlier run's files it did not
        write, and that are still as that run left them, are moved into replaced-<UTC time>/
        first; one line names those that stay."""
        files = self._outcome()
        todo = set(self.pending) - files
        read = {n for n in todo if real_path(self.d / n) in READ}
        nested = {n for n in todo - read if _in_nested_run(self.d, n)}
        edited = {n for n in todo - read - nested if not self._as_recorded(n)}
        stay = {
            "read by this process": read,
            "in a sub-folder that holds its own run (left to it)": nested,
            "changed since the earlier run wrote them (edited or replaced)": edited,
        }
        left = todo - read - nested - edited
        self.record.update(status="finished", finished=time.strftime("%Y-%m-%dT%H:%M:%S%z"))
        if self.overwrite and left:  # finished, and all still to move, should the move stop
            self._replacing(read | left)
            atomic_write_json(self.d / MARKER_NAME, self.record)
        if self.overwrite:
            moved, kept = self._move(sorted(left))
            stay["that could not be moved"] = kept
            self._name_unplaced(files | moved | set().union(*stay.values()))
        else:
            kept = left
            stay["left for the next --overwrite to move"] = kept
        self._replacing(read | kept)  # an edited file is the user's now, a nested one its run's
        atomic_write_json(self.d / MARKER_NAME, self.record)
        parts = [f"{_count(len(n))} {why} ({_names(n)})" for why, n in stay.items() if n]
        if parts:
            runs = self._runs(set().union(*stay.values()))
            _say(self.d, f"files of the {runs} that this run did not write, left in place: "
                 f"{'; '.join(parts)}")  # fmt: skip

    def _name_unplaced(self, placed: set[str]) -> None:
        """One line for the files in DIR that no list places (not this run's, not moved): an
        earlier record's 'unlisted', or (a record without a list: a killed run's, an older
        flexwing's, none) the entries directly in DIR that hold none of the placed files."""
        if self.complete:
            listed = self.earlier.get("unlisted")
            names = _relative(self.d, listed if isinstance(listed, list) else [])
            why = (f"they changed during the earlier '{self.of}' run but no flexwing writer "
                   "registered them (saved there meanwhile, or written outside "
                   "flexwing)")  # fmt: skip
        else:
            tops = {n.split("/")[0] + "/" for n in placed if "/" in n}
            names = _top_entries(self.d) - tops
            why = (
                "no flexwing run recorded them"
                if self.earlier is None
                else f"the earlier '{self.of}' run's record does not list its files (a "
                "flexwing before the list, or a run killed before its end)"
            )
        names -= placed
        if names:
            _say(self.d, f"not part of this run (it did not write them), left in place: "
                 f"{_entries(names)} ({_names(names)}): {why}")  # fmt: skip

    def _move(self, todo: list[str]) -> tuple[set[str], set[str]]:
        """Move ``todo`` (relative paths) into a new DIR/replaced-<UTC time>/ under the same
        relative paths (never over a file); (moved, not moved). A folder left empty goes too."""
        if not todo:
            return set(), set()
        folder = _new_folder(self.d)
        if folder is None:
            return set(), set(todo)
        moved, failed = set(), set()
        for rel in todo:
            target = folder / rel
            try:
                target.parent.mkdir(parents=True, exist_ok=True)
                if os.path.lexists(target):
                    raise FileExistsError(rel)
                os.replace(self.d / rel, target)
                moved.add(rel)
            except OSError:
                failed.add(rel)
                continue
            for parent in Path(rel).parents[:-1]:  # a folder of the earlier run left empty
                try:
                    (self.d / parent).rmdir()
                except OSError:
                    break
        if moved:
            of = sorted({self.origin.get(n, self.of) for n in moved})
            self.record["replaced"] = {"folder": folder.name + "/", "files": len(moved),
                                       "command": ", ".join(of)}  # fmt: skip
            _say(self.d, f"moved {_count(len(moved))} of the {self._runs(moved)} that this "
                 f"run did not write to {folder}/ (nothing is deleted; delete that folder when "
                 "you no longer need them)")  # fmt: skip
        else:
            with contextlib.suppress(OSError):
                _remove_empty(folder)
        return moved, failed


def _new_folder(d: Path) -> Path | None:
    """A new folder DIR/replaced-<UTC time>[-N]/ (None if none can be made)."""
    stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())
    for i in range(1, 100):
        folder = d / f"{REPLACED_PREFIX}{stamp}{'' if i == 1 else f'-{i}'}"
        try:
            folder.mkdir()
            return folder
        except FileExistsError:
            continue
        except OSError:
            return None
    return None


def _remove_empty(folder: Path) -> None:
    """Remove ``folder`` and its sub-folders if they hold no file (rmdir: never a file)."""
    for sub in sorted((p for p in folder.rglob("*") if p.is_dir()), reverse=True):
        sub.rmdir()
    folder.rmdir()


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
        run = _Run(d, command, overwrite, resume)
        try:
            atomic_write_json(d / MARKER_NAME, run.record)
        except OSError as exc:
            _remove_created(d, created)
            raise _output_error(d, exc) from None
        _HELD.add(key)
        run.start_watching()
        try:
            yield d
        except BaseException as exc:
            run.stop_watching()
            if had_results or _results_in(d):
                run.failed(exc)
            else:  # wrote nothing: the place as it was found
                _remove_created(d, created)
            if isinstance(exc, OSError) and not isinstance(exc, FlexwingError):
                raise _output_error(d, exc) from None
            raise
        finally:
            _HELD.discard(key)
            run.stop_watching()
        try:
            run.finished()
        except OSError as exc:
            raise _output_error(d, exc) from None
    finally:
        _LOCKS.discard(fh)
        fcntl.flock(fh.fileno(), fcntl.LOCK_UN)  # also for a forked child's copy of the fd
        fh.close()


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
