"""What both backends do in plain MAVLink through the link: the first requests, modes,
position targets, readiness and the geofence fallbacks.

MAVSDK's plugins do not cover every firmware: they ask for streams with
SET_MESSAGE_INTERVAL only, change modes with DO_SET_MODE only, upload fences as a
mission of type FENCE only, and on ArduPilot stream position setpoints at 20 Hz (each
one restarts ArduCopter's path). :class:`RawVehicle` holds the one implementation of
each of those jobs that works on old and new firmware alike, on the link both
backends share; :class:`~mavlink_bridge.capabilities.Protocols` records what was
picked and why. The pymavlink backend flies entirely through it; the MAVSDK backend
where MAVSDK cannot.
"""

from __future__ import annotations

import asyncio
import math
import time
from collections.abc import Awaitable, Callable
from typing import Unpack

from mavlink_bridge.capabilities import FenceProtocol
from mavlink_bridge.dialect import mav
from mavlink_bridge.errors import CommandRejected, MissionUploadError
from mavlink_bridge.field_frame import NedM
from mavlink_bridge.modes import mode_request
from mavlink_bridge.position_target import PositionTarget
from mavlink_bridge.pymavlink_commands import result_name
from mavlink_bridge.vehicle_base import VehicleBase, VehicleOptions

__all__ = ["RawVehicle"]

_ASK_HOME_EVERY_S = 2.0  # as MAVSDK
# PX4 flies a target in OFFBOARD, which needs a stream (20 Hz, and a second of it before
# the mode switch); ArduPilot in GUIDED, where one target holds until replaced.
_KEEP_PERIOD_S = {"px4": 0.05, "ardupilot": 0.25}
_PRIME_S = {"px4": 1.0, "ardupilot": 0.0}


class RawVehicle(VehicleBase):
    """:class:`~mavlink_bridge.vehicle_base.VehicleBase` plus the plain-MAVLink jobs;
    see the module's docstring. Parameters: as VehicleBase."""

    def __init__(self, url: str, **options: Unpack[VehicleOptions]) -> None:
        super().__init__(url, **options)
        self._home_asked_s = -math.inf
        self._yaw_rad = math.nan
        self._target = PositionTarget(
            self.link, system_id=lambda: self.state.system_id, local_position=self._local_ned
        )

    def _local_ned(self) -> NedM | None:
        sample = self._sample()
        return None if sample is None else sample.local_ned_m

    # ---- the first requests ----------------------------------------------------------

    def _stream_rates(self) -> dict[int, float]:
        """The messages the bridge reads, at their rates (vehicle clock), most needed
        first: the first answer decides between SET_MESSAGE_INTERVAL and
        REQUEST_DATA_STREAM."""
        hz = self.telemetry_hz
        rates = {
            mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: hz,
            mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED: hz,
            mav.MAVLINK_MSG_ID_ATTITUDE: hz,
            mav.MAVLINK_MSG_ID_GPS_RAW_INT: min(2.0, hz),
            mav.MAVLINK_MSG_ID_SYS_STATUS: min(1.0, hz),
        }
        if self.state.flavour == "ardupilot":
            rates[mav.MAVLINK_MSG_ID_EKF_STATUS_REPORT] = min(1.0, hz)
        return rates

    async def _negotiate(self) -> None:
        """Version and capabilities, the streams, home: each the way the firmware
        understands (:class:`~mavlink_bridge.capabilities.Negotiation`)."""
        await self.negotiation.identify()
        # EKF_STATUS_REPORT is ArduPilot's own: a vehicle without it is not held back.
        optional = frozenset({mav.MAVLINK_MSG_ID_EKF_STATUS_REPORT})
        await self.negotiation.request_streams(self._stream_rates(), optional)
        self._ask_home()

    def _ask_home(self) -> None:
        self._home_asked_s = time.monotonic()
        self.negotiation.request_home()

    def ask_again(self) -> None:
        """Ask again for what the vehicle has not answered yet (home, the local
        origin, the firmware version), every 2 s at most: a booting autopilot answers
        late. Cheap to call at every message."""
        if time.monotonic() - self._home_asked_s <= _ASK_HOME_EVERY_S:
            return
        if self.frames.missing():
            self._ask_home()
        if self.protocols.firmware is None:
            self._home_asked_s = time.monotonic()
            self.negotiation.ask_version_again()

    def readiness_missing(self) -> list[str]:
        """What the vehicle itself says stops it from arming (its pre-arm checks, its
        estimator), with its words."""
        return self.readiness.missing(self.state.texts.since(time.monotonic() - 30.0))

    # ---- modes -------------------------------------------------------------------------

    async def _await_mode(self, names: tuple[str, ...], timeout_s: float) -> None:
        """Until the heartbeat shows one of ``names`` (whole names, not substrings).

        Raises
        ------
        CommandRejected
            Named ``mode A/B``, when it does not within ``timeout_s``.
        """
        if not await self._until(lambda: self.state.mode in names, timeout_s):
            raise CommandRejected(
                f"mode {'/'.join(names)}",
                f"heartbeat still shows {self.state.mode} after {timeout_s:g} s",
                reason=self._reason(),
            )

    async def set_mode(self, name: str, *, timeout_s: float = 3.0) -> None:
        """Switch mode and wait until the heartbeat shows it: MAV_CMD_DO_SET_MODE, or
        the SET_MODE message where the firmware does not support the command.

        Raises
        ------
        CommandRejected
            ``DO_SET_MODE NAME`` refused, or ``mode NAME`` not shown in ``timeout_s``.
        """
        if self.state.mode == name:
            return
        if self.protocols.set_mode_command is False:
            await self.set_mode_message(name, timeout_s=timeout_s)
            return
        (p1, p2, p3), _ = mode_request(self.state.flavour, name, self.state.armed)
        params = (p1, p2, p3, 0.0, 0.0, 0.0, 0.0)

        def shown() -> bool:
            return self.state.mode == name

        result = await self.commands.result(mav.MAV_CMD_DO_SET_MODE, params, effect=shown)
        if result == mav.MAV_RESULT_UNSUPPORTED:
            self._no_set_mode_command()
            await self.set_mode_message(name, timeout_s=timeout_s)
            return
        if result != mav.MAV_RESULT_ACCEPTED:
            raise CommandRejected(f"DO_SET_MODE {name}", result_name(result), reason=self._reason())
        self.protocols.set_mode_command = True
        await self._await_mode((name,), timeout_s)

    def _no_set_mode_command(self) -> None:
        self.protocols.set_mode_command = False
        self.protocols.note("DO_SET_MODE UNSUPPORTED → modes changed with the SET_MODE message")

    async def set_mode_message(self, name: str, *, timeout_s: float = 3.0) -> None:
        """Switch mode with the SET_MODE message (what firmware without
        MAV_CMD_DO_SET_MODE understands) and wait until the heartbeat shows it.

        Raises
        ------
        CommandRejected
            Named ``mode NAME``, if the heartbeat does not show it within ``timeout_s``.
        """
        state = self.state
        if state.mode == name:
            return
        (base, _, _), custom = mode_request(state.flavour, name, state.armed)
        self.link.mav.set_mode_send(state.system_id, int(base), custom)
        await self._await_mode((name,), timeout_s)

    async def _prepare_arm(self) -> None:
        """Put the vehicle in a mode it arms in, as both backends need: ArduCopter
        arms in GUIDED for our flight (MAVSDK would pick BRAKE after an RTL landing,
        where it refuses); PX4 refuses to arm in OFFBOARD without a setpoint stream
        (after landing from RTL its heartbeat shows OFFBOARD again), and in RTL or LAND,
        so it is sent to HOLD first."""
        state = self.state
        if state.flavour == "ardupilot" and state.mode != "GUIDED":
            await self.set_mode("GUIDED")
        elif state.flavour == "px4" and state.mode in ("OFFBOARD", "RTL", "LAND"):
            await self.set_mode("HOLD")

    async def _px4_takeoff(self, alt_amsl_m: float) -> None:
        """PX4's take-off to an altitude above sea level (NAV_TAKEOFF p7), for both
        backends: MAVSDK's ``takeoff()`` climbs ``MIS_TAKEOFF_ALT`` above PX4's home,
        which PX4 1.16 SITL moves by up to ±1.5 m every second or so. PX4 raises an
        altitude below its position + ``MIS_TAKEOFF_ALT`` to that."""
        nan = math.nan
        await self.commands.run(mav.MAV_CMD_NAV_TAKEOFF, nan, 0, 0, nan, nan, nan, alt_amsl_m)

    # ---- position targets through the link ---------------------------------------------

    async def _fly_target(self, ned_m: NedM, yaw_deg: float | None) -> None:
        """Fly a local-frame target in the guided mode (switching to it if needed)."""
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
            await asyncio.sleep(_PRIME_S[self.state.flavour])
            await self.set_mode(self.guided_mode)
            self._target.send()

    async def _keep_target(self) -> None:
        """Background: keep the target flying (PX4's stream, ArduPilot's re-send when
        the approach stalled)."""
        while True:
            flavour = self.state.flavour
            await asyncio.sleep(_KEEP_PERIOD_S[flavour])
            self._target.keep(stream=flavour == "px4")

    def _drop_target(self) -> None:
        """Nothing to fly any more (the vehicle holds, lands or returns)."""
        self._target.setpoint = None

    # ---- the geofence ---------------------------------------------------------------

    async def _fence_with_fallbacks(
        self,
        vertices_deg: list[tuple[float, float]],
        mission_upload: Callable[[list[tuple[float, float]]], Awaitable[None]],
    ) -> FenceProtocol:
        """Upload by the protocol the firmware has: a mission of type FENCE, else
        (ArduPilot) FENCE_POINT messages, else none, with a note saying why.

        ``mission_upload`` is the backend's coroutine function for the mission way.
        """
        p, flavour = self.protocols, self.state.flavour
        first = p.fence_protocol(flavour)
        reasons = []
        if first in (None, "mission"):
            try:
                await mission_upload(vertices_deg)
                p.fence = "mission"
                return "mission"
            except MissionUploadError as exc:
                reasons.append(f"mission-protocol fence failed ({exc.reason})")
        elif first == "legacy":
            reasons.append("no MISSION_FENCE capability")
        if flavour == "ardupilot":
            try:
                await self.legacy_fence.upload(vertices_deg)
                p.fence = "legacy"
                p.note("; ".join(reasons) + " → fence uploaded as FENCE_POINTs and FENCE_TOTAL")
                return "legacy"
            except MissionUploadError as exc:
                reasons.append(f"legacy fence failed ({exc.reason})")
        p.fence = "none"
        p.note("NO GEOFENCE: " + "; ".join(reasons or ["the firmware has no fence protocol"]))
        return "none"
