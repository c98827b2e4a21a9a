"""The two autopilot families the stub imitates, PX4 and ArduCopter, as data.

The stub's autopilot (:mod:`.autopilot`) is written in a flavour-neutral vocabulary,
:class:`Behaviour`: what the vehicle is doing (holding, flying the client's setpoints,
taking off, ...). A flavour says which of its family's modes the stub implements and
what each one does, which mode the autopilot switches to for a behaviour, and the
family's habits: heartbeat autopilot type, take-off semantics, parameters and their
units, the arm refusal without a GPS fix, ... (``docs/mavlink.md`` has the MAVLink side
of these). Mode numbers are never written here: they come from the one mode table the
bridge reads modes with, :mod:`mavlink_bridge.modes`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from enum import Enum
from types import MappingProxyType
from typing import TypeVar

from mavlink_bridge.dialect import mav
from mavlink_bridge.modes import FLAVOURS, Flavour, custom_mode

__all__ = [
    "ARDUCOPTER",
    "FLAVOURS",
    "PX4",
    "AutopilotFlavour",
    "Behaviour",
    "ParamSpec",
    "Setting",
    "flavour_named",
]

_K = TypeVar("_K")
_V = TypeVar("_V")


class Behaviour(Enum):
    """What the stub's autopilot does in a mode, whatever the family calls the mode."""

    HOLD = "hold"  # stays where it is (also the pilot modes: no sticks here)
    GUIDED = "guided"  # flies the client's position or velocity setpoints
    TAKEOFF = "takeoff"  # climbs to the take-off altitude
    LAND = "land"  # descends where it is and disarms on the ground
    RTL = "rtl"  # climbs to the return altitude, flies home, lands
    MISSION = "mission"  # flies the uploaded mission


class Setting(Enum):
    """What the autopilot reads from a parameter, in SI units."""

    TAKEOFF_ALT_M = "take-off altitude above home when the command gives none"
    RTL_ALT_M = "return altitude above home"
    HORIZONTAL_SPEED_M_S = "horizontal speed limit"
    LAND_DISARM_S = "delay from touch-down in LAND to disarming"


@dataclass(frozen=True)
class ParamSpec:
    """One parameter of a family's set (REAL32 on the wire).

    Parameters
    ----------
    name : str
    default : float or Setting
        In the parameter's own unit; a :class:`Setting` takes the stub configuration's
        value of it (converted with ``per_si``).
    per_si : float
        Parameter units per SI unit: 100 for ArduPilot's centimetres (cm/s).
    sets : Setting, optional
        What the autopilot reads the parameter as; None: stored and echoed only.
    """

    name: str
    default: float | Setting
    per_si: float = 1.0
    sets: Setting | None = None


@dataclass(frozen=True, eq=False)  # one object per family: compared by identity
class AutopilotFlavour:
    """How one autopilot family looks and behaves on the link.

    Parameters
    ----------
    name : {"px4", "ardupilot"}
    autopilot : int
        MAV_AUTOPILOT of the heartbeat.
    modes : mapping of str to Behaviour
        The modes the stub implements, as the family names them, and what each does;
        requests for the family's other modes are refused.
    mode_for : mapping of Behaviour to str
        The mode the autopilot switches to when it starts a behaviour on its own (a
        failsafe, the end of a take-off, a command such as NAV_LAND).
    variants : mapping of str to str
        Modes that behave exactly like another one and only show under their own name
        (ArduCopter's BRAKE holds like LOITER): switching between the two is no change
        of mode, and a switch the autopilot makes to the other keeps the variant.
    initial_mode : str
    after_takeoff : Behaviour
        What a completed take-off switches to.
    reposition : Behaviour
        What MAV_CMD_DO_REPOSITION flies in.
    takeoff_only_in : Behaviour, optional
        MAV_CMD_NAV_TAKEOFF is refused unless the vehicle does this.
    takeoff_p7_amsl : bool
        True: NAV_TAKEOFF's param 7 is an altitude above mean sea level and NaN means
        the default; False: metres above home, and 0 or NaN means the default.
    setpoint_timeout_s : float, optional
        GUIDED needs a stream of setpoints: it is refused without one and left for the
        hold mode when the stream stops for this long. None: a target holds until
        replaced.
    skips_home_item : bool
        Mission item 0 is home and never flown.
    no_fix_refusal : str
        The STATUSTEXT that refuses arming without a GPS fix.
    params : tuple of ParamSpec
        The parameter set, in the order PARAM_REQUEST_LIST sends it.
    fixed_settings : mapping of Setting to float
        Settings the family has no parameter for.
    """

    name: Flavour
    autopilot: int
    modes: Mapping[str, Behaviour]
    mode_for: Mapping[Behaviour, str]
    variants: Mapping[str, str]
    initial_mode: str
    after_takeoff: Behaviour
    reposition: Behaviour
    takeoff_only_in: Behaviour | None
    takeoff_p7_amsl: bool
    setpoint_timeout_s: float | None
    skips_home_item: bool
    no_fix_refusal: str
    params: tuple[ParamSpec, ...]
    fixed_settings: Mapping[Setting, float]

    def __post_init__(self) -> None:
        for mode in self.modes:
            custom_mode(self.name, mode)  # raises for a mode the shared table lacks
        used = {self.initial_mode, *self.mode_for.values(), *self.variants.values()}
        if not used <= self.modes.keys() or not self.variants.keys() <= self.modes.keys():
            raise ValueError(f"{self.name}: a mode in use is not implemented")
        if any(self.modes[v] is not self.modes[m] for v, m in self.variants.items()):
            raise ValueError(f"{self.name}: a variant must behave like its mode")
        if set(self.mode_for) != set(Behaviour):
            raise ValueError(f"{self.name}: mode_for must name a mode for every behaviour")
        settings = [p.sets for p in self.params if p.sets is not None]
        if len(settings) != len(set(settings)) or set(settings) & self.fixed_settings.keys():
            raise ValueError(f"{self.name}: a setting is defined twice")

    def param(self, name: str) -> ParamSpec:
        """The parameter called ``name``.

        Raises
        ------
        KeyError
            Not one of the family's parameters.
        """
        for p in self.params:
            if p.name == name:
                return p
        raise KeyError(name)

    def canonical(self, mode: str) -> str:
        """The mode that ``mode`` is a variant of, or ``mode`` itself."""
        return self.variants.get(mode, mode)

    def custom_mode(self, mode: str) -> int:
        """The heartbeat's ``custom_mode`` of an implemented mode."""
        return custom_mode(self.name, mode)

    def initial_params(self, settings: Mapping[Setting, float]) -> dict[str, float]:
        """Parameter values at boot, from the configuration's ``settings`` (SI units)."""
        return {
            p.name: settings[p.default] * p.per_si if isinstance(p.default, Setting) else p.default
            for p in self.params
        }

    def setting(self, params: Mapping[str, float], setting: Setting) -> float:
        """The value of ``setting`` (SI units) under the current parameter values."""
        for p in self.params:
            if p.sets is setting:
                return params[p.name] / p.per_si
        return self.fixed_settings[setting]

    def takeoff_alt_rel_m(self, p7: float, default_m: float, home_alt_amsl_m: float) -> float:
        """The take-off altitude above home that NAV_TAKEOFF's param 7 asks for."""
        if self.takeoff_p7_amsl:
            return p7 - home_alt_amsl_m if math.isfinite(p7) else default_m
        return p7 if math.isfinite(p7) and p7 > 0 else default_m


def _frozen(mapping: dict[_K, _V]) -> Mapping[_K, _V]:
    return MappingProxyType(mapping)


PX4 = AutopilotFlavour(
    name="px4",
    autopilot=mav.MAV_AUTOPILOT_PX4,
    modes=_frozen(
        {
            "MANUAL": Behaviour.HOLD,
            "ALTCTL": Behaviour.HOLD,
            "POSCTL": Behaviour.HOLD,
            "OFFBOARD": Behaviour.GUIDED,
            "STABILIZED": Behaviour.HOLD,
            "READY": Behaviour.HOLD,
            "TAKEOFF": Behaviour.TAKEOFF,
            "HOLD": Behaviour.HOLD,
            "MISSION": Behaviour.MISSION,
            "RTL": Behaviour.RTL,
            "LAND": Behaviour.LAND,
        }
    ),
    mode_for=_frozen(
        {
            Behaviour.HOLD: "HOLD",
            Behaviour.GUIDED: "OFFBOARD",
            Behaviour.TAKEOFF: "TAKEOFF",
            Behaviour.LAND: "LAND",
            Behaviour.RTL: "RTL",
            Behaviour.MISSION: "MISSION",
        }
    ),
    variants=_frozen({}),
    initial_mode="HOLD",
    after_takeoff=Behaviour.HOLD,
    reposition=Behaviour.HOLD,  # PX4 flies a reposition in Hold
    takeoff_only_in=None,
    takeoff_p7_amsl=True,
    setpoint_timeout_s=0.5,
    skips_home_item=False,
    no_fix_refusal="Arming denied: GPS fix too low",
    params=(
        ParamSpec("MIS_TAKEOFF_ALT", Setting.TAKEOFF_ALT_M, sets=Setting.TAKEOFF_ALT_M),
        ParamSpec("RTL_RETURN_ALT", Setting.RTL_ALT_M, sets=Setting.RTL_ALT_M),
        ParamSpec("MPC_XY_VEL_MAX", 5.0, sets=Setting.HORIZONTAL_SPEED_M_S),
        ParamSpec("MPC_Z_VEL_MAX_UP", 2.5),
        ParamSpec("COM_DISARM_LAND", 2.0, sets=Setting.LAND_DISARM_S),
    ),
    fixed_settings=_frozen({}),
)
"""PX4: Hold after take-off and for repositions, OFFBOARD needs a setpoint stream."""

ARDUCOPTER = AutopilotFlavour(
    name="ardupilot",
    autopilot=mav.MAV_AUTOPILOT_ARDUPILOTMEGA,
    modes=_frozen(
        {
            "STABILIZE": Behaviour.HOLD,
            "ALT_HOLD": Behaviour.HOLD,
            "AUTO": Behaviour.MISSION,
            "GUIDED": Behaviour.GUIDED,
            "LOITER": Behaviour.HOLD,
            "RTL": Behaviour.RTL,
            "LAND": Behaviour.LAND,
            "BRAKE": Behaviour.HOLD,
        }
    ),
    mode_for=_frozen(
        {
            Behaviour.HOLD: "LOITER",
            Behaviour.GUIDED: "GUIDED",
            Behaviour.TAKEOFF: "GUIDED",  # Copter has no take-off mode: GUIDED takes off
            Behaviour.LAND: "LAND",
            Behaviour.RTL: "RTL",
            Behaviour.MISSION: "AUTO",
        }
    ),
    variants=_frozen({"BRAKE": "LOITER"}),
    initial_mode="STABILIZE",
    after_takeoff=Behaviour.GUIDED,  # stays in GUIDED, holding the take-off target
    reposition=Behaviour.GUIDED,
    takeoff_only_in=Behaviour.GUIDED,
    takeoff_p7_amsl=False,
    setpoint_timeout_s=None,
    skips_home_item=True,
    no_fix_refusal="PreArm: Need 3D Fix",
    params=(
        ParamSpec("RTL_ALT", Setting.RTL_ALT_M, per_si=100.0, sets=Setting.RTL_ALT_M),
        # Reported only: the stub flies its Limits whatever WPNAV_SPEED says.
        ParamSpec("WPNAV_SPEED", Setting.HORIZONTAL_SPEED_M_S, per_si=100.0),
        ParamSpec(
            "PILOT_TKOFF_ALT", Setting.TAKEOFF_ALT_M, per_si=100.0, sets=Setting.TAKEOFF_ALT_M
        ),
        ParamSpec("DISARM_DELAY", 10.0),
    ),
    fixed_settings=_frozen({Setting.LAND_DISARM_S: 1.0}),
)
"""ArduCopter: takes off in GUIDED only and stays there; item 0 of a mission is home."""

_BY_NAME: dict[str, AutopilotFlavour] = {f.name: f for f in (PX4, ARDUCOPTER)}


def flavour_named(name: str) -> AutopilotFlavour:
    """The flavour called ``name`` (one of :data:`FLAVOURS`).

    Raises
    ------
    ValueError
        Another name.
    """
    try:
        return _BY_NAME[name]
    except KeyError:
        raise ValueError(f"flavour {name!r} is not one of {', '.join(FLAVOURS)}") from None
