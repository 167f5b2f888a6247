"""The daemon's long-lived tasks, all started and watched the same way.

A stage, the motion scheduler's worker or the link supervisor that ends with an error
must not vanish silently (an asyncio task that nobody awaits just drops its exception).
`TaskSupervisor.spawn` logs such an end with its traceback and calls `on_failure`, which
the daemon uses to shut down with a non-zero exit code so that systemd restarts it.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable, Coroutine
from typing import Any, Protocol

log = logging.getLogger(__name__)


class Spawn(Protocol):
    def __call__(self, coro: Coroutine[Any, Any, Any], name: str) -> asyncio.Task[Any]: ...


class TaskSupervisor:
    def __init__(self, on_failure: Callable[[str, BaseException], None] | None = None) -> None:
        self.on_failure = on_failure
        self._tasks: set[asyncio.Task[Any]] = set()
        self.failures: list[tuple[str, BaseException]] = []

    def spawn(self, coro: Coroutine[Any, Any, Any], name: str) -> asyncio.Task[Any]:
        """A task this supervisor watches and cancels at `close`."""
        task = self.spawn_owned(coro, name)
        self._tasks.add(task)
        return task

    def spawn_owned(self, coro: Coroutine[Any, Any, Any], name: str) -> asyncio.Task[Any]:
        """A task this supervisor watches; its owner ends it (the scheduler's worker, the
        link supervisor: their own close stops the motors in order, which a bulk cancel
        must not pre-empt)."""
        task = asyncio.create_task(coro, name=f"babi-{name}")
        task.add_done_callback(self._ended)
        return task

    def _ended(self, task: asyncio.Task[Any]) -> None:
        self._tasks.discard(task)
        if task.cancelled():
            return
        exc = task.exception()
        if exc is None:
            return
        self.failures.append((task.get_name(), exc))
        log.critical("%s died: %r", task.get_name(), exc, exc_info=exc)
        if self.on_failure is not None:
            self.on_failure(task.get_name(), exc)

    async def close(self) -> None:
        """Cancel every task and wait until all have ended (their errors are logged, not raised)."""
        tasks = set(self._tasks)
        for task in tasks:
            task.cancel()
        if tasks:
            await asyncio.wait(tasks)


def spawn_task(coro: Coroutine[Any, Any, Any], name: str) -> asyncio.Task[Any]:
    """The default `Spawn` outside the daemon: a task whose error is at least logged."""
    return _DEFAULT.spawn_owned(coro, name)


_DEFAULT = TaskSupervisor()
