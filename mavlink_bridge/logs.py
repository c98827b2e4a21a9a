"""Telemetry logs: write ``.tlog`` as MAVProxy does, read it back as a pose track.

A ``.tlog`` is a plain sequence of records, each an 8-byte big-endian Unix timestamp
in microseconds followed by one raw MAVLink packet, both directions interleaved in the
order they crossed the link (docs/mavlink.md). pymavlink's ``mavlink_connection(path)``,
MAVExplorer, mavlogdump and QGroundControl read it.
"""

from __future__ import annotations

import struct
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mavlink_bridge.dialect import mavlink2_connection

__all__ = ["PoseTrack", "TlogWriter", "read_tlog"]

_FLUSH_EVERY_S = 0.5


class TlogWriter:
    """Append MAVLink packets to a ``.tlog``.

    While packets come, the file is flushed every half second, so a crash or Ctrl-C
    keeps all but the last moments of the flight; :meth:`close` flushes the rest.

    Parameters
    ----------
    path : str or Path
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._file = open(self.path, "wb")
        self._lock = threading.Lock()
        self._last_flush = time.monotonic()

    def write(self, packet: bytes, unix_time_s: float | None = None) -> None:
        """One record: the packet, stamped now (or at ``unix_time_s``)."""
        t_us = int((time.time() if unix_time_s is None else unix_time_s) * 1e6)
        with self._lock:
            if self._file.closed:
                return
            self._file.write(struct.pack(">Q", t_us) + bytes(packet))
            now = time.monotonic()
            if now - self._last_flush > _FLUSH_EVERY_S:
                self._file.flush()
                self._last_flush = now

    def close(self) -> None:
        with self._lock:
            if not self._file.closed:
                self._file.close()


@dataclass(frozen=True)
class PoseTrack:
    """Positions of one vehicle over time.

    Attributes
    ----------
    system : int
        MAVLink system id of the vehicle.
    time_s : ndarray, shape (n,)
        Unix time of each sample.
    lat_deg, lon_deg, alt_amsl_m, alt_rel_m : ndarray, shape (n,)
        From GLOBAL_POSITION_INT.
    """

    system: int
    time_s: np.ndarray
    lat_deg: np.ndarray
    lon_deg: np.ndarray
    alt_amsl_m: np.ndarray
    alt_rel_m: np.ndarray

    def __len__(self) -> int:
        return int(self.time_s.size)


def read_tlog(path: str | Path, *, system: int | None = None) -> PoseTrack:
    """The GLOBAL_POSITION_INT track of one vehicle in a ``.tlog``.

    Parameters
    ----------
    path : str or Path
    system : int, optional
        Which vehicle; by default the first one that reports a position.

    Raises
    ------
    ValueError
        If the log holds no position of that vehicle.
    """
    log = mavlink2_connection(str(path))
    rows: list[tuple[float, float, float, float, float]] = []
    try:
        while True:
            msg = log.recv_match(type="GLOBAL_POSITION_INT")
            if msg is None:
                break
            src = msg.get_srcSystem()
            if system is None:
                system = src
            if src != system:
                continue
            rows.append(
                (
                    msg._timestamp,
                    msg.lat / 1e7,
                    msg.lon / 1e7,
                    msg.alt / 1e3,
                    msg.relative_alt / 1e3,
                )
            )
    finally:
        log.close()
    if not rows or system is None:
        raise ValueError(
            f"{path}: no GLOBAL_POSITION_INT"
            + ("" if system is None else f" from system {system}")
            + " in this log (is it a .tlog of a vehicle link?)"
        )
    a = np.array(rows, dtype=float)
    return PoseTrack(int(system), a[:, 0], a[:, 1], a[:, 2], a[:, 3], a[:, 4])
