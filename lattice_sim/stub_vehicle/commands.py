"""The MAVLink commands the stub vehicle carries out, as a table keyed by MAV_CMD id.

COMMAND_LONG and COMMAND_INT are decoded into one :class:`Command`; its handler
returns the MAV_RESULT that the COMMAND_ACK carries. Commands not in the table are
UNSUPPORTED. The legacy firmware (ArduCopter 3.5, ``GCS_MAVLINK_Copter::handleMessage``)
has no SET_MESSAGE_INTERVAL, REQUEST_MESSAGE or DO_SET_MODE, answers GET_HOME_POSITION
with FAILED before it has a home and REQUEST_AUTOPILOT_CAPABILITIES only with param 1 =
1 (else FAILED), and has DO_FENCE_ENABLE (:data:`LEGACY_COMMANDS`).
``docs/mavlink.md`` has the parameters of each command.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from lattice_sim.stub_vehicle.autopilot import Autopilot
from lattice_sim.stub_vehicle.firmware import FENCE_ENABLE
from lattice_sim.stub_vehicle.telemetry import Telemetry
from mavlink_bridge.dialect import Message, mav
from mavlink_bridge.modes import requested_mode

__all__ = ["COMMANDS", "LEGACY_COMMANDS", "LEGACY_MISSING", "Command", "CommandHandler", "Commands"]

_FORCE_DISARM = 21196  # param 2 of a disarm that is obeyed in the air too


@dataclass(frozen=True)
class Command:
    """A COMMAND_LONG or COMMAND_INT, decoded.

    COMMAND_INT's ``x`` and ``y`` (degrees × 1e7) become ``param5`` and ``param6`` in
    degrees, its ``z`` ``param7``.
    """

    command: int
    param1: float
    param2: float
    param3: float
    param4: float
    param5: float
    param6: float
    param7: float

    @classmethod
    def from_message(cls, msg: Message) -> Command:
        if msg.get_type() == "COMMAND_INT":
            p5, p6, p7 = msg.x / 1e7, msg.y / 1e7, msg.z
        else:
            p5, p6, p7 = msg.param5, msg.param6, msg.param7
        return cls(msg.command, msg.param1, msg.param2, msg.param3, msg.param4, p5, p6, p7)


CommandHandler = Callable[[Autopilot, Telemetry, Command], int]


def _arm_disarm(ap: Autopilot, tel: Telemetry, c: Command) -> int:
    if c.param1 == 1:
        return ap.arm()
    # Param 2 matters only in the air, where a NaN there makes the command malformed.
    return ap.disarm(force=not ap.kin.on_ground and int(c.param2) == _FORCE_DISARM)


def _takeoff(ap: Autopilot, tel: Telemetry, c: Command) -> int:
    return ap.takeoff(c.param7)


def _land(ap: Autopilot, tel: Telemetry, c: Command) -> int:
    return ap.land()


def _return_to_launch(ap: Autopilot, tel: Telemetry, c: Command) -> int:
    return ap.return_to_launch()


def _set_mode(ap: Autopilot, tel: Telemetry, c: Command) -> int:
    return ap.request_mode(requested_mode(ap.flavour.name, c.param2, c.param3))


def _reposition(ap: Autopilot, tel: Telemetry, c: Command) -> int:
    return ap.reposition(c.param5, c.param6, c.param7, c.param4)


def _mission_start(ap: Autopilot, tel: Telemetry, c: Command) -> int:
    return ap.start_mission(c.param1)


def _set_mission_current(ap: Autopilot, tel: Telemetry, c: Command) -> int:
    ap.set_mission_current(int(c.param1))
    return mav.MAV_RESULT_ACCEPTED


def _change_speed(ap: Autopilot, tel: Telemetry, c: Command) -> int:
    ap.change_speed(c.param2)
    return mav.MAV_RESULT_ACCEPTED


def _request_message(ap: Autopilot, tel: Telemetry, c: Command) -> int:
    sent = tel.send_once(int(c.param1))
    return mav.MAV_RESULT_ACCEPTED if sent else mav.MAV_RESULT_UNSUPPORTED


def _get_home_position(ap: Autopilot, tel: Telemetry, c: Command) -> int:
    tel.send_once(mav.MAVLINK_MSG_ID_HOME_POSITION)
    return mav.MAV_RESULT_ACCEPTED


def _request_capabilities(ap: Autopilot, tel: Telemetry, c: Command) -> int:
    tel.send_once(mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    return mav.MAV_RESULT_ACCEPTED


def _set_message_interval(ap: Autopilot, tel: Telemetry, c: Command) -> int:
    return tel.set_interval(int(c.param1), c.param2)


COMMANDS: dict[int, CommandHandler] = {
    mav.MAV_CMD_COMPONENT_ARM_DISARM: _arm_disarm,
    mav.MAV_CMD_NAV_TAKEOFF: _takeoff,
    mav.MAV_CMD_NAV_LAND: _land,
    mav.MAV_CMD_NAV_RETURN_TO_LAUNCH: _return_to_launch,
    mav.MAV_CMD_DO_SET_MODE: _set_mode,
    mav.MAV_CMD_DO_REPOSITION: _reposition,
    mav.MAV_CMD_MISSION_START: _mission_start,
    mav.MAV_CMD_DO_SET_MISSION_CURRENT: _set_mission_current,
    mav.MAV_CMD_DO_CHANGE_SPEED: _change_speed,
    mav.MAV_CMD_REQUEST_MESSAGE: _request_message,
    mav.MAV_CMD_GET_HOME_POSITION: _get_home_position,
    mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: _request_capabilities,
    mav.MAV_CMD_SET_MESSAGE_INTERVAL: _set_message_interval,
}
"""Every command the stub carries out, by MAV_CMD id."""


def _legacy_get_home_position(ap: Autopilot, tel: Telemetry, c: Command) -> int:
    sent = tel.send_once(mav.MAVLINK_MSG_ID_HOME_POSITION)
    return mav.MAV_RESULT_ACCEPTED if sent else mav.MAV_RESULT_FAILED  # no home yet


def _legacy_request_capabilities(ap: Autopilot, tel: Telemetry, c: Command) -> int:
    if c.param1 != 1:
        return mav.MAV_RESULT_FAILED
    tel.send_once(mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    return mav.MAV_RESULT_ACCEPTED


def _fence_enable(ap: Autopilot, tel: Telemetry, c: Command) -> int:
    # Copter reads param 1 as (uint16_t): 0 disables, 1 enables, anything else fails.
    enable = int(c.param1) if math.isfinite(c.param1) else -1
    if enable not in (0, 1):
        return mav.MAV_RESULT_FAILED
    ap.set_param(FENCE_ENABLE, float(enable))
    return mav.MAV_RESULT_ACCEPTED


LEGACY_MISSING = frozenset(
    {
        mav.MAV_CMD_SET_MESSAGE_INTERVAL,
        mav.MAV_CMD_REQUEST_MESSAGE,
        mav.MAV_CMD_DO_SET_MODE,
    }
)
"""The commands of :data:`COMMANDS` that ArduCopter 3.5 lacks (UNSUPPORTED)."""

LEGACY_COMMANDS: dict[int, CommandHandler] = {
    mav.MAV_CMD_GET_HOME_POSITION: _legacy_get_home_position,
    mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: _legacy_request_capabilities,
    mav.MAV_CMD_DO_FENCE_ENABLE: _fence_enable,
}
"""The commands ArduCopter 3.5 carries out differently, or that only it has here."""


class Commands:
    """Carries out the commands of one vehicle.

    Parameters
    ----------
    autopilot : Autopilot
    telemetry : Telemetry
    set_mode_command : bool
        False leaves MAV_CMD_DO_SET_MODE out (UNSUPPORTED, as older ArduPilot).
    legacy : bool
        The command set of ArduCopter 3.5: without :data:`LEGACY_MISSING`, with
        :data:`LEGACY_COMMANDS`.
    """

    def __init__(
        self,
        autopilot: Autopilot,
        telemetry: Telemetry,
        set_mode_command: bool,
        legacy: bool = False,
    ) -> None:
        self._autopilot = autopilot
        self._telemetry = telemetry
        self.table = dict(COMMANDS)
        if not set_mode_command:
            del self.table[mav.MAV_CMD_DO_SET_MODE]
        if legacy:
            self.table = {k: v for k, v in self.table.items() if k not in LEGACY_MISSING}
            self.table.update(LEGACY_COMMANDS)

    def __call__(self, command: Command) -> int:
        """Carry out ``command``; the MAV_RESULT."""
        handler = self.table.get(command.command)
        if handler is None:
            return mav.MAV_RESULT_UNSUPPORTED
        return handler(self._autopilot, self._telemetry, command)
