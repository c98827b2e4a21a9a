"""A log's samples as the MAVLink an autopilot would have sent (for ``.ulg`` and ``.bin``).

An on-board log holds no MAVLink, so a live re-publication synthesises the telemetry a
ground station needs to show the flight: HEARTBEAT (about once a second, with the
logged mode and arming state), GLOBAL_POSITION_INT, GPS_RAW_INT (a 3-D fix while the
log has a position: MAVSDK publishes positions only with one), LOCAL_POSITION_NED,
ATTITUDE and HOME_POSITION (about once a second once home is known: the log's, else
the first position). ``time_boot_ms`` counts from the log's first sample.
"""

from __future__ import annotations

import math

from pymavlink import mavutil

from mavlink_bridge.dialect import Message, mav
from mavlink_bridge.frames import Anchor
from mavlink_bridge.logs.records import Home, LogRecord, VehicleSample
from mavlink_bridge.modes import PX4_MODES

__all__ = ["Synthesizer"]

_EVERY_S = 1.0  # heartbeat and home period


def _custom_mode(autopilot: int, mav_type: int, mode: str | None) -> int:
    """The heartbeat's ``custom_mode`` of a logged mode name (0 when unknown)."""
    if mode is None:
        return 0
    if autopilot == mav.MAV_AUTOPILOT_PX4:
        code = PX4_MODES.get(mode)
        return 0 if code is None else code[0] << 16 | code[1] << 24
    return int((mavutil.mode_mapping_byname(mav_type) or {}).get(mode, 0))


class Synthesizer:
    """Turns records into packets, one record at a time.

    Parameters
    ----------
    autopilot : int
        MAV_AUTOPILOT of the heartbeat (PX4 for ``.ulg``, ArduPilot for ``.bin``).
    mav_type : int
        MAV_TYPE of the heartbeat.
    system : int
        The system id the packets come from (component 1, the autopilot).
    """

    def __init__(self, autopilot: int, mav_type: int, system: int = 1) -> None:
        self.autopilot, self.mav_type = autopilot, mav_type
        self.encoder = mav.MAVLink(None, srcSystem=system, srcComponent=1)
        self._t0: float | None = None
        self._home: Anchor | None = None
        self._last_heartbeat = self._last_home = -math.inf

    def packets(self, record: LogRecord) -> list[bytes]:
        """What the vehicle would have sent at this record."""
        if isinstance(record, Home) and not record.origin and math.isfinite(record.lat_deg):
            self._home = Anchor(record.lat_deg, record.lon_deg, record.alt_amsl_m)
            self._last_home = -math.inf  # send it with the next sample
            return []
        if not isinstance(record, VehicleSample):
            return []
        s = record
        if self._t0 is None:
            self._t0 = s.time_s
        if self._home is None and s.has_global and math.isfinite(s.alt_amsl_m):
            self._home = Anchor(s.lat_deg, s.lon_deg, s.alt_amsl_m - _finite(s.alt_rel_m))
        ms = round(max(s.time_s - self._t0, 0.0) * 1000) & 0xFFFFFFFF
        msgs = []
        if s.time_s - self._last_heartbeat >= _EVERY_S:
            self._last_heartbeat = s.time_s
            msgs.append(self._heartbeat(s))
        if s.has_global:
            msgs += self._global(s, ms)
        local = self._local(s)
        if local is not None:
            msgs.append(self.encoder.local_position_ned_encode(ms, *local))
        if math.isfinite(s.roll_deg):
            r, p, y = (math.radians(a) for a in (s.roll_deg, s.pitch_deg, s.yaw_deg))
            msgs.append(self.encoder.attitude_encode(ms, r, p, _wrap_pi(y), 0.0, 0.0, 0.0))
        if self._home is not None and s.time_s - self._last_home >= _EVERY_S:
            self._last_home = s.time_s
            h = self._home
            msgs.append(self.encoder.home_position_encode(
                int(h.lat_deg * 1e7), int(h.lon_deg * 1e7), int(h.alt_amsl_m * 1000),
                0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0))  # fmt: skip
        return [m.pack(self.encoder) for m in msgs]

    def _heartbeat(self, s: VehicleSample) -> Message:
        base = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if s.armed:
            base |= mav.MAV_MODE_FLAG_SAFETY_ARMED
        state = mav.MAV_STATE_ACTIVE if s.armed else mav.MAV_STATE_STANDBY
        custom = _custom_mode(self.autopilot, self.mav_type, s.mode)
        return self.encoder.heartbeat_encode(self.mav_type, self.autopilot, base, custom, state)

    def _global(self, s: VehicleSample, ms: int) -> list[Message]:
        lat, lon = round(s.lat_deg * 1e7), round(s.lon_deg * 1e7)
        amsl_mm = round(_finite(s.alt_amsl_m) * 1000)
        rel_mm = round(_finite(s.alt_rel_m) * 1000)
        vn, ve, vd = s.velocity_ned_m_s or (0.0, 0.0, 0.0)
        hdg = round(s.yaw_deg * 100) % 36000 if math.isfinite(s.yaw_deg) else 65535
        cog = int(math.degrees(math.atan2(ve, vn)) % 360 * 100)
        return [
            self.encoder.global_position_int_encode(
                ms, lat, lon, amsl_mm, rel_mm, _cm(vn), _cm(ve), _cm(vd), hdg),
            self.encoder.gps_raw_int_encode(
                ms * 1000, mav.GPS_FIX_TYPE_3D_FIX, lat, lon, amsl_mm, 65535, 65535,
                _cm(math.hypot(vn, ve)) & 0xFFFF, cog, 10),
        ]  # fmt: skip

    def _local(self, s: VehicleSample) -> tuple[float, ...] | None:
        v = s.velocity_ned_m_s or (0.0, 0.0, 0.0)
        if s.local_ned_m is not None:
            return (*s.local_ned_m, *v)
        if self._home is None or not (s.has_global and math.isfinite(s.alt_amsl_m)):
            return None
        n, e, up = self._home.to_local(s.lat_deg, s.lon_deg, s.alt_amsl_m)
        return (n, e, -up, *v)


def _finite(x: float) -> float:
    return x if math.isfinite(x) else 0.0


def _cm(v: float) -> int:
    return round(max(min(v * 100.0, 32767.0), -32768.0))


def _wrap_pi(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi
