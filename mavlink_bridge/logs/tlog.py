"""``.tlog`` files: written as MAVProxy does, read back as one vehicle's records.

A ``.tlog`` is a plain sequence of records, each an 8-byte big-endian Unix timestamp
in microseconds followed by one raw MAVLink packet, both directions interleaved in the
order they crossed the link (docs/mavlink.md). pymavlink's ``mavlink_connection(path)``,
MAVExplorer, mavlogdump and QGroundControl read it.

:class:`TlogReader` streams a file record by record (constant memory, whatever its
length), keeps the messages of one vehicle (a two-way log also holds the ground
station's), and turns them into :mod:`~mavlink_bridge.logs.records`: a sample at every
position message, with the latest attitude, mode and arming state; home and the local
origin; camera triggers; the photo markers ``uavsense fly`` writes. A record cut short
or bytes that are no record are counted and skipped (the reader finds the next record),
never guessed at.
"""

from __future__ import annotations

import dataclasses
import math
import struct
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO

from pymavlink import mavutil

from mavlink_bridge.dialect import Message, mav
from mavlink_bridge.logs.markers import MarkerReader
from mavlink_bridge.logs.records import CameraTrigger, Home, LogRecord, VehicleSample
from mavlink_bridge.modes import flavour_of, mode_name

__all__ = ["ReadStats", "TlogReader", "TlogWriter"]

_FLUSH_EVERY_S = 0.5
# A record's timestamp is plausible between 2000 and 2100 (µs since 1970).
_T_MIN_US, _T_MAX_US = 946_684_800_000_000, 4_102_444_800_000_000
_V1, _V2 = 0xFE, 0xFD
_SIGNED = 0x01  # MAVLink 2 incompat flag: a 13-byte signature follows
_CHUNK = 1 << 16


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


@dataclass
class ReadStats:
    """How a read went: what was read, and what was not."""

    records: int = 0
    bytes_read: int = 0
    bytes_total: int = 0
    skipped_bytes: int = 0  # bytes that were no record (resynchronised past)
    bad_packets: int = 0  # records whose packet does not decode (CRC, unknown id)
    truncated_at: int | None = None  # byte offset of a last record cut short
    types: dict[str, int] = field(default_factory=dict)


def _packet_length(buf: bytes | bytearray, at: int) -> int | None:
    """Length of the MAVLink packet starting at ``at`` (None: not a packet start)."""
    if at + 3 > len(buf):
        return None
    magic, payload = buf[at], buf[at + 1]
    if magic == _V1:
        return 8 + payload
    if magic == _V2:
        return 12 + payload + (13 if buf[at + 2] & _SIGNED else 0)
    return None


def _record_start(buf: bytes | bytearray, at: int) -> bool:
    t_us = struct.unpack_from(">Q", buf, at)[0]
    return _T_MIN_US <= t_us <= _T_MAX_US and buf[at + 8] in (_V1, _V2)


class _Records:
    """The raw records of a ``.tlog``, streamed: ``(time_s, message)``."""

    def __init__(self, f: BinaryIO, stats: ReadStats) -> None:
        self._f, self.stats = f, stats
        self._buf = bytearray()
        self._pos = 0  # where in _buf the next record starts
        self._offset = 0  # file offset of _buf[0]
        self._parser = mav.MAVLink(None)
        self._parser.robust_parsing = True

    def _fill(self, need: int) -> bool:
        """At least ``need`` bytes from the current position (False at the end)."""
        while len(self._buf) - self._pos < need:
            if self._pos > _CHUNK:  # drop what was read, rarely: cheap on average
                del self._buf[: self._pos]
                self._offset += self._pos
                self._pos = 0
            chunk = self._f.read(_CHUNK)
            if not chunk:
                return False
            self._buf += chunk
        return True

    def _resync(self) -> None:
        """Skip to the next place a record could start (a packet's first byte 8 on)."""
        buf, start = self._buf, self._pos + 9
        hits = [i for i in (buf.find(_V1, start), buf.find(_V2, start)) if i >= 0]
        nxt = min(hits) - 8 if hits else len(buf)
        self.stats.skipped_bytes += nxt - self._pos
        self._pos = nxt

    def __iter__(self) -> Iterator[tuple[float, Message]]:
        while self._fill(9 + 3):
            if not _record_start(self._buf, self._pos):
                self._resync()
                continue
            length = _packet_length(self._buf, self._pos + 8)
            if length is None or not self._fill(8 + length):
                self.stats.truncated_at = self._offset + self._pos
                return
            at = self._pos
            self._pos += 8 + length
            self.stats.records += 1
            self.stats.bytes_read = self._offset + self._pos
            msg = self._decode(bytes(self._buf[at + 8 : self._pos]))
            if msg is not None:
                yield struct.unpack_from(">Q", self._buf, at)[0] / 1e6, msg
        if len(self._buf) > self._pos:
            self.stats.truncated_at = self._offset + self._pos

    def _decode(self, packet: bytes) -> Message | None:
        try:
            msg = self._parser.decode(bytearray(packet))
        except Exception:  # pymavlink raises its own MAVError and others on bad bytes
            self.stats.bad_packets += 1
            return None
        kind = msg.get_type()
        self.stats.types[kind] = self.stats.types.get(kind, 0) + 1
        return msg


@dataclass
class _Vehicle:
    """What the log has said about the vehicle so far."""

    system: int = 0
    autopilot: int = 0
    armed: bool | None = None
    mode: str | None = None
    attitude: tuple[float, float, float] = (math.nan, math.nan, math.nan)
    local: tuple[tuple[float, float, float], tuple[float, float, float]] | None = None
    has_global: bool = False


class TlogReader:
    """One vehicle's records from a ``.tlog``, streamed.

    Parameters
    ----------
    path : str or Path
    system : int, optional
        The vehicle to read (a log of several); by default the first autopilot heard.

    Attributes
    ----------
    format : str
        ``"tlog"``.
    time_base : str
        ``"unix"``: record times are the ground station's clock.
    stats : ReadStats
        Filled in as :meth:`records` is read.
    systems : set of int
        Every autopilot system heard (filled in as the log is read).
    """

    format = "tlog"
    time_base = "unix"

    def __init__(self, path: str | Path, *, system: int | None = None) -> None:
        self.path = Path(path)
        self.wanted = system
        self.stats = ReadStats(bytes_total=self.path.stat().st_size)
        self.systems: set[int] = set()

    def records(self) -> Iterator[LogRecord]:
        """Every record of the vehicle (and our photo markers), in log order."""
        v = _Vehicle(system=self.wanted or 0)
        markers = MarkerReader()
        with open(self.path, "rb") as f:
            for time_s, msg in _Records(f, self.stats):
                if msg.get_type() == "STATUSTEXT" and msg.get_srcComponent() != 1:
                    marker = markers.feed(msg, time_s)  # ours come from the ground side
                    if marker is not None:
                        yield marker
                    continue
                record = self._vehicle_record(v, time_s, msg)
                if record is not None:
                    yield record

    def packets(self) -> Iterator[tuple[float, bytes]]:
        """The vehicle's own packets as recorded (every component of its system), with
        their times: what a live re-publication sends."""
        v = _Vehicle(system=self.wanted or 0)
        with open(self.path, "rb") as f:
            for time_s, msg in _Records(f, self.stats):
                if v.system == 0 or msg.get_type() == "HEARTBEAT":
                    self._vehicle_record(v, time_s, msg)  # which system, which are heard
                if v.system != 0 and msg.get_srcSystem() == v.system:
                    yield time_s, bytes(msg.get_msgbuf())

    def _vehicle_record(self, v: _Vehicle, time_s: float, msg: Message) -> LogRecord | None:
        kind, src = msg.get_type(), msg.get_srcSystem()
        if msg.get_srcComponent() != mav.MAV_COMP_ID_AUTOPILOT1:
            # a ground station, a companion computer; a camera of the vehicle says when
            # it took a photo
            if kind in _CAMERA and src == v.system:
                return _HANDLERS[kind](v, time_s, msg)
            return None
        if kind == "HEARTBEAT":
            if msg.type == mav.MAV_TYPE_GCS or msg.autopilot == mav.MAV_AUTOPILOT_INVALID:
                return None
            self.systems.add(src)
        if v.system == 0:
            v.system = src  # the first autopilot heard is the vehicle
        if src != v.system:
            return None
        if kind == "HEARTBEAT":
            v.autopilot = msg.autopilot
            v.armed = bool(msg.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
            v.mode = _mode(msg)
            return None
        handle = _HANDLERS.get(kind)
        return None if handle is None else handle(v, time_s, msg)


def _mode(hb: Message) -> str:
    """A heartbeat's mode, by the autopilot family and, for ArduPilot, the vehicle type
    (Copter, Plane and Rover number their modes differently)."""
    if flavour_of(hb.autopilot) == "ardupilot":
        names = mavutil.mode_mapping_bynumber(hb.type)
        if names is not None:
            return str(names.get(hb.custom_mode, f"UNKNOWN({hb.custom_mode})"))
    return mode_name(flavour_of(hb.autopilot), hb.custom_mode)


def _sample(
    v: _Vehicle, time_s: float, source: str, lat: float, lon: float, amsl: float, rel: float
) -> VehicleSample:
    local = v.local
    return VehicleSample(
        time_s, v.system, lat, lon, amsl, rel,
        None if local is None else local[0], None if local is None else local[1],
        *v.attitude, v.armed, v.mode, source,
    )  # fmt: skip


def _global(v: _Vehicle, time_s: float, m: Message) -> VehicleSample:
    v.has_global = True
    fix = (m.lat, m.lon) != (0, 0)  # 0, 0: no fix yet, and no altitude either
    nan = math.nan
    lat, lon, amsl = (m.lat / 1e7, m.lon / 1e7, m.alt / 1e3) if fix else (nan, nan, nan)
    s = _sample(v, time_s, "GLOBAL_POSITION_INT", lat, lon, amsl, m.relative_alt / 1e3)
    if s.velocity_ned_m_s is None:  # no LOCAL_POSITION_NED: this message's own velocity
        s = dataclasses.replace(s, velocity_ned_m_s=(m.vx / 100.0, m.vy / 100.0, m.vz / 100.0))
    return s


def _local(v: _Vehicle, time_s: float, m: Message) -> VehicleSample | None:
    v.local = ((float(m.x), float(m.y), float(m.z)), (float(m.vx), float(m.vy), float(m.vz)))
    if v.has_global:
        return None  # the global position is the sample; this one rides along with it
    nan = math.nan
    return _sample(v, time_s, "LOCAL_POSITION_NED", nan, nan, nan, -float(m.z))


def _attitude(v: _Vehicle, time_s: float, m: Message) -> None:
    v.attitude = (math.degrees(m.roll), math.degrees(m.pitch), math.degrees(m.yaw) % 360.0)


def _home(v: _Vehicle, time_s: float, m: Message) -> Home:
    return Home(time_s, m.latitude / 1e7, m.longitude / 1e7, m.altitude / 1e3,
                origin=m.get_type() == "GPS_GLOBAL_ORIGIN")  # fmt: skip


def _camera_feedback(v: _Vehicle, time_s: float, m: Message) -> CameraTrigger:
    return CameraTrigger(time_s, m.lat / 1e7, m.lng / 1e7, float(m.alt_msl), int(m.img_idx))


def _camera_trigger(v: _Vehicle, time_s: float, m: Message) -> CameraTrigger:
    nan = math.nan
    return CameraTrigger(time_s, nan, nan, nan, int(m.seq))


def _image_captured(v: _Vehicle, time_s: float, m: Message) -> CameraTrigger:
    return CameraTrigger(time_s, m.lat / 1e7, m.lon / 1e7, m.alt / 1e3, int(m.image_index))


_CAMERA = ("CAMERA_FEEDBACK", "CAMERA_TRIGGER", "CAMERA_IMAGE_CAPTURED")
_Handler = Callable[[_Vehicle, float, Message], LogRecord | None]
_HANDLERS: dict[str, _Handler] = {
    "GLOBAL_POSITION_INT": _global,
    "LOCAL_POSITION_NED": _local,
    "ATTITUDE": _attitude,
    "HOME_POSITION": _home,
    "GPS_GLOBAL_ORIGIN": _home,
    "CAMERA_FEEDBACK": _camera_feedback,
    "CAMERA_TRIGGER": _camera_trigger,
    "CAMERA_IMAGE_CAPTURED": _image_captured,
}
