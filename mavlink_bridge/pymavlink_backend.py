"""The pymavlink backend: the ``Vehicle`` hooks in plain MAVLink messages.

It reads the vehicle's messages itself (the latest of each type); the first requests
(version, streams, home), modes, position targets and the fence fallbacks are the
plain-MAVLink jobs of :class:`~mavlink_bridge.vehicle_raw.RawVehicle`, which the
MAVSDK backend shares. Commands and their ACKs are
:mod:`mavlink_bridge.pymavlink_commands`, the mission-protocol fence upload
:mod:`mavlink_bridge.pymavlink_fence`.

PX4 and ArduPilot differ in arming, take-off and landing (docs/mavlink.md); that is in
:class:`_Px4` and :class:`_ArduPilot`, chosen from the heartbeat's autopilot type.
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
from mavlink_bridge.modes import HOLD_MODE, Flavour
from mavlink_bridge.pymavlink_commands import result_name
from mavlink_bridge.pymavlink_fence import FENCE_MESSAGES, FenceUpload
from mavlink_bridge.vehicle import Vehicle
from mavlink_bridge.vehicle_base import VehicleOptions

__all__ = ["PymavlinkVehicle"]

_NO_HEADING = 65535  # GLOBAL_POSITION_INT.hdg when unknown


class _Px4:
    """PX4: take-off to an altitude above sea level, from the ground it stood on."""

    async def takeoff(self, v: PymavlinkVehicle, alt_rel_m: float, alt_amsl_m: float) -> None:
        await v._px4_takeoff(alt_amsl_m)

    async def land(self, v: PymavlinkVehicle) -> None:
        nan = math.nan

        def landing() -> bool:
            return v.mode == "LAND"

        await v.commands.run(mav.MAV_CMD_NAV_LAND, 0, 0, 0, nan, nan, nan, nan, effect=landing)


class _ArduPilot:
    """ArduCopter: arms and takes off in GUIDED; take-off ``param7`` is above home."""

    async def takeoff(self, v: PymavlinkVehicle, alt_rel_m: float, alt_amsl_m: float) -> None:
        await v.set_mode("GUIDED")  # ArduCopter takes off in GUIDED only
        await v.commands.run(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, alt_rel_m)

    async def land(self, v: PymavlinkVehicle) -> None:
        await v.set_mode("LAND")


_FLAVOURS: dict[Flavour, _Px4 | _ArduPilot] = {"px4": _Px4(), "ardupilot": _ArduPilot()}


class PymavlinkVehicle(Vehicle):
    """A vehicle flown with pymavlink messages; see :class:`Vehicle` for the API."""

    backend = "pymavlink"

    def __init__(self, url: str, **options: Unpack[VehicleOptions]) -> None:
        super().__init__(url, **options)
        self._fl: _Px4 | _ArduPilot = _FLAVOURS["px4"]
        self._latest: dict[str, Message] = {}
        self._latest_s: dict[str, float] = {}
        self._fence = FenceUpload(
            self.link, url, system_id=lambda: self.state.system_id, check_link=self.check_link
        )

    # ---- link and messages -------------------------------------------------------

    async def _open(self, timeout_s: float) -> None:
        await self.link.open()
        self._background(self._heartbeats())
        await self._wait_heartbeat(timeout_s)
        self._fl = _FLAVOURS[self.state.flavour]
        await self._negotiate()
        self._background(self._keep_target())

    async def _heartbeats(self) -> None:
        while True:
            self.link.mav.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            await asyncio.sleep(1.0)

    def _on_vehicle_message(self, kind: str, msg: Message) -> None:
        self._latest[kind], self._latest_s[kind] = msg, time.monotonic()
        if kind in FENCE_MESSAGES:
            self._fence.on_message(msg)
        elif kind in ("HOME_POSITION", "GPS_GLOBAL_ORIGIN"):
            self._update_home()  # later ones too: home moves when arming
        elif kind in ("GLOBAL_POSITION_INT", "LOCAL_POSITION_NED"):
            self.frames.position_seen()
            if self.frames.home is None or self.frames.origin is None:
                self._update_home()

    def latest(self, kind: str) -> Message | None:
        """The vehicle's latest message of a type (``"GPS_RAW_INT"``), None if none."""
        return self._latest.get(kind)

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
        return missing + self.frames.missing()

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
        await self._prepare_arm()

        def armed() -> bool:
            return self.state.armed

        await self.commands.run(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1, 0, 0, 0, 0, 0, 0, effect=armed)

    async def _takeoff(self, alt_rel_m: float, alt_amsl_m: float) -> None:
        await self._fl.takeoff(self, alt_rel_m, alt_amsl_m)

    async def _goto_local(self, ned_m: NedM, yaw_deg: float | None) -> None:
        await self._fly_target(ned_m, yaw_deg)

    async def _hold(self) -> None:
        await self.set_mode(HOLD_MODE[self.state.flavour])
        self._drop_target()  # only once the new mode shows: OFFBOARD must not starve

    async def _land(self) -> None:
        await self._fl.land(self)
        self._drop_target()

    async def _return_to_launch(self) -> None:
        try:

            def returning() -> bool:
                return self.state.mode in ("RTL", "LAND")

            await self.commands.run(
                mav.MAV_CMD_NAV_RETURN_TO_LAUNCH, 0, 0, 0, 0, 0, 0, 0, effect=returning
            )
        except CommandRejected as exc:
            if exc.result != result_name(mav.MAV_RESULT_UNSUPPORTED):
                raise
            await self.set_mode("RTL")
        self._drop_target()

    async def _upload_fence(self, vertices_deg: list[tuple[float, float]]) -> None:
        await self._fence.upload(vertices_deg)

    async def _close(self) -> None:
        self._drop_target()  # the streams stopped with the background tasks


def _anchor(lat_e7: int, lon_e7: int, alt_mm: int) -> Anchor | None:
    """A geodetic point from MAVLink's integers (1e-7 degrees, millimetres); None for
    values that name no point."""
    return Anchor.received(lat_e7 / 1e7, lon_e7 / 1e7, alt_mm / 1e3)
