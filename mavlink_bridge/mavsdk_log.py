"""MAVSDK's log lines, routed into the ``mavlink_bridge.mavsdk`` logger.

MAVSDK prints to stderr by default; library code never prints, so its lines go to our
logger instead (``fly`` writes them to the run folder's ``bridge.log``).
"""

from __future__ import annotations

import functools
import logging

from mavsdk.logging import LogLevel, log_subscribe

__all__ = ["route_mavsdk_log"]

_log = logging.getLogger("mavlink_bridge.mavsdk")
_LEVELS = {
    LogLevel.DEBUG: logging.DEBUG,
    LogLevel.INFO: logging.INFO,
    LogLevel.WARN: logging.WARNING,
    LogLevel.ERROR: logging.ERROR,
}


def _to_logging(level: LogLevel, message: str, file: str | None, line: int) -> bool:
    _log.log(_LEVELS.get(level, logging.INFO), "%s", message)
    return True  # MAVSDK's own printing to stderr stays off


@functools.cache
def route_mavsdk_log() -> None:
    """MAVSDK's log lines into ours, once per process (MAVSDK keeps one subscriber)."""
    log_subscribe(_to_logging)
