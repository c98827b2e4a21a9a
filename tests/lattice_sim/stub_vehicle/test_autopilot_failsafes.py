"""The autopilot's failsafes in flight: link loss, low battery, geofence."""

import math

import numpy as np
import pytest

from lattice_sim.stub_vehicle.frames import PX4_SITL_HOME, LocalFrame
from lattice_sim.stub_vehicle.missions import MissionItem
from mavlink_bridge.dialect import mav

HOME_ALT = PX4_SITL_HOME.alt_amsl_m
FRAME = LocalFrame(PX4_SITL_HOME)


@pytest.mark.parametrize(("flavour", "hold"), [("px4", "HOLD"), ("ardupilot", "LOITER")])
def test_losing_the_ground_station_holds_then_returns(airborne, fly, flavour, hold):
    ap, sent, _ = airborne(flavour, gcs_timeout_s=5.0, gcs_rtl_after_s=10.0)
    ap.request_mode("POSCTL" if flavour == "px4" else "ALT_HOLD")
    sent.clear()
    ap.gcs_heartbeat()
    heard_s = ap.time_s
    assert fly(ap, 20, until=lambda: ap.mode == hold)
    assert ap.time_s - heard_s == pytest.approx(5.0, abs=0.06)
    assert sent.texts()[:2] == ["Failsafe: ground station lost, holding", f"Mode {hold}"]
    assert sent[0].severity == mav.MAV_SEVERITY_CRITICAL
    assert fly(ap, 20, until=lambda: ap.mode == "RTL")
    assert ap.time_s - heard_s == pytest.approx(15.0, abs=0.11)
    assert "Failsafe: ground station lost, returning" in sent.texts()
    ap.gcs_heartbeat()
    assert sent.texts()[-1] == "Ground station regained" and ap.mode == "RTL"


def test_the_link_timeout_is_at_least_three_wall_clock_heartbeats(airborne, fly):
    ap, _, _ = airborne(speedup=10.0, gcs_timeout_s=5.0)
    ap.gcs_heartbeat()
    heard_s = ap.time_s
    assert fly(ap, 60, until=lambda: ap.failsafes.active is not None)
    assert ap.time_s - heard_s == pytest.approx(30.0, abs=0.06)  # 3 heartbeats at 10x


def test_without_a_ground_station_ever_there_is_no_link_failsafe(airborne, fly):
    ap, sent, _ = airborne()
    fly(ap, 60)
    assert ap.mode == "HOLD" and sent.texts() == []


def test_low_battery_returns_to_launch(make_autopilot, fly):
    ap, sent, _ = make_autopilot(low_battery=0.9)
    ap.kin.battery_remaining = 0.91
    ap.arm()
    ap.takeoff(HOME_ALT + 10)
    assert fly(ap, 60, until=lambda: ap.mode == "RTL")
    assert ap.kin.battery_remaining < 0.9
    assert sent.texts()[-2:] == ["Failsafe: low battery, returning", "Mode RTL"]


def _fence(command: int, points, radius_m: float = 0.0) -> list[MissionItem]:
    fence = []
    for seq, (n, e) in enumerate(points):
        lat, lon, _ = FRAME.to_geodetic(np.array([n, e, 0.0]))
        x, y = round(lat * 1e7), round(lon * 1e7)
        fence.append(MissionItem(seq, 0, command, 0, 1, radius_m, 0, 0, 0, x, y, 0.0, 1))
    return fence


@pytest.mark.parametrize(
    "fence",
    [
        _fence(mav.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, [(0, 0)], radius_m=12.0),
        _fence(
            mav.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
            [(-12, -12), (12, -12), (12, 12), (-12, 12)],
        ),
    ],
    ids=["circle", "polygon"],
)
def test_leaving_the_geofence_returns_to_launch(airborne, fly, fence):
    ap, sent, lists = airborne(alt_m=5.0)
    lists[1] = fence
    lat, lon, _ = FRAME.to_geodetic(np.array([25.0, 0.0, 0.0]))
    ap.reposition(lat, lon, HOME_ALT + 5, math.nan)
    assert fly(ap, 30, until=lambda: ap.mode == "RTL")
    assert 12.0 < ap.kin.position_ned_m[0] < 12.3
    assert sent.texts()[-2:] == ["Failsafe: geofence breached, returning", "Mode RTL"]


def test_a_failsafe_never_triggers_on_the_ground(make_autopilot, fly):
    ap, sent, _ = make_autopilot(low_battery=1.1)
    ap.gcs_heartbeat()
    ap.arm()
    fly(ap, 8)
    assert ap.failsafes.active is None and sent.texts() == ["Armed"]
