"""The parameter protocol of the stub vehicle, on its autopilot's parameters.

PARAM_REQUEST_LIST sends every parameter; PARAM_REQUEST_READ one, by index (when not
negative) or name; PARAM_SET stores a finite value and echoes it, as PARAM_VALUE, all
REAL32 (``docs/mavlink.md``). Unknown names get no answer (as on PX4: the client times
out).
"""

from __future__ import annotations

import math

from lattice_sim.stub_vehicle.autopilot import Autopilot, Outbox
from mavlink_bridge.dialect import Message, mav

__all__ = ["ParamProtocol"]


def _param_id(msg: Message) -> str:
    name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode()
    return str(name).rstrip("\x00")


class ParamProtocol:
    """Answers a client's parameter messages.

    Parameters
    ----------
    autopilot : Autopilot
        Holds the parameters (``params``) and applies a set one.
    send : callable
    """

    def __init__(self, autopilot: Autopilot, send: Outbox) -> None:
        self._autopilot = autopilot
        self._send = send

    def request_list(self, msg: Message) -> None:
        for name in self._autopilot.params:
            self._send(self._value(name))

    def request_read(self, msg: Message) -> None:
        names = list(self._autopilot.params)
        name = _param_id(msg)
        if msg.param_index >= 0:
            if msg.param_index >= len(names):
                return
            name = names[msg.param_index]
        if name in self._autopilot.params:
            self._send(self._value(name))

    def set(self, msg: Message) -> None:
        name = _param_id(msg)
        if name not in self._autopilot.params or not math.isfinite(msg.param_value):
            return
        self._autopilot.set_param(name, msg.param_value)
        self._send(self._value(name))

    def _value(self, name: str) -> Message:
        params = self._autopilot.params
        names = list(params)
        return mav.MAVLink_param_value_message(
            name.encode(),
            float(params[name]),
            mav.MAV_PARAM_TYPE_REAL32,
            len(names),
            names.index(name),
        )
