"""The ``Vehicle`` the mission runner flies through: commands, and waits for their effect.

::

    from mavlink_bridge.connect import connect

    async with connect("udpin://127.0.0.1:14540", backend="pymavlink") as v:
        await v.wait_ready()
        await v.arm()
        await v.takeoff(10.0)               # alt_rel_m: above home
        await v.goto(12.5, 6.25, 16.2)      # field metres: north_m, east_m, up_m
        pose = await v.wait_arrived(tolerance_m=0.2)
        await v.return_to_launch()

Positions say their datum: ``goto(north_m, east_m, up_m)`` is in the field frame
(metres from the anchor, ``up_m`` above the anchor's altitude, the field's ground);
``takeoff(alt_rel_m)`` is above home; a :class:`VehiclePose` has both ``up_m`` and
``alt_rel_m``.

:class:`Vehicle` adds to :class:`~mavlink_bridge.vehicle_raw.RawVehicle` (the link,
the heartbeat and STATUSTEXT, the field frame, the life cycle, and the plain-MAVLink
jobs both backends share: first requests, modes, targets, fences) what does not depend on
the backend about commanding it: readiness, arming with retries and the vehicle's own
reason, take-off, arrival (within a tolerance, settled), hold / land / RTL confirmed
by the heartbeat's mode (docs/mavlink.md), and the hooks a backend implements for them
(:mod:`~mavlink_bridge.pymavlink_backend`, :mod:`~mavlink_bridge.mavsdk_backend`).

Positions are commanded and measured in the vehicle's local NED frame (float
setpoints and LOCAL_POSITION_NED), not through 1e-7° integers, so a position is
exact to micrometres, not to a centimetre; geodetic values are reported alongside.
"""

from __future__ import annotations

import abc
import asyncio
import math
import time
from collections.abc import Sequence

from mavlink_bridge.arrival import Arrival
from mavlink_bridge.capabilities import FenceProtocol
from mavlink_bridge.errors import ArrivalTimeout, BridgeError, CommandRejected, NotReady
from mavlink_bridge.field_frame import NedM, VehiclePose
from mavlink_bridge.modes import HOLD_MODES
from mavlink_bridge.vehicle_raw import RawVehicle

__all__ = ["Vehicle"]


class Vehicle(RawVehicle):
    """One vehicle over one link, to command. Make one with :mod:`mavlink_bridge.connect`.

    Parameters and attributes: see :class:`~mavlink_bridge.vehicle_base.VehicleBase`.
    """

    # (altitude AMSL, clock time) of the vehicle when this bridge last asked it to arm
    _ground: tuple[float, float] | None = None

    # ---- what a backend provides ----------------------------------------------------

    @abc.abstractmethod
    async def _arm_once(self) -> None:
        """One arming attempt; CommandRejected if refused."""

    async def _prepare_takeoff(self, alt_rel_m: float) -> None:
        """Backends that must set the altitude beforehand (a parameter) do it here."""

    @abc.abstractmethod
    async def _takeoff(self, alt_rel_m: float, alt_amsl_m: float) -> None:
        """Start a climb to ``alt_rel_m`` above the ground it stands on, which is
        ``alt_amsl_m`` above mean sea level."""

    @abc.abstractmethod
    async def _goto_local(self, ned_m: NedM, yaw_deg: float | None) -> None:
        """Fly to a point of the vehicle's local NED frame and hold there."""

    @abc.abstractmethod
    async def _hold(self) -> None:
        """Ask the vehicle to hover where it is."""

    @abc.abstractmethod
    async def _land(self) -> None:
        """Ask the vehicle to land where it is."""

    @abc.abstractmethod
    async def _return_to_launch(self) -> None:
        """Ask for the autopilot's RTL."""

    @abc.abstractmethod
    async def _upload_fence(self, vertices_deg: list[tuple[float, float]]) -> None:
        """Replace the geofence with one inclusion polygon by the mission protocol
        (MissionUploadError)."""

    # ---- readiness, arming, take-off -------------------------------------------------

    def missing(self) -> list[str]:
        """What the vehicle still lacks before it can arm and fly (empty when ready):
        position, home, GPS fix, local position, and what the vehicle itself reports
        (its pre-arm checks, its estimator)."""
        self.ask_again()
        return self._missing() + self.readiness_missing()

    async def wait_ready(self, timeout_s: float = 30.0) -> None:
        """Until heartbeat, position, home, GPS fix (and local position) are there and
        the vehicle reports itself able to arm; then home is the anchor, unless the
        vehicle was given one.

        Raises
        ------
        NotReady
            Listing what is still missing at the deadline, in the vehicle's words.
        """
        if not await self._until(lambda: not self.missing(), timeout_s):
            raise NotReady(self.url, self.missing(), timeout_s)
        if self.protocols.firmware is None:
            self.protocols.note("no AUTOPILOT_VERSION: firmware version and capabilities unknown")
        self.frames.adopt_home()

    async def arm(self, timeout_s: float = 30.0, retry_every_s: float = 1.0) -> None:
        """Arm, retrying until ``timeout_s`` (an autopilot refuses while its estimator
        settles), and say why it refused with the vehicle's own words.

        Raises
        ------
        CommandRejected
            With the vehicle's last STATUSTEXT as the reason.
        """
        deadline = time.monotonic() + timeout_s
        started = time.monotonic()
        pose = self.pose()
        if pose is not None and not self.state.armed:
            self._ground = (pose.alt_amsl_m, time.monotonic())
        while True:
            try:
                await self._arm_once()
                if await self._until(lambda: self.state.armed, min(3.0, timeout_s)):
                    return
                refusal = CommandRejected("ARM", "accepted, but the heartbeat never showed armed")
            except CommandRejected as exc:
                refusal = exc
            if time.monotonic() + retry_every_s > deadline:
                texts = self.texts_since(started)
                raise CommandRejected(
                    "ARM",
                    refusal.result,
                    reason=texts[-1] if texts else refusal.reason,
                    hint=f"tried for {timeout_s:g} s; `uavsense doctor {self.url}` "
                    "shows GPS, home and health",
                ) from None
            await asyncio.sleep(retry_every_s)

    async def takeoff(
        self, alt_rel_m: float, *, timeout_s: float = 60.0, arm_timeout_s: float = 30.0
    ) -> VehiclePose:
        """Take off to ``alt_rel_m`` above home: above the ground it stood on when this
        bridge armed it.

        Arms first if the vehicle is not armed (an autopilot disarms by itself a few
        seconds after arming without a take-off: PX4 after 10 s, a stub's 10 s at
        speed-up 40 being a quarter of a second).

        The climb is commanded and judged against that ground's altitude above sea
        level, not against the home the vehicle reports: PX4 1.16 SITL moves its
        HOME_POSITION by up to ±1.5 m every second or so, in flight too, so a climb
        judged by the latest home could fall short of an altitude it had reached. A
        vehicle armed by someone else climbs above its reported home.

        Parameters
        ----------
        alt_rel_m : float
            Above home.
        timeout_s : float
            For the climb.
        arm_timeout_s : float
            For arming, if needed.

        Returns
        -------
        VehiclePose
            The first pose within 5 % (at least 0.3 m) of the altitude (autopilots end a
            take-off inside an acceptance radius).

        Raises
        ------
        CommandRejected, ArrivalTimeout, LinkLost
        NotReady
            Neither the ground it armed on nor home is known (no position yet).
        """
        if not alt_rel_m > 0:
            raise ValueError(f"takeoff alt_rel_m must be > 0, got {alt_rel_m!r}")
        await self._prepare_takeoff(alt_rel_m)
        for attempt in range(3):
            if not self.state.armed:
                await self.arm(arm_timeout_s)
            ground_amsl_m = self._ground_amsl_m()
            try:
                await self._takeoff(alt_rel_m, ground_amsl_m + alt_rel_m)
                break
            except CommandRejected:
                if self.state.armed or attempt == 2:
                    raise  # refused for another reason than having disarmed meanwhile
        floor_amsl_m = ground_amsl_m + alt_rel_m - max(0.3, 0.05 * alt_rel_m)

        def high_enough() -> bool:
            pose = self.pose()
            return pose is not None and pose.alt_amsl_m >= floor_amsl_m

        if not await self._until(high_enough, timeout_s, check_link=True):
            pose = self.pose()
            raise ArrivalTimeout(
                self.url,
                f"take-off altitude {alt_rel_m:g} m above home",
                ground_amsl_m + alt_rel_m - (pose.alt_amsl_m if pose else ground_amsl_m),
                timeout_s,
            )
        pose = self.pose()
        assert pose is not None  # high_enough() saw one
        return pose

    def _ground_amsl_m(self) -> float:
        """Where a take-off climbs from, above sea level: the vehicle's altitude when
        this bridge armed it (if that arming is the current one), else home's."""
        if self._ground is not None:
            amsl_m, seen_s = self._ground
            if self.state.armed and self.state.armed_s >= seen_s:
                return amsl_m
        if self.home is None:
            raise NotReady(self.url, self.missing(), 0.0)
        return self.home.alt_amsl_m

    # ---- modes -----------------------------------------------------------------------

    async def hold(self, *, timeout_s: float = 3.0) -> None:
        """Stop and hover where it is; returns once the heartbeat shows a hold mode.

        Raises
        ------
        CommandRejected
        """
        await self._hold()
        await self._await_mode(HOLD_MODES, timeout_s)

    async def land(self, *, timeout_s: float = 3.0) -> None:
        """Land where it is; returns once the heartbeat shows LAND.

        Raises
        ------
        CommandRejected
        """
        await self._land()
        await self._await_mode(("LAND",), timeout_s)

    async def return_to_launch(self, *, timeout_s: float = 3.0) -> None:
        """The autopilot's RTL (climb, return, land); returns once the heartbeat shows
        it (or already LAND: a vehicle over home may skip straight to landing).

        Raises
        ------
        CommandRejected
        """
        await self._return_to_launch()
        await self._await_mode(("RTL", "LAND"), timeout_s)

    # ---- flying ----------------------------------------------------------------------

    async def goto(
        self, north_m: float, east_m: float, up_m: float, *, yaw_deg: float | None = None
    ) -> None:
        """Fly to a field point; returns once the target is sent (:meth:`wait_arrived`
        waits for the vehicle).

        Parameters
        ----------
        north_m, east_m : float
            From the anchor (the mission's geodetic anchor, or home by default).
        up_m : float
            Above the anchor's altitude (the field's ground).
        yaw_deg : float, optional
            Heading; by default the one it has.

        Raises
        ------
        ValueError
            A coordinate that is not finite.
        TargetRefused
            Outside :attr:`target_limits` (nothing is sent).
        FieldFrameUnknown
            Before :meth:`wait_ready`.
        CommandRejected, LinkLost
        """
        for name, v in (("north_m", north_m), ("east_m", east_m), ("up_m", up_m)):
            if not math.isfinite(v):
                raise ValueError(f"goto {name} must be finite, got {v!r}")
        if self.target_limits is not None:
            self.target_limits.check(self.url, north_m, east_m, up_m)
        self.check_link()
        self.target_field = (north_m, east_m, up_m)
        await self._goto_local(self.frames.field_to_local(north_m, east_m, up_m), yaw_deg)

    async def goto_geodetic(
        self, lat_deg: float, lon_deg: float, alt_amsl_m: float, *, yaw_deg: float | None = None
    ) -> None:
        """Fly to a geodetic point (altitude above mean sea level); as :meth:`goto`."""
        anchor = self.frames.field_anchor()
        await self.goto(*anchor.to_local(lat_deg, lon_deg, alt_amsl_m), yaw_deg=yaw_deg)

    async def upload_geofence(self, polygon_m: Sequence[tuple[float, float]]) -> FenceProtocol:
        """Replace the vehicle's geofence with one inclusion polygon, by the protocol
        its firmware has: a mission of type FENCE, else ArduPilot's FENCE_POINT
        messages, else none (``protocols.notes`` then says why: never silently).

        Parameters
        ----------
        polygon_m : sequence of (north_m, east_m), at least 3
            Vertices in field metres from the anchor, in order.

        The autopilot enforces it only if its fence action is set (PX4 ``GF_ACTION``,
        ArduPilot ``FENCE_ENABLE`` / ``FENCE_ACTION``).

        Returns
        -------
        {"mission", "legacy", "none"}
            The protocol it went by; ``"none"``: the vehicle has no fence now.

        Raises
        ------
        ValueError
            Fewer than 3 vertices.
        FieldFrameUnknown
            Before :meth:`wait_ready`.
        LinkLost
        """
        if len(polygon_m) < 3:
            raise ValueError(f"a geofence polygon needs 3 or more vertices, got {len(polygon_m)}")
        anchor = self.frames.field_anchor()
        vertices = [anchor.to_geodetic(n, e, 0.0)[:2] for n, e in polygon_m]
        return await self._fence_with_fallbacks(vertices, self._upload_fence)

    async def wait_arrived(
        self,
        tolerance_m: float = 0.2,
        *,
        settle_s: float = 0.0,
        speed_tolerance_m_s: float = 0.2,
        timeout_s: float = 60.0,
    ) -> VehiclePose:
        """Until the vehicle is within ``tolerance_m`` (3-D, field frame) of the last
        goto target, slower than ``speed_tolerance_m_s``, for ``settle_s`` in a row.

        Parameters
        ----------
        tolerance_m, speed_tolerance_m_s, settle_s, timeout_s : float

        Returns
        -------
        VehiclePose
            The first pose at which it counts as arrived.

        Raises
        ------
        BridgeError
            Before any :meth:`goto`.
        ArrivalTimeout, LinkLost
        """
        if self.target_field is None:
            raise BridgeError(f"{self.url}: wait_arrived() before any goto()")
        target = self.target_field
        arrival = Arrival(target, tolerance_m, speed_tolerance_m_s, settle_s)
        arrived = await self._until(lambda: arrival.seen(self.pose()), timeout_s, check_link=True)
        if arrived and arrival.pose is not None:  # seen() holds only with a pose
            return arrival.pose
        raise ArrivalTimeout(
            self.url, "({:.2f}, {:.2f}, {:.2f}) m".format(*target), arrival.distance_m, timeout_s
        )

    async def wait_landed(self, timeout_s: float = 60.0) -> bool:
        """Until the vehicle has disarmed (landed); False at the deadline."""
        return await self._until(lambda: not self.state.armed, timeout_s)
