"""Flight-mode names of the two autopilot families, from the heartbeat's custom mode.

(The vehicle side, ``lattice_sim.stub_vehicle``, keeps its own tables: the layers may
not import each other.)
"""

from __future__ import annotations

__all__ = ["ARDUCOPTER_MODES", "PX4_MODES", "flavour_of", "mode_name"]

PX4_MODES: dict[tuple[int, int], str] = {
    (1, 0): "MANUAL",
    (2, 0): "ALTCTL",
    (3, 0): "POSCTL",
    (5, 0): "ACRO",
    (6, 0): "OFFBOARD",
    (7, 0): "STABILIZED",
    (4, 1): "READY",
    (4, 2): "TAKEOFF",
    (4, 3): "HOLD",
    (4, 4): "MISSION",
    (4, 5): "RTL",
    (4, 6): "LAND",
}
ARDUCOPTER_MODES: dict[int, str] = {
    0: "STABILIZE",
    1: "ACRO",
    2: "ALT_HOLD",
    3: "AUTO",
    4: "GUIDED",
    5: "LOITER",
    6: "RTL",
    7: "CIRCLE",
    9: "LAND",
    16: "POSHOLD",
    17: "BRAKE",
    21: "SMART_RTL",
}
_MAV_AUTOPILOT_ARDUPILOTMEGA = 3


def flavour_of(autopilot: int) -> str:
    """``"ardupilot"`` for autopilot type 3, else ``"px4"`` (as MAVSDK decides)."""
    return "ardupilot" if autopilot == _MAV_AUTOPILOT_ARDUPILOTMEGA else "px4"


def mode_name(autopilot: int, custom_mode: int) -> str:
    """The mode's name, or ``"UNKNOWN(n)"``."""
    if flavour_of(autopilot) == "ardupilot":
        return ARDUCOPTER_MODES.get(custom_mode, f"UNKNOWN({custom_mode})")
    key = ((custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF)
    return PX4_MODES.get(key) or PX4_MODES.get((key[0], 0), f"UNKNOWN({custom_mode})")
