"""Incoming MAVLink messages to the part of the stub that handles them, by message type.

Messages with a ``target_system`` are handled only when it is 0 (broadcast) or this
vehicle's system id; HEARTBEAT and TIMESYNC from anyone. Commands get their
COMMAND_ACK back to the sender (:mod:`.commands`); setpoints are decoded by
:mod:`.setpoints`; a ground station's heartbeat feeds the link failsafe. The legacy
firmware adds its own messages (REQUEST_DATA_STREAM, FENCE_POINT, FENCE_FETCH_POINT)
and, as ArduPilot does (``GCS_MAVLINK::handle_set_mode``), acknowledges SET_MODE with
a COMMAND_ACK whose ``command`` is 11, the message id: ACCEPTED, else FAILED.
``docs/mavlink.md`` has the messages.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

from lattice_sim.stub_vehicle.autopilot import Autopilot, Outbox
from lattice_sim.stub_vehicle.commands import Command, Commands
from lattice_sim.stub_vehicle.missions import MissionProtocol
from lattice_sim.stub_vehicle.params import ParamProtocol
from lattice_sim.stub_vehicle.setpoints import global_setpoint, local_setpoint
from mavlink_bridge.dialect import Message, mav
from mavlink_bridge.modes import lookup_mode

__all__ = ["MISSION_MESSAGES", "Dispatcher"]

Handler = Callable[[Message], object]

MISSION_MESSAGES = frozenset(
    m.msgname
    for m in mav.mavlink_map.values()
    if m.msgname.startswith("MISSION_") and m.msgname != "MISSION_SET_CURRENT"
)
"""The message types the mission protocol gets (it ignores those it does not know)."""


class Dispatcher:
    """Hands each received message to its handler.

    Parameters
    ----------
    autopilot : Autopilot
    commands : Commands
    missions : MissionProtocol
    params : ParamProtocol
    send : callable
        Sends replies (COMMAND_ACK, TIMESYNC).
    extra : mapping of str to callable, optional
        Handlers of further addressed message types (the legacy firmware's).
    ack_set_mode : bool
        Answer SET_MODE with a COMMAND_ACK (the legacy firmware).
    """

    def __init__(
        self,
        autopilot: Autopilot,
        commands: Commands,
        missions: MissionProtocol,
        params: ParamProtocol,
        send: Outbox,
        extra: Mapping[str, Handler] | None = None,
        ack_set_mode: bool = False,
    ) -> None:
        self._autopilot = autopilot
        self._commands = commands
        self._send = send
        self._ack_set_mode = ack_set_mode
        self._system_id = autopilot.config.system_id
        self._addressed: dict[str, Handler] = {
            "COMMAND_LONG": self._command,
            "COMMAND_INT": self._command,
            "SET_POSITION_TARGET_LOCAL_NED": self._setpoint_local,
            "SET_POSITION_TARGET_GLOBAL_INT": self._setpoint_global,
            "SET_MODE": self._set_mode,
            "MISSION_SET_CURRENT": self._mission_set_current,
            "PARAM_REQUEST_LIST": params.request_list,
            "PARAM_REQUEST_READ": params.request_read,
            "PARAM_SET": params.set,
            **dict.fromkeys(MISSION_MESSAGES, missions.handle),
            **(extra or {}),
        }
        self._anyone: dict[str, Handler] = {
            "HEARTBEAT": self._heartbeat,
            "TIMESYNC": self._timesync,
        }

    def __call__(self, msg: Message) -> None:
        kind = msg.get_type()
        handler = self._addressed.get(kind)
        if handler is not None:
            if getattr(msg, "target_system", 0) in (0, self._system_id):
                handler(msg)
            return
        handler = self._anyone.get(kind)
        if handler is not None:
            handler(msg)

    def _command(self, msg: Message) -> None:
        result = self._commands(Command.from_message(msg))
        self._send(
            mav.MAVLink_command_ack_message(
                msg.command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()
            )
        )

    def _set_mode(self, msg: Message) -> None:
        ap = self._autopilot
        if not self._ack_set_mode:
            ap.request_mode(lookup_mode(ap.flavour.name, msg.custom_mode))
            return
        # ArduPilot takes only custom modes, and answers either way.
        result = mav.MAV_RESULT_FAILED
        if msg.base_mode & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            mode = lookup_mode(ap.flavour.name, msg.custom_mode)
            if ap.request_mode(mode) == mav.MAV_RESULT_ACCEPTED:
                result = mav.MAV_RESULT_ACCEPTED
        self._send(
            mav.MAVLink_command_ack_message(
                mav.MAVLINK_MSG_ID_SET_MODE, result, 0, 0, msg.get_srcSystem(),
                msg.get_srcComponent(),
            )
        )  # fmt: skip

    def _mission_set_current(self, msg: Message) -> None:
        self._autopilot.set_mission_current(msg.seq)

    def _setpoint_local(self, msg: Message) -> None:
        sp = local_setpoint(msg, self._autopilot.kin)
        if sp is not None:
            self._autopilot.setpoint(sp)

    def _setpoint_global(self, msg: Message) -> None:
        sp = global_setpoint(msg, self._autopilot.frame)
        if sp is not None:
            self._autopilot.setpoint(sp)

    def _heartbeat(self, msg: Message) -> None:
        # Other vehicles' autopilots (component 1, not a GCS) do not keep the link up.
        if msg.type == mav.MAV_TYPE_GCS or msg.get_srcComponent() != 1:
            self._autopilot.gcs_heartbeat()

    def _timesync(self, msg: Message) -> None:
        if msg.tc1 == 0:  # a request; answered with our clock in ns
            now_ns = int(self._autopilot.time_s * 1e9)
            self._send(mav.MAVLink_timesync_message(now_ns, msg.ts1))
