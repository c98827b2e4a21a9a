"""What a reader does when its third-party parser (pyulog, DFReader) fails on a damaged
file: one :class:`~mavlink_bridge.errors.LogError`, and no file left open."""

from __future__ import annotations

import gc
import traceback
import warnings
from pathlib import Path

from mavlink_bridge.errors import LogError

__all__ = ["refused"]


def refused(path: Path, what: str, exc: Exception) -> LogError:
    """The error for ``path``: ``what`` went wrong, and the parser's own words.

    pyulog and DFReader open the file in their constructors and leave it open when
    they raise there. Their finished frames (which hold it) are cleared and the file
    closed now, quietly, rather than whenever the garbage collector next runs, with a
    ResourceWarning.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ResourceWarning)
        traceback.clear_frames(exc.__traceback__)
        gc.collect()
    detail = f"{type(exc).__name__}: {exc}"[:200]
    return LogError(path, f"{what} ({detail})")
