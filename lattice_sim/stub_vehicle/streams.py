"""Telemetry of the legacy firmware: ArduPilot's stream groups, asked for by rate.

ArduCopter 3.5 streams nothing on its own (``SR0_*`` default 0): it sends a group of
messages once a ground station asks with REQUEST_DATA_STREAM (msg 66:
``req_stream_id``, ``req_message_rate`` Hz, ``start_stop``) or sets the group's
``SR0_*`` parameter. REQUEST_DATA_STREAM writes that same parameter, so a PARAM_READ
shows the rate asked for. Followed: ``GCS_MAVLINK::handle_request_data_stream`` and
``GCS_MAVLINK_Copter::data_stream_send`` of ArduCopter 3.5 (MAV_DATA_STREAM_ALL sets
every group; ``start_stop`` 0 or rate 0 stops one; another ``start_stop`` is ignored;
rates are whole Hz, at most 50). Each group lists only the messages the stub encodes
(:mod:`.telemetry`): it has no RAW_IMU, RC_CHANNELS, VFR_HUD, AHRS or
EKF_STATUS_REPORT, so those groups are accepted and send nothing. HOME_POSITION is in
no group (3.5 sends it on MAV_CMD_GET_HOME_POSITION only), nor are EXTENDED_SYS_STATE
and GPS_GLOBAL_ORIGIN. Rates are in vehicle time.
"""

from __future__ import annotations

import math

from lattice_sim.stub_vehicle.autopilot import Autopilot
from lattice_sim.stub_vehicle.firmware import STREAM_RATE_PARAMS
from lattice_sim.stub_vehicle.telemetry import Telemetry
from mavlink_bridge.dialect import Message, mav

__all__ = ["GROUPS", "MAX_RATE_HZ", "LegacyStreams", "rate_hz"]

GROUPS: dict[int, tuple[int, ...]] = {
    mav.MAV_DATA_STREAM_RAW_SENSORS: (),
    mav.MAV_DATA_STREAM_EXTENDED_STATUS: (
        mav.MAVLINK_MSG_ID_SYS_STATUS,
        mav.MAVLINK_MSG_ID_MISSION_CURRENT,
        mav.MAVLINK_MSG_ID_GPS_RAW_INT,
    ),
    mav.MAV_DATA_STREAM_RC_CHANNELS: (),
    mav.MAV_DATA_STREAM_RAW_CONTROLLER: (),
    mav.MAV_DATA_STREAM_POSITION: (
        mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
        mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
    ),
    mav.MAV_DATA_STREAM_EXTRA1: (mav.MAVLINK_MSG_ID_ATTITUDE,),
    mav.MAV_DATA_STREAM_EXTRA2: (),
    mav.MAV_DATA_STREAM_EXTRA3: (
        mav.MAVLINK_MSG_ID_SYSTEM_TIME,
        mav.MAVLINK_MSG_ID_BATTERY_STATUS,
    ),
}
"""MAV_DATA_STREAM group → the stub's messages in it, in ArduCopter 3.5's order."""

MAX_RATE_HZ = 50  # streams are triggered from a 50 Hz loop


def rate_hz(value: float) -> int:
    """The rate a ``SR0_*`` value streams at: whole Hz (integer parameters, rounded as
    ArduPilot's PARAM_SET rounds them), 0 to :data:`MAX_RATE_HZ`."""
    if not math.isfinite(value):
        return 0
    return max(0, min(int(value + 0.01), MAX_RATE_HZ))


class LegacyStreams:
    """The stream groups of one legacy vehicle, driving its telemetry's periods.

    Every periodic message starts off; :meth:`poll` applies the ``SR0_*`` parameters
    whenever one changed (by PARAM_SET or REQUEST_DATA_STREAM).

    Parameters
    ----------
    autopilot : Autopilot
        Holds the ``SR0_*`` parameters.
    telemetry : Telemetry
        Whose periods are set.
    """

    def __init__(self, autopilot: Autopilot, telemetry: Telemetry) -> None:
        self._autopilot = autopilot
        self._telemetry = telemetry
        for msg_id in list(telemetry.periods_s):
            telemetry.set_period(msg_id, math.inf)
        self._applied: dict[int, int] = dict.fromkeys(STREAM_RATE_PARAMS, 0)
        self.poll()

    def request(self, msg: Message) -> None:
        """REQUEST_DATA_STREAM: set the rate of one group, or of all."""
        if msg.start_stop not in (0, 1):
            return
        rate = msg.req_message_rate if msg.start_stop == 1 else 0
        if msg.req_stream_id == mav.MAV_DATA_STREAM_ALL:
            names = list(STREAM_RATE_PARAMS.values())
        else:
            names = [STREAM_RATE_PARAMS[msg.req_stream_id]] if msg.req_stream_id in GROUPS else []
        for name in names:
            self._autopilot.set_param(name, float(rate))
        self.poll()

    def poll(self) -> None:
        """Apply the ``SR0_*`` rates that changed since the last call."""
        params = self._autopilot.params
        for group, name in STREAM_RATE_PARAMS.items():
            hz = rate_hz(params[name])
            if hz != self._applied[group]:
                self._applied[group] = hz
                period_s = 1.0 / hz if hz else math.inf
                for msg_id in GROUPS[group]:
                    self._telemetry.set_period(msg_id, period_s)

    def rates_hz(self) -> dict[int, int]:
        """The rate each group streams at now, by MAV_DATA_STREAM id."""
        return dict(self._applied)
