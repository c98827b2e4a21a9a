"""One way to stop a run: Ctrl-C and SIGTERM ask it to stop, and it stops where it is safe.

Python turns Ctrl-C into a KeyboardInterrupt raised wherever the interpreter happens
to be — inside numpy, a garbage-collector callback, an asyncio callback — where it can
be lost ("Exception ignored in ...") or leave half-written state. So the command line
installs :class:`StopSignals` for both signals instead: the first one is only
*recorded*, and each run honours it at its next safe point:

- ``sim`` calls :meth:`StopSignals.check` after every step, which raises
  KeyboardInterrupt there; the run folder then gets its final files;
- ``fly`` registers :meth:`StopSignals.on_stop` to cancel its mission task, whose abort
  path sends every vehicle to ``vehicle.on_abort`` (RTL) before the interrupt goes on;
- ``experiment`` checks while it waits for runs, and interrupts its workers, each of
  which has a :class:`StopSignals` of its own that its run checks after every step;
- ``stub`` waits on :meth:`StopSignals.wait`.

A second signal raises KeyboardInterrupt at once (the user insists), except inside
:func:`shielded` blocks, where a run writes its final outputs: there every signal waits
until the block is done. Commands with no safe point to offer (``doctor``, ``terrain``)
use ``StopSignals(at_safe_points=False)``: the first signal raises at once, as
Python's own Ctrl-C does.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Callable, Iterator
from types import FrameType
from typing import Any

__all__ = ["STOP_SIGNALS", "StopSignals", "shielded"]

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


class StopSignals:
    """Ctrl-C and SIGTERM as a request to stop, honoured at a safe point.

    Use :meth:`installed` around the work; pass the object to the runs.

    Parameters
    ----------
    at_safe_points : bool
        True: the first signal only records the request. False: it raises
        KeyboardInterrupt at once (for work that never calls :meth:`check`).

    Attributes
    ----------
    signum : int or None
        The first signal received (None: no stop requested).
    """

    def __init__(self, *, at_safe_points: bool = True) -> None:
        self.at_safe_points = at_safe_points
        self.signum: int | None = None
        self._event = threading.Event()
        self._callbacks: list[Callable[[], None]] = []

    @property
    def requested(self) -> bool:
        return self.signum is not None

    def check(self) -> None:
        """Raise KeyboardInterrupt if a stop was requested (call at a safe point)."""
        if self.requested:
            raise KeyboardInterrupt

    def wait(self, timeout_s: float | None = None) -> bool:
        """Until a stop is requested (True) or ``timeout_s`` passes (False)."""
        return self._event.wait(timeout_s)

    @contextlib.contextmanager
    def on_stop(self, callback: Callable[[], None]) -> Iterator[None]:
        """Within the block, ``callback()`` runs when a stop is requested (at once, if
        one already was). It runs in the signal handler: keep it to a thread-safe
        wake-up such as ``loop.call_soon_threadsafe(task.cancel)``."""
        self._callbacks.append(callback)
        try:
            if self.requested:
                callback()
            yield
        finally:
            self._callbacks.remove(callback)

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if self.requested or not self.at_safe_points:
            raise KeyboardInterrupt  # a second Ctrl-C (or no safe point): stop now
        self.signum = signum
        self._event.set()
        for callback in list(self._callbacks):
            callback()

    def install(self) -> None:
        """Handle Ctrl-C and SIGTERM with this object from now on, for a process that
        is one piece of work to the end (an experiment's worker). Off the main thread
        it installs nothing."""
        if _main_thread():
            for s in STOP_SIGNALS:
                signal.signal(s, self._handle)

    @contextlib.contextmanager
    def installed(self) -> Iterator[StopSignals]:
        """Handle Ctrl-C and SIGTERM with this object within the block; the previous
        handlers are back afterwards. Off the main thread (where Python cannot handle
        signals) it installs nothing."""
        if not _main_thread():
            yield self
            return
        previous = {s: signal.signal(s, self._handle) for s in STOP_SIGNALS}
        try:
            yield self
        finally:
            for s, handler in previous.items():
                signal.signal(s, handler)


@contextlib.contextmanager
def shielded() -> Iterator[None]:
    """Hold Ctrl-C and SIGTERM until the block ends, then hand the first one held to
    the handler that was in place (the default one raises KeyboardInterrupt). Off the
    main thread it does nothing."""
    if not _main_thread():
        yield
        return
    held: list[int] = []

    def hold(signum: int, frame: FrameType | None) -> None:
        held.append(signum)

    previous: dict[int, Any] = {s: signal.signal(s, hold) for s in STOP_SIGNALS}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    if held:
        handler = previous[held[0]]
        if callable(handler):
            handler(held[0], None)
        elif handler != signal.SIG_IGN:
            raise KeyboardInterrupt
