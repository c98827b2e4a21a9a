"""The listening half of a vehicle: its link, what it said, where it is, its life cycle.

:class:`VehicleBase` wires one :class:`~mavlink_bridge.link.Link` to
:class:`~mavlink_bridge.state.VehicleState` (the heartbeat and STATUSTEXT: docs/mavlink.md)
and to :class:`~mavlink_bridge.field_frame.FieldFrame` (home, the local origin, poses),
wakes the waiters of :mod:`mavlink_bridge.tasks` at every message from the vehicle,
and tells a lost link. It declares the hooks of that half (open, close, telemetry,
readiness); :class:`mavlink_bridge.vehicle.Vehicle` adds the commands and their waits,
and the backends implement both sets of hooks.
"""

from __future__ import annotations

import abc
import logging
from collections.abc import Callable, Coroutine
from pathlib import Path
from typing import Any, Self, TypedDict

from mavlink_bridge.capabilities import Negotiation, Protocols
from mavlink_bridge.dialect import Message
from mavlink_bridge.errors import BackgroundTaskFailed, ConnectionTimeout, LinkLost
from mavlink_bridge.field_frame import FieldFrame, FieldM, NedM, Sample, VehiclePose
from mavlink_bridge.frames import Anchor
from mavlink_bridge.legacy_fence import LegacyFence
from mavlink_bridge.limits import TargetLimits
from mavlink_bridge.link import Link
from mavlink_bridge.logs.records import PhotoMarker
from mavlink_bridge.modes import GUIDED_MODE, Flavour
from mavlink_bridge.params import Params
from mavlink_bridge.pymavlink_commands import Commands
from mavlink_bridge.readiness import Readiness
from mavlink_bridge.state import VehicleState
from mavlink_bridge.tasks import BackgroundTasks, Updates

__all__ = ["VehicleBase", "VehicleOptions"]

_log = logging.getLogger("mavlink_bridge.vehicle")


class VehicleOptions(TypedDict, total=False):
    """The keyword options of a vehicle (its constructor's, every backend's, the
    factory's); see :class:`VehicleBase`."""

    anchor: Anchor | None
    tlog: str | Path | None
    link_timeout_s: float
    telemetry_hz: float
    signing_key: bytes | None


class VehicleBase(abc.ABC):
    """One vehicle over one link, as heard. Make one with :mod:`mavlink_bridge.connect`.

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
    signing_key : bytes, optional
        A 32-byte MAVLink 2 signing key: everything sent is signed (MAVSDK's packets
        too, re-signed on their way out), and what the vehicle sends unsigned (but
        RADIO_STATUS), wrongly signed or replayed is dropped before either backend
        sees it (:mod:`mavlink_bridge.signing`).

    Attributes
    ----------
    url : str
    link : Link
    state : VehicleState
        Its heartbeat and STATUSTEXT lines.
    frames : FieldFrame
        Home, its local origin, the anchor and the conversions between them.
    target_field : (float, float, float) or None
        The last goto target, ``(north_m, east_m, up_m)`` in the field frame.
    target_limits : TargetLimits or None
        The flight area: ``goto`` refuses a target outside it (None: no limit).
    commands : Commands
        COMMAND_LONG to this vehicle through the link, with ACKs and retries (both
        backends: MAVSDK's plugins do not cover every firmware).
    protocols : Protocols
        What the firmware answered, and the protocol picked for each job.
    negotiation : Negotiation
        The first requests (version, streams, home) and their fallbacks.
    params : Params
    readiness : Readiness
        The vehicle's own pre-arm and estimator reports.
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
        signing_key: bytes | None = None,
    ) -> None:
        if not telemetry_hz > 0:
            raise ValueError(f"telemetry_hz must be > 0, got {telemetry_hz!r}")
        self.telemetry_hz = telemetry_hz
        self.url = url
        self.link = Link(url, tlog=tlog, signing_key=signing_key)
        self.link_timeout_s = link_timeout_s
        self.state = VehicleState()
        self.frames = FieldFrame(url, anchor=anchor, say=self.state.texts.add)
        self.target_field: FieldM | None = None
        # The flight area: goto refuses targets outside it (None: no limit).
        self.target_limits: TargetLimits | None = None
        self._updates = Updates()
        self._tasks = BackgroundTasks(url, on_failure=self._updates.notify)
        self._init_protocols()
        self.link.on_message(self._on_link_message)

    def _init_protocols(self) -> None:
        state, link, url = self.state, self.link, self.url

        def system_id() -> int:
            return state.system_id

        self.commands = Commands(
            link, system_id=system_id, reason=self._reason, check_link=self.check_link
        )
        self.protocols = Protocols()
        self.negotiation = Negotiation(
            link,
            self.commands,
            self.protocols,
            system_id=system_id,
            heartbeat_types=lambda: (state.autopilot, state.vehicle_type),
        )
        self.params = Params(link, url, system_id=system_id, check_link=self.check_link)
        self.legacy_fence = LegacyFence(
            link, url, self.params, system_id=system_id, check_link=self.check_link
        )
        self.readiness = Readiness()
        self._handlers: dict[str, Callable[[str, Message], None]] = {
            "COMMAND_ACK": lambda _, m: self.commands.on_ack(m),
            "AUTOPILOT_VERSION": lambda _, m: self.negotiation.on_message(m),
            "PARAM_VALUE": lambda _, m: self.params.on_message(m),
            "FENCE_POINT": lambda _, m: self.legacy_fence.on_message(m),
            "SYS_STATUS": self.readiness.hear,
            "EKF_STATUS_REPORT": self.readiness.hear,
        }

    # ---- what a backend provides ----------------------------------------------------

    @abc.abstractmethod
    async def _open(self, timeout_s: float) -> None:
        """Open the link and wait for the autopilot's heartbeat (or ConnectionTimeout)."""

    @abc.abstractmethod
    async def _close(self) -> None:
        """Stop streams and release the backend (the link is closed after)."""

    @abc.abstractmethod
    def _missing(self) -> list[str]:
        """What the vehicle still lacks before it can fly (empty when ready)."""

    @abc.abstractmethod
    def _sample(self) -> Sample | None:
        """The latest telemetry."""

    def _on_vehicle_message(self, kind: str, msg: Message) -> None:  # noqa: B027 - optional
        """Every message of our vehicle, for backends that read messages themselves."""

    # ---- for the backends ------------------------------------------------------------

    def _on_link_message(self, msg: Message) -> None:
        kind = self.state.hear(msg)
        if kind is None:
            return
        handler = self._handlers.get(kind)
        if handler is not None:
            handler(kind, msg)
        self._on_vehicle_message(kind, msg)
        self._updates.notify()

    def _notify(self) -> None:
        """Backends call this on every telemetry update: wakes the waiters."""
        self._updates.notify()

    def _background(self, coro: Coroutine[Any, Any, None]) -> None:
        """Run ``coro`` as long as the connection; if it dies, waiters raise."""
        self._tasks.start(coro)

    def _update_frames(
        self,
        *,
        home: Anchor | None,
        home_local_ned_m: NedM | None,
        origin: Anchor | None,
        position: Anchor | None,
        local_ned_m: NedM | None,
    ) -> None:
        """Home and the local origin from the latest reports (:meth:`FieldFrame.update`)."""
        self.frames.update(
            flavour=self.state.flavour,
            home=home,
            home_local_ned_m=home_local_ned_m,
            origin=origin,
            position=position,
            local_ned_m=local_ned_m,
            in_flight=self.target_field is not None,
        )

    async def _wait_heartbeat(self, timeout_s: float) -> None:
        if not await self._until(lambda: self.state.system_id != 0, timeout_s):
            raise ConnectionTimeout(self.url, timeout_s)

    async def _until(
        self, condition: Callable[[], bool], timeout_s: float, *, check_link: bool = False
    ) -> bool:
        """Wait until ``condition()`` holds (re-checked at each update); False at the
        deadline. With ``check_link``, raise LinkLost if the vehicle goes silent."""
        check = self.check_link if check_link else None
        return await self._updates.until(condition, timeout_s, check=check)

    def _reason(self) -> str:
        """The vehicle's latest STATUSTEXT of the last second: why it refused."""
        return self.state.texts.reason()

    # ---- what the vehicle is ---------------------------------------------------------

    @property
    def system_id(self) -> int:
        """MAVLink system id (0 until the first heartbeat)."""
        return self.state.system_id

    @property
    def flavour(self) -> Flavour:
        """``"px4"`` or ``"ardupilot"`` (``"px4"`` until the heartbeat says)."""
        return self.state.flavour

    @property
    def mode(self) -> str:
        """The mode the heartbeat shows."""
        return self.state.mode

    @property
    def armed(self) -> bool:
        """Whether the heartbeat shows it armed."""
        return self.state.armed

    @property
    def guided_mode(self) -> str:
        """The mode in which the vehicle flies our targets (PX4 OFFBOARD, ArduPilot GUIDED)."""
        return GUIDED_MODE[self.state.flavour]

    @property
    def home(self) -> Anchor | None:
        """Home (HOME_POSITION, or the first position without one); None until known."""
        return self.frames.home

    @property
    def anchor(self) -> Anchor | None:
        """Origin of the field frame: the one given, or home once ``wait_ready()``."""
        return self.frames.anchor

    @property
    def home_field_m(self) -> tuple[float, float, float] | None:
        """Home in the field frame: ``(north_m, east_m, up_m)`` from the anchor."""
        return self.frames.home_field_m()

    def record_photo(self, marker: PhotoMarker) -> None:
        """Note a photo taken from this vehicle in its ``.tlog`` (a replay finds it
        there, with the exact pose); nothing is sent to the vehicle."""
        self.link.note_photo(marker)

    def texts_since(self, t_s: float) -> list[str]:
        """STATUSTEXT lines the vehicle sent since ``time.monotonic()`` = ``t_s`` (and
        the bridge's own notes, which start with ``bridge:``)."""
        return self.state.texts.since(t_s)

    def heard_since(self, t_s: float) -> bool:
        """Whether a heartbeat and a position came after ``time.monotonic()`` = ``t_s``
        (so that :attr:`mode`, :attr:`armed` and :meth:`pose` are news since then)."""
        pose = self.pose()
        return self.state.heartbeat_s > t_s and pose is not None and pose.time_s > t_s

    def silent_s(self) -> float:
        """Seconds since the vehicle (our system, component 1) last spoke."""
        return self.state.silent_s()

    def pose(self) -> VehiclePose | None:
        """The latest telemetry as a field-frame snapshot (None before any position).

        Converted once per position sample and frame: waiters may ask at every message.
        """
        state = self.state
        return self.frames.pose(self._sample(), armed=state.armed, mode=state.mode)

    # ---- life cycle ------------------------------------------------------------------

    async def open(self, timeout_s: float = 10.0) -> Self:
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
        await self._tasks.stop()
        try:
            await self._close()
        except Exception as exc:  # closing must not hide what happened before
            _log.warning("%s: while closing: %r", self.url, exc)
        self.link.close()

    def check_link(self) -> None:
        """Raise if the link is gone.

        Raises
        ------
        LinkLost
            After ``link_timeout_s`` of silence from the vehicle, or when the TCP peer
            closed the connection.
        BackgroundTaskFailed
            A stream the bridge keeps for the vehicle died.
        """
        if self.link.peer_closed:
            raise LinkLost(self.url, self.silent_s(), hint="the TCP peer closed the connection")
        if self._tasks.failure is not None:
            raise BackgroundTaskFailed(self.url, self._tasks.failure)
        silent = self.silent_s()
        if silent > self.link_timeout_s:
            raise LinkLost(self.url, silent)
