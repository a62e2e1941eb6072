"""The one progress bar: a rich bar on stderr, or nothing when the user asks for none.

The sweep (points), the stability trackers (speeds) and the time march (simulated time) draw
their bars here, each with its own columns. Imports nothing of flexwing (part of the shared
base), and rich only when a bar is drawn.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager

# the named columns; any other column is a rich text column (a format of ``task``)
NAMED = {"bar": "BarColumn", "m/n": "MofNCompleteColumn", "elapsed": "TimeElapsedColumn",
         "remaining": "TimeRemainingColumn"}  # fmt: skip


@contextmanager
def progress_bar(
    show: bool, title: str, total: float, *columns: str, done: float = 0.0,
    transient: bool = False, **fields,
) -> Iterator[Callable[..., None]]:  # fmt: skip
    """A bar of ``total`` on stderr titled ``title`` (``show``), or nothing; yields
    ``update(completed=None, **fields)``: one more done, or ``completed`` done, and the task's
    fields. ``columns``: names of ``NAMED`` or text formats (default: rich's own columns)."""
    if not show:
        yield lambda completed=None, **fields: None
        return
    import rich.progress as rp
    from rich.console import Console

    made = [getattr(rp, NAMED[c])() if c in NAMED else rp.TextColumn(c) for c in columns]
    with rp.Progress(*made, console=Console(stderr=True), transient=transient) as bar:
        task = bar.add_task(title, total=total, completed=done, **fields)

        def update(completed: float | None = None, **fields) -> None:
            bar.update(task, advance=None if completed is not None else 1, completed=completed,
                       **fields)  # fmt: skip

        yield update
