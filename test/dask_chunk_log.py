"""A preload for `dask scheduler --preload`: the scheduler logs every task it hands a worker and every
task that finishes, so a test can see which chunk the killed worker held and that it ran again.

    python -m distributed.cli.dask_scheduler --preload test/dask_chunk_log.py

A client reads the log with ``client.run_on_scheduler(chunk_log)``.
"""
from __future__ import annotations

from typing import Any

from distributed.diagnostics.plugin import SchedulerPlugin

NAME = "drill_sim_chunk_log"


class ChunkLog(SchedulerPlugin):
    """(task key, worker address) each time a task goes to a worker; (task key, "done") when it is in memory."""

    def __init__(self, scheduler: Any) -> None:
        self.scheduler = scheduler
        self.events: list[tuple[str, str]] = []

    def transition(self, key: Any, start: str, finish: str, *args: Any, **kwargs: Any) -> None:
        if finish == "processing":
            task = self.scheduler.tasks.get(key)
            worker = task.processing_on.address if task is not None and task.processing_on is not None else "?"
            self.events.append((str(key), worker))
        elif finish == "memory":
            self.events.append((str(key), "done"))


def dask_setup(scheduler: Any) -> None:
    scheduler.add_plugin(ChunkLog(scheduler), name=NAME)


def chunk_log(dask_scheduler: Any) -> list[tuple[str, str]]:
    """For ``Client.run_on_scheduler``: the events logged so far."""
    return list(dask_scheduler.plugins[NAME].events)
