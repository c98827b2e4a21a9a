"""Waiting on a vehicle: the update signal, and the tasks that live with the link.

Everything a :class:`~mavlink_bridge.vehicle.Vehicle` waits for (armed, an altitude,
an arrival, a mode) is a condition on what it last heard, re-checked whenever
something new arrives: :class:`Updates` is that signal. The streams that feed it and
keep the vehicle flying (heartbeats, setpoints, MAVSDK subscriptions) are
:class:`BackgroundTasks`: if one dies, the waiters wake and raise instead of waiting
for an update that will never come.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from collections.abc import Callable, Coroutine
from typing import Any

__all__ = ["BackgroundTasks", "Updates"]

_log = logging.getLogger("mavlink_bridge.vehicle")
_POLL_S = 0.2  # longest sleep between checks: deadlines and the link are checked too


class Updates:
    """Set at every update from the vehicle; waiters re-check their condition then."""

    def __init__(self) -> None:
        self._changed = asyncio.Event()

    def notify(self) -> None:
        """Something new arrived: wake the waiters."""
        self._changed.set()

    def clear(self) -> None:
        """Call *before* reading the state a wait is about, so nothing slips between."""
        self._changed.clear()

    async def next(self, timeout_s: float) -> None:
        """Until the next update, or ``timeout_s`` (no error either way)."""
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(self._changed.wait(), timeout_s)

    async def until(
        self,
        condition: Callable[[], bool],
        timeout_s: float,
        *,
        check: Callable[[], None] | None = None,
    ) -> bool:
        """Wait until ``condition()`` holds, re-checked at each update.

        Parameters
        ----------
        condition : callable
        timeout_s : float
        check : callable, optional
            Called at each check; what it raises ends the wait (a lost link).

        Returns
        -------
        bool
            False at the deadline.
        """
        deadline = time.monotonic() + timeout_s
        while True:
            self.clear()
            if condition():
                return True
            if check is not None:
                check()
            left = deadline - time.monotonic()
            if left <= 0:
                return False
            await self.next(min(left, _POLL_S))


class BackgroundTasks:
    """Tasks that live as long as the connection; if one dies, waiters raise.

    Parameters
    ----------
    url : str
        The vehicle's URL, for the log line of a failure.
    on_failure : callable
        Called when a task fails (wakes the waiters, who then see :attr:`failure`).

    Attributes
    ----------
    failure : BaseException or None
        What the latest task to fail raised (None while all run).
    """

    def __init__(self, url: str, on_failure: Callable[[], None]) -> None:
        self.url = url
        self.failure: BaseException | None = None
        self._on_failure = on_failure
        self._tasks: list[asyncio.Task[None]] = []

    def start(self, coro: Coroutine[Any, Any, None]) -> asyncio.Task[None]:
        """Run ``coro`` until :meth:`stop`."""
        task = asyncio.create_task(coro)
        task.add_done_callback(self._done)
        self._tasks.append(task)
        return task

    def _done(self, task: asyncio.Task[None]) -> None:
        if not task.cancelled() and task.exception() is not None:
            self.failure = task.exception()
            _log.error("%s: background task failed: %r", self.url, self.failure)
            self._on_failure()

    async def stop(self) -> None:
        """Cancel every task and wait until they have ended."""
        for task in self._tasks:
            task.cancel()
        await asyncio.gather(*self._tasks, return_exceptions=True)
        self._tasks.clear()
