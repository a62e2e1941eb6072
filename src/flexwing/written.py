"""The files a run writes and reads, registered by flexwing's own writers and readers.

Every writer into an ``--out`` folder names what it wrote with :func:`note_written` (the atomic
writers of ``io.atomic`` do it for their callers); the run holding that folder
(``io.outdir.claim_out_dir``) lists it. Outside a held folder a registration does nothing but
one test (no folder held: it returns). A file that no writer registers is no run's: never moved
by a later ``--overwrite`` (the safe way to fail). The readers of a run's inputs (a case, a
controller, a checkpoint) name them with :func:`note_read`, held folder or not (an input is
often read before its folder is claimed): a later ``--overwrite`` in this process never moves a
file it read.
"""

from __future__ import annotations

import os


class Watch:
    """The real paths written in one held folder (``root``: its real path)."""

    def __init__(self, root: str):
        self.prefix = root.rstrip(os.sep) + os.sep
        self.written: set[str] = set()


WATCHES: list[Watch] = []  # the held folders of this process, outermost first
READ: set[str] = set()  # the real paths this process read as inputs (note_read)
REAL_FOLDERS: dict[str, str] = {}  # folder -> its real path, during one claim (io.outdir)


def real_path(path: str | os.PathLike) -> str:
    """The path with its folder's symbolic links resolved (the file itself not followed)."""
    a = os.path.abspath(os.fsdecode(path))
    return os.path.join(os.path.realpath(os.path.dirname(a)), os.path.basename(a))


def note_written(path: str | os.PathLike) -> None:
    """Name ``path`` as written by the run holding its folder (the innermost held folder that
    contains it: a nested claim's files are its own); nothing outside a held folder."""
    if not WATCHES:
        return
    a = os.path.abspath(os.fsdecode(path))
    folder, name = os.path.split(a)
    real_folder = REAL_FOLDERS.get(folder)  # one look-up: another thread's claim may clear it
    if real_folder is None:  # realpath stats every part: once a folder (~20 us)
        real_folder = REAL_FOLDERS[folder] = os.path.realpath(folder)
    real = os.path.join(real_folder, name)
    inner = [w for w in WATCHES if real.startswith(w.prefix)]
    if inner:
        max(inner, key=lambda w: len(w.prefix)).written.add(real)


def note_read(path: str | os.PathLike) -> None:
    """Name ``path`` as an input this process read: an --overwrite never moves it."""
    READ.add(real_path(path))
