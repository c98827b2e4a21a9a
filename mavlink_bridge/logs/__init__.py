"""Flight logs: ``.tlog`` (ours and any ground station's), PX4 ``.ulg``, ArduPilot ``.bin``.

:func:`open_log` tells the format from the file's first bytes (not its name) and gives
a reader whose ``records()`` streams :mod:`~mavlink_bridge.logs.records` in time order:

    reader = open_log("flight.tlog")
    for record in reader.records():
        ...

The readers: :class:`~mavlink_bridge.logs.tlog.TlogReader`,
:class:`~mavlink_bridge.logs.ulog.UlogReader`,
:class:`~mavlink_bridge.logs.dataflash.DataflashReader`.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Protocol

from mavlink_bridge.errors import LogError
from mavlink_bridge.logs.records import LogRecord

__all__ = ["FORMATS", "LogReader", "open_log", "sniff_format"]

FORMATS = ("tlog", "ulog", "dataflash")
_ULOG_MAGIC = b"ULog\x01\x12\x35"
_DATAFLASH_HEAD = b"\xa3\x95"
_TLOG_T_MIN_US, _TLOG_T_MAX_US = 946_684_800_000_000, 4_102_444_800_000_000


class LogReader(Protocol):
    """What every reader offers."""

    path: Path
    format: str
    time_base: str  # "unix", or "boot" (seconds since the autopilot started)
    systems: set[int]

    def records(self) -> Iterator[LogRecord]: ...


def sniff_format(path: str | Path) -> str:
    """``"tlog"``, ``"ulog"`` or ``"dataflash"``, from the file's first bytes.

    Raises
    ------
    LogError
        An empty file, or one that starts like none of them.
    """
    path = Path(path)
    try:
        with open(path, "rb") as f:
            head = f.read(16)
    except OSError as exc:
        raise LogError(path, f"cannot be read ({exc.strerror})") from None
    if not head:
        raise LogError(path, "is empty (0 bytes)")
    if head.startswith(_ULOG_MAGIC):
        return "ulog"
    if head.startswith(_DATAFLASH_HEAD):
        return "dataflash"
    if len(head) >= 9 and head[8] in (0xFD, 0xFE):
        t_us = int.from_bytes(head[:8], "big")
        if _TLOG_T_MIN_US <= t_us <= _TLOG_T_MAX_US:
            return "tlog"
    raise LogError(
        path,
        f"is not a flight log this tool reads: its first bytes {head[:8].hex(' ')} are not "
        "a .tlog record, a ULog header or a DataFlash message",
    )


def open_log(path: str | Path, *, system: int | None = None) -> LogReader:
    """A reader for the log at ``path`` (its format from its content).

    Parameters
    ----------
    path : str or Path
    system : int, optional
        Which vehicle of a ``.tlog`` that holds several (default: the first heard).

    Raises
    ------
    LogError
        Not a log, or unreadable.
    """
    fmt = sniff_format(path)
    if fmt == "tlog":
        from mavlink_bridge.logs.tlog import TlogReader

        return TlogReader(path, system=system)
    if fmt == "ulog":
        from mavlink_bridge.logs.ulog import UlogReader

        return UlogReader(path)
    from mavlink_bridge.logs.dataflash import DataflashReader

    return DataflashReader(path)
