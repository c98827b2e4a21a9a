"""What a vehicle's firmware answers, and the protocol picked for each job.

Firmware of different ages speaks different MAVLink (docs/mavlink.md): ArduCopter
3.5 answers SET_MESSAGE_INTERVAL, REQUEST_MESSAGE and DO_SET_MODE with UNSUPPORTED,
streams nothing until asked with REQUEST_DATA_STREAM, and takes its geofence as
FENCE_POINT messages rather than a mission of type FENCE. The bridge does not guess
from version numbers: it asks (AUTOPILOT_VERSION for the version and the
MAV_PROTOCOL_CAPABILITY bits), reads the answers to its first requests, and keeps
what it learnt in one :class:`Protocols` record per vehicle. Both backends, and
``uavsense doctor``, go through :class:`Negotiation` for it, on the vehicle's own
link.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

from mavlink_bridge.dialect import Message, mav
from mavlink_bridge.errors import CommandRejected
from mavlink_bridge.link import Link
from mavlink_bridge.pymavlink_commands import Commands, result_name
from mavlink_bridge.tasks import wait_for

__all__ = [
    "DATA_STREAM_OF",
    "Firmware",
    "Negotiation",
    "Protocols",
    "firmware_from",
]

_RELEASES = {0: "dev", 64: "alpha", 128: "beta", 192: "rc", 255: ""}
_ARDUPILOT_NAMES = {
    mav.MAV_TYPE_QUADROTOR: "ArduCopter",
    mav.MAV_TYPE_HEXAROTOR: "ArduCopter",
    mav.MAV_TYPE_OCTOROTOR: "ArduCopter",
    mav.MAV_TYPE_TRICOPTER: "ArduCopter",
    mav.MAV_TYPE_COAXIAL: "ArduCopter",
    mav.MAV_TYPE_HELICOPTER: "ArduCopter",
    mav.MAV_TYPE_FIXED_WING: "ArduPlane",
    mav.MAV_TYPE_GROUND_ROVER: "Rover",
    mav.MAV_TYPE_SUBMARINE: "ArduSub",
}
_VERSION_WAIT_S = 1.5

DATA_STREAM_OF: dict[int, int] = {
    mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: mav.MAV_DATA_STREAM_POSITION,
    mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED: mav.MAV_DATA_STREAM_POSITION,
    mav.MAVLINK_MSG_ID_ATTITUDE: mav.MAV_DATA_STREAM_EXTRA1,
    mav.MAVLINK_MSG_ID_VFR_HUD: mav.MAV_DATA_STREAM_EXTRA2,
    mav.MAVLINK_MSG_ID_SYS_STATUS: mav.MAV_DATA_STREAM_EXTENDED_STATUS,
    mav.MAVLINK_MSG_ID_GPS_RAW_INT: mav.MAV_DATA_STREAM_EXTENDED_STATUS,
    mav.MAVLINK_MSG_ID_EKF_STATUS_REPORT: mav.MAV_DATA_STREAM_EXTRA3,
}
"""Message id → the REQUEST_DATA_STREAM group ArduPilot sends it in."""


@dataclass(frozen=True)
class Firmware:
    """The vehicle's AUTOPILOT_VERSION.

    Attributes
    ----------
    autopilot, vehicle_type : int
        MAV_AUTOPILOT and MAV_TYPE of its heartbeat.
    version : (major, minor, patch)
    release : str
        ``""`` for an official release, else ``dev``, ``alpha``, ``beta``, ``rc``.
    git : str
        The ``flight_custom_version`` (a git hash), ``""`` if none.
    capabilities : int
        MAV_PROTOCOL_CAPABILITY bits.
    """

    autopilot: int
    vehicle_type: int
    version: tuple[int, int, int]
    release: str
    git: str
    capabilities: int

    @property
    def name(self) -> str:
        """``ArduCopter 4.0.7``, ``PX4 1.16.0 rc``, ..."""
        if self.autopilot == mav.MAV_AUTOPILOT_PX4:
            family = "PX4"
        elif self.autopilot == mav.MAV_AUTOPILOT_ARDUPILOTMEGA:
            family = _ARDUPILOT_NAMES.get(self.vehicle_type, "ArduPilot")
        else:
            family = f"autopilot {self.autopilot}"
        text = f"{family} {'.'.join(map(str, self.version))}"
        text += f" {self.release}" if self.release else ""
        return text + (f" ({self.git})" if self.git else "")

    def has(self, capability: int) -> bool:
        """Whether a MAV_PROTOCOL_CAPABILITY bit is set."""
        return bool(self.capabilities & capability)


def firmware_from(msg: Message, autopilot: int, vehicle_type: int) -> Firmware:
    """A :class:`Firmware` from an AUTOPILOT_VERSION message and the heartbeat's types."""
    v = int(msg.flight_sw_version)
    release = _RELEASES.get(v & 0xFF, f"type {v & 0xFF}")
    raw = bytes(int(b) & 0xFF for b in msg.flight_custom_version)
    git = raw.split(b"\0", 1)[0].decode("ascii", "replace")
    return Firmware(
        autopilot=autopilot,
        vehicle_type=vehicle_type,
        version=((v >> 24) & 0xFF, (v >> 16) & 0xFF, (v >> 8) & 0xFF),
        release=release,
        git=git,
        capabilities=int(msg.capabilities),
    )


FenceProtocol = Literal["mission", "legacy", "none"]


@dataclass
class Protocols:
    """What one vehicle answered, and the protocol picked for each job.

    ``None`` is "not learnt yet" throughout.

    Attributes
    ----------
    firmware : Firmware or None
    message_interval : bool or None
        SET_MESSAGE_INTERVAL accepted; False: streams asked with REQUEST_DATA_STREAM.
    request_message : bool or None
        MAV_CMD_REQUEST_MESSAGE accepted; False: GET_HOME_POSITION and
        REQUEST_AUTOPILOT_CAPABILITIES instead.
    set_mode_command : bool or None
        MAV_CMD_DO_SET_MODE accepted; False: modes by the SET_MODE message.
    fence : {"mission", "legacy", "none"} or None
        How the geofence was uploaded; ``"none"``: it could not be (see ``notes``).
    notes : list of str
        One line per fallback taken or refusal met, for the terminal and the run folder.
    """

    firmware: Firmware | None = None
    message_interval: bool | None = None
    request_message: bool | None = None
    set_mode_command: bool | None = None
    fence: FenceProtocol | None = None
    notes: list[str] = field(default_factory=list)

    def note(self, text: str) -> None:
        """Record a line once."""
        if text not in self.notes:
            self.notes.append(text)

    def fence_protocol(self, flavour: str) -> FenceProtocol | None:
        """The fence protocol to try first: what the capabilities say, None if unknown.

        Only ArduPilot has another protocol than the mission one: elsewhere a missing
        MISSION_FENCE bit is no reason not to try."""
        if self.fence is not None:
            return self.fence
        if self.firmware is None:
            return None
        if self.firmware.has(mav.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE):
            return "mission"
        return "legacy" if flavour == "ardupilot" else None

    def as_dict(self) -> dict[str, object]:
        """For ``summary.json``."""
        fw = self.firmware
        return {
            "firmware": None if fw is None else fw.name,
            "capabilities": None if fw is None else fw.capabilities,
            "streams": _which(self.message_interval, "SET_MESSAGE_INTERVAL", "REQUEST_DATA_STREAM"),
            "set_mode": _which(self.set_mode_command, "DO_SET_MODE", "SET_MODE message"),
            "fence": self.fence,
            "notes": list(self.notes),
        }


class Negotiation:
    """The first requests to a vehicle, and the fallbacks their answers call for.

    Parameters
    ----------
    link : Link
    commands : Commands
        COMMAND_LONG with ACKs, on the same link.
    protocols : Protocols
        Filled in here.
    system_id, heartbeat_types : callable
        The vehicle's system id, and its heartbeat's ``(autopilot, type)``.
    """

    def __init__(
        self,
        link: Link,
        commands: Commands,
        protocols: Protocols,
        *,
        system_id: Callable[[], int],
        heartbeat_types: Callable[[], tuple[int, int]],
    ) -> None:
        self._link, self._commands, self.protocols = link, commands, protocols
        self._system_id, self._types = system_id, heartbeat_types
        self._version: asyncio.Event | None = None

    def on_message(self, msg: Message) -> None:
        """AUTOPILOT_VERSION from the vehicle."""
        if msg.get_type() == "AUTOPILOT_VERSION":
            self.protocols.firmware = firmware_from(msg, *self._types())
            if self._version is not None:
                self._version.set()

    async def identify(self) -> Firmware | None:
        """Ask for AUTOPILOT_VERSION: REQUEST_MESSAGE, else (refused, or no answer)
        REQUEST_AUTOPILOT_CAPABILITIES; waits 1.5 s for it. None if it has not come
        (it is taken when it does: :meth:`ask_version_again`).

        Raises
        ------
        LinkLost
        """
        self._version = asyncio.Event()
        p = self.protocols
        result = await self._try(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
        p.request_message = result == mav.MAV_RESULT_ACCEPTED
        if not p.request_message:
            p.note(
                f"REQUEST_MESSAGE {_said(result)} → AUTOPILOT_VERSION asked with "
                "REQUEST_AUTOPILOT_CAPABILITIES, home with GET_HOME_POSITION"
            )
            await self._try(mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1)
        if p.firmware is None:
            # A booting autopilot may answer later: on_message() takes it whenever.
            with contextlib.suppress(TimeoutError):
                await wait_for(self._version.wait(), _VERSION_WAIT_S)
        return p.firmware

    def ask_version_again(self) -> None:
        """Ask for AUTOPILOT_VERSION once more, the way the vehicle understands; no wait."""
        if self.protocols.request_message is False:
            self._commands.send(mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1, 0, 0, 0, 0, 0, 0)
        else:
            self._commands.send(
                mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0
            )

    async def request_streams(
        self, rates_hz: dict[int, float], optional: frozenset[int] = frozenset()
    ) -> None:
        """Ask for each message at its rate: SET_MESSAGE_INTERVAL, else (the first one
        refused or unanswered) REQUEST_DATA_STREAM for the groups that carry them.
        A refusal for one of the ``optional`` messages, once others were accepted, is
        not worth a note (a vehicle without that message).

        Raises
        ------
        LinkLost
        """
        p = self.protocols
        if p.message_interval is not False:
            for msg_id, hz in rates_hz.items():
                result = await self._try(mav.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 1e6 / hz)
                if result == mav.MAV_RESULT_ACCEPTED:
                    p.message_interval = True
                    continue
                if p.message_interval:  # others were accepted: this one is not streamed
                    if msg_id not in optional:
                        p.note(f"SET_MESSAGE_INTERVAL for {_msg_name(msg_id)} {_said(result)}")
                    continue
                p.message_interval = False
                p.note(f"SET_MESSAGE_INTERVAL {_said(result)} → streams asked with "
                       "REQUEST_DATA_STREAM")  # fmt: skip
                break
        if p.message_interval is False:
            await self._data_streams(rates_hz)

    async def _data_streams(self, rates_hz: dict[int, float]) -> None:
        groups: dict[int, float] = {}
        for msg_id, hz in rates_hz.items():
            group = DATA_STREAM_OF.get(msg_id)
            if group is not None:
                groups[group] = max(groups.get(group, 0.0), hz)
        # No ACK comes for REQUEST_DATA_STREAM: sent three times against a lost packet.
        for _ in range(3):
            for group, hz in groups.items():
                self._link.mav.request_data_stream_send(
                    self._system_id(), mav.MAV_COMP_ID_AUTOPILOT1, group, max(1, math.ceil(hz)), 1
                )
            await asyncio.sleep(0.1)

    def request_home(self) -> None:
        """Ask for HOME_POSITION and GPS_GLOBAL_ORIGIN, the way the vehicle understands
        (both ways while that is not known yet); no wait."""
        send = self._commands.send
        if self.protocols.request_message is not False:
            send(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_HOME_POSITION, 0, 0, 0, 0, 0, 0)
            send(
                mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN, 0, 0, 0, 0, 0, 0
            )
        if self.protocols.request_message is not True:
            send(mav.MAV_CMD_GET_HOME_POSITION, 0, 0, 0, 0, 0, 0, 0)

    async def _try(self, command: int, *params: float) -> int | None:
        """The MAV_RESULT of one command, None if it went unanswered."""
        padded = (*params, *([0.0] * (7 - len(params))))
        try:
            return await self._commands.result(command, padded)
        except CommandRejected:  # no ACK at all: firmware that ignores the command
            return None


def _which(learnt: bool | None, yes: str, no: str) -> str | None:
    """The protocol a learnt True/False stands for; None while not learnt."""
    return None if learnt is None else (yes if learnt else no)


def _said(result: int | None) -> str:
    if result is None:
        return "unanswered"
    return result_name(result).removeprefix("MAV_RESULT_")


def _msg_name(msg_id: int) -> str:
    cls = mav.mavlink_map.get(msg_id)
    return cls.msgname if cls is not None else str(msg_id)
