"""Rich progress bars on stderr for the library's progress callbacks (plant/progress.py).

``with progress_bar("evaluate", enabled=not json_) as cb: run(..., progress=cb)`` draws
one bar with the finished share, elapsed time, ETA and the current item's label. When
disabled (``--json``, ``--quiet``) the callback is ``None`` and costs nothing.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

from plant.progress import ProgressFn

__all__ = ["progress_bar"]


@contextmanager
def progress_bar(description: str, enabled: bool = True) -> Iterator[ProgressFn | None]:
    """A progress callback drawing a rich bar with ETA on stderr (``None`` if disabled)."""
    if not enabled:
        yield None
        return
    from rich.progress import (
        BarColumn,
        Progress,
        TaskProgressColumn,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    from mtbctl.common import err_console

    columns = (TextColumn("{task.description}"), BarColumn(bar_width=20),
               TaskProgressColumn(), TimeElapsedColumn(), TextColumn("ETA"),
               TimeRemainingColumn(), TextColumn("[dim]{task.fields[label]}"))
    with Progress(*columns, console=err_console, transient=False) as prog:
        task = prog.add_task(description, total=None, label="")

        def callback(done: float, total: float, label: str = "") -> None:
            prog.update(task, completed=done, total=total, label=label[:40])

        yield callback
