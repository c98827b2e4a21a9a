"""Firmware generations of the stub: today's ("current") and ArduCopter 3.5 ("legacy").

ArduCopter 3.5.x still flies on many vehicles and speaks older MAVLink than 4.x: no
SET_MESSAGE_INTERVAL, REQUEST_MESSAGE or DO_SET_MODE; telemetry only once a ground
station asks with REQUEST_DATA_STREAM (or sets the ``SR0_*`` rates, :mod:`.streams`);
missions that ignore ``mission_type``; and its geofence in ``FENCE_*`` parameters and
FENCE_POINT messages (:mod:`.legacy_fence`). This module is the data those modules
share, so that it imports none of them: the legacy parameters, the flavour that carries
them, and the AUTOPILOT_VERSION each generation reports. ``docs/mavlink.md`` has the
wire behaviour.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from lattice_sim.stub_vehicle.flavours import ARDUCOPTER, AutopilotFlavour, ParamSpec, flavour_named
from mavlink_bridge.dialect import mav

__all__ = [
    "FENCE_ACTION",
    "FENCE_ENABLE",
    "FENCE_TOTAL",
    "FENCE_TYPE",
    "FENCE_TYPE_POLYGON",
    "FIRMWARES",
    "LEGACY_ARDUCOPTER",
    "STREAM_RATE_PARAMS",
    "Version",
    "flavour_for",
    "version_of",
]

FIRMWARES = ("current", "legacy")

# ArduPilot's stream groups and the serial-0 parameters that hold their rates (Hz);
# REQUEST_DATA_STREAM sets these very parameters (GCS_MAVLINK::handle_request_data_stream).
STREAM_RATE_PARAMS: dict[int, str] = {
    mav.MAV_DATA_STREAM_RAW_SENSORS: "SR0_RAW_SENS",
    mav.MAV_DATA_STREAM_EXTENDED_STATUS: "SR0_EXT_STAT",
    mav.MAV_DATA_STREAM_RC_CHANNELS: "SR0_RC_CHAN",
    mav.MAV_DATA_STREAM_RAW_CONTROLLER: "SR0_RAW_CTRL",
    mav.MAV_DATA_STREAM_POSITION: "SR0_POSITION",
    mav.MAV_DATA_STREAM_EXTRA1: "SR0_EXTRA1",
    mav.MAV_DATA_STREAM_EXTRA2: "SR0_EXTRA2",
    mav.MAV_DATA_STREAM_EXTRA3: "SR0_EXTRA3",
}
"""MAV_DATA_STREAM group → its ``SR0_*`` rate parameter (whole Hz, 0 off)."""

FENCE_ENABLE, FENCE_TYPE, FENCE_ACTION, FENCE_TOTAL = (
    "FENCE_ENABLE", "FENCE_TYPE", "FENCE_ACTION", "FENCE_TOTAL",
)  # fmt: skip
FENCE_TYPE_POLYGON = 4  # AC_FENCE_TYPE_POLYGON, bit 2 of FENCE_TYPE

_LEGACY_PARAMS = (
    *(ParamSpec(name, 0.0) for name in STREAM_RATE_PARAMS.values()),
    # Copter 3.5 ships FENCE_ENABLE 0; the stub starts enabled so that a stored polygon
    # is enforced as the mission-protocol fence is (which has no switch here). A ground
    # station that wants the fence on a real vehicle sets FENCE_ENABLE 1 anyway.
    ParamSpec(FENCE_ENABLE, 1.0),
    ParamSpec(FENCE_TYPE, 7.0),  # altitude, circle and polygon: 3.5's default
    ParamSpec(FENCE_ACTION, 1.0),  # 1 RTL (or land), 0 report only
    ParamSpec(FENCE_TOTAL, 0.0),
)

LEGACY_ARDUCOPTER = replace(ARDUCOPTER, params=ARDUCOPTER.params + _LEGACY_PARAMS)
"""ArduCopter with 3.5's stream-rate and fence parameters added."""


def flavour_for(flavour: str, firmware: str) -> AutopilotFlavour:
    """The flavour object of a configuration (``legacy`` adds its parameters).

    Raises
    ------
    ValueError
        An unknown flavour, or ``legacy`` with another flavour than ``ardupilot``.
    """
    if firmware != "legacy":
        return flavour_named(flavour)
    if flavour != ARDUCOPTER.name:
        raise ValueError(f"firmware 'legacy' needs flavour 'ardupilot', got {flavour!r}")
    return LEGACY_ARDUCOPTER


@dataclass(frozen=True)
class Version:
    """What AUTOPILOT_VERSION reports: the version word and the capability bits."""

    flight_sw_version: int  # major << 24 | minor << 16 | patch << 8 | 0xFF (official)
    capabilities: int


# The protocols the stub speaks; PX4 reports these plus the mission fence and rally
# lists, which it keeps (no MAVFTP, so no FTP bit).
_STUB_PROTOCOLS = (
    mav.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | mav.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mav.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2
)
_PX4 = Version(
    0x011000FF,  # PX4 1.16.0
    _STUB_PROTOCOLS
    | mav.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
    | mav.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY,
)
_ARDUCOPTER_4_0_7 = Version(0x040007FF, 64495)  # 0xFBEF, as ArduCopter 4.0.7 SITL sends
# 4.0 brought MAVFTP and the mission-protocol fence and rally points: 3.5.7 reports the
# same bits without those three (0x3BCF).
_ARDUCOPTER_3_5_7 = Version(
    0x030507FF,
    _ARDUCOPTER_4_0_7.capabilities
    & ~(
        mav.MAV_PROTOCOL_CAPABILITY_FTP
        | mav.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
        | mav.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
    ),
)
_VERSIONS = {
    ("px4", "current"): _PX4,
    ("ardupilot", "current"): _ARDUCOPTER_4_0_7,
    ("ardupilot", "legacy"): _ARDUCOPTER_3_5_7,
}


def version_of(flavour: str, firmware: str) -> Version:
    """The AUTOPILOT_VERSION contents of a flavour and firmware generation."""
    return _VERSIONS[(flavour, firmware)]
