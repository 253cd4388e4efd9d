"""The project's one progress bar (rich, on stderr) for long commands."""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Callable, Iterator

ProgressFn = Callable[[int], None]
"""``advance(k)``: k more units done."""


@contextlib.contextmanager
def progress_bar(
    total: int,
    description: str,
    quiet: bool = False,
    unit: str = "matches",
    transient: bool = False,
) -> Iterator[ProgressFn]:
    """A rich progress bar on stderr counting ``total`` ``unit``; silent when ``quiet`` or when
    stderr is not a terminal. Yields ``advance(k)``; ``transient``: erased when done."""
    if quiet or total <= 0 or not sys.stderr.isatty():
        yield lambda k: None
        return
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    with Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn(unit),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=Console(stderr=True),
        transient=transient,
    ) as bar:
        task = bar.add_task(description, total=total)
        yield lambda k: bar.advance(task, k)
