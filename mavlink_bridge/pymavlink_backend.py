"""The pymavlink backend: the ``Vehicle`` hooks in plain MAVLink messages.

It reads the vehicle's messages itself (the latest of each type), asks for the
position streams, home and the local origin, and flies
:class:`~mavlink_bridge.pymavlink_target.PositionTarget` s. Commands and their ACKs
are :mod:`mavlink_bridge.pymavlink_commands`, the geofence upload
:mod:`mavlink_bridge.pymavlink_fence`.

PX4 and ArduPilot differ in modes, take-off altitude and how a position target is
kept flying (docs/mavlink.md); all of that is in :class:`_Px4` and :class:`_ArduPilot`,
chosen from the heartbeat's autopilot type. PX4 flies targets in OFFBOARD, which needs
a stream (20 Hz, and a second of setpoints before the mode switch); ArduPilot flies
them in GUIDED, where one is enough (re-sent only when the approach stalls).
"""

from __future__ import annotations

import asyncio
import math
import time
from typing import Unpack

from mavlink_bridge.dialect import Message, mav
from mavlink_bridge.errors import CommandRejected
from mavlink_bridge.field_frame import NedM, Sample
from mavlink_bridge.frames import Anchor
from mavlink_bridge.modes import HOLD_MODE, Flavour, mode_request
from mavlink_bridge.pymavlink_commands import Commands, result_name
from mavlink_bridge.pymavlink_fence import FENCE_MESSAGES, FenceUpload
from mavlink_bridge.pymavlink_target import PositionTarget
from mavlink_bridge.vehicle import Vehicle
from mavlink_bridge.vehicle_base import VehicleOptions

__all__ = ["PymavlinkVehicle"]

_POSITION_MESSAGES = (
    mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
    mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
    mav.MAVLINK_MSG_ID_ATTITUDE,
)
_ASK_HOME_EVERY_S = 2.0  # as MAVSDK
_NO_HEADING = 65535  # GLOBAL_POSITION_INT.hdg when unknown


class _Px4:
    """PX4: OFFBOARD setpoint streams; take-off ``param7`` is AMSL."""

    setpoint_period_s = 0.05
    prime_s = 1.0  # PX4 engages OFFBOARD only after a second of streamed setpoints

    def keep_target(self, target: PositionTarget) -> None:
        target.stream()

    async def before_arm(self, v: PymavlinkVehicle) -> None:
        return None

    async def takeoff(self, v: PymavlinkVehicle, alt_rel_m: float) -> None:
        assert v.home is not None
        nan = math.nan
        await v.commands.run(mav.MAV_CMD_NAV_TAKEOFF, nan, 0, 0, nan, nan, nan,
                             v.home.alt_amsl_m + alt_rel_m)  # fmt: skip

    async def land(self, v: PymavlinkVehicle) -> None:
        nan = math.nan
        await v.commands.run(mav.MAV_CMD_NAV_LAND, 0, 0, 0, nan, nan, nan, nan)


class _ArduPilot:
    """ArduCopter: GUIDED position targets; take-off ``param7`` is above home."""

    setpoint_period_s = 0.25  # checks for a lost target; sends only when needed
    prime_s = 0.0

    def keep_target(self, target: PositionTarget) -> None:
        target.resend_if_stalled()

    async def before_arm(self, v: PymavlinkVehicle) -> None:
        await v.set_mode("GUIDED")

    async def takeoff(self, v: PymavlinkVehicle, alt_rel_m: float) -> None:
        await v.set_mode("GUIDED")  # ArduCopter takes off in GUIDED only
        await v.commands.run(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, alt_rel_m)

    async def land(self, v: PymavlinkVehicle) -> None:
        await v.set_mode("LAND")


_FLAVOURS: dict[Flavour, _Px4 | _ArduPilot] = {"px4": _Px4(), "ardupilot": _ArduPilot()}


class PymavlinkVehicle(Vehicle):
    """A vehicle flown with pymavlink messages; see :class:`Vehicle` for the API.

    Attributes
    ----------
    commands : Commands
        COMMAND_LONG to this vehicle, with ACKs and retries.
    """

    backend = "pymavlink"

    def __init__(self, url: str, **options: Unpack[VehicleOptions]) -> None:
        super().__init__(url, **options)
        self._fl: _Px4 | _ArduPilot = _FLAVOURS["px4"]
        self._latest: dict[str, Message] = {}
        self._latest_s: dict[str, float] = {}
        self._home_asked_s = -math.inf
        self._yaw_rad = math.nan

        def system_id() -> int:
            return self.state.system_id

        self.commands = Commands(
            self.link, system_id=system_id, reason=self._reason, check_link=self.check_link
        )
        self._fence = FenceUpload(self.link, url, system_id=system_id, check_link=self.check_link)
        self._target = PositionTarget(
            self.link,
            system_id=system_id,
            local_position=lambda: self._latest.get("LOCAL_POSITION_NED"),
        )

    # ---- link and messages -------------------------------------------------------

    async def _open(self, timeout_s: float) -> None:
        await self.link.open()
        self._background(self._heartbeats())
        await self._wait_heartbeat(timeout_s)
        self._fl = _FLAVOURS[self.state.flavour]
        rates_hz = dict.fromkeys(_POSITION_MESSAGES, self.telemetry_hz)
        rates_hz[mav.MAVLINK_MSG_ID_GPS_RAW_INT] = min(2.0, self.telemetry_hz)
        for msg_id, hz in rates_hz.items():
            self.commands.send(mav.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 1e6 / hz, 0, 0, 0, 0, 0)
        self._ask_home_and_origin()
        self._background(self._setpoint_stream())

    async def _heartbeats(self) -> None:
        while True:
            self.link.mav.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            await asyncio.sleep(1.0)

    def _ask_home_and_origin(self) -> None:
        self._home_asked_s = time.monotonic()
        for msg_id in (mav.MAVLINK_MSG_ID_HOME_POSITION, mav.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN):
            self.commands.send(mav.MAV_CMD_REQUEST_MESSAGE, msg_id, 0, 0, 0, 0, 0, 0)
        # Older firmware knows only GET_HOME_POSITION (docs/mavlink.md).
        self.commands.send(mav.MAV_CMD_GET_HOME_POSITION, 0, 0, 0, 0, 0, 0, 0)

    def _on_vehicle_message(self, kind: str, msg: Message) -> None:
        self._latest[kind], self._latest_s[kind] = msg, time.monotonic()
        if kind == "COMMAND_ACK":
            self.commands.on_ack(msg)
        elif kind in FENCE_MESSAGES:
            self._fence.on_message(msg)
        elif kind in ("HOME_POSITION", "GPS_GLOBAL_ORIGIN"):
            self._update_home()  # later ones too: home moves when arming
        elif kind in ("GLOBAL_POSITION_INT", "LOCAL_POSITION_NED"):
            self.frames.position_seen()
            if self.frames.home is None or self.frames.origin is None:
                self._update_home()

    async def set_mode(self, name: str, *, timeout_s: float = 3.0) -> None:
        """Switch mode and wait until the heartbeat shows it. DO_SET_MODE first; the
        SET_MODE message where the autopilot does not support the command.

        Raises
        ------
        CommandRejected
            ``DO_SET_MODE NAME`` refused, or ``mode NAME`` not shown in ``timeout_s``.
        """
        if self.state.mode == name:
            return
        (p1, p2, p3), _ = mode_request(self.state.flavour, name, self.state.armed)
        result = await self.commands.result(mav.MAV_CMD_DO_SET_MODE, (p1, p2, p3, 0, 0, 0, 0))
        if result == mav.MAV_RESULT_UNSUPPORTED:
            await self.set_mode_message(name, timeout_s=timeout_s)
            return
        if result != mav.MAV_RESULT_ACCEPTED:
            raise CommandRejected(f"DO_SET_MODE {name}", result_name(result), reason=self._reason())
        await self._await_mode((name,), timeout_s)

    # ---- readiness and telemetry -------------------------------------------------

    def _missing(self) -> list[str]:
        missing = []
        gps = self._latest.get("GPS_RAW_INT")
        if gps is not None and gps.fix_type < mav.GPS_FIX_TYPE_3D_FIX:
            missing.append(
                f"a 3-D GPS fix (GPS_RAW_INT fix type {gps.fix_type}, "
                f"{gps.satellites_visible} satellites)"
            )
        if "GLOBAL_POSITION_INT" not in self._latest:
            missing.append("GLOBAL_POSITION_INT (no position estimate yet)")
        if "LOCAL_POSITION_NED" not in self._latest:
            missing.append("LOCAL_POSITION_NED (no local position estimate yet)")
        self._update_home()
        frames = self.frames.missing()
        if frames and time.monotonic() - self._home_asked_s > _ASK_HOME_EVERY_S:
            self._ask_home_and_origin()
        return missing + frames

    def _update_home(self) -> None:
        home = self._latest.get("HOME_POSITION")
        origin = self._latest.get("GPS_GLOBAL_ORIGIN")
        glob = self._latest.get("GLOBAL_POSITION_INT")
        local = self._latest.get("LOCAL_POSITION_NED")
        self._update_frames(
            home=None if home is None else _anchor(home.latitude, home.longitude, home.altitude),
            home_local_ned_m=None if home is None else (home.x, home.y, home.z),
            origin=None
            if origin is None
            else _anchor(origin.latitude, origin.longitude, origin.altitude),
            position=None if glob is None else _anchor(glob.lat, glob.lon, glob.alt),
            local_ned_m=None if local is None else (local.x, local.y, local.z),
        )

    def _sample(self) -> Sample | None:
        local = self._latest.get("LOCAL_POSITION_NED")
        glob = self._latest.get("GLOBAL_POSITION_INT")
        if local is None and glob is None:
            return None
        nan = math.nan
        lat = lon = amsl = yaw = nan
        if glob is not None:
            lat, lon, amsl = glob.lat / 1e7, glob.lon / 1e7, glob.alt / 1e3
            yaw = glob.hdg / 100.0 if glob.hdg != _NO_HEADING else nan
        if local is not None:
            speed = math.sqrt(local.vx**2 + local.vy**2 + local.vz**2)
            return Sample(
                self._latest_s["LOCAL_POSITION_NED"],
                (float(local.x), float(local.y), float(local.z)),
                lat, lon, amsl, yaw, speed,
            )  # fmt: skip
        assert glob is not None  # one of the two is there
        speed = math.sqrt(glob.vx**2 + glob.vy**2 + glob.vz**2) / 100.0
        return Sample(self._latest_s["GLOBAL_POSITION_INT"], None, lat, lon, amsl, yaw, speed)

    # ---- flying --------------------------------------------------------------------

    async def _arm_once(self) -> None:
        await self._fl.before_arm(self)
        await self.commands.run(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1, 0, 0, 0, 0, 0, 0)

    async def _takeoff(self, alt_rel_m: float) -> None:
        await self._fl.takeoff(self, alt_rel_m)

    async def _goto_local(self, ned_m: NedM, yaw_deg: float | None) -> None:
        if yaw_deg is not None:
            self._yaw_rad = math.radians(yaw_deg)
        elif math.isnan(self._yaw_rad):
            # Keep the heading it has: with yaw "ignored" ArduCopter turns its nose (and
            # the camera) toward every target.
            s = self._sample()
            self._yaw_rad = math.radians(s.yaw_deg) if s and math.isfinite(s.yaw_deg) else 0.0
        self._target.setpoint = (*ned_m, self._yaw_rad)
        self._target.send()
        if self.state.mode != self.guided_mode:
            await asyncio.sleep(self._fl.prime_s)
            await self.set_mode(self.guided_mode)
            self._target.send()

    async def _setpoint_stream(self) -> None:
        while True:
            await asyncio.sleep(self._fl.setpoint_period_s)
            if self._target.setpoint is not None:
                self._fl.keep_target(self._target)

    async def _hold(self) -> None:
        await self.set_mode(HOLD_MODE[self.state.flavour])
        self._target.setpoint = None  # only once the new mode shows: OFFBOARD must not starve

    async def _land(self) -> None:
        await self._fl.land(self)
        self._target.setpoint = None

    async def _return_to_launch(self) -> None:
        try:
            await self.commands.run(mav.MAV_CMD_NAV_RETURN_TO_LAUNCH, 0, 0, 0, 0, 0, 0, 0)
        except CommandRejected as exc:
            if exc.result != result_name(mav.MAV_RESULT_UNSUPPORTED):
                raise
            await self.set_mode("RTL")
        self._target.setpoint = None

    async def _upload_fence(self, vertices_deg: list[tuple[float, float]]) -> None:
        await self._fence.upload(vertices_deg)

    async def _close(self) -> None:
        self._target.setpoint = None  # the streams stopped with the background tasks


def _anchor(lat_e7: int, lon_e7: int, alt_mm: int) -> Anchor:
    """A geodetic point from MAVLink's integers (1e-7 degrees, millimetres)."""
    return Anchor(lat_e7 / 1e7, lon_e7 / 1e7, alt_mm / 1e3)
