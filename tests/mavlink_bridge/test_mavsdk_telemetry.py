"""What the MAVSDK backend keeps of MAVSDK's telemetry, with MAVSDK's own types."""

import math

import numpy as np
import pytest
from mavsdk.asyncio.plugins.telemetry import (
    FixType,
    GpsInfo,
    Heading,
    HomePosition,
    Position,
    PositionNed,
    PositionVelocityNed,
    VelocityNed,
)

from mavlink_bridge.frames import Anchor
from mavlink_bridge.mavsdk_telemetry import MavsdkTelemetry, wire_anchor


def _home(alt_m: float) -> HomePosition:
    return HomePosition(0, 47.397742, 8.545594, alt_m, 0.0, 1.0, 2.0, -0.5)


def test_before_any_report_it_says_what_is_missing_and_has_no_sample():
    t = MavsdkTelemetry()
    assert t.sample() is None
    assert t.missing() == [
        "position (MAVSDK publishes it only with a GPS fix)",
        "local position (LOCAL_POSITION_NED)",
    ]
    t.take_gps(GpsInfo(4, FixType.FIX_2D))
    assert t.missing()[0] == "a 3-D GPS fix (fix type 2, 4 satellites)"
    assert t.frame_reports() == {
        "home": None, "home_local_ned_m": None, "origin": None, "position": None,
        "local_ned_m": None,
    }  # fmt: skip


def test_a_sample_takes_the_local_position_and_speed_and_the_global_position():
    t = MavsdkTelemetry()
    t.take_position(Position(47.4, 8.5, 500.25, 12.0))
    only_global = t.sample()
    assert only_global is not None and only_global.local_ned_m is None
    assert math.isnan(only_global.speed_m_s) and math.isnan(only_global.yaw_deg)
    t.take_local(PositionVelocityNed(PositionNed(1.0, 2.0, -3.0), VelocityNed(3.0, 4.0, 0.0)))
    t.take_heading(Heading(91.5))
    t.take_gps(GpsInfo(12, FixType.FIX_3D))
    s = t.sample()
    assert s is not None and s.time_s == t.local[2]
    assert s.local_ned_m == (1.0, 2.0, -3.0) and s.speed_m_s == 5.0 and s.yaw_deg == 91.5
    assert (s.lat_deg, s.lon_deg, s.alt_amsl_m) == (47.4, 8.5, 500.25)
    assert t.missing() == []


def test_home_and_positions_go_to_the_frame_at_the_wire_resolution():
    t = MavsdkTelemetry()
    # MAVSDK's altitudes are float32: 488.123 arrives 10 µm off.
    t.take_home(_home(float(np.float32(488.123))))
    t.take_position(Position(47.39774251, 8.54559449, float(np.float32(500.5)), 12.0))
    reports = t.frame_reports()
    assert reports["home"] == Anchor(47.397742, 8.545594, 488.123)
    assert reports["home_local_ned_m"] == (1.0, 2.0, -0.5)
    assert reports["position"] == Anchor(47.3977425, 8.5455945, 500.5)


def test_the_origin_comes_from_the_link_and_a_message_naming_no_point_keeps_it():
    t = MavsdkTelemetry()
    t.take_origin(473977420, 85455940, 488000)
    assert t.frame_reports()["origin"] == Anchor(47.397742, 8.545594, 488.0)
    t.take_origin(2**31 - 1, 85455940, 488000)  # a latitude of 214°: no point
    assert t.origin == Anchor(47.397742, 8.545594, 488.0)


@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_wire_anchor_names_no_point_for_values_that_are_not_one(bad):
    assert wire_anchor(bad, 8.5, 488.0) is None
    assert wire_anchor(47.3977421234, 8.5455941234, 488.0004) == Anchor(
        47.3977421, 8.5455941, 488.0
    )
