"""The MAVSDK 4.x backend: the ``Vehicle`` interface through MAVSDK's plugins.

MAVSDK runs on a ``raw://`` connection fed by our :class:`~mavlink_bridge.link.Link`,
so URLs, the ``.tlog``, the heartbeat state and link-loss detection are the same as
with pymavlink, while arming, take-off, offboard control, hold, land, RTL and
telemetry are MAVSDK's own. MAVSDK's log lines go to the ``mavlink_bridge.mavsdk``
logger, from the first vehicle opened on.

MAVSDK already maps its actions to the two autopilot families (its Hold is BRAKE on
ArduPilot; ``set_takeoff_altitude`` is ArduPilot's take-off altitude above home).
Where MAVSDK does not fit the firmware, the backend does the job in plain MAVLink on
the same link (:class:`~mavlink_bridge.vehicle_raw.RawVehicle`, as the pymavlink
backend):

- the first requests (version, streams, home): MAVSDK knows SET_MESSAGE_INTERVAL and
  REQUEST_MESSAGE only, which ArduCopter 3.5 refuses;
- modes on firmware without MAV_CMD_DO_SET_MODE, by the SET_MODE message
  (:meth:`MavsdkVehicle._action`);
- position targets on ArduPilot: MAVSDK's Offboard streams them at 20 Hz and each one
  restarts ArduCopter's path, so a 3 m move took several times as long; one target
  per decision in GUIDED, re-sent only when the approach stalls, flies as pymavlink
  does;
- the geofence where the firmware has no mission-protocol fence;
- PX4's take-off: MAVSDK's climbs ``MIS_TAKEOFF_ALT`` above PX4's home, which PX4
  SITL moves by up to ±1.5 m every second or so; the bridge sends an altitude above
  sea level, from the ground the vehicle stood on.

The link sends as MAVSDK's ground-station system (245) from a component of its own,
:data:`RAW_COMPONENT`, so the ACKs of our commands and MAVSDK's are told apart.

What the backend keeps of MAVSDK's telemetry streams, and makes of them, is
:class:`~mavlink_bridge.mavsdk_telemetry.MavsdkTelemetry`.

MAVSDK's Python package ships no type information; its classes are named in the
annotations all the same (mypy sees them as ``Any``).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
import time
from collections.abc import AsyncIterator, Awaitable, Callable
from typing import TypeVar, Unpack

from mavsdk.asyncio import (
    ComponentType,
    Configuration,
    Mavsdk,
)
from mavsdk.asyncio.plugins.action import (
    ActionAsync,
    ActionError,
    ActionResult,
)
from mavsdk.asyncio.plugins.geofence import (
    FenceType,
    GeofenceAsync,
    GeofenceData,
    GeofenceError,
    Point,
    Polygon,
)
from mavsdk.asyncio.plugins.offboard import (
    OffboardAsync,
    OffboardError,
    OffboardResult,
    PositionNedYaw,
)
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

from mavlink_bridge.dialect import Message, mav
from mavlink_bridge.errors import CommandRejected, ConnectionTimeout, MissionUploadError
from mavlink_bridge.field_frame import NedM, Sample
from mavlink_bridge.mavsdk_log import route_mavsdk_log
from mavlink_bridge.mavsdk_telemetry import MavsdkTelemetry
from mavlink_bridge.modes import HOLD_MODE, HOLD_MODES
from mavlink_bridge.pymavlink_commands import EFFECT_WAIT_S
from mavlink_bridge.tasks import use_daemon_threads, wait_for
from mavlink_bridge.vehicle import Vehicle
from mavlink_bridge.vehicle_base import VehicleOptions

__all__ = ["RAW_COMPONENT", "MavsdkVehicle"]

_log = logging.getLogger("mavlink_bridge.mavsdk")
_MAVSDK_GCS_SYSTEM = 245  # MAVSDK's ground-station system id
RAW_COMPONENT = mav.MAV_COMP_ID_PATHPLANNER
"""The component our own messages on a MAVSDK link come from (MAVSDK's is 190)."""
_T = TypeVar("_T")
_START_TRIES = 3
_FENCE_UPLOAD_S = 30.0
# Offboard refusals that the next try (the setpoint set again, then start) can mend.
# NO_SETPOINT_SET is MAVSDK's own: it stops streaming the setpoint when a heartbeat
# shows another mode more than 3 s after the last start, which on a lossy link can
# fall between our set_position_ned and the next start.
_OFFBOARD_AGAIN = (
    OffboardResult.COMMAND_DENIED,
    OffboardResult.TIMEOUT,
    OffboardResult.NO_SETPOINT_SET,
)


class MavsdkVehicle(Vehicle):
    """A vehicle flown with MAVSDK; see :class:`Vehicle` for the API."""

    backend = "mavsdk"
    # MAVSDK's plugins, from _open() on.
    _tel: TelemetryAsync
    _act: ActionAsync
    _off: OffboardAsync
    _fence: GeofenceAsync

    def __init__(self, url: str, **options: Unpack[VehicleOptions]) -> None:
        super().__init__(url, **options)
        self._mavsdk: Mavsdk | None = None
        self._latest = MavsdkTelemetry()
        self._offboard = False
        self._yaw_deg = 0.0

    # ---- link -----------------------------------------------------------------------

    async def _open(self, timeout_s: float) -> None:
        route_mavsdk_log()
        use_daemon_threads()  # a MAVSDK call that never returns must not hang the loop's end
        await self.link.open(source_system=_MAVSDK_GCS_SYSTEM, source_component=RAW_COMPONENT)
        self._mavsdk = Mavsdk(
            Configuration.create_with_component_type(ComponentType.GROUND_STATION)
        )
        deadline = time.monotonic() + timeout_s
        core = self._mavsdk._mavsdk  # the synchronous core owns the raw-bytes calls
        core.subscribe_raw_bytes_to_be_sent(self.link.send_bytes)  # before its first packet
        await self._mavsdk.add_any_connection("raw://")
        self.link.on_bytes(core.pass_received_raw_bytes)
        system = await self._mavsdk.first_autopilot(timeout_s=timeout_s)
        if system is None:
            raise ConnectionTimeout(self.url, timeout_s)
        # Our own parser of the same bytes has the heartbeat by now, or nearly.
        await self._wait_heartbeat(max(deadline - time.monotonic(), 0.5))
        self._tel = TelemetryAsync(system)
        self._act = ActionAsync(system)
        self._off = OffboardAsync(system)
        self._fence = GeofenceAsync(system)
        await self._negotiate()
        if self.state.flavour == "ardupilot":
            self._background(self._keep_target())
        tel, latest = self._tel, self._latest
        local, position = tel.subscribe_position_velocity_ned(), tel.subscribe_position()
        self._background(self._follow(local, latest.take_local, position=True))
        self._background(self._follow(position, latest.take_position, position=True))
        self._background(self._follow(tel.subscribe_home(), latest.take_home, frames=True))
        self._background(self._follow(tel.subscribe_gps_info(), latest.take_gps))
        self._background(self._follow(tel.subscribe_heading(), latest.take_heading))

    def _on_vehicle_message(self, kind: str, msg: Message) -> None:
        # GPS_GLOBAL_ORIGIN as the link heard it: asked for with home by the
        # negotiation (both ways), not once more through MAVSDK's REQUEST_MESSAGE.
        if kind == "GPS_GLOBAL_ORIGIN":
            self._latest.take_origin(msg.latitude, msg.longitude, msg.altitude)
            self._refresh_frames()

    async def _follow(
        self,
        updates: AsyncIterator[_T],
        take: Callable[[_T], None],
        *,
        frames: bool = False,
        position: bool = False,
    ) -> None:
        """Each update into ``take``; the frames refreshed after it if ``frames`` or
        while home or the origin is unknown. A ``position`` stream starts the wait
        for home and the origin."""
        async for item in updates:
            take(item)
            if position:
                self.frames.position_seen()
            if frames or self.frames.home is None or self.frames.origin is None:
                self._refresh_frames()
            self._notify()

    # ---- readiness and telemetry -------------------------------------------------------

    def _missing(self) -> list[str]:
        missing = self._latest.missing()
        self._refresh_frames()
        return missing + self.frames.missing()

    def _refresh_frames(self) -> None:
        self._update_frames(**self._latest.frame_reports())

    def _sample(self) -> Sample | None:
        return self._latest.sample()

    # ---- flying ------------------------------------------------------------------------

    async def _arm_once(self) -> None:
        await self._prepare_arm()
        try:
            await self._act.arm()
        except ActionError as exc:
            raise CommandRejected("ARM", exc.result.name) from None

    async def _prepare_takeoff(self, alt_rel_m: float) -> None:
        if self.state.flavour == "px4":
            return  # PX4 gets the altitude in the command itself
        try:
            await self._act.set_takeoff_altitude(alt_rel_m)
        except ActionError as exc:
            raise CommandRejected("set_takeoff_altitude", exc.result.name) from None

    async def _takeoff(self, alt_rel_m: float, alt_amsl_m: float) -> None:
        if self.state.flavour == "px4":
            await self._px4_takeoff(alt_amsl_m)
            return
        # MAVSDK takes off to the altitude _prepare_takeoff set; Copter only in GUIDED.
        await self._action("TAKEOFF", self._act.takeoff, fallback_mode="GUIDED", retry=True)

    async def _goto_local(self, ned_m: NedM, yaw_deg: float | None) -> None:
        if self.state.flavour == "ardupilot":
            await self._fly_target(ned_m, yaw_deg)  # one GUIDED target, not a stream
            return
        if yaw_deg is not None:
            self._yaw_deg = yaw_deg
        elif math.isfinite(self._latest.heading_deg) and not self._offboard:
            self._yaw_deg = self._latest.heading_deg  # keep the heading it has
        north_m, east_m, down_m = ned_m
        target = PositionNedYaw(float(north_m), float(east_m), float(down_m), self._yaw_deg)
        guided = lambda: self.state.mode == self.guided_mode  # noqa: E731
        for attempt in range(_START_TRIES):
            try:
                await self._off.set_position_ned(target)  # MAVSDK streams it from now on
                if not (self._offboard and guided()):
                    await self._off.start()  # PX4 OFFBOARD
                    self._offboard = True
                    # Its ACK precedes the heartbeat: a watchdog would see HOLD between.
                    await self._shows(guided)
                return
            except OffboardError as exc:
                # On a lossy link the first setpoints may not have arrived yet (PX4
                # refuses OFFBOARD without them), MAVSDK may have stopped streaming
                # them (_OFFBOARD_AGAIN), or every ACK of the mode change was lost
                # although it happened: look, wait for the stream, ask again.
                if exc.result not in _OFFBOARD_AGAIN or attempt == _START_TRIES - 1:
                    raise CommandRejected("offboard position", exc.result.name) from None
            if await self._shows(guided):
                self._offboard = True
                return

    async def _leave_offboard(self) -> None:
        if self._offboard:
            self._offboard = False
            with contextlib.suppress(OffboardError):
                await self._off.stop()

    async def _hold(self) -> None:
        await self._leave_offboard()
        await self._action(
            "HOLD",
            self._act.hold,
            fallback_mode=HOLD_MODE[self.state.flavour],
            effect=lambda: self.state.mode in HOLD_MODES,
        )
        self._drop_target()

    async def _land(self) -> None:
        await self._leave_offboard()
        await self._action(
            "LAND", self._act.land, fallback_mode="LAND", effect=lambda: self.state.mode == "LAND"
        )
        self._drop_target()

    async def _return_to_launch(self) -> None:
        self._offboard = False  # MAVSDK stops the setpoint stream once the mode changes
        await self._action(
            "RETURN_TO_LAUNCH",
            self._act.return_to_launch,
            fallback_mode="RTL",
            effect=lambda: self.state.mode in ("RTL", "LAND"),
        )
        self._drop_target()

    async def _action(
        self,
        name: str,
        call: Callable[[], Awaitable[None]],
        *,
        fallback_mode: str | None = None,
        retry: bool = False,
        effect: Callable[[], bool] | None = None,
    ) -> None:
        """A MAVSDK action; where the firmware refuses MAVSDK's mode change as
        UNSUPPORTED (no DO_SET_MODE), the mode by the SET_MODE message instead. With
        ``effect`` (true once telemetry shows the action done), a TIMEOUT is followed
        by a look at it and, if it does not show, another try (3 in all).

        Raises
        ------
        CommandRejected
            Named ``name``, with MAVSDK's result and the vehicle's reason.
        """
        if fallback_mode is not None and self.protocols.set_mode_command is False:
            await self.set_mode_message(fallback_mode)  # MAVSDK's DO_SET_MODE would fail
            if not retry:
                return
        for attempt in range(3):
            try:
                await call()
                return
            except ActionError as exc:
                result = exc.result
            if attempt == 2:
                raise CommandRejected(name, result.name, reason=self._reason())
            if result == ActionResult.TIMEOUT and effect is not None:
                # MAVSDK's own tries all unanswered: the command may have been carried
                # out with every ACK lost (a lossy radio); its effect says.
                if await self._shows(effect):
                    return
                continue
            if fallback_mode is None or result != ActionResult.UNSUPPORTED:
                raise CommandRejected(name, result.name, reason=self._reason())
            if attempt == 0 and await self._fall_back(fallback_mode, retry):
                return  # the mode change was the action
            # MAVSDK may not have seen the new mode yet, and would ask for it again.
            await asyncio.sleep(0.2)

    async def _fall_back(self, mode: str, retry: bool) -> bool:
        """MAVSDK's DO_SET_MODE is UNSUPPORTED: from now on modes go by SET_MODE. True
        when that mode change was all the action needed (no ``retry``)."""
        if self.protocols.set_mode_command is False:
            return False
        self._no_set_mode_command()
        await self.set_mode_message(mode)
        return not retry

    async def _shows(self, effect: Callable[[], bool]) -> bool:
        """Whether telemetry shows ``effect()`` within ``EFFECT_WAIT_S``."""
        return await self._until(effect, EFFECT_WAIT_S)

    async def _upload_fence(self, vertices_deg: list[tuple[float, float]]) -> None:
        polygon = Polygon([Point(lat, lon) for lat, lon in vertices_deg], FenceType.INCLUSION)
        data = GeofenceData(polygons=[polygon], circles=[])
        try:
            # MAVSDK's own timeouts should end it; on a lossy link its upload was seen
            # to wait for ever.
            await wait_for(self._fence.upload_geofence(data), _FENCE_UPLOAD_S)
        except GeofenceError as exc:
            raise MissionUploadError(self.url, "geofence", exc.result.name) from None
        except TimeoutError:
            reason = f"no end after {_FENCE_UPLOAD_S:g} s"
            raise MissionUploadError(self.url, "geofence", reason) from None

    async def _close(self) -> None:
        if self._mavsdk is not None:
            self._mavsdk.destroy()
            self._mavsdk = None
