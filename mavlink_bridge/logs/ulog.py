"""PX4 ULog ``.ulg`` files, read with pyulog.

PX4's topics and fields have changed between versions; the reader takes whichever the
log has, in order of preference:

- position: ``vehicle_global_position`` (degrees), else ``sensor_gps`` (``latitude_deg``
  in v1.14+, or ``lat`` × 1e7), else ``vehicle_gps_position`` (``lat`` × 1e7, ``alt`` in
  mm); without any, ``vehicle_local_position`` alone (no geodetic position);
- local position and velocity: ``vehicle_local_position``;
- attitude: ``vehicle_attitude`` (quaternion);
- arming and mode: ``vehicle_status`` (``arming_state``, ``nav_state``);
- home: ``home_position`` (its local ``z`` makes heights above home; without it they
  are above the EKF's origin); photos: ``camera_capture``.

One sample per message of the position topic, with the latest of the others at that
time (never interpolated). Times are Unix seconds when the GPS gives UTC
(``time_utc_usec``), else seconds since boot (``time_base = "boot"``). pyulog loads the
topics it is asked for whole, so memory follows their size (only these topics are
loaded).
"""

from __future__ import annotations

import contextlib
import heapq
import io
import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from mavlink_bridge.dialect import mav
from mavlink_bridge.logs.damaged import refused
from mavlink_bridge.logs.records import CameraTrigger, Home, LogRecord, VehicleSample

__all__ = ["UlogReader"]

_TOPICS = [
    "vehicle_global_position",
    "sensor_gps",
    "vehicle_gps_position",
    "vehicle_local_position",
    "vehicle_attitude",
    "vehicle_status",
    "home_position",
    "camera_capture",
]
_POSITION_TOPICS = ("vehicle_global_position", "sensor_gps", "vehicle_gps_position")
_ARMED = 2  # vehicle_status.arming_state
# vehicle_status.vehicle_type → MAV_TYPE (for logs without system_type)
_MAV_TYPES = {1: mav.MAV_TYPE_QUADROTOR, 2: mav.MAV_TYPE_FIXED_WING, 3: mav.MAV_TYPE_GROUND_ROVER}
# vehicle_status.nav_state → the mode names PX4's ground stations show.
_NAV_STATES = {
    0: "MANUAL", 1: "ALTCTL", 2: "POSCTL", 3: "MISSION", 4: "HOLD", 5: "RTL",
    10: "ACRO", 12: "DESCEND", 13: "TERMINATION", 14: "OFFBOARD", 15: "STABILIZED",
    17: "TAKEOFF", 18: "LAND", 19: "FOLLOW_TARGET", 20: "PRECLAND", 21: "ORBIT",
}  # fmt: skip


# What pyulog may read of a file before it is taken to be going round in circles. Read
# whole, it takes each byte about twice, in two calls a message; stepping over a
# damaged stretch byte by byte, two calls and up to 64 KiB a byte.
_READS_PER_BYTE = 8
_READ_SLACK = 100_000
_BYTES_PER_BYTE = 64 << 10


class _GoingRound(Exception):
    """pyulog read far more than the file holds: it is looping over a damaged part."""


class _BoundedFile:
    """The log file as pyulog reads it (``read``, ``seek``, ``tell``, ``close``), with a
    cap on the reads. pyulog 1.3 steps back over a message it finds damaged by the size
    its header claims, also when the file ended before that many bytes: a damaged
    header near the end can send it back to where it started, for ever."""

    def __init__(self, path: Path) -> None:
        size = path.stat().st_size
        self._reads_left = _READS_PER_BYTE * size + _READ_SLACK
        self._bytes_left = _BYTES_PER_BYTE * (size + _READ_SLACK)
        self._file = open(path, "rb")  # closed by pyulog, or by _ulog when it raises

    def read(self, n: int = -1) -> bytes:
        data = self._file.read(n)
        self._reads_left -= 1
        self._bytes_left -= len(data)
        if self._reads_left < 0 or self._bytes_left < 0:
            raise _GoingRound("it read far more than the file holds, and went on")
        return data

    def seek(self, offset: int, whence: int = 0) -> int:
        return self._file.seek(offset, whence)

    def tell(self) -> int:
        return self._file.tell()

    def close(self) -> None:
        self._file.close()


def _ulog(path: Path) -> Any:
    from pyulog import ULog  # here, not at import: most runs read no .ulg

    source = _BoundedFile(path)
    try:
        with contextlib.redirect_stdout(io.StringIO()):  # pyulog prints what it finds odd
            return ULog(source, message_name_filter_list=_TOPICS)
    # pyulog meets a damaged file with whatever its parsing hits (a seek before the
    # start, a short struct, a bad index, undecodable names): all mean the same here.
    except Exception as exc:
        source.close()
        raise refused(path, "is a ULog that pyulog cannot read", exc) from None


def _geodetic(topic: str, d: dict[str, np.ndarray]) -> tuple[np.ndarray, ...]:
    """``(lat_deg, lon_deg, alt_amsl_m)`` arrays of a position topic, whatever its
    field names and units."""
    if "latitude_deg" in d:
        return d["latitude_deg"], d["longitude_deg"], d["altitude_msl_m"]
    lat, lon, alt = d["lat"], d["lon"], d["alt"]
    if topic == "vehicle_global_position":
        return lat, lon, alt
    # sensor_gps before v1.14 and vehicle_gps_position: 1e-7 degrees, millimetres
    return lat / 1e7, lon / 1e7, alt / 1e3


def _euler_deg(q: np.ndarray) -> np.ndarray:
    """Roll, pitch (±180°) and yaw (0–360°) of quaternions ``(w, x, y, z)``, shape
    ``(n, 4)``; shape ``(n, 3)``."""
    w, x, y, z = q.T.astype(np.float64)
    with np.errstate(all="ignore"):  # a damaged log's quaternion gives NaN, not a warning
        roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
        pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
        yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
        return np.degrees(np.stack([roll, pitch, yaw % (2 * np.pi)], axis=1))


_Record = VehicleSample | Home | CameraTrigger


def _time_of(r: _Record) -> float:
    return r.time_s


class _Latest:
    """The latest row of a topic at or before a time (sample-and-hold)."""

    def __init__(self, t_us: np.ndarray, values: np.ndarray) -> None:
        self.t_us, self.values = t_us, values

    def at(self, t_us: int) -> Any:
        i = int(np.searchsorted(self.t_us, t_us, side="right")) - 1
        return None if i < 0 else self.values[i]


class UlogReader:
    """One vehicle's records from a PX4 ``.ulg`` (see the module).

    Attributes
    ----------
    format : str
        ``"ulog"``.
    time_base : str
        ``"unix"`` or ``"boot"``.
    mav_type : int
        The vehicle's MAV_TYPE (from ``vehicle_status``; quadrotor by default).
    """

    format = "ulog"

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.time_base = "boot"
        self.systems = {1}
        self.topics: list[str] = []
        self.mav_type = mav.MAV_TYPE_QUADROTOR
        self.warnings: list[str] = []

    def records(self) -> Iterator[LogRecord]:
        """Every record of the log, in time order."""
        log = _ulog(self.path)
        data = {d.name: d.data for d in log.data_list if d.multi_id == 0}
        self.topics = sorted(data)
        self._vehicle_type(data.get("vehicle_status"))
        offset_s = self._clock(data)
        if getattr(log, "file_corruption", False):
            self.warnings.append("pyulog found the file corrupt: read what it could")
        # merged, not sorted: each topic is in time order (a sample before its home)
        streams: list[Iterator[_Record]] = [
            self._samples(data, offset_s),
            _homes(data, offset_s),
            _captures(data, offset_s),
        ]
        yield from heapq.merge(*streams, key=_time_of)

    def _vehicle_type(self, status: dict[str, np.ndarray] | None) -> None:
        if status is None or not status["timestamp"].size:
            return
        if "system_type" in status:  # the MAV_TYPE itself
            self.mav_type = int(status["system_type"][0])
        elif "vehicle_type" in status:
            self.mav_type = _MAV_TYPES.get(int(status["vehicle_type"][0]), self.mav_type)

    def _clock(self, data: dict[str, dict[str, np.ndarray]]) -> float:
        """Seconds to add to ``timestamp / 1e6`` for Unix time (0: boot time)."""
        for topic in ("sensor_gps", "vehicle_gps_position"):
            d = data.get(topic)
            if d is not None and "time_utc_usec" in d:
                utc = d["time_utc_usec"].astype(np.float64)
                good = utc > 0
                if good.any():
                    self.time_base = "unix"
                    return float(np.median(utc[good] - d["timestamp"][good]) / 1e6)
        return 0.0

    def _samples(
        self, data: dict[str, dict[str, np.ndarray]], offset_s: float
    ) -> Iterator[VehicleSample]:
        topic = next((t for t in _POSITION_TOPICS if t in data), None)
        local = data.get("vehicle_local_position")
        if topic is not None:
            t_us = data[topic]["timestamp"]
            lat, lon, amsl = _geodetic(topic, data[topic])
        elif local is not None:
            t_us = local["timestamp"]
            lat = lon = amsl = np.full(t_us.size, np.nan)
        else:
            return
        context = _Context(data)
        source = topic or "vehicle_local_position"
        for t, la, lo, al in zip(t_us, lat, lon, amsl, strict=True):
            yield context.sample(int(t), float(t) / 1e6 + offset_s, float(la), float(lo),
                                 float(al), source)  # fmt: skip


class _Context:
    """What the other topics say at a time."""

    def __init__(self, data: dict[str, dict[str, np.ndarray]]) -> None:
        self.local = self.velocity = self.attitude = self.status = self.home_z = None
        home = data.get("home_position")
        if home is not None and "z" in home:  # home in the local frame: heights from it
            self.home_z = _Latest(home["timestamp"], home["z"])
        lp = data.get("vehicle_local_position")
        if lp is not None:
            self.local = _Latest(lp["timestamp"], np.stack([lp["x"], lp["y"], lp["z"]], 1))
            self.velocity = _Latest(lp["timestamp"], np.stack([lp["vx"], lp["vy"], lp["vz"]], 1))
        att = data.get("vehicle_attitude")
        if att is not None:
            q = np.stack([att[f"q[{k}]"] for k in range(4)], axis=1)
            self.attitude = _Latest(att["timestamp"], _euler_deg(q))
        st = data.get("vehicle_status")
        if st is not None:
            self.status = _Latest(
                st["timestamp"], np.stack([st["arming_state"], st["nav_state"]], 1)
            )

    def sample(
        self, t_us: int, time_s: float, lat: float, lon: float, amsl: float, source: str
    ) -> VehicleSample:
        local = None if self.local is None else self.local.at(t_us)
        vel = None if self.velocity is None else self.velocity.at(t_us)
        att = None if self.attitude is None else self.attitude.at(t_us)
        st = None if self.status is None else self.status.at(t_us)
        home_z = None if self.home_z is None else self.home_z.at(t_us)
        nan = math.nan
        rel = nan if local is None else float(home_z or 0.0) - float(local[2])
        return VehicleSample(
            time_s, 1, lat, lon, amsl, rel,
            None if local is None else (float(local[0]), float(local[1]), float(local[2])),
            None if vel is None else (float(vel[0]), float(vel[1]), float(vel[2])),
            *((nan, nan, nan) if att is None else (float(att[0]), float(att[1]), float(att[2]))),
            None if st is None else bool(st[0] == _ARMED),
            None if st is None else _NAV_STATES.get(int(st[1]), f"UNKNOWN({int(st[1])})"),
            source,
        )  # fmt: skip


def _homes(data: dict[str, dict[str, np.ndarray]], offset_s: float) -> Iterator[Home]:
    d = data.get("home_position")
    if d is None:
        return
    for t, la, lo, al in zip(d["timestamp"], d["lat"], d["lon"], d["alt"], strict=True):
        yield Home(float(t) / 1e6 + offset_s, float(la), float(lo), float(al))


def _captures(data: dict[str, dict[str, np.ndarray]], offset_s: float) -> Iterator[CameraTrigger]:
    d = data.get("camera_capture")
    if d is None:
        return
    index = d["seq"] if "seq" in d else np.arange(d["timestamp"].size)
    for t, la, lo, al, k in zip(d["timestamp"], d["lat"], d["lon"], d["alt"], index,
                                strict=True):  # fmt: skip
        yield CameraTrigger(float(t) / 1e6 + offset_s, float(la), float(lo), float(al), int(k))
