"""One way to stop a run: SIGTERM does what Ctrl-C does, and final writes finish first.

:func:`sigterm_as_ctrl_c` (installed by the command line for the whole command) hands
SIGTERM to whatever handles Ctrl-C at that moment: Python's default raises
KeyboardInterrupt, which ends ``sim`` after the step in progress; inside ``fly``,
``asyncio.run`` cancels the mission, whose abort path sends every vehicle to RTL. So
a scheduler's ``kill`` and a user's Ctrl-C take the same path everywhere.

:func:`shielded` defers both while a run writes its final outputs, so a second Ctrl-C
(or a SIGTERM) cannot cut ``summary.json`` in half; the interrupt is raised once the
block is done.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from types import FrameType

__all__ = ["shielded", "sigterm_as_ctrl_c"]


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def _pass_to_ctrl_c(signum: int, frame: FrameType | None) -> None:
    handler = signal.getsignal(signal.SIGINT)
    if callable(handler):
        handler(signal.SIGINT, frame)
    elif handler != signal.SIG_IGN:
        raise KeyboardInterrupt


@contextlib.contextmanager
def sigterm_as_ctrl_c() -> Iterator[None]:
    """Within the block, SIGTERM is handled as Ctrl-C (SIGINT) would be right then;
    the previous SIGTERM handler is back afterwards. Off the main thread (where
    signals cannot be handled) it does nothing."""
    if not _main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _pass_to_ctrl_c)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


@contextlib.contextmanager
def shielded() -> Iterator[None]:
    """Defer Ctrl-C (and SIGTERM passed to it) until the block ends, then raise
    KeyboardInterrupt if one came. Off the main thread it does nothing."""
    if not _main_thread():
        yield
        return
    caught: list[int] = []

    def hold(signum: int, frame: FrameType | None) -> None:
        caught.append(signum)

    previous = signal.signal(signal.SIGINT, hold)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if caught:
        raise KeyboardInterrupt
