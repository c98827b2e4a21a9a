"""What the vehicle says about itself: its heartbeat and its STATUSTEXT lines.

Our vehicle is the first autopilot heard: a HEARTBEAT from component 1 whose
autopilot type is not MAV_AUTOPILOT_INVALID and whose vehicle type is not a ground
station (docs/mavlink.md). From then on only that system's
component 1 counts: its heartbeat gives the mode (``custom_mode``, decoded per
autopilot family by :mod:`mavlink_bridge.modes`) and the armed flag of ``base_mode``,
its STATUSTEXT lines are why it refused a command, and any message of it shows the
link alive.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable

from mavlink_bridge.dialect import Message, mav
from mavlink_bridge.modes import Flavour, flavour_of, mode_name

__all__ = ["StatusTexts", "VehicleState"]

# Looked up once: the message handler runs for every message on the link.
_AUTOPILOT_INVALID = mav.MAV_AUTOPILOT_INVALID
_TYPE_GCS = mav.MAV_TYPE_GCS
_SAFETY_ARMED = mav.MAV_MODE_FLAG_SAFETY_ARMED
_CHUNK = 50  # characters of one STATUSTEXT


class StatusTexts:
    """The vehicle's STATUSTEXT lines and the bridge's own notes, oldest first.

    Parameters
    ----------
    maxlen : int
        How many lines are kept.
    clock : callable
        Seconds, monotonic (``time.monotonic``); the lines are stamped with it.
    """

    def __init__(self, maxlen: int = 100, clock: Callable[[], float] = time.monotonic) -> None:
        self._lines: deque[tuple[float, str]] = deque(maxlen=maxlen)
        self._clock = clock

    def add(self, text: str) -> None:
        """Record a line, stamped now."""
        self._lines.append((self._clock(), text))

    def since(self, t_s: float) -> list[str]:
        """The lines recorded at or after ``t_s`` (on the clock), oldest first."""
        return [text for t, text in self._lines if t >= t_s]

    def reason(self, within_s: float = 1.0) -> str:
        """The latest line of the last ``within_s`` seconds ("" if none): what the
        vehicle said when it refused a command."""
        texts = self.since(self._clock() - within_s)
        return texts[-1] if texts else ""


class VehicleState:
    """The vehicle's heartbeat, as last heard, and its STATUSTEXT history.

    Parameters
    ----------
    clock : callable
        Seconds, monotonic (``time.monotonic``).

    Attributes
    ----------
    system_id : int
        MAVLink system id of the vehicle; 0 until its first heartbeat.
    autopilot : int
        The heartbeat's MAV_AUTOPILOT (-1 until heard).
    vehicle_type : int
        The heartbeat's MAV_TYPE (-1 until heard).
    flavour : {"px4", "ardupilot"}
        Autopilot family; ``"px4"`` until the heartbeat says.
    mode : str
        Mode name (``"UNKNOWN"`` until heard; ``"UNKNOWN(n)"`` for a number the family
        does not have).
    armed : bool
    battery_percent : int or None
        SYS_STATUS's battery remaining (None until heard, or when the vehicle does
        not know).
    last_heard_s : float
        Clock time the vehicle (its component 1) last sent anything; -inf before.
    heartbeat_s : float
        Clock time of its last heartbeat (so of ``mode`` and ``armed``); -inf before.
    armed_s : float
        Clock time of the first heartbeat of the current arming; -inf while disarmed.
    texts : StatusTexts
    """

    def __init__(self, clock: Callable[[], float] = time.monotonic) -> None:
        self.system_id = 0
        self.autopilot = -1
        self.vehicle_type = -1
        self.flavour: Flavour = "px4"
        self.mode = "UNKNOWN"
        self.armed = False
        self.battery_percent: int | None = None
        self.last_heard_s = -math.inf
        self.heartbeat_s = -math.inf
        self.armed_s = -math.inf
        self.texts = StatusTexts(clock=clock)
        self._clock = clock
        self._chunks: dict[int, list[str]] = {}

    def hear(self, msg: Message) -> str | None:
        """Take one incoming message into account.

        Returns
        -------
        str or None
            Its type (``"HEARTBEAT"``, …) if it came from our vehicle's autopilot,
            None for anything else (other systems and components, ground stations).
        """
        kind: str = msg.get_type()
        src, comp = msg.get_srcSystem(), msg.get_srcComponent()
        if self.system_id == 0 and not self._adopt(kind, src, comp, msg):
            return None
        if src != self.system_id or comp != mav.MAV_COMP_ID_AUTOPILOT1:
            return None
        self.last_heard_s = self._clock()
        if kind == "HEARTBEAT":
            self.heartbeat_s = self.last_heard_s
            self.mode = mode_name(self.flavour, msg.custom_mode)
            armed = bool(msg.base_mode & _SAFETY_ARMED)
            if armed != self.armed:
                self.armed_s = self.last_heard_s if armed else -math.inf
            self.armed = armed
        elif kind == "SYS_STATUS":
            remaining = int(msg.battery_remaining)
            self.battery_percent = remaining if remaining >= 0 else None
        elif kind == "STATUSTEXT":
            line = self._joined(msg)
            if line is not None:
                self.texts.add(line)
        return kind

    def _joined(self, msg: Message) -> str | None:
        """A whole STATUSTEXT line, once its last chunk came (None before).

        A line longer than the 50 characters of one message comes in chunks of one
        ``id`` (PX4 sends them; 0 means "not chunked"); the last one is shorter than
        50. PX4 also ends its lines with a tab, which says nothing."""
        text, text_id = msg.text, getattr(msg, "id", 0)
        if text_id == 0:
            return text.rstrip("\t ")
        if getattr(msg, "chunk_seq", 0) == 0 or text_id not in self._chunks:
            if len(self._chunks) > 16:  # lines whose last chunk was lost
                self._chunks.clear()
            self._chunks[text_id] = []
        self._chunks[text_id].append(text)
        if len(text) >= _CHUNK:
            return None
        return "".join(self._chunks.pop(text_id)).rstrip("\t ")

    def _adopt(self, kind: str, src: int, comp: int, msg: Message) -> bool:
        """Whether this message makes its sender our vehicle (the first autopilot)."""
        if kind != "HEARTBEAT" or comp != mav.MAV_COMP_ID_AUTOPILOT1:
            return False
        if msg.autopilot == _AUTOPILOT_INVALID or msg.type == _TYPE_GCS:
            return False
        self.system_id, self.autopilot, self.vehicle_type = src, msg.autopilot, msg.type
        self.flavour = flavour_of(msg.autopilot)
        return True

    def silent_s(self) -> float:
        """Seconds since the vehicle last spoke (inf before its first message)."""
        return self._clock() - self.last_heard_s
