"""Mission execution: which uploaded item the vehicle flies, and when it is done.

The autopilot (:mod:`.autopilot`) steps a :class:`MissionRunner` while it flies a
mission. The runner starts each item (:func:`start_item` sets the vehicle's target for
it) and sends MISSION_ITEM_REACHED and MISSION_CURRENT when one is done: a navigation
item on arrival at its target, any other item as soon as it started. ArduPilot's item
0 is home and never flown (``docs/mavlink.md``). The transfer protocol that fills the
lists is :mod:`.missions`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping

import numpy as np

from lattice_sim.stub_vehicle.frames import LocalFrame
from lattice_sim.stub_vehicle.kinematics import Kinematics
from lattice_sim.stub_vehicle.missions import AMSL_FRAMES, GLOBAL_FRAMES, MissionItem
from mavlink_bridge.dialect import Message, mav

__all__ = ["MissionRunner", "start_item"]

_NAV_COMMANDS = (
    mav.MAV_CMD_NAV_WAYPOINT,
    mav.MAV_CMD_NAV_TAKEOFF,
    mav.MAV_CMD_NAV_LAND,
    mav.MAV_CMD_NAV_LOITER_UNLIM,
    mav.MAV_CMD_NAV_LOITER_TIME,
)


class MissionRunner:
    """Progress through the mission list (``lists[0]``, as the protocol stores it).

    Parameters
    ----------
    lists : mapping of int to list of MissionItem
        The mission protocol's lists by mission type, read afresh on every step (an
        upload replaces them).
    skips_home_item : bool
        Item 0 is home and never flown (ArduPilot).
    kin : Kinematics
    frame : LocalFrame
    send : callable
        Sends MISSION_ITEM_REACHED and MISSION_CURRENT.
    say : callable
        Sends a STATUSTEXT.
    """

    def __init__(
        self,
        lists: Mapping[int, list[MissionItem]],
        skips_home_item: bool,
        kin: Kinematics,
        frame: LocalFrame,
        send: Callable[[Message], None],
        say: Callable[[str], None],
    ) -> None:
        self._lists = lists
        self._skips_home_item = skips_home_item
        self._kin = kin
        self._frame = frame
        self._send = send
        self._say = say
        self.seq = 0
        self._started_seq: int | None = None

    @property
    def items(self) -> list[MissionItem]:
        return self._lists[0]

    def set_current(self, seq: int) -> None:
        """Fly item ``seq`` next (clamped to the list; its end means done)."""
        self.seq = max(0, min(seq, len(self.items)))
        self._started_seq = None

    def step(self, arrived: bool, armed: bool, takeoff_alt_m: Callable[[], float]) -> bool:
        """One tick of the mission; True when an item asks to return to launch.

        Parameters
        ----------
        arrived : bool
            The vehicle is at its position target.
        armed : bool
        takeoff_alt_m : callable
            The default take-off altitude above home (m).
        """
        items = self.items
        if self._skips_home_item and self.seq == 0:
            self.seq = 1
        if not armed or self.seq >= len(items):
            return False
        item = items[self.seq]
        if self._started_seq != self.seq:
            self._started_seq = self.seq
            return start_item(item, self._kin, self._frame, takeoff_alt_m())
        if item.command in _NAV_COMMANDS and not arrived:
            return False
        self._send(mav.MAVLink_mission_item_reached_message(item.seq))
        if self.seq + 1 < len(items):
            self.seq += 1
        else:
            self.seq = len(items)  # done: holds the last target
            self._say("Mission finished")
        self._send(self.current_message(flying=True))
        return False

    def current_message(self, flying: bool) -> Message:
        """MISSION_CURRENT; ``flying``: the vehicle is in its mission mode."""
        total = len(self.items)
        if total == 0:
            state = mav.MISSION_STATE_NO_MISSION
        elif self.seq >= total:
            state = mav.MISSION_STATE_COMPLETE
        elif flying:
            state = mav.MISSION_STATE_ACTIVE
        else:
            state = mav.MISSION_STATE_NOT_STARTED
        return mav.MAVLink_mission_current_message(min(self.seq, max(total - 1, 0)), total, state)


def _item_target(item: MissionItem, kin: Kinematics, frame: LocalFrame) -> np.ndarray:
    """Local NED target of a global item (x, y are degrees × 1e7; 0 means here)."""
    here = frame.to_geodetic(kin.position_ned_m)
    lat = item.x / 1e7 if item.x else here.lat_deg
    lon = item.y / 1e7 if item.y else here.lon_deg
    alt = item.z if item.frame in AMSL_FRAMES else frame.home.alt_amsl_m + item.z
    return frame.to_ned(lat, lon, alt)


def start_item(item: MissionItem, kin: Kinematics, frame: LocalFrame, takeoff_alt_m: float) -> bool:
    """Set the vehicle's target for ``item``; True when the item returns to launch.

    Parameters
    ----------
    item : MissionItem
    kin : Kinematics
    frame : LocalFrame
    takeoff_alt_m : float
        Take-off altitude above home for a NAV_TAKEOFF in a non-global frame.
    """
    if item.command == mav.MAV_CMD_NAV_TAKEOFF:
        target = _item_target(item, kin, frame) if item.frame in GLOBAL_FRAMES else None
        alt = -target[2] if target is not None else takeoff_alt_m
        kin.set_position_target(np.array([*kin.position_ned_m[:2], -alt]))
    elif item.command == mav.MAV_CMD_NAV_LAND:
        target = _item_target(item, kin, frame)
        target[2] = 0.0
        kin.set_position_target(target)
    elif item.command == mav.MAV_CMD_NAV_RETURN_TO_LAUNCH:
        return True
    elif item.command in _NAV_COMMANDS:
        yaw_deg = item.param4 if math.isfinite(item.param4) else None
        kin.set_position_target(_item_target(item, kin, frame), yaw_deg)
    elif item.command == mav.MAV_CMD_DO_CHANGE_SPEED and item.param2 > 0:
        kin.speed_override_m_s = item.param2
    return False
