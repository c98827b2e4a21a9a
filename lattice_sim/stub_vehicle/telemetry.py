"""What the stub vehicle tells its clients: telemetry encoders, by message id, and rates.

HEARTBEAT at 1 Hz of vehicle time (the flavour's autopilot type and custom-mode
encoding); GLOBAL_POSITION_INT, LOCAL_POSITION_NED, ATTITUDE at 10 Hz; SYS_STATUS,
GPS_RAW_INT, BATTERY_STATUS at 2 Hz; EXTENDED_SYS_STATE, SYSTEM_TIME, MISSION_CURRENT
at 1 Hz; HOME_POSITION every 5 s; GPS_GLOBAL_ORIGIN and AUTOPILOT_VERSION on request
only. SET_MESSAGE_INTERVAL changes a streamed message's period (the legacy firmware
has no such command: its periods come from :mod:`.streams`, all off at first). Before
the GPS has a fix there is no global position, home or origin. Reported positions carry the
configured GPS noise; the vehicle flies its true position. ``docs/mavlink.md`` has the
fields and units.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from lattice_sim.stub_vehicle.autopilot import Autopilot, Outbox
from lattice_sim.stub_vehicle.firmware import version_of
from lattice_sim.stub_vehicle.flavours import Behaviour
from mavlink_bridge.dialect import Message, mav

__all__ = ["DEFAULT_PERIODS_S", "ENCODERS", "Telemetry"]

DEFAULT_PERIODS_S: dict[int, float] = {
    mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 0.1,
    mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 0.1,
    mav.MAVLINK_MSG_ID_ATTITUDE: 0.1,
    mav.MAVLINK_MSG_ID_SYS_STATUS: 0.5,
    mav.MAVLINK_MSG_ID_GPS_RAW_INT: 0.5,
    mav.MAVLINK_MSG_ID_BATTERY_STATUS: 0.5,
    mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 1.0,
    mav.MAVLINK_MSG_ID_SYSTEM_TIME: 1.0,
    mav.MAVLINK_MSG_ID_HOME_POSITION: 5.0,
    mav.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0,
}
"""Vehicle-time period (s) of each streamed message, by message id, in sending order."""

_HEARTBEAT_PERIOD_S = 1.0
# Sensors reported present, enabled and healthy in SYS_STATUS.
_SENSORS = (
    mav.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mav.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mav.MAV_SYS_STATUS_SENSOR_3D_MAG
    | mav.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | mav.MAV_SYS_STATUS_SENSOR_GPS
    | mav.MAV_SYS_STATUS_AHRS
    | mav.MAV_SYS_STATUS_PREARM_CHECK
)
_NEEDS_FIX = frozenset(
    {
        mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
        mav.MAVLINK_MSG_ID_HOME_POSITION,
        mav.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN,
    }
)
_UNUSED_CELLS_MV = 65535


class Telemetry:
    """The messages of one vehicle, on request and streamed at their rates.

    Parameters
    ----------
    autopilot : Autopilot
        Whose state is reported.
    send : callable
        Sends a message (through the link's faults).
    gps_noise_m : callable
        ``gps_noise_m(sigma_m)``: a noise draw, ndarray, shape (3,) (from the link's
        seeded generator).
    """

    def __init__(
        self,
        autopilot: Autopilot,
        send: Outbox,
        gps_noise_m: Callable[[float], np.ndarray],
    ) -> None:
        self.autopilot = autopilot
        self.config = autopilot.config
        self._send = send
        self._gps_noise_m = gps_noise_m
        self.periods_s = dict(DEFAULT_PERIODS_S)
        self._next_send_s: dict[int, float] = dict.fromkeys(self.periods_s, 0.0)
        self._next_heartbeat_s = 0.0

    @property
    def time_ms(self) -> int:
        """Vehicle time as the uint32 ``time_boot_ms`` fields carry it."""
        return int(self.autopilot.time_s * 1000) & 0xFFFFFFFF

    @property
    def time_us(self) -> int:
        return int(self.autopilot.time_s * 1e6)

    def reported_position_ned_m(self) -> np.ndarray:
        """Where the GPS says the vehicle is: the truth plus seeded noise, shape (3,)."""
        sigma = self.config.gps_noise_m
        p = self.autopilot.kin.position_ned_m
        return p if sigma == 0 else p + self._gps_noise_m(sigma)

    def message(self, msg_id: int) -> Message | None:
        """Message ``msg_id`` as it stands, or None (not one of ours, or no fix yet)."""
        if msg_id in _NEEDS_FIX and not self.autopilot.gps_fixed:
            return None
        encode = ENCODERS.get(msg_id)
        return None if encode is None else encode(self)

    def send_once(self, msg_id: int) -> bool:
        """Send message ``msg_id`` now; False when there is none to send."""
        msg = self.message(msg_id)
        if msg is None:
            return False
        self._send(msg)
        return True

    def set_interval(self, msg_id: int, interval_us: float) -> int:
        """MAV_CMD_SET_MESSAGE_INTERVAL: 0 the default rate, negative off; a MAV_RESULT."""
        if msg_id == mav.MAVLINK_MSG_ID_HEARTBEAT:
            return mav.MAV_RESULT_ACCEPTED  # always 1 Hz
        if msg_id not in DEFAULT_PERIODS_S:
            return mav.MAV_RESULT_UNSUPPORTED
        if interval_us == 0:
            self.set_period(msg_id, DEFAULT_PERIODS_S[msg_id])
        elif interval_us < 0:
            self.set_period(msg_id, math.inf)
        else:
            self.set_period(msg_id, interval_us / 1e6)
        return mav.MAV_RESULT_ACCEPTED

    def set_period(self, msg_id: int, period_s: float) -> None:
        """Stream message ``msg_id`` (one of :data:`DEFAULT_PERIODS_S`) every
        ``period_s`` of vehicle time from now on, the first at once (inf: not at all)."""
        self.periods_s[msg_id] = period_s
        self._next_send_s[msg_id] = self.autopilot.time_s

    def stream(self) -> None:
        """Send what is due at the current vehicle time."""
        t = self.autopilot.time_s
        if t >= self._next_heartbeat_s:
            self._send(_heartbeat(self))
            self._next_heartbeat_s = t + _HEARTBEAT_PERIOD_S
        for msg_id, period_s in self.periods_s.items():
            if math.isfinite(period_s) and t >= self._next_send_s[msg_id]:
                self.send_once(msg_id)
                self._next_send_s[msg_id] = t + period_s


def _heartbeat(t: Telemetry) -> Message:
    ap = t.autopilot
    base = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    if ap.armed:
        base |= mav.MAV_MODE_FLAG_SAFETY_ARMED
    return mav.MAVLink_heartbeat_message(
        mav.MAV_TYPE_QUADROTOR,
        ap.flavour.autopilot,
        base,
        ap.flavour.custom_mode(ap.mode),
        mav.MAV_STATE_ACTIVE if ap.armed else mav.MAV_STATE_STANDBY,
        3,  # MAVLink version field, as pymavlink's heartbeat_encode sends it
    )


def _gps_global_origin(t: Telemetry) -> Message:  # the local frame's origin: home
    home = t.config.home
    return mav.MAVLink_gps_global_origin_message(
        round(home.lat_deg * 1e7), round(home.lon_deg * 1e7), round(home.alt_amsl_m * 1000),
        t.time_us,
    )  # fmt: skip


def _global_position_int(t: Telemetry) -> Message:
    k = t.autopilot.kin
    lat, lon, alt = t.autopilot.frame.to_geodetic(t.reported_position_ned_m())
    v = k.velocity_ned_m_s
    return mav.MAVLink_global_position_int_message(
        t.time_ms,
        round(lat * 1e7),
        round(lon * 1e7),
        round(alt * 1000),
        round(k.altitude_m * 1000),
        int(v[0] * 100),
        int(v[1] * 100),
        int(v[2] * 100),
        int(k.yaw_deg * 100) % 36000,
    )


def _local_position_ned(t: Telemetry) -> Message:
    p = t.reported_position_ned_m()
    v = t.autopilot.kin.velocity_ned_m_s
    return mav.MAVLink_local_position_ned_message(t.time_ms, p[0], p[1], p[2], v[0], v[1], v[2])


def _attitude(t: Telemetry) -> Message:
    yaw = math.radians(t.autopilot.kin.yaw_deg)
    wrapped = (yaw + math.pi) % (2 * math.pi) - math.pi
    return mav.MAVLink_attitude_message(t.time_ms, 0.0, 0.0, wrapped, 0.0, 0.0, 0.0)


def _sys_status(t: Telemetry) -> Message:
    battery = round(100 * t.autopilot.kin.battery_remaining)
    # The geofence as ArduPilot reports it: present and enabled while one is enforced,
    # healthy unless breached (a ground station shows an unhealthy fence as a breach).
    enforced, breached = t.autopilot.fence_status()
    fence = mav.MAV_SYS_STATUS_GEOFENCE if enforced else 0
    healthy = _SENSORS | (0 if breached else fence)
    return mav.MAVLink_sys_status_message(
        _SENSORS | fence, _SENSORS | fence, healthy, 200, 16000, 1000, battery, 0, 0, 0, 0, 0, 0
    )


def _gps_raw_int(t: Telemetry) -> Message:
    ap = t.autopilot
    lat, lon, alt = ap.frame.to_geodetic(t.reported_position_ned_m())
    v = ap.kin.velocity_ned_m_s
    speed = math.hypot(v[0], v[1])
    cog = (math.degrees(math.atan2(v[1], v[0])) % 360) if speed > 0.1 else 0.0
    fix = mav.GPS_FIX_TYPE_3D_FIX if ap.gps_fixed else mav.GPS_FIX_TYPE_NO_FIX
    return mav.MAVLink_gps_raw_int_message(
        t.time_us, fix, round(lat * 1e7), round(lon * 1e7), round(alt * 1000),
        80, 120, int(speed * 100), int(cog * 100), 12,
    )  # fmt: skip


def _battery_status(t: Telemetry) -> Message:
    cells_mv = [4000] + [_UNUSED_CELLS_MV] * 9
    return mav.MAVLink_battery_status_message(
        0, mav.MAV_BATTERY_FUNCTION_ALL, mav.MAV_BATTERY_TYPE_LIPO, 2500, cells_mv,
        1000, -1, -1, round(100 * t.autopilot.kin.battery_remaining),
    )  # fmt: skip


_LANDED_STATES = {
    Behaviour.LAND: mav.MAV_LANDED_STATE_LANDING,
    Behaviour.TAKEOFF: mav.MAV_LANDED_STATE_TAKEOFF,
}


def _extended_sys_state(t: Telemetry) -> Message:
    ap = t.autopilot
    if ap.kin.on_ground:
        landed = mav.MAV_LANDED_STATE_ON_GROUND
    else:
        landed = _LANDED_STATES.get(ap.behaviour, mav.MAV_LANDED_STATE_IN_AIR)
    return mav.MAVLink_extended_sys_state_message(mav.MAV_VTOL_STATE_UNDEFINED, landed)


def _system_time(t: Telemetry) -> Message:
    return mav.MAVLink_system_time_message(int(time.time() * 1e6), t.time_ms)


def _home_position(t: Telemetry) -> Message:
    home = t.config.home
    return mav.MAVLink_home_position_message(
        round(home.lat_deg * 1e7), round(home.lon_deg * 1e7), round(home.alt_amsl_m * 1000),
        0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, t.time_us,
    )  # fmt: skip


def _autopilot_version(t: Telemetry) -> Message:
    v = version_of(t.config.flavour, t.config.firmware)
    return mav.MAVLink_autopilot_version_message(
        v.capabilities, v.flight_sw_version, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0,
        t.config.system_id,
    )  # fmt: skip


def _mission_current(t: Telemetry) -> Message:
    return t.autopilot.mission_current()


ENCODERS: dict[int, Callable[[Telemetry], Message]] = {
    mav.MAVLINK_MSG_ID_HEARTBEAT: _heartbeat,
    mav.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN: _gps_global_origin,
    mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: _global_position_int,
    mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED: _local_position_ned,
    mav.MAVLINK_MSG_ID_ATTITUDE: _attitude,
    mav.MAVLINK_MSG_ID_SYS_STATUS: _sys_status,
    mav.MAVLINK_MSG_ID_GPS_RAW_INT: _gps_raw_int,
    mav.MAVLINK_MSG_ID_BATTERY_STATUS: _battery_status,
    mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: _extended_sys_state,
    mav.MAVLINK_MSG_ID_SYSTEM_TIME: _system_time,
    mav.MAVLINK_MSG_ID_HOME_POSITION: _home_position,
    mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION: _autopilot_version,
    mav.MAVLINK_MSG_ID_MISSION_CURRENT: _mission_current,
}
"""How each message the vehicle sends is built from its state, by message id."""
