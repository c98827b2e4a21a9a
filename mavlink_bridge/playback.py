"""A flight log re-published as a live, read-only MAVLink vehicle.

Like MAVProxy's ``mavplayback``, without its GUI: the log is paced by its own
timestamps (``speed`` times faster) and sent to a ground station, MAVProxy or
``uavsense doctor``. A ``.tlog`` is sent as recorded — the vehicle's packets, byte for
byte (the ground station's own side and our photo markers stay out); a ``.ulg`` or
``.bin`` holds no MAVLink, so its samples are sent as the telemetry an autopilot
would have sent (:mod:`mavlink_bridge.logs.synth`). The vehicle is read-only: every
command is answered with a COMMAND_ACK that denies it — but a request for home
(MAV_CMD_GET_HOME_POSITION, or MAV_CMD_REQUEST_MESSAGE of HOME_POSITION) is answered
with the log's latest HOME_POSITION when it has one — and a mission download finds an
empty mission.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

from mavlink_bridge.dialect import Connection, Message, mav, mavlink2_connection
from mavlink_bridge.errors import LinkOpenError, LogError
from mavlink_bridge.frames import parse_url
from mavlink_bridge.logs import open_log
from mavlink_bridge.logs.records import Home, VehicleSample
from mavlink_bridge.logs.synth import Synthesizer
from mavlink_bridge.logs.tlog import TlogReader

__all__ = ["DEFAULT_TO", "Playback", "PlaybackStats"]

DEFAULT_TO = "udpout:127.0.0.1:14550"  # where QGroundControl and MAVProxy listen
_POLL_S = 0.01
_HOME_ID = mav.MAVLINK_MSG_ID_HOME_POSITION


def _msgid(packet: bytes) -> int:
    if packet[0] == 0xFD:  # MAVLink 2: a 24-bit id at bytes 7..9
        return int.from_bytes(packet[7:10], "little")
    return packet[5]


@dataclass
class PlaybackStats:
    """What a playback sent.

    Attributes
    ----------
    packets : int
    log_s : float
        Log time covered, from the first packet sent to the last.
    wall_s : float
        Wall time it took.
    refused : int
        Commands answered with a denial (a request for home the log can answer is
        not refused).
    stopped : bool
        Whether ``stop`` ended it before the log's end.
    """

    packets: int = 0
    log_s: float = 0.0
    wall_s: float = 0.0
    refused: int = 0
    stopped: bool = False


class Playback:
    """Send a log as a live vehicle.

    Parameters
    ----------
    path : str or Path
        A ``.tlog``, ``.ulg`` or ``.bin``.
    to : str
        Where to send: a connection URL (``udpout:127.0.0.1:14550``, ``tcpin:127.0.0.1:5760``,
        ``udpin://127.0.0.1:14550`` which answers whoever sends first; ``0.0.0.0`` to
        serve other machines...).
    speed : float
        Log seconds per wall second.
    system : int, optional
        Which vehicle of a ``.tlog`` of several.
    start_s, duration_s : float
        The window of the log to send, in seconds from its first packet.

    Raises
    ------
    ValueError
        A speed or window that is not positive, or a bad URL.
    LogError
        Not a log (here), or (from :meth:`run`) one that is unreadable part-way or has
        nothing to send.
    """

    def __init__(
        self,
        path: str | Path,
        to: str = DEFAULT_TO,
        *,
        speed: float = 1.0,
        system: int | None = None,
        start_s: float = 0.0,
        duration_s: float = math.inf,
    ) -> None:
        if not (math.isfinite(speed) and speed > 0):
            raise ValueError(f"speed = {speed}: must be a positive number (1 = real time)")
        if not (start_s >= 0 and duration_s > 0):
            raise ValueError(f"window from {start_s} s for {duration_s} s: must be positive")
        self.url = parse_url(to)
        self.to, self.speed = to, speed
        self.start_s, self.duration_s = start_s, duration_s
        self.reader = open_log(path, system=system)
        self.system = system or 1
        self._home: bytes | None = None  # the latest HOME_POSITION of the log

    def _stream(self) -> Iterator[tuple[float, bytes]]:
        """The packets to send, with their log times; damage part-way is a LogError."""
        try:
            yield from self._packets()
        except Exception as exc:  # DFReader and pyulog raise bare Exceptions on damage
            raise LogError(self.reader.path, f"unreadable part-way: {type(exc).__name__}: "
                           f"{exc}") from exc  # fmt: skip

    def _packets(self) -> Iterator[tuple[float, bytes]]:
        reader = self.reader
        if isinstance(reader, TlogReader):
            for t, packet in reader.packets():
                self.system = packet[5] if packet[0] == 0xFD else packet[3]
                yield t, packet
            return
        ulog = reader.format == "ulog"
        autopilot = mav.MAV_AUTOPILOT_PX4 if ulog else mav.MAV_AUTOPILOT_ARDUPILOTMEGA
        synth = Synthesizer(autopilot, getattr(reader, "mav_type", mav.MAV_TYPE_QUADROTOR))
        for record in reader.records():
            if isinstance(record, VehicleSample | Home):
                # a .bin names its vehicle type in its first messages: keep up with it
                synth.mav_type = getattr(reader, "mav_type", synth.mav_type)
                for p in synth.packets(record):
                    yield record.time_s, p

    def _open(self) -> Connection:
        try:
            return mavlink2_connection(
                self.url.pymavlink, source_system=self.system, source_component=1,
                **self.url.pymavlink_kwargs(),
            )  # fmt: skip
        except OSError as exc:
            raise LinkOpenError(self.to, exc) from exc

    def run(self, stop: Callable[[], bool] = lambda: False) -> PlaybackStats:
        """Send the log's window, paced; returns when it is sent or ``stop()`` is true."""
        stats = PlaybackStats()
        conn = self._open()
        first: float | None = None
        wall0 = time.monotonic()
        try:
            for t, packet in self._stream():
                if _msgid(packet) == _HOME_ID:
                    self._home = packet
                first = t if first is None else first
                if t - first < self.start_s:
                    continue
                if t - first > self.start_s + self.duration_s:
                    break
                if stats.packets == 0:
                    wall0, log0 = time.monotonic(), t
                if not self._wait(conn, wall0 + (t - log0) / self.speed, stats, stop):
                    stats.stopped = True
                    break
                conn.write(packet)
                stats.packets += 1
                stats.log_s = t - log0
        finally:
            stats.wall_s = time.monotonic() - wall0
            conn.close()
        if stats.packets == 0 and not stats.stopped:
            heard = ", ".join(map(str, sorted(self.reader.systems))) or "none"
            raise LogError(self.reader.path, f"has nothing to send in the window from "
                           f"{self.start_s:g} s for {self.duration_s:g} s (vehicles heard: "
                           f"{heard})")  # fmt: skip
        return stats

    def _wait(
        self, conn: Connection, until: float, stats: PlaybackStats, stop: Callable[[], bool]
    ) -> bool:
        """Answer what comes in until the wall clock reaches ``until`` (False: stopped)."""
        while True:
            while (msg := conn.recv_msg()) is not None:
                stats.refused += self._answer(conn, msg)
            if stop():
                return False
            left = until - time.monotonic()
            if left <= 0:
                return True
            time.sleep(min(left, _POLL_S))

    def _answer(self, conn: Connection, msg: Message) -> int:
        """Refuse a command (1), or give an empty mission (0)."""
        kind = msg.get_type()
        target = getattr(msg, "target_system", 0)
        if target not in (0, self.system):
            return 0
        src, comp = msg.get_srcSystem(), msg.get_srcComponent()
        conn.mav.srcSystem = self.system
        if kind in ("COMMAND_LONG", "COMMAND_INT"):
            if self._home is not None and _asks_home(msg):
                conn.mav.command_ack_send(msg.command, mav.MAV_RESULT_ACCEPTED, 0, 0, src, comp)
                conn.write(self._home)
                return 0
            conn.mav.command_ack_send(msg.command, mav.MAV_RESULT_DENIED, 0, 0, src, comp)
            return 1
        if kind == "MISSION_REQUEST_LIST":
            conn.mav.mission_count_send(src, comp, 0, getattr(msg, "mission_type", 0))
        return 0


def _asks_home(msg: Message) -> bool:
    if msg.command == mav.MAV_CMD_GET_HOME_POSITION:
        return True
    return msg.command == mav.MAV_CMD_REQUEST_MESSAGE and int(msg.param1) == _HOME_ID
