"""Client setpoints: SET_POSITION_TARGET_LOCAL_NED and _GLOBAL_INT, decoded.

Local setpoints are in home's NED frame (MAV_FRAME_LOCAL_NED) or relative to the
vehicle (MAV_FRAME_LOCAL_OFFSET_NED); global ones have AMSL or relative altitudes, in
the old and the new frame numbers. The type mask says what is flown: the position
when its bits are clear, else the velocity when its bits are; the yaw unless ignored
(``docs/mavlink.md``). Other frames are ignored.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from lattice_sim.stub_vehicle.frames import LocalFrame
from lattice_sim.stub_vehicle.kinematics import Kinematics
from lattice_sim.stub_vehicle.missions import AMSL_FRAMES, GLOBAL_FRAMES
from mavlink_bridge.dialect import Message, mav

__all__ = ["Setpoint", "global_setpoint", "local_setpoint"]

_LOCAL_FRAMES = (mav.MAV_FRAME_LOCAL_NED, mav.MAV_FRAME_LOCAL_OFFSET_NED)
_POSITION_BITS = 0b111
_VELOCITY_BITS = 0b111000


@dataclass(frozen=True)
class Setpoint:
    """What a client asks GUIDED / OFFBOARD to fly.

    Parameters
    ----------
    type_mask : int
        POSITION_TARGET_TYPEMASK bits.
    yaw_rad : float
    velocity_ned_m_s : (float, float, float)
    position_ned_m : callable
        Returns the position target (ndarray, shape (3,), local NED); called only
        when the position is flown (a geodetic conversion costs).
    """

    type_mask: int
    yaw_rad: float
    velocity_ned_m_s: tuple[float, float, float]
    position_ned_m: Callable[[], np.ndarray]

    def fly(self, kin: Kinematics) -> None:
        """Make it ``kin``'s target."""
        mask = self.type_mask
        ignore_yaw = mask & mav.POSITION_TARGET_TYPEMASK_YAW_IGNORE
        yaw_deg = None if ignore_yaw else math.degrees(self.yaw_rad)
        if not mask & _POSITION_BITS:
            kin.set_position_target(self.position_ned_m(), yaw_deg)
        elif not mask & _VELOCITY_BITS:
            kin.set_velocity_target(np.array(self.velocity_ned_m_s), yaw_deg)


def _setpoint(msg: Message, position: Callable[[], np.ndarray]) -> Setpoint:
    return Setpoint(msg.type_mask, msg.yaw, (msg.vx, msg.vy, msg.vz), position)


def local_setpoint(msg: Message, kin: Kinematics) -> Setpoint | None:
    """SET_POSITION_TARGET_LOCAL_NED, or None in a frame it does not fly."""
    if msg.coordinate_frame not in _LOCAL_FRAMES:
        return None

    def position() -> np.ndarray:
        target = np.array([msg.x, msg.y, msg.z], dtype=float)
        if msg.coordinate_frame == mav.MAV_FRAME_LOCAL_OFFSET_NED:
            target += kin.position_ned_m
        return target

    return _setpoint(msg, position)


def global_setpoint(msg: Message, frame: LocalFrame) -> Setpoint | None:
    """SET_POSITION_TARGET_GLOBAL_INT, or None in a frame it does not fly."""
    if msg.coordinate_frame not in GLOBAL_FRAMES:
        return None

    def position() -> np.ndarray:
        alt = msg.alt
        if msg.coordinate_frame not in AMSL_FRAMES:
            alt += frame.home.alt_amsl_m
        return frame.to_ned(msg.lat_int / 1e7, msg.lon_int / 1e7, alt)

    return _setpoint(msg, position)
