"""The ``Vehicle`` interface the mission runner flies through, and :func:`connect`.

::

    async with connect("udpin://0.0.0.0:14540", backend="pymavlink") as v:
        await v.wait_ready()
        await v.arm()
        await v.takeoff(10.0)
        await v.goto(12.5, 6.25, 16.2)      # field metres: north, east, above the anchor
        pose = await v.wait_arrived(tolerance_m=0.2)
        await v.return_to_launch()

Everything that does not depend on the backend lives here: frames (field NED from a
geodetic anchor — the mission's, or by default the vehicle's home — and the vehicle's
own local NED frame), readiness, arming with retries and the vehicle's STATUSTEXT
reason, arrival (within a tolerance and settled), link-loss detection. A backend
(:mod:`mavlink_bridge.pymavlink_backend`, :mod:`mavlink_bridge.mavsdk_backend`)
supplies telemetry samples and the few commands, with the PX4 / ArduPilot difference
kept in one place of its own.

Positions are commanded and measured in the vehicle's local NED frame (float
setpoints and LOCAL_POSITION_NED), not through 1e-7° integers, so a position is
exact to micrometres, not to a centimetre; geodetic values are reported alongside.
"""

from __future__ import annotations

import abc
import asyncio
import contextlib
import logging
import math
import time
from collections import deque
from collections.abc import AsyncIterator, Callable, Coroutine, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mavlink_bridge.errors import (
    ArrivalTimeout,
    BridgeError,
    CommandRejected,
    ConnectionTimeout,
    LinkLost,
    NotReady,
)
from mavlink_bridge.frames import Anchor
from mavlink_bridge.link import Link
from mavlink_bridge.modes import (
    GUIDED_MODE,
    HOLD_MODES,
    Flavour,
    flavour_of,
    mode_name,
    mode_request,
)

__all__ = ["BACKENDS", "Sample", "Vehicle", "VehiclePose", "connect"]

BACKENDS = ("mavsdk", "pymavlink")
_log = logging.getLogger("mavlink_bridge.vehicle")
HOME_WAIT_S = 3.0  # after the first position, before home is taken as that position
# MAVLink constants (this module stays free of pymavlink's import-time setup).
_MAV_AUTOPILOT_INVALID = 8
_MAV_TYPE_GCS = 6
_MAV_MODE_FLAG_SAFETY_ARMED = 128


@dataclass(frozen=True)
class Sample:
    """What a backend last heard, in the vehicle's own terms.

    Attributes
    ----------
    time_s : float
        ``time.monotonic()`` when the position arrived.
    local_ned_m : (float, float, float) or None
        LOCAL_POSITION_NED (origin: the vehicle's local-frame origin).
    lat_deg, lon_deg, alt_amsl_m : float
        Global position (NaN before the first).
    yaw_deg : float
    speed_m_s : float
        Ground speed, 3-D.
    """

    time_s: float
    local_ned_m: tuple[float, float, float] | None
    lat_deg: float
    lon_deg: float
    alt_amsl_m: float
    yaw_deg: float
    speed_m_s: float


@dataclass(frozen=True)
class VehiclePose:
    """A snapshot of where the vehicle is.

    Attributes
    ----------
    time_s : float
        ``time.monotonic()`` of the telemetry sample.
    north_m, east_m, up_m : float
        Field frame: from the anchor (``up_m`` above the anchor's altitude).
    lat_deg, lon_deg, alt_amsl_m : float
    alt_rel_m : float
        Above home.
    yaw_deg, speed_m_s : float
    armed : bool
    mode : str
    """

    time_s: float
    north_m: float
    east_m: float
    up_m: float
    lat_deg: float
    lon_deg: float
    alt_amsl_m: float
    alt_rel_m: float
    yaw_deg: float
    speed_m_s: float
    armed: bool
    mode: str


class Vehicle(abc.ABC):
    """One vehicle over one link. Use :func:`connect` rather than a backend directly.

    Parameters
    ----------
    url : str
        Connection URL, either spelling.
    anchor : Anchor, optional
        Geodetic origin of the field frame; default the vehicle's home.
    tlog : str or Path, optional
        Record the link (both directions) to this ``.tlog``.
    link_timeout_s : float
        Silence after which a flying vehicle counts as lost (:class:`LinkLost`).
    telemetry_hz : float
        Rate asked for the position messages (and attitude), in the vehicle's clock.
    """

    backend: str = ""

    def __init__(
        self,
        url: str,
        *,
        anchor: Anchor | None = None,
        tlog: str | Path | None = None,
        link_timeout_s: float = 3.0,
        telemetry_hz: float = 10.0,
    ) -> None:
        if not telemetry_hz > 0:
            raise ValueError(f"telemetry_hz must be > 0, got {telemetry_hz!r}")
        self.telemetry_hz = telemetry_hz
        self.url = url
        self.link = Link(url, tlog=tlog)
        self.anchor = anchor
        self.link_timeout_s = link_timeout_s
        self.flavour: Flavour = "px4"  # until the heartbeat says
        self.system_id = 0
        self.home: Anchor | None = None
        self.origin: Anchor | None = None  # of the vehicle's local NED frame
        self.armed = False
        self.mode = "UNKNOWN"
        self.status_texts: deque[tuple[float, str]] = deque(maxlen=100)
        self.target_field: tuple[float, float, float] | None = None
        self._changed = asyncio.Event()
        self._autopilot = -1
        self._first_position_s: float | None = None
        self._origin_reported = False  # by GPS_GLOBAL_ORIGIN, which then prevails
        self._last_vehicle_s = -math.inf
        self._task_failure: BaseException | None = None
        self._tasks: list[asyncio.Task[None]] = []
        self._pose_key: tuple | None = None
        self._pose: VehiclePose | None = None
        self.link.on_message(self._on_link_message)

    # ---- what a backend provides ----------------------------------------------------

    @abc.abstractmethod
    async def _open(self, timeout_s: float) -> None:
        """Open the link and wait for the autopilot's heartbeat (or ConnectionTimeout)."""

    @abc.abstractmethod
    def _missing(self) -> list[str]:
        """What the vehicle still lacks before it can fly (empty when ready)."""

    @abc.abstractmethod
    def _sample(self) -> Sample | None:
        """The latest telemetry."""

    @abc.abstractmethod
    async def _arm_once(self) -> None:
        """One arming attempt; CommandRejected if refused."""

    @abc.abstractmethod
    async def _takeoff(self, altitude_m: float) -> None:
        """Start a climb to ``altitude_m`` above home."""

    @abc.abstractmethod
    async def _goto_local(self, ned_m: tuple[float, float, float], yaw_deg: float | None) -> None:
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
        """Replace the geofence with one inclusion polygon (MissionUploadError)."""

    @abc.abstractmethod
    async def _close(self) -> None:
        """Stop streams and release the backend (the link is closed after)."""

    # ---- what every backend shares: the heartbeat, STATUSTEXT, frames -----------------

    def _on_link_message(self, msg: object) -> None:
        kind = msg.get_type()
        src, comp = msg.get_srcSystem(), msg.get_srcComponent()
        if self.system_id == 0:
            # The first autopilot heard (component 1, not a ground station) is ours.
            if kind != "HEARTBEAT" or comp != 1 or msg.autopilot == _MAV_AUTOPILOT_INVALID:
                return
            if msg.type == _MAV_TYPE_GCS:
                return
            self.system_id, self._autopilot = src, msg.autopilot
            self.flavour = flavour_of(msg.autopilot)
        if src != self.system_id or comp != 1:
            return
        self._last_vehicle_s = time.monotonic()  # only our vehicle counts as alive
        if kind == "HEARTBEAT":
            self.mode = mode_name(self.flavour, msg.custom_mode)
            self.armed = bool(msg.base_mode & _MAV_MODE_FLAG_SAFETY_ARMED)
        elif kind == "STATUSTEXT":
            self._say(msg.text)
        self._on_vehicle_message(kind, msg)
        self._notify()

    def _on_vehicle_message(self, kind: str, msg: object) -> None:  # noqa: B027 - optional hook
        """Backends that read messages themselves override this."""

    async def _wait_heartbeat(self, timeout_s: float) -> None:
        if not await self._until(lambda: self.system_id != 0, timeout_s):
            raise ConnectionTimeout(self.url, timeout_s)

    def _position_seen(self) -> None:
        if self._first_position_s is None:
            self._first_position_s = time.monotonic()

    def _update_frames(
        self,
        *,
        home: Anchor | None,
        home_local_ned_m: tuple[float, float, float] | None,
        origin: Anchor | None,
        position: Anchor | None,
        local_ned_m: tuple[float, float, float] | None,
    ) -> None:
        """Home and the local frame's origin from whatever the vehicle reported.

        Home: HOME_POSITION; failing that for a few seconds after the first position,
        the current position (older firmware sends home only after arming). Origin
        (what LOCAL_POSITION_NED and local setpoints are relative to): GPS_GLOBAL_ORIGIN;
        on PX4 also home moved back by home's local position (ArduPilot always reports
        home's local position as zeros, so that says nothing there); failing both for a
        few seconds, the global position moved back by the local one.
        """
        waited = (
            self._first_position_s is not None
            and time.monotonic() - self._first_position_s > HOME_WAIT_S
        )
        if home is not None:
            self.home = home
        elif self.home is None and position is not None and local_ned_m is not None and waited:
            self.home = position
            self._say("bridge: no HOME_POSITION, home is the position at connect")
        if origin is not None:
            if self.origin not in (None, origin) and self.target_field is not None:
                _log.warning("%s: the local origin moved in flight to %s", self.url, origin)
                self._say("bridge: the vehicle's local origin moved; targets follow it")
            self.origin, self._origin_reported = origin, True
            return
        if self._origin_reported:
            return
        if self.flavour == "px4" and home is not None and home_local_ned_m is not None:
            n, e, d = home_local_ned_m
            if all(math.isfinite(v) for v in (n, e, d)):
                self.origin = Anchor(*home.to_geodetic(-n, -e, d))
                return
        if self.origin is None and waited and position is not None and local_ned_m is not None:
            n, e, d = local_ned_m
            self.origin = Anchor(*position.to_geodetic(-n, -e, d))
            self._say("bridge: no GPS_GLOBAL_ORIGIN, local origin taken from the position")

    def _frames_missing(self) -> list[str]:
        missing = []
        if self.home is None:
            missing.append("HOME_POSITION (asked with REQUEST_MESSAGE and GET_HOME_POSITION)")
        if self.origin is None:
            missing.append("GPS_GLOBAL_ORIGIN (the local frame's origin; asked for)")
        return missing

    # ---- life cycle ------------------------------------------------------------------

    async def open(self, timeout_s: float = 10.0) -> Vehicle:
        """Open the link and wait for the autopilot's heartbeat.

        Parameters
        ----------
        timeout_s : float
            How long to wait for a heartbeat from an autopilot (component 1).

        Raises
        ------
        ConnectionTimeout, LinkOpenError
        """
        try:
            await self._open(timeout_s)
        except BaseException:
            await self.close()
            raise
        return self

    async def close(self) -> None:
        """Stop the streams, release the backend and close the link (and its tlog)."""
        await self._stop_background()
        try:
            await self._close()
        except Exception as exc:  # closing must not hide what happened before
            _log.warning("%s: while closing: %r", self.url, exc)
        self.link.close()

    def _notify(self) -> None:
        """Backends call this on every telemetry update: wakes the waiters."""
        self._changed.set()

    async def _next_update(self, timeout_s: float) -> None:
        # Loops clear the event *before* reading the state, so nothing slips between.
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(self._changed.wait(), timeout_s)

    def _say(self, text: str) -> None:
        self.status_texts.append((time.monotonic(), text))

    def texts_since(self, t_s: float) -> list[str]:
        """STATUSTEXT lines the vehicle sent since ``time.monotonic()`` = ``t_s``."""
        return [text for t, text in self.status_texts if t >= t_s]

    # ---- readiness, arming, take-off -------------------------------------------------

    async def wait_ready(self, timeout_s: float = 30.0) -> None:
        """Until heartbeat, position, home, GPS fix (and local position) are there.

        Raises
        ------
        NotReady
            Listing what is still missing at the deadline.
        """
        if not await self._until(lambda: not self._missing(), timeout_s):
            raise NotReady(self.url, self._missing(), timeout_s)
        if self.anchor is None:
            self.anchor = self.home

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
        while True:
            try:
                await self._arm_once()
                if await self._until(lambda: self.armed, min(3.0, timeout_s)):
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

    async def _until(
        self, condition: Callable[[], bool], timeout_s: float, *, check_link: bool = False
    ) -> bool:
        """Wait until ``condition()`` holds (re-checked at each update); False at the
        deadline. With ``check_link``, raise LinkLost if the vehicle goes silent."""
        deadline = time.monotonic() + timeout_s
        while True:
            self._changed.clear()
            if condition():
                return True
            if check_link:
                self.check_link()
            left = deadline - time.monotonic()
            if left <= 0:
                return False
            await self._next_update(min(left, 0.2))

    async def set_mode_message(self, name: str, *, timeout_s: float = 3.0) -> None:
        """Switch mode with the SET_MODE message (what firmware without
        MAV_CMD_DO_SET_MODE understands) and wait until the heartbeat shows it."""
        if self.mode == name:
            return
        (base, _, _), custom = mode_request(self.flavour, name, self.armed)
        self.link.mav.set_mode_send(self.system_id, int(base), custom)
        await self._await_mode((name,), timeout_s)

    async def _await_mode(self, names: tuple[str, ...], timeout_s: float) -> None:
        if not await self._until(lambda: self.mode in names, timeout_s):
            raise CommandRejected(
                f"mode {'/'.join(names)}",
                f"heartbeat still shows {self.mode} after {timeout_s:g} s",
                reason=self._reason(),
            )

    @property
    def guided_mode(self) -> str:
        """The mode in which the vehicle flies our targets (PX4 OFFBOARD, ArduPilot GUIDED)."""
        return GUIDED_MODE[self.flavour]

    async def hold(self, *, timeout_s: float = 3.0) -> None:
        """Stop and hover where it is; returns once the heartbeat shows a hold mode.

        Raises
        ------
        CommandRejected
        """
        await self._hold()
        await self._await_mode(HOLD_MODES, timeout_s)

    async def land(self, *, timeout_s: float = 3.0) -> None:
        """Land where it is; returns once the heartbeat shows LAND."""
        await self._land()
        await self._await_mode(("LAND",), timeout_s)

    async def return_to_launch(self, *, timeout_s: float = 3.0) -> None:
        """The autopilot's RTL (climb, return, land); returns once the heartbeat shows
        it (or already LAND: a vehicle over home may skip straight to landing)."""
        await self._return_to_launch()
        await self._await_mode(("RTL", "LAND"), timeout_s)

    async def _prepare_takeoff(self, altitude_m: float) -> None:  # noqa: B027 - optional hook
        """Backends that must set the altitude beforehand (a parameter) do it here."""

    async def takeoff(
        self, altitude_m: float, *, timeout_s: float = 60.0, arm_timeout_s: float = 30.0
    ) -> VehiclePose:
        """Take off to ``altitude_m`` above home.

        Arms first if the vehicle is not armed (an autopilot disarms by itself a few
        seconds after arming without a take-off: PX4 after 10 s, a stub's 10 s at
        speed-up 40 being a quarter of a second).

        Parameters
        ----------
        altitude_m : float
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
        """
        if not altitude_m > 0:
            raise ValueError(f"takeoff altitude_m must be > 0, got {altitude_m!r}")
        await self._prepare_takeoff(altitude_m)
        for attempt in range(3):
            if not self.armed:
                await self.arm(arm_timeout_s)
            try:
                await self._takeoff(altitude_m)
                break
            except CommandRejected:
                if self.armed or attempt == 2:
                    raise  # refused for another reason than having disarmed meanwhile
        floor_m = altitude_m - max(0.3, 0.05 * altitude_m)

        def high_enough() -> bool:
            pose = self.pose()
            return pose is not None and pose.alt_rel_m >= floor_m

        if not await self._until(high_enough, timeout_s, check_link=True):
            pose = self.pose()
            raise ArrivalTimeout(
                self.url,
                f"take-off altitude {altitude_m:g} m",
                altitude_m - (pose.alt_rel_m if pose else 0.0),
                timeout_s,
            )
        return self.pose()

    # ---- frames ----------------------------------------------------------------------

    def _frame_anchor(self) -> Anchor:
        if self.anchor is None or self.origin is None:
            raise BridgeError(f"{self.url}: no home or local origin yet; call wait_ready() first")
        return self.anchor

    def field_to_local(self, north_m: float, east_m: float, up_m: float) -> tuple[float, ...]:
        """Field metres (from the anchor) → the vehicle's local NED."""
        anchor, origin = self._frame_anchor(), self.origin
        if anchor == origin:
            return north_m, east_m, -up_m
        n, e, u = origin.to_local(*anchor.to_geodetic(north_m, east_m, up_m))
        return n, e, -u

    def local_to_field(self, n: float, e: float, d: float) -> tuple[float, float, float]:
        """The vehicle's local NED → field metres (north, east, up from the anchor)."""
        anchor, origin = self._frame_anchor(), self.origin
        if anchor == origin:
            return n, e, -d
        return anchor.to_local(*origin.to_geodetic(n, e, -d))

    def pose(self) -> VehiclePose | None:
        """The latest telemetry as a field-frame snapshot (None before any position).

        Waiters ask at every message the vehicle sends; the frame conversion (three
        pymap3d calls) is done once per position sample and frame."""
        s = self._sample()
        if s is None or self.home is None or self.anchor is None:
            return None
        key = (s, self.origin, self.anchor, self.home, self.armed, self.mode)
        if key != self._pose_key:
            self._pose_key, self._pose = key, self._convert(s)
        return self._pose

    def _convert(self, s: Sample) -> VehiclePose:
        assert self.home is not None and self.anchor is not None
        if s.local_ned_m is not None and self.origin is not None:
            north, east, up = self.local_to_field(*s.local_ned_m)
            lat, lon, amsl = self.anchor.to_geodetic(north, east, up)
        else:
            lat, lon, amsl = s.lat_deg, s.lon_deg, s.alt_amsl_m
            north, east, up = self.anchor.to_local(lat, lon, amsl)
        return VehiclePose(
            s.time_s,
            north,
            east,
            up,
            lat,
            lon,
            amsl,
            amsl - self.home.alt_amsl_m,
            s.yaw_deg,
            s.speed_m_s,
            self.armed,
            self.mode,
        )

    # ---- flying ----------------------------------------------------------------------

    async def goto(
        self, north_m: float, east_m: float, altitude_m: float, *, yaw_deg: float | None = None
    ) -> None:
        """Fly to a field point; returns once the target is sent (:meth:`wait_arrived`
        waits for the vehicle).

        Parameters
        ----------
        north_m, east_m : float
            From the anchor (the mission's geodetic anchor, or home by default).
        altitude_m : float
            Above the anchor (the field's ground).
        yaw_deg : float, optional
            Heading; by default the one it has.

        Raises
        ------
        ValueError, CommandRejected, LinkLost
        """
        for name, v in (("north_m", north_m), ("east_m", east_m), ("altitude_m", altitude_m)):
            if not math.isfinite(v):
                raise ValueError(f"goto {name} must be finite, got {v!r}")
        self.check_link()
        self.target_field = (north_m, east_m, altitude_m)
        await self._goto_local(self.field_to_local(north_m, east_m, altitude_m), yaw_deg)

    async def upload_geofence(self, polygon_m: Sequence[tuple[float, float]]) -> None:
        """Replace the vehicle's geofence with one inclusion polygon.

        Parameters
        ----------
        polygon_m : sequence of (north_m, east_m), at least 3
            Vertices in field metres from the anchor, in order.

        The autopilot enforces it only if its fence action is set (PX4 ``GF_ACTION``,
        ArduPilot ``FENCE_ENABLE`` / ``FENCE_ACTION``).

        Raises
        ------
        MissionUploadError
        """
        if len(polygon_m) < 3:
            raise ValueError(f"a geofence polygon needs 3 or more vertices, got {len(polygon_m)}")
        anchor = self._frame_anchor()
        vertices = [anchor.to_geodetic(n, e, 0.0)[:2] for n, e in polygon_m]
        await self._upload_fence(vertices)

    async def goto_geodetic(
        self, lat_deg: float, lon_deg: float, alt_amsl_m: float, *, yaw_deg: float | None = None
    ) -> None:
        """Fly to a geodetic point (altitude above mean sea level)."""
        anchor = self._frame_anchor()
        await self.goto(*anchor.to_local(lat_deg, lon_deg, alt_amsl_m), yaw_deg=yaw_deg)

    async def wait_arrived(
        self,
        tolerance_m: float = 0.2,
        *,
        settle_s: float = 0.0,
        speed_tolerance_m_s: float = 0.2,
        timeout_s: float = 60.0,
    ) -> VehiclePose:
        """Until the vehicle is within ``tolerance_m`` (3-D) of the last goto target,
        slower than ``speed_tolerance_m_s``, for ``settle_s`` seconds in a row.

        Parameters
        ----------
        tolerance_m, speed_tolerance_m_s, settle_s, timeout_s : float

        Returns
        -------
        VehiclePose
            The first pose at which it counts as arrived.

        Raises
        ------
        ArrivalTimeout, LinkLost
        """
        if self.target_field is None:
            raise BridgeError("wait_arrived() before any goto()")
        target = self.target_field
        deadline = time.monotonic() + timeout_s
        inside_since: float | None = None
        distance = math.inf
        last_time = -math.inf
        while True:
            self._changed.clear()
            pose = self.pose()
            if pose is not None and pose.time_s != last_time:
                last_time = pose.time_s
                distance = math.dist((pose.north_m, pose.east_m, pose.up_m), target)
                if distance <= tolerance_m and pose.speed_m_s <= speed_tolerance_m_s:
                    inside_since = pose.time_s if inside_since is None else inside_since
                    if pose.time_s - inside_since >= settle_s:
                        return pose
                else:
                    inside_since = None
            self.check_link()
            left = deadline - time.monotonic()
            if left <= 0:
                raise ArrivalTimeout(
                    self.url, "({:.2f}, {:.2f}, {:.2f}) m".format(*target), distance, timeout_s
                )
            await self._next_update(min(left, 0.2))

    async def wait_landed(self, timeout_s: float = 60.0) -> bool:
        """Until the vehicle has disarmed (landed); False at the deadline."""
        return await self._until(lambda: not self.armed, timeout_s)

    def check_link(self) -> None:
        """Raise if the link is gone: LinkLost after ``link_timeout_s`` of silence from
        the vehicle or when the TCP peer closed; BridgeError if a stream task died."""
        if self.link.peer_closed:
            raise LinkLost(self.url, self.silent_s(), hint="the TCP peer closed the connection")
        if self._task_failure is not None:
            raise BridgeError(
                f"{self.url}: a background task of the bridge failed: {self._task_failure!r}"
            )
        silent = self.silent_s()
        if silent > self.link_timeout_s:
            raise LinkLost(self.url, silent)

    def _background(self, coro: Coroutine[Any, Any, None]) -> asyncio.Task[None]:
        """A task that lives as long as the connection; if it dies, waiters raise."""
        task = asyncio.create_task(coro)

        def done(t: asyncio.Task[None]) -> None:
            if not t.cancelled() and t.exception() is not None:
                self._task_failure = t.exception()
                _log.error("%s: background task failed: %r", self.url, t.exception())
                self._notify()

        task.add_done_callback(done)
        self._tasks.append(task)
        return task

    async def _stop_background(self) -> None:
        for task in self._tasks:
            task.cancel()
        await asyncio.gather(*self._tasks, return_exceptions=True)
        self._tasks.clear()

    def _reason(self) -> str:
        """The vehicle's latest STATUSTEXT of the last second: why it refused."""
        texts = self.texts_since(time.monotonic() - 1.0)
        return texts[-1] if texts else ""

    def silent_s(self) -> float:
        """Seconds since the vehicle (our system, component 1) last spoke."""
        return time.monotonic() - self._last_vehicle_s


@contextlib.asynccontextmanager
async def connect(
    url: str,
    *,
    backend: str = "pymavlink",
    timeout_s: float = 10.0,
    anchor: Anchor | None = None,
    tlog: str | Path | None = None,
    link_timeout_s: float = 3.0,
    telemetry_hz: float = 10.0,
) -> AsyncIterator[Vehicle]:
    """Open a vehicle on ``url`` through ``backend``; closed on exit.

    Raises
    ------
    ConnectionTimeout
        No autopilot heartbeat within ``timeout_s`` (with the port-layout hint).
    ValueError
        Unknown backend or malformed URL.
    """
    vehicle = make_vehicle(
        url,
        backend=backend,
        anchor=anchor,
        tlog=tlog,
        link_timeout_s=link_timeout_s,
        telemetry_hz=telemetry_hz,
    )
    await vehicle.open(timeout_s)
    try:
        yield vehicle
    finally:
        await vehicle.close()


def make_vehicle(url: str, *, backend: str = "pymavlink", **kwargs: object) -> Vehicle:
    """An unopened vehicle of ``backend`` (``await v.open(timeout_s)`` it)."""
    if backend == "pymavlink":
        from mavlink_bridge.pymavlink_backend import PymavlinkVehicle

        return PymavlinkVehicle(url, **kwargs)
    if backend == "mavsdk":
        from mavlink_bridge.mavsdk_backend import MavsdkVehicle

        return MavsdkVehicle(url, **kwargs)
    raise ValueError(f"backend {backend!r} is not one of {', '.join(BACKENDS)}")
