"""A progress bar with rate and time left (rich), for every long run."""

from __future__ import annotations

from contextlib import contextmanager


@contextmanager
def progress_bar(total: int, description: str, unit: str = "cases", enabled: bool = True):
    """Yield ``update(n_done)`` that moves a bar on stderr to ``n_done`` of ``total``.

    Shows the count, the rate in ``unit``/s and the estimated time left. With
    ``enabled=False`` the callable does nothing.
    """
    if not enabled:
        yield lambda n_done: None
        return
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TaskProgressColumn,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    class Rate(TextColumn):
        def __init__(self):
            super().__init__("")

        def render(self, task):
            speed = task.finished_speed or task.speed
            return TextColumn(f"{speed:,.0f} {unit}/s" if speed else f"- {unit}/s").render(task)

    columns = (
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TaskProgressColumn(),
        Rate(),
        TimeElapsedColumn(),
        TextColumn("left"),
        TimeRemainingColumn(),
    )
    with Progress(*columns, console=Console(stderr=True), transient=False) as bar:
        task = bar.add_task(description, total=total)
        yield lambda n_done: bar.update(task, completed=n_done)
