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
import concurrent.futures
import contextlib
import logging
import threading
import time
import weakref
from collections.abc import Awaitable, Callable, Coroutine
from typing import Any, TypeVar

__all__ = ["BackgroundTasks", "DaemonThreads", "Updates", "ask", "use_daemon_threads", "wait_for"]

_T = TypeVar("_T")
_K = TypeVar("_K")

_log = logging.getLogger("mavlink_bridge.vehicle")
_POLL_S = 0.2  # longest sleep between checks: deadlines and the link are checked too


class DaemonThreads(concurrent.futures.ThreadPoolExecutor):
    """An executor that runs every call in a daemon thread of its own and never waits
    for one at shutdown.

    MAVSDK's asyncio API runs each call in the loop's default executor. A call into a
    system that is gone (its link lost mid-transfer, the instance destroyed) may never
    return, and ``asyncio.run`` (which shuts the default executor down and waits for
    its threads) would then never end: ``uavsense fly`` hung after an abort that way.
    With this executor the stuck thread is abandoned, and the interpreter does not
    wait for it at exit either.
    """

    def __init__(self) -> None:
        super().__init__(max_workers=1)  # no thread is ever started by the pool itself

    def submit(
        self, fn: Callable[..., _T], /, *args: Any, **kwargs: Any
    ) -> concurrent.futures.Future[_T]:
        future: concurrent.futures.Future[_T] = concurrent.futures.Future()

        def run() -> None:
            if not future.set_running_or_notify_cancel():
                return
            try:
                future.set_result(fn(*args, **kwargs))
            except BaseException as exc:  # handed to whoever awaits the call
                future.set_exception(exc)

        threading.Thread(target=run, name="mavsdk-call", daemon=True).start()
        return future

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        return None  # nothing to wait for: the threads are daemons


_DAEMON_LOOPS: weakref.WeakSet[asyncio.AbstractEventLoop] = weakref.WeakSet()


def use_daemon_threads() -> None:
    """Make :class:`DaemonThreads` the running loop's default executor (once per
    loop)."""
    loop = asyncio.get_running_loop()
    if loop not in _DAEMON_LOOPS:
        loop.set_default_executor(DaemonThreads())
        _DAEMON_LOOPS.add(loop)


async def wait_for(aw: Awaitable[_T], timeout_s: float) -> _T:
    """``asyncio.wait_for`` that never loses a cancellation.

    Python 3.11's ``wait_for`` swallows a cancellation that arrives just as the
    awaited thing completes (it returns the result instead): with telemetry waking the
    waiters a hundred times a second, Ctrl-C was lost that way now and then, and the
    mission flew on. ``asyncio.timeout`` cancels the waiting task itself, so an
    outside cancellation always comes through.

    Raises
    ------
    TimeoutError
    """
    async with asyncio.timeout(timeout_s):
        return await aw


async def ask(
    send: Callable[[int], None],
    waiting: dict[_K, asyncio.Future[_T]],
    key: _K,
    *,
    timeout_s: float,
    tries: int,
) -> _T | None:
    """A request answered by a message: ``send(attempt)``, then wait ``timeout_s`` for
    the future kept in ``waiting[key]`` (the message handler resolves it), up to
    ``tries`` times; None if no answer came (the MAVLink request/answer protocols:
    commands, parameters, fence points).
    """
    loop = asyncio.get_running_loop()
    for attempt in range(tries):
        fut: asyncio.Future[_T] = loop.create_future()
        waiting[key] = fut
        send(attempt)
        try:
            return await wait_for(fut, timeout_s)
        except TimeoutError:
            continue
        finally:
            waiting.pop(key, None)
    return None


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
            await wait_for(self._changed.wait(), timeout_s)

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
