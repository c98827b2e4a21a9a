"""The stub's autopilot: modes, arming, take-off, landing, return, failsafes, missions.

A state machine with no sockets. It receives decoded requests (arm, take off, set a
mode, fly a setpoint, ...), each answered with a MAV_RESULT, is advanced in vehicle
time by :meth:`Autopilot.advance`, and sends what it has to say (STATUSTEXT on every
mode change, refusal and failsafe; MISSION_ITEM_REACHED; MISSION_CURRENT) to an
*outbox*, a callable that takes a pymavlink message.

It keeps its mode as the autopilot family names it ("GUIDED", "BRAKE"; "OFFBOARD",
"POSCTL") and asks its :class:`~.flavours.AutopilotFlavour` what that mode does, a
:class:`~.flavours.Behaviour`. The behaviour is the mode's, except while ArduCopter
takes off: GUIDED then climbs (``TAKEOFF``) until it arrives or a setpoint comes.
``docs/mavlink.md`` has the commands and modes of the two families.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import replace

import numpy as np

from lattice_sim.stub_vehicle.config import StubConfig
from lattice_sim.stub_vehicle.failsafes import (
    AutoDisarm,
    Failsafes,
    heartbeats_to_lose,
    idle_on_ground,
)
from lattice_sim.stub_vehicle.fence import Geofence
from lattice_sim.stub_vehicle.firmware import flavour_for
from lattice_sim.stub_vehicle.flavours import Behaviour, Setting
from lattice_sim.stub_vehicle.frames import LocalFrame
from lattice_sim.stub_vehicle.kinematics import Kinematics
from lattice_sim.stub_vehicle.mission_runner import MissionRunner
from lattice_sim.stub_vehicle.missions import MissionItem
from lattice_sim.stub_vehicle.mode_state import ModeState
from lattice_sim.stub_vehicle.setpoints import Setpoint
from mavlink_bridge.dialect import Message, mav

__all__ = ["Autopilot", "Outbox"]

Outbox = Callable[[Message], None]

_ACCEPTED, _DENIED = mav.MAV_RESULT_ACCEPTED, mav.MAV_RESULT_DENIED
_ARRIVED_M = 0.2  # a position target is reached within this distance
_MIN_TAKEOFF_M = 1.0


class Autopilot:
    """The autopilot of one stub vehicle.

    Parameters
    ----------
    config : StubConfig
    outbox : callable
        Takes every message the autopilot sends (pymavlink message objects).
    mission_lists : mapping of int to list of MissionItem
        The mission protocol's lists by mission type (0 mission, 1 geofence), read on
        every use.

    Attributes
    ----------
    kin : Kinematics
    frame : LocalFrame
        Home's local NED frame.
    params : dict of str to float
        The flavour's parameters, in its own units.
    statustexts : deque of str
        The latest STATUSTEXTs sent, for tests and logs.
    """

    def __init__(
        self,
        config: StubConfig,
        outbox: Outbox,
        mission_lists: Mapping[int, list[MissionItem]],
    ) -> None:
        self.config = config
        self.flavour = flavour_for(config.flavour, config.firmware)
        self.frame = LocalFrame(config.home)
        self.kin = Kinematics(config.limits, wind_ned_m_s=np.array(config.wind_ned_m_s, float))
        self.params = self.flavour.initial_params(config.settings)
        self.statustexts: deque[str] = deque(maxlen=200)
        self.mission = MissionRunner(
            mission_lists, self.flavour.skips_home_item, self.kin, self.frame, outbox, self.say
        )
        # Ground stations send heartbeats at 1 Hz of *wall* time, i.e. every `speedup`
        # vehicle seconds: the timeout never drops below three of their periods, nor
        # below as many as the injected loss drops in a row once in a million.
        beats = heartbeats_to_lose(config.faults.loss_in)
        self.failsafes = Failsafes(
            config.low_battery, max(config.gcs_timeout_s, beats * config.speedup),
            config.gcs_rtl_after_s,
        )  # fmt: skip
        self._outbox = outbox
        self._lists = mission_lists
        self._fence = Geofence(self.frame)
        self._modes = ModeState(self.flavour)
        self._armed = False
        self._time_s = 0.0
        self._last_setpoint_s = -math.inf
        self._auto_disarm = AutoDisarm()
        self._rtl_climbing = True

    # ---- state ----------------------------------------------------------------------

    @property
    def mode(self) -> str:
        """The current mode, as the flavour names it."""
        return self._modes.mode

    @property
    def behaviour(self) -> Behaviour:
        """What the vehicle does in that mode."""
        return self._modes.behaviour

    @property
    def armed(self) -> bool:
        return self._armed

    @property
    def time_s(self) -> float:
        """Vehicle time since start."""
        return self._time_s

    @property
    def gps_fixed(self) -> bool:
        """The GPS has its 3-D fix (``gps_fix_after_s`` of vehicle time passed)."""
        return self._time_s >= self.config.gps_fix_after_s

    def setting(self, setting: Setting) -> float:
        """A parameter-backed setting in SI units (take-off altitude, ...)."""
        return self.flavour.setting(self.params, setting)

    def mission_current(self) -> Message:
        """MISSION_CURRENT as it stands."""
        return self.mission.current_message(self._modes.behaviour is Behaviour.MISSION)

    def say(self, text: str, severity: int = mav.MAV_SEVERITY_INFO) -> None:
        """Send a STATUSTEXT (cut to the field's 50 bytes) and keep it."""
        self.statustexts.append(text)
        self._outbox(mav.MAVLink_statustext_message(severity, text.encode()[:50]))

    # ---- requests -------------------------------------------------------------------

    def request_mode(self, name: str | None) -> int:
        """A client asks for mode ``name`` of the family (None: numbers it has no
        name for)."""
        behaviour = self.flavour.modes.get(name) if name is not None else None
        if behaviour is None:
            self.say("Mode unknown", mav.MAV_SEVERITY_WARNING)
            return mav.MAV_RESULT_UNSUPPORTED
        if behaviour is Behaviour.MISSION and not self.mission.items:
            self.say("Mission refused: no mission", mav.MAV_SEVERITY_WARNING)
            return _DENIED
        if behaviour is Behaviour.GUIDED and self._setpoints_stale():
            guided = self.flavour.mode_for[Behaviour.GUIDED]  # PX4's "Offboard"
            self.say(f"{guided.capitalize()} refused: no setpoints", mav.MAV_SEVERITY_WARNING)
            return _DENIED
        self._enter(behaviour, mode=name)
        return _ACCEPTED

    def arm(self) -> int:
        """Arm, unless a pre-arm check (the configured one, or the GPS fix) refuses."""
        refusal = self.config.arm_refusal or ("" if self.gps_fixed else self.flavour.no_fix_refusal)
        if refusal and not self._armed:
            self.say(refusal, mav.MAV_SEVERITY_CRITICAL)
            return _DENIED
        if not self._armed:
            self._armed = True
            self.say("Armed")
        return _ACCEPTED

    def disarm(self, force: bool = False) -> int:
        """Disarm; refused in the air unless ``force``."""
        if not self.kin.on_ground and not force:
            self.say("Disarm refused: in the air", mav.MAV_SEVERITY_WARNING)
            return _DENIED
        if self._armed:
            self._armed = False
            self.say("Disarmed")
        return _ACCEPTED

    def takeoff(self, p7: float) -> int:
        """MAV_CMD_NAV_TAKEOFF with altitude ``p7`` in the flavour's datum."""
        if not self._armed:
            self.say("Takeoff denied: disarmed", mav.MAV_SEVERITY_WARNING)
            return _DENIED
        needed = self.flavour.takeoff_only_in
        if needed is not None and self._modes.behaviour is not needed:
            text = f"Takeoff denied: not in {self.flavour.mode_for[needed]}"
            self.say(text, mav.MAV_SEVERITY_WARNING)
            return _DENIED
        rel_m = self.flavour.takeoff_alt_rel_m(
            p7, self.setting(Setting.TAKEOFF_ALT_M), self.frame.home.alt_amsl_m
        )
        self._enter(Behaviour.TAKEOFF)
        k = self.kin
        k.set_position_target(np.array([*k.position_ned_m[:2], -max(rel_m, _MIN_TAKEOFF_M)]))
        return _ACCEPTED

    def land(self) -> int:
        """Land where it is (and disarm on the ground)."""
        self._enter(Behaviour.LAND)
        return _ACCEPTED

    def return_to_launch(self) -> int:
        """Climb to the return altitude, fly home, land; refused when disarmed."""
        if not self._armed:
            return _DENIED
        self._enter(Behaviour.RTL)
        return _ACCEPTED

    def reposition(self, lat_deg: float, lon_deg: float, alt_amsl_m: float, yaw_rad: float) -> int:
        """MAV_CMD_DO_REPOSITION: fly there (NaN or 0 latitude / longitude, NaN
        altitude or yaw: keep the current one)."""
        if not self._armed:
            return _DENIED
        here = self.frame.to_geodetic(self.kin.position_ned_m)
        target = self.frame.to_ned(
            lat_deg if math.isfinite(lat_deg) and lat_deg != 0 else here.lat_deg,
            lon_deg if math.isfinite(lon_deg) and lon_deg != 0 else here.lon_deg,
            alt_amsl_m if math.isfinite(alt_amsl_m) else here.alt_amsl_m,
        )
        yaw_deg = math.degrees(yaw_rad) if math.isfinite(yaw_rad) else None
        self._enter(self.flavour.reposition)
        self.kin.set_position_target(target, yaw_deg)
        return _ACCEPTED

    def setpoint(self, sp: Setpoint) -> None:
        """A position or velocity setpoint, flown in GUIDED / OFFBOARD."""
        self._last_setpoint_s = self._time_s
        self._modes.setpoint_ends_takeoff()
        if self._modes.behaviour is Behaviour.GUIDED:
            sp.fly(self.kin)

    def start_mission(self, first_seq: float) -> int:
        """MAV_CMD_MISSION_START (from item ``first_seq`` when positive)."""
        if not self.mission.items:
            return _DENIED
        if math.isfinite(first_seq) and first_seq > 0:
            self.set_mission_current(int(first_seq))
        self._enter(Behaviour.MISSION)
        return _ACCEPTED

    def set_mission_current(self, seq: int) -> None:
        """Fly item ``seq`` next, and say so with MISSION_CURRENT."""
        self.mission.set_current(seq)
        self._outbox(self.mission_current())

    def mission_changed(self, mission_type: int) -> None:
        """The protocol replaced list ``mission_type``; a new mission starts at 0."""
        if mission_type == mav.MAV_MISSION_TYPE_MISSION:
            self.set_mission_current(0)

    def change_speed(self, speed_m_s: float) -> None:
        """MAV_CMD_DO_CHANGE_SPEED: fly at this speed (not positive: the limit)."""
        self.kin.speed_override_m_s = speed_m_s if speed_m_s > 0 else None

    def set_param(self, name: str, value: float) -> None:
        """PARAM_SET of one of the flavour's parameters (in its own unit)."""
        self.params[name] = float(value)
        spec = self.flavour.param(name)
        if spec.sets is Setting.HORIZONTAL_SPEED_M_S:
            speed_m_s = max(float(value) / spec.per_si, 0.1)
            self.kin.limits = replace(self.kin.limits, horizontal_speed_m_s=speed_m_s)

    def gcs_heartbeat(self) -> None:
        """A ground station's heartbeat arrived."""
        if self.failsafes.gcs_heartbeat(self._time_s):
            self.say("Ground station regained")

    # ---- time -----------------------------------------------------------------------

    def advance(self, dt_s: float) -> None:
        """Advance ``dt_s`` seconds of vehicle time: fly, then follow up on arrival,
        failsafes and disarming."""
        self._time_s += dt_s
        k = self.kin
        if not self._armed:
            k.set_position_target(np.array([*k.position_ned_m[:2], 0.0]))
        k.step(dt_s)
        target = k.target_position
        arrived = target is not None and bool(
            np.linalg.norm(k.position_ned_m - target) < _ARRIVED_M
        )
        step = _STEPS.get(self._modes.behaviour)
        if step is not None:
            step(self, target, arrived)
        if self._armed and not k.on_ground:
            self._check_failsafes()
        self._disarm_when_idle()

    def _step_takeoff(self, target: np.ndarray | None, arrived: bool) -> None:
        if arrived:
            self._enter(self.flavour.after_takeoff, "takeoff complete")
            if target is not None:
                # Hold the take-off altitude, not wherever the tick that saw the arrival
                # left the vehicle: that depends on the tick's length (the machine's load).
                self.kin.set_position_target(target)

    def _step_rtl(self, target: np.ndarray | None, arrived: bool) -> None:
        if not arrived or target is None:
            return
        if self._rtl_climbing:
            self._rtl_climbing = False
            self.kin.set_position_target(np.array([0.0, 0.0, target[2]]))
        else:
            self._enter(Behaviour.LAND, "returned")

    def _step_mission(self, target: np.ndarray | None, arrived: bool) -> None:
        if self.mission.step(arrived, self._armed, self._takeoff_alt_m):
            self._enter(Behaviour.RTL)

    def _step_guided(self, target: np.ndarray | None, arrived: bool) -> None:
        if self._setpoints_stale():
            guided = self.flavour.mode_for[Behaviour.GUIDED]
            self._enter(Behaviour.HOLD, f"{guided.lower()} setpoints lost")

    def _check_failsafes(self) -> None:
        action = self.failsafes.check(self._time_s, self.kin.battery_remaining, self._outside_fence)
        if action is not None:
            self.say(action.text, mav.MAV_SEVERITY_CRITICAL)
            self._enter(action.behaviour)

    def _outside_fence(self) -> bool:
        return self._fence.outside(self._lists[1], self.kin.position_ned_m)

    def fence_status(self) -> tuple[bool, bool]:
        """``(enforced, breached)``: a fence is loaded (and so enforced), and the
        vehicle is outside it."""
        enforced = bool(self._lists[1])
        return enforced, enforced and self._outside_fence()

    def _disarm_when_idle(self) -> None:
        k, behaviour = self.kin, self._modes.behaviour
        idle = idle_on_ground(k.on_ground, behaviour, k.target_position)
        landed = behaviour is Behaviour.LAND
        if self._auto_disarm.due(self._time_s, self._armed and idle, landed, self._land_delay_s):
            self._armed = False
            self.say("Disarmed: landed")

    def _land_delay_s(self) -> float:
        return self.setting(Setting.LAND_DISARM_S)

    # ---- modes ----------------------------------------------------------------------

    def _setpoints_stale(self) -> bool:
        """GUIDED lacks its setpoint stream (flavours that need one). The timeout is at
        least 0.5 s of wall time: clients stream setpoints by the wall clock (MAVSDK at
        20 Hz), which a speed-up stretches."""
        timeout_s = self.flavour.setpoint_timeout_s
        if timeout_s is None:
            return False
        return self._time_s - self._last_setpoint_s > timeout_s * max(1.0, self.config.speedup)

    def _takeoff_alt_m(self) -> float:
        return self.setting(Setting.TAKEOFF_ALT_M)

    def _enter(self, behaviour: Behaviour, why: str = "", mode: str | None = None) -> None:
        """Start ``behaviour`` (in ``mode``, see :meth:`ModeState.switch`), saying so
        when that changes the mode; the behaviour's entry action even when not."""
        if self._modes.switch(behaviour, mode):
            self.say(f"Mode {self._modes.mode}{': ' + why if why else ''}")
        entry = _ENTRIES.get(behaviour)
        if entry is not None:
            entry(self)

    def _entry_hold(self) -> None:
        self.kin.hold()

    def _entry_land(self) -> None:
        p = self.kin.position_ned_m.copy()
        p[2] = 0.0
        self.kin.set_position_target(p)

    def _entry_rtl(self) -> None:
        self._rtl_climbing = True
        p = self.kin.position_ned_m.copy()
        p[2] = min(p[2], -self.setting(Setting.RTL_ALT_M))
        self.kin.set_position_target(p)


# What each behaviour does on entry, and on every tick (with the target and arrival).
_ENTRIES: dict[Behaviour, Callable[[Autopilot], None]] = {
    Behaviour.HOLD: Autopilot._entry_hold,
    Behaviour.LAND: Autopilot._entry_land,
    Behaviour.RTL: Autopilot._entry_rtl,
}
_STEPS: dict[Behaviour, Callable[[Autopilot, np.ndarray | None, bool], None]] = {
    Behaviour.TAKEOFF: Autopilot._step_takeoff,
    Behaviour.RTL: Autopilot._step_rtl,
    Behaviour.MISSION: Autopilot._step_mission,
    Behaviour.GUIDED: Autopilot._step_guided,
}
