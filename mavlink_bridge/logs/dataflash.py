"""ArduPilot DataFlash ``.bin`` logs, read with pymavlink's DFReader.

Times are Unix seconds from the log's GPS week and milliseconds (DFReader's clock; a
log without GPS time keeps seconds since boot, ``time_base = "boot"``). The position
is POS (the EKF's estimate) where the log has it, else GPS; velocity comes from the
EKF (XKF1 / NKF1) or, failing that, GPS speed and course; attitude from ATT; the mode
from MODE (named by the vehicle type the log announces: Copter, Plane, Rover); arming
from ARM or the EV events; home and the EKF origin from ORGN; photos from CAM / TRIG.
"""

from __future__ import annotations

import contextlib
import io
import math
import os
import re
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from pymavlink import DFReader

from mavlink_bridge.dialect import Message, mav
from mavlink_bridge.logs.damaged import refused
from mavlink_bridge.logs.records import CameraTrigger, Home, LogRecord, VehicleSample
from mavlink_bridge.logs.tlog import ReadStats

__all__ = ["DataflashReader"]

_EV_ARMED, _EV_DISARMED = 10, 11
_BATCH = 2000  # messages decoded per batch (memory stays flat)
_SKIPPED = re.compile(r"Skipped (\d+) bad bytes")
_TAIL = 528  # DFReader's own "garbage at the end" bound, bytes
_ORGN_EKF_ORIGIN = 0


@dataclass
class _State:
    velocity: tuple[float, float, float] | None = None
    ekf_velocity: bool = False  # the EKF's velocity seen: GPS speed no longer used
    attitude: tuple[float, float, float] = (math.nan, math.nan, math.nan)
    armed: bool | None = None
    has_pos: bool = False


@contextlib.contextmanager
def _quiet(sink: io.StringIO) -> Iterator[None]:
    with contextlib.redirect_stdout(sink), contextlib.redirect_stderr(sink):
        yield


@contextlib.contextmanager
def _quiet_fd2() -> Iterator[None]:
    """Silence file descriptor 2 too: DFReader's compiled indexer writes to it
    directly, a line per bad byte."""
    try:
        saved = os.dup(2)
    except OSError:  # no stderr at all: nothing to silence
        yield
        return
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 2)
            yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


class DataflashReader:
    """One vehicle's records from an ArduPilot DataFlash ``.bin`` (see the module).

    Attributes
    ----------
    format : str
        ``"dataflash"``.
    time_base : str
        ``"unix"`` once the log's GPS time is known, else ``"boot"``.
    messages : int
        Messages read so far.
    stats : ReadStats
        What was read and skipped (filled in as :meth:`records` is read).
    mav_type : int
        The vehicle's MAV_TYPE (quadrotor, fixed wing, rover...), from the log's
        firmware message.
    """

    format = "dataflash"

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.time_base = "boot"
        self.messages = 0
        self.stats = ReadStats(bytes_total=self.path.stat().st_size)
        self.systems = {1}
        self.mav_type = mav.MAV_TYPE_GENERIC  # the log's first message says which

    def records(self) -> Iterator[LogRecord]:
        """Every record of the log, in log order."""
        sink = io.StringIO()
        try:
            with _quiet(sink), _quiet_fd2():  # DFReader prints what it skips: counted
                log = DFReader.DFReader_binary(str(self.path), zero_time_base=False)
        except Exception as exc:  # a damaged header: DFReader raises whatever it hits
            raise refused(self.path, "is a DataFlash log DFReader cannot read", exc) from None
        state = _State()
        try:
            while True:
                with _quiet(sink):
                    batch = self._batch(log)
                self._note(log, sink, len(batch))
                types = self.stats.types
                for m, mode, mav_type in batch:
                    self.messages += 1
                    kind = m.get_type()
                    types[kind] = types.get(kind, 0) + 1
                    self.mav_type = mav_type
                    try:
                        record = self._record(state, m, mode)
                    # A damaged FMT leaves a message without the fields of its type.
                    except (AttributeError, KeyError, TypeError, ValueError):
                        self.stats.bad_packets += 1
                        continue
                    if record is not None:
                        yield record
                if len(batch) < _BATCH:
                    return
        finally:
            log.close()

    def _batch(self, log: DFReader.DFReader_binary) -> list[tuple[Message, str | None, int]]:
        try:
            return _batch(log)
        except Exception as exc:  # a damaged format or message further on
            where = f"DFReader stopped at byte {int(log.offset)} of {log.data_len}"
            raise refused(
                self.path, f"{where}; the {self.messages} messages before it were read", exc
            ) from None

    def _note(self, log: DFReader.DFReader_binary, sink: io.StringIO, batch: int) -> None:
        """What a batch read and skipped, into ``stats``."""
        st = self.stats
        st.records, st.bytes_read = self.messages + batch, int(log.offset)
        text = sink.getvalue()
        sink.seek(0)
        sink.truncate()
        st.skipped_bytes += sum(int(n) for n in _SKIPPED.findall(text))
        if log.data_len - log.offset > 0 and st.truncated_at is None and log.remaining < _TAIL:
            st.truncated_at = int(log.offset)

    def _record(self, state: _State, m: Message, mode: str | None) -> LogRecord | None:
        kind = m.get_type()
        if kind == "GPS" and getattr(m, "GWk", 0):
            self.time_base = "unix"
        handle = _HANDLERS.get(kind)
        return None if handle is None else handle(state, m, float(m._timestamp), mode)


def _batch(log: DFReader.DFReader_binary) -> list[tuple[Message, str | None, int]]:
    """Up to ``_BATCH`` messages, each with the mode and vehicle type DFReader knew
    right after reading it (it updates both as it reads)."""
    out = []
    for _ in range(_BATCH):
        m = log.recv_match()
        if m is None:
            break
        mode = log.flightmode if log.flightmode not in (None, "UNKNOWN") else None
        out.append((m, mode, int(log.mav_type)))
    return out


def _sample(
    state: _State, m: Message, t: float, mode: str | None, source: str, rel: float
) -> VehicleSample:
    lat, lon = float(m.Lat), float(m.Lng)
    if lat == 0.0 and lon == 0.0:  # no fix yet
        lat = lon = math.nan
    return VehicleSample(
        t, 1, lat, lon, float(m.Alt), rel, None, state.velocity, *state.attitude,
        state.armed, mode, source,
    )  # fmt: skip


def _pos(state: _State, m: Message, t: float, mode: str | None) -> VehicleSample:
    state.has_pos = True
    return _sample(state, m, t, mode, "POS", float(getattr(m, "RelHomeAlt", math.nan)))


def _gps(state: _State, m: Message, t: float, mode: str | None) -> VehicleSample | None:
    if not state.ekf_velocity:
        course = math.radians(float(m.GCrs))
        spd = float(m.Spd)
        state.velocity = (spd * math.cos(course), spd * math.sin(course), float(m.VZ))
    if state.has_pos:
        return None  # the EKF's position is the sample
    return _sample(state, m, t, mode, "GPS", math.nan)


def _ekf(state: _State, m: Message, t: float, mode: str | None) -> None:
    if getattr(m, "C", 0) == 0:  # the primary core only
        state.velocity = (float(m.VN), float(m.VE), float(m.VD))
        state.ekf_velocity = True


def _att(state: _State, m: Message, t: float, mode: str | None) -> None:
    state.attitude = (float(m.Roll), float(m.Pitch), float(m.Yaw) % 360.0)


def _arm(state: _State, m: Message, t: float, mode: str | None) -> None:
    state.armed = bool(m.ArmState)


def _event(state: _State, m: Message, t: float, mode: str | None) -> None:
    if m.Id in (_EV_ARMED, _EV_DISARMED):
        state.armed = m.Id == _EV_ARMED


def _origin(state: _State, m: Message, t: float, mode: str | None) -> Home:
    origin = m.Type == _ORGN_EKF_ORIGIN
    return Home(t, float(m.Lat), float(m.Lng), float(m.Alt), origin=origin)


def _camera(state: _State, m: Message, t: float, mode: str | None) -> CameraTrigger:
    return CameraTrigger(t, float(m.Lat), float(m.Lng), float(m.Alt), int(getattr(m, "Img", 0)))


_HANDLERS = {
    "POS": _pos,
    "GPS": _gps,
    "XKF1": _ekf,
    "NKF1": _ekf,
    "ATT": _att,
    "ARM": _arm,
    "EV": _event,
    "ORGN": _origin,
    "CAM": _camera,
    "TRIG": _camera,
}
