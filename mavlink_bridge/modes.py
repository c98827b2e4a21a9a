"""Flight modes of the two autopilot families: names and their MAVLink encodings.

One table for both ends of the link: the bridge reads and requests modes with it, and
the stub vehicle (``lattice_sim.stub_vehicle``) encodes its own with it, so the two can
never disagree about a number. ArduCopter's numbers are pymavlink's own table
(``mavutil.mode_mapping_acm``). PX4's modes are a main and a sub mode, sent in the
heartbeat as ``custom_mode = main << 16 | sub << 24``; their numbers are pymavlink's
``PX4_CUSTOM_*`` constants, under the names PX4's ground stations show (pymavlink
calls AUTO.LOITER "LOITER", PX4, QGroundControl and MAVSDK call it Hold).

This module imports nothing of the bridge: it is the one piece the stub vehicle shares.
"""

from __future__ import annotations

import math
from typing import Literal

from pymavlink import mavutil

__all__ = [
    "ARDUCOPTER_MODES",
    "FLAVOURS",
    "GUIDED_MODE",
    "HOLD_MODE",
    "HOLD_MODES",
    "PX4_MODES",
    "Flavour",
    "custom_mode",
    "flavour_of",
    "lookup_mode",
    "mode_name",
    "mode_request",
    "requested_mode",
]

Flavour = Literal["px4", "ardupilot"]
FLAVOURS: tuple[Flavour, ...] = ("px4", "ardupilot")

_AUTO = mavutil.PX4_CUSTOM_MAIN_MODE_AUTO
PX4_MODES: dict[str, tuple[int, int]] = {
    "MANUAL": (mavutil.PX4_CUSTOM_MAIN_MODE_MANUAL, 0),
    "ALTCTL": (mavutil.PX4_CUSTOM_MAIN_MODE_ALTCTL, 0),
    "POSCTL": (mavutil.PX4_CUSTOM_MAIN_MODE_POSCTL, 0),
    "ACRO": (mavutil.PX4_CUSTOM_MAIN_MODE_ACRO, 0),
    "OFFBOARD": (mavutil.PX4_CUSTOM_MAIN_MODE_OFFBOARD, 0),
    "STABILIZED": (mavutil.PX4_CUSTOM_MAIN_MODE_STABILIZED, 0),
    "READY": (_AUTO, mavutil.PX4_CUSTOM_SUB_MODE_AUTO_READY),
    "TAKEOFF": (_AUTO, mavutil.PX4_CUSTOM_SUB_MODE_AUTO_TAKEOFF),
    "HOLD": (_AUTO, mavutil.PX4_CUSTOM_SUB_MODE_AUTO_LOITER),
    "MISSION": (_AUTO, mavutil.PX4_CUSTOM_SUB_MODE_AUTO_MISSION),
    "RTL": (_AUTO, mavutil.PX4_CUSTOM_SUB_MODE_AUTO_RTL),
    "LAND": (_AUTO, mavutil.PX4_CUSTOM_SUB_MODE_AUTO_LAND),
}
"""PX4 mode name → ``(main, sub)``."""

ARDUCOPTER_MODES: dict[str, int] = {name: n for n, name in mavutil.mode_mapping_acm.items()}
"""ArduCopter mode name → its number (the heartbeat's ``custom_mode``)."""

_PX4_BY_CODE = {code: name for name, code in PX4_MODES.items()}
_ARDUCOPTER_BY_NUMBER = dict(mavutil.mode_mapping_acm)

# The mode that flies a client's position targets, and the one that hovers in place.
GUIDED_MODE: dict[Flavour, str] = {"px4": "OFFBOARD", "ardupilot": "GUIDED"}
HOLD_MODE: dict[Flavour, str] = {"px4": "HOLD", "ardupilot": "LOITER"}
HOLD_MODES = ("HOLD", "LOITER", "BRAKE")  # MAVSDK's hold on ArduPilot is BRAKE
_MAV_AUTOPILOT_ARDUPILOTMEGA = 3
_MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
_MAV_MODE_FLAG_SAFETY_ARMED = 128


def flavour_of(autopilot: int) -> Flavour:
    """``"ardupilot"`` for the heartbeat's autopilot type 3, else ``"px4"`` (as MAVSDK
    decides: a generic autopilot gets PX4's encoding)."""
    return "ardupilot" if autopilot == _MAV_AUTOPILOT_ARDUPILOTMEGA else "px4"


def lookup_mode(flavour: Flavour, custom: int) -> str | None:
    """The name of a heartbeat's ``custom_mode``, or None for a number the family does
    not have (a PX4 sub mode it does not know falls back to its main mode)."""
    if flavour == "ardupilot":
        return _ARDUCOPTER_BY_NUMBER.get(custom)
    key = ((custom >> 16) & 0xFF, (custom >> 24) & 0xFF)
    return _PX4_BY_CODE.get(key) or _PX4_BY_CODE.get((key[0], 0))


def mode_name(flavour: Flavour, custom: int) -> str:
    """The name of a heartbeat's ``custom_mode``, or ``"UNKNOWN(n)"``."""
    return lookup_mode(flavour, custom) or f"UNKNOWN({custom})"


def custom_mode(flavour: Flavour, name: str) -> int:
    """The heartbeat's ``custom_mode`` of mode ``name``.

    Raises
    ------
    ValueError
        A mode the family does not have.
    """
    if flavour == "ardupilot":
        number = ARDUCOPTER_MODES.get(name)
        if number is None:
            raise ValueError(f"ArduCopter has no mode {name!r}")
        return number
    code = PX4_MODES.get(name)
    if code is None:
        raise ValueError(f"PX4 has no mode {name!r}")
    main, sub = code
    return main << 16 | sub << 24


def mode_request(
    flavour: Flavour, name: str, armed: bool
) -> tuple[tuple[float, float, float], int]:
    """How to ask for mode ``name``: ``((p1, p2, p3) of MAV_CMD_DO_SET_MODE,
    custom_mode of the SET_MODE message)``.

    Raises
    ------
    ValueError
        A mode the family does not have.
    """
    custom = custom_mode(flavour, name)
    if flavour == "ardupilot":
        return (_MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, custom, 0), custom
    main, sub = PX4_MODES[name]
    base = _MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (_MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
    return (base, main, sub), custom


def requested_mode(flavour: Flavour, main: float, sub: float = 0.0) -> str | None:
    """The mode a MAV_CMD_DO_SET_MODE asks for (``p2``, ``p3``; ArduPilot: ``p2`` is the
    mode number), or None when the numbers name no mode of the family."""
    if not math.isfinite(main):
        return None
    if flavour == "ardupilot":
        return _ARDUCOPTER_BY_NUMBER.get(int(main))
    sub_n = int(sub) if math.isfinite(sub) else 0
    return lookup_mode(flavour, int(main) << 16 | sub_n << 24)
